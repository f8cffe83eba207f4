"""The gymnasium front: one game, all pursuers acting jointly, a scalar team reward."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..config import Scenario
from ..grid.game import validate_actions
from .core import FrontShell, joint_action_space, pursuer_observation_space, render_metadata


class PursuitEvasionEnv(FrontShell, gym.Env):
    """``pe_mujoco/PursuitEvasion-v0``.

    Observation ``Box(n_pursuers, 53)`` (DESIGN §3), action ``MultiDiscrete([5] * n_pursuers)``
    in Table 1 order, reward = team sum of Eq. 6. ``info`` holds ``agent_rewards``, ``state``,
    ``forces``, ``captured``, ``invalid_moves``, ``step`` and the backend's diagnostics.

    Keyword arguments: ``scenario`` (preset name, ``Scenario`` or dict), ``backend``
    (``"grid"`` or ``"mujoco"``), ``render_mode``, any scenario field as an override, and
    the backend's own options.
    """

    metadata = render_metadata()

    def __init__(self, scenario: str | Scenario | dict | None = "paper", backend: str = "grid",
                 render_mode: str | None = None, **kwargs: Any):
        sc = self._open_front(scenario, backend, 1, render_mode, kwargs)
        self.observation_space = pursuer_observation_space(sc.n_pursuers, sc)
        self.action_space = joint_action_space(sc.n_pursuers)
        self._overlay: dict | None = None

    @property
    def backend(self):
        """The backend object (e.g. for ``backend.model`` / ``backend.data`` on MuJoCo)."""
        return self.front.backend

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.front.backend.reset(seeds=[seed], options=[options])
        self._overlay = None
        obs = self.front.observe()[0].copy()
        return obs, self._info(None)

    def step(self, action):
        action = validate_actions(action, (self.scenario.n_pursuers,))
        outcome = self.front.backend.step(action[None])
        obs = self.front.observe()[0].copy()
        reward = float(outcome.rewards[0].sum())
        return (obs, reward, bool(outcome.terminated[0]), bool(outcome.truncated[0]),
                self._info(outcome))

    def _info(self, outcome) -> dict[str, Any]:
        # Env 0 of the batch: every value stays a numpy array or numpy scalar.
        return {k: v[0] for k, v in self.front.infos(outcome).items()}

    def global_state(self) -> np.ndarray:
        return self.front.state()[0]

    def set_overlay(self, overlay: dict | None) -> None:
        """Hand the renderer per-pursuer ``weights`` (P, 3) and/or ``forces`` (P, 3, 2)."""
        self._overlay = overlay

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        return self.front.backend.render(0, overlay=self._overlay)

    def close(self):
        self.front.close()
