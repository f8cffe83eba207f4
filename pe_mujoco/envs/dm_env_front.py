"""The dm_env front (for dm_control users): ``pe_mujoco.dm_env(scenario=..., backend=...)``.

One game, all pursuers acting jointly, as the gymnasium front, in dm_env's terms:
``TimeStep`` with ``FIRST`` / ``MID`` / ``LAST``; all evaders captured ends the episode with
discount 0 (termination), ``max_steps`` with discount 1 (truncation: bootstrap). A ``step``
on a fresh environment or after ``LAST`` starts a new episode.

Specs: observation ``{"pursuers": (P, 53) float32 (DESIGN §3), "state": (3(P+E)+1,)
float32}``, action ``(P,)`` int64 in {0..4} (Table 1 order), reward ``(P,)`` float32 per
pursuer (Eq. 6; the team reward is its sum), discount scalar in [0, 1].
"""

from __future__ import annotations

from typing import Any

import dm_env as _dm_env
import numpy as np
from dm_env import specs

from ..config import Scenario
from ..grid.game import validate_actions
from .core import GameFront, observation_bounds


class PursuitEvasionDmEnv(_dm_env.Environment):
    """``dm_env.Environment`` over one backend (``"grid"`` or ``"mujoco"``)."""

    def __init__(self, scenario: str | Scenario | dict | None = "paper", backend: str = "grid",
                 seed: int | None = None, **kwargs: Any):
        self.front = GameFront.from_arguments(scenario, backend, 1, kwargs)
        sc = self.front.scenario
        self.scenario = sc
        self._seed = seed
        self._needs_reset = True
        P = sc.n_pursuers
        low, high = observation_bounds()
        self._observation_spec = {
            "pursuers": specs.BoundedArray((P, low.size), np.float32, np.tile(low, (P, 1)),
                                           np.tile(high, (P, 1)), name="pursuers"),
            "state": specs.BoundedArray((self.front.state_dim,), np.float32, 0.0, 1.0,
                                        name="state"),
        }
        self._action_spec = specs.BoundedArray((P,), np.int64, 0, 4, name="moves")
        self._reward_spec = specs.Array((P,), np.float32, name="agent_rewards")

    @property
    def backend(self):
        """The backend object (``backend.model`` / ``backend.data`` on MuJoCo)."""
        return self.front.backend

    def _observation(self) -> dict[str, np.ndarray]:
        return {"pursuers": self.front.observe()[0].copy(),
                "state": self.front.state()[0].astype(np.float32)}

    def reset(self) -> _dm_env.TimeStep:
        """New episode; the first one uses ``seed``, later ones continue its stream."""
        seed, self._seed = self._seed, None
        self.front.backend.reset(seeds=[seed])
        self._needs_reset = False
        return _dm_env.restart(self._observation())

    def step(self, action) -> _dm_env.TimeStep:
        if self._needs_reset:
            return self.reset()
        moves = validate_actions(np.asarray(action), (self.scenario.n_pursuers,))
        out = self.front.backend.step(moves[None])
        reward = out.rewards[0].astype(np.float32)
        obs = self._observation()
        if out.terminated[0]:
            self._needs_reset = True
            return _dm_env.termination(reward, obs)
        if out.truncated[0]:
            self._needs_reset = True
            return _dm_env.truncation(reward, obs)
        return _dm_env.transition(reward, obs)

    def observation_spec(self) -> dict[str, specs.BoundedArray]:
        return self._observation_spec

    def action_spec(self) -> specs.BoundedArray:
        return self._action_spec

    def reward_spec(self) -> specs.Array:
        return self._reward_spec

    def close(self) -> None:
        self.front.close()


def dm_env(scenario: str | Scenario | dict | None = "paper", backend: str = "grid",
           **kwargs: Any) -> PursuitEvasionDmEnv:
    """A dm_env ``Environment``; keywords: ``seed``, scenario fields, backend options."""
    return PursuitEvasionDmEnv(scenario=scenario, backend=backend, **kwargs)
