"""Fronts over the backends: gymnasium Env and VectorEnv, PettingZoo, dm_env.

The front classes load on first use, so that ``import pe_mujoco`` (which imports the
registration from here) stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

from .registration import ENV_ID, register_envs

# public name -> module of this package that defines it
_LAZY = {
    "PursuitEvasionEnv": "gym_env",
    "PursuitEvasionVectorEnv": "vector_env",
    "AngularActions": "wrappers",
    "FlattenPursuers": "wrappers",
}

__all__ = ["ENV_ID", "AngularActions", "FlattenPursuers", "PursuitEvasionEnv",
           "PursuitEvasionVectorEnv", "register_envs"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
