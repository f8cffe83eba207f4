"""One module per ``pe-mujoco`` command (``add_arguments``, ``run``) and the CLI."""
