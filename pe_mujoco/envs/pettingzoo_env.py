"""The PettingZoo front: one game, each pursuer an agent ``pursuer_i`` with its own reward.

Same game as the gymnasium front (one ``GameFront`` with B = 1): the observation of
``pursuer_i`` is row i of the gymnasium observation, its reward is ``agent_rewards[i]``
(Eq. 6), and ``state()`` is the global state of DESIGN §3.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces

try:
    from pettingzoo import ParallelEnv
except ImportError as _err:  # an optional dependency (extra "pettingzoo")
    raise ImportError("the PettingZoo front needs pettingzoo: pip install "
                      "'pe-mujoco[pettingzoo]'") from _err

from ..config import Scenario
from ..grid.game import OPTION_KEYS, validate_actions
from .core import FrontShell, observation_bounds, render_metadata


class PursuitEvasionParallelEnv(FrontShell, ParallelEnv):
    """Parallel pursuit-evasion: agents ``pursuer_0 .. pursuer_{P-1}``.

    ``observation_space(agent)`` is ``Box(53)`` (DESIGN §3), ``action_space(agent)`` is
    ``Discrete(5)`` in Table 1 order. Every agent ends together: ``terminated`` when all
    evaders are captured, ``truncated`` at ``max_steps``; then ``agents`` is empty.
    Per-agent ``info``: ``forces`` (3, 2), ``invalid_move``, ``captured`` (E,), ``step``.
    """

    metadata = {"name": "pe_mujoco_pursuit_evasion_v0", **render_metadata(),
                "is_parallelizable": True}

    def __init__(self, scenario: str | Scenario | dict | None = "paper", backend: str = "grid",
                 render_mode: str | None = None, **kwargs: Any):
        sc = self._open_front(scenario, backend, 1, render_mode, kwargs)
        self.possible_agents = [f"pursuer_{i}" for i in range(sc.n_pursuers)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        low, high = observation_bounds(sc)
        # One space object per agent, returned every time (PettingZoo seeds spaces by identity).
        self.observation_spaces = {a: spaces.Box(low, high, dtype=np.float32)
                                   for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(5) for a in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, shape=(self.front.state_dim,), dtype=np.float32)
        self._actions = np.full((1, sc.n_pursuers), 4, np.int64)
        self._overlay: dict | None = None

    @property
    def backend(self):
        return self.front.backend

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self.agent_name_mapping:
            raise KeyError(f"unknown agent {agent!r}; agents are "
                           f"{self.possible_agents[0]} .. {self.possible_agents[-1]}")
        return agent

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``options`` may fix the state (keys of ``GridGame.reset``)."""
        state = None
        if options is not None:
            if not isinstance(options, dict):
                raise ValueError(f"options must be a dict with keys {list(OPTION_KEYS)}, "
                                 f"got {type(options).__name__}")
            state = {k: v for k, v in options.items() if k in OPTION_KEYS}
            ignored = sorted(set(options) - set(OPTION_KEYS))
            if ignored:
                # PettingZoo's own API test passes arbitrary options; a state key is never lost.
                warnings.warn(f"reset options {ignored} ignored; state keys are "
                              f"{list(OPTION_KEYS)}", stacklevel=2)
        self.front.backend.reset(seeds=[seed], options=[state or None])
        self.agents = list(self.possible_agents)
        self._overlay = None
        obs = self.front.observe()[0].copy()
        return self._per_agent_obs(obs), self._per_agent_info(None)

    def step(self, actions: dict[str, Any]):
        """Apply one move per live agent; every live agent must act."""
        if not self.agents:
            raise RuntimeError("step() called with no live agents: call reset() first")
        unknown = [a for a in actions if a not in self.agent_name_mapping]
        if unknown:
            raise KeyError(f"unknown agent(s) {unknown}; agents are {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise KeyError(f"no action for agent(s) {missing}; every live agent acts each step")
        # validate_actions names the offending pursuer_i, which is the agent's own name.
        self._actions[0] = validate_actions([actions[a] for a in self.possible_agents],
                                            (self.scenario.n_pursuers,))
        outcome = self.front.backend.step(self._actions)
        obs = self.front.observe()[0].copy()
        rewards = {a: float(outcome.rewards[0, i]) for i, a in enumerate(self.possible_agents)}
        term, trunc = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        terminations = dict.fromkeys(self.possible_agents, term)
        truncations = dict.fromkeys(self.possible_agents, trunc)
        out_obs = self._per_agent_obs(obs)
        infos = self._per_agent_info(outcome)
        if term or trunc:
            self.agents = []
        return out_obs, rewards, terminations, truncations, infos

    def _per_agent_obs(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def _per_agent_info(self, outcome) -> dict[str, dict[str, Any]]:
        forces = self.front.forces[0].astype(np.float32)
        invalid = (outcome.invalid[0].copy() if outcome is not None
                   else np.zeros(self.scenario.n_pursuers, np.bool_))
        captured = ~self.front.backend.alive[0]
        step = int(self.front.backend.t[0])
        return {a: {"forces": forces[i], "invalid_move": bool(invalid[i]),
                    "captured": captured, "step": step}
                for i, a in enumerate(self.possible_agents)}

    def state(self) -> np.ndarray:
        """Global state (DESIGN §3): (x/(W-1), y/(H-1), alive) per agent, then t/max_steps."""
        return self.front.state()[0]

    def set_overlay(self, overlay: dict | None) -> None:
        """Hand the renderer per-pursuer ``weights`` (P, 3) and/or ``forces`` (P, 3, 2)."""
        self._overlay = overlay

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            warnings.warn("render() called without render_mode; pass render_mode='rgb_array'",
                          stacklevel=2)
            return None
        return self.front.backend.render(0, overlay=self._overlay)

    def close(self) -> None:
        self.front.close()


def parallel_env(scenario: str | Scenario | dict | None = "paper", backend: str = "grid",
                 render_mode: str | None = None, **overrides: Any) -> PursuitEvasionParallelEnv:
    """``pe_mujoco.parallel_env(scenario="paper", n_pursuers=15)``: the PettingZoo front.

    ``overrides`` are scenario fields (DESIGN §4) or the backend's own options.
    """
    return PursuitEvasionParallelEnv(scenario, backend=backend, render_mode=render_mode,
                                     **overrides)
