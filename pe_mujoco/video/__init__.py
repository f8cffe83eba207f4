"""Episode videos: frames from inside the grid step, a HUD, role colours, a weights panel,
side-by-side comparisons, and the MP4 / GIF writer (``pe-mujoco render``)."""
