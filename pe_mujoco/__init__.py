"""pe-mujoco: multi-agent pursuit-evasion on an exact grid and on MuJoCo physics.

Importing the package registers ``pe_mujoco/PursuitEvasion-v0`` with gymnasium. Heavy parts
(gymnasium fronts, PettingZoo, dm_env, evaluation) load on first use, so ``import pe_mujoco``
stays fast and needs neither torch nor MuJoCo.
"""

from __future__ import annotations

import importlib
from typing import Any

from . import jit_cache  # noqa: F401  (first: sets numba's cache directory before numba loads)
from .config import PRESETS, ConfigError, Scenario, UnexpectedKeywordError, make_scenario
from .envs.registration import ENV_ID, register_envs

register_envs()

__version__ = "0.1.0"

# public name -> "module:attribute", resolved lazily
_LAZY = {
    "parallel_env": "pe_mujoco.envs.pettingzoo_env:parallel_env",
    "dm_env": "pe_mujoco.envs.dm_env_front:dm_env",
    "evaluate": "pe_mujoco.evaluation.episodes:evaluate",
    "make_policy": "pe_mujoco.algos.runs:make_policy",
    "PursuitEvasionEnv": "pe_mujoco.envs.gym_env:PursuitEvasionEnv",
    "PursuitEvasionVectorEnv": "pe_mujoco.envs.vector_env:PursuitEvasionVectorEnv",
    "AngularActions": "pe_mujoco.envs.wrappers:AngularActions",
}

__all__ = ["ENV_ID", "PRESETS", "ConfigError", "Scenario", "UnexpectedKeywordError",
           "make_scenario", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, _, attr = _LAZY[name].partition(":")
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pe_mujoco' has no attribute {name!r}")
