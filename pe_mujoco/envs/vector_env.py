"""Native batched front: B games stepped in one compiled call, with autoreset.

Registered as the ``vector_entry_point`` of ``pe_mujoco/PursuitEvasion-v0``, so
``gymnasium.make_vec("pe_mujoco/PursuitEvasion-v0", num_envs=B)`` returns it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..config import Scenario
from ..grid.game import validate_actions
from .core import FrontShell, joint_action_space, pursuer_observation_space, render_metadata

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


class PursuitEvasionVectorEnv(FrontShell, VectorEnv):
    """B pursuit-evasion games; observations (B, P, 53), actions (B, P), rewards (B,).

    ``autoreset_mode``: ``"NextStep"`` (gymnasium's default: the step after an episode ends
    resets that env and returns its first observation with reward 0) or ``"SameStep"``
    (the ending step already returns the new episode's observation; the last one is in
    ``infos["final_obs"]`` and ``infos["final_info"]``).
    """

    def __init__(self, num_envs: int = 1, scenario: str | Scenario | dict | None = "paper",
                 backend: str = "grid", render_mode: str | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any):
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode must be one of "
                             f"{[m.value for m in AUTORESET_MODES]}, got {autoreset_mode!r}")
        sc = self._open_front(scenario, backend, num_envs, render_mode, kwargs)
        self.num_envs = num_envs
        # An attribute as on gymnasium's own vector envs, and in the metadata, where
        # gymnasium's wrappers look for it.
        self.autoreset_mode = mode
        self.metadata = {**render_metadata(),
                         "autoreset_mode": mode}
        self.single_observation_space = pursuer_observation_space(sc.n_pursuers, sc)
        self.single_action_space = joint_action_space(sc.n_pursuers)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._needs_reset = np.zeros(num_envs, np.bool_)
        self._rewards = np.zeros(num_envs, np.float64)
        self._started = False

    @property
    def backend(self):
        return self.front.backend

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None):
        """Reset all envs; an int ``seed`` seeds env i with ``seed + i``."""
        B = self.num_envs
        if seed is None:
            seeds = [None] * B
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(B)]
        else:
            seeds = list(seed)
            if len(seeds) != B:
                raise ValueError(f"seed list must have num_envs = {B} entries, got {len(seeds)}")
        self.front.backend.reset(seeds=seeds, options=[options] * B)
        self._needs_reset[:] = False
        self._started = True
        return self.front.observe().copy(), self._infos(None)

    def step(self, actions):
        if not self._started:
            raise RuntimeError("step() called before reset()")
        B = self.num_envs
        acts = validate_actions(actions, (B, self.scenario.n_pursuers))
        backend = self.front.backend
        reset_now = np.flatnonzero(self._needs_reset)
        if len(reset_now):
            # NextStep: these envs ended last step; this step starts them anew.
            backend.reset(envs=reset_now)
        # NextStep: envs reset in this call report their first state and do not move.
        outcome = backend.step(acts, active=~self._needs_reset if len(reset_now) else None)
        rewards = outcome.rewards.sum(axis=1).astype(np.float64)
        terminated = outcome.terminated.copy()
        truncated = outcome.truncated.copy()
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = self.front.observe().copy()
            final_info = self._infos(outcome)
            ended = np.flatnonzero(done)
            backend.reset(envs=ended)
            obs = self.front.observe().copy()
            infos = self._infos(outcome)
            infos["final_obs"] = final_obs
            infos["_final_obs"] = done.copy()
            infos["final_info"] = final_info
            infos["_final_info"] = done.copy()
            return obs, rewards, terminated, truncated, infos
        self._needs_reset = done
        return self.front.observe().copy(), rewards, terminated, truncated, self._infos(outcome)

    def _infos(self, outcome) -> dict[str, Any]:
        info: dict[str, Any] = self.front.infos(outcome)
        for key in list(info):
            info[f"_{key}"] = np.ones(self.num_envs, np.bool_)
        return info

    def set_overlay(self, overlay: dict | None, env_index: int = 0) -> None:
        self._overlay = (env_index, overlay)

    def render(self):
        if self.render_mode is None:
            return None
        index, overlay = getattr(self, "_overlay", (0, None))
        return self.front.backend.render(index, overlay=overlay)

    def close_extras(self, **kwargs: Any):
        self.front.close()
