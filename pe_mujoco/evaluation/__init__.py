"""Noise-free evaluation of any Policy (``episodes``), and the tallies plugged into it: role
weights per situation (``roles``), evader sides (``sides``), the per-step trace (``trace``)."""
