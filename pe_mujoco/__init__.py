"""pe-mujoco: multi-agent pursuit-evasion on an exact grid and on MuJoCo physics."""

from .config import PRESETS, ConfigError, Scenario, make_scenario

__version__ = "0.1.0"
__all__ = ["PRESETS", "ConfigError", "Scenario", "make_scenario", "__version__"]
