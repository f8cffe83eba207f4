"""Entry points: evaluate, train, trace, render, bench, export-xml (``pe-mujoco --help``)."""
