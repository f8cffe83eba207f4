"""Wrappers over the gymnasium front."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..forces import angular_action


class AngularActions(gym.ActionWrapper):
    """Take continuous control vectors ``Box(n_pursuers, 2)`` and execute them through Eq. 19.

    Each row ``(F_x, F_y)`` maps to the move whose Table 1 sector holds ``atan2(F_y, F_x)``,
    or to ``stay`` when its norm is below the scenario's ``stay_norm``.
    """

    def __init__(self, env: gym.Env, bound: float = 1.0):
        super().__init__(env)
        n = env.action_space.shape[0]
        self.stay_norm = env.unwrapped.scenario.stay_norm
        self.action_space = spaces.Box(-bound, bound, shape=(n, 2), dtype=np.float32)

    def action(self, action):
        vec = np.asarray(action, dtype=np.float64)
        if vec.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape} "
                             f"(one (F_x, F_y) per pursuer), got {vec.shape}")
        if not np.all(np.isfinite(vec)):
            raise ValueError("actions must be finite control vectors")
        return angular_action(vec, self.stay_norm)


class FlattenPursuers(gym.Wrapper):
    """Joint observation flattened to ``Box(n_pursuers * 53)`` for single-agent libraries."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        space = env.observation_space
        self.observation_space = spaces.Box(space.low.reshape(-1), space.high.reshape(-1),
                                            dtype=space.dtype)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs.reshape(-1), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs.reshape(-1), reward, terminated, truncated, info
