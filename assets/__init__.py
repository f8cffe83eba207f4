"""The MJCF pieces of the arena; installed as the package ``pe_mujoco.assets``."""
