"""``pe-mujoco bench``: one module per benchmark and the shared goal table."""
