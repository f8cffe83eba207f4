"""Fronts over the backends: gymnasium Env and VectorEnv, PettingZoo, dm_env."""

from .gym_env import PursuitEvasionEnv
from .registration import ENV_ID, register_envs
from .vector_env import PursuitEvasionVectorEnv
from .wrappers import AngularActions, FlattenPursuers

register_envs()

__all__ = ["ENV_ID", "AngularActions", "FlattenPursuers", "PursuitEvasionEnv",
           "PursuitEvasionVectorEnv", "register_envs"]
