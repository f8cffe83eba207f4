"""What every front shares: argument resolution, spaces, observation, state and info.

``GameFront`` wraps one backend of B environments and turns its cell arrays into the §3
observation, the global state and the per-env info arrays. The gymnasium, vector and
PettingZoo fronts are thin shells over it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ..config import SCENARIO_FIELDS, Scenario, make_scenario
from ..grid.game import StepOutcome
from ..observe import (
    MEMORY_AGE_CAP,
    MEMORY_LAYOUT,
    OBS_LAYOUT,
    ObservationHistory,
    Observer,
    global_state,
    observation_dim,
    observation_layout,
    state_dim,
)
from .backends import Backend, make_backend

RENDER_MODES = ("rgb_array",)
# A grid step lasts T = 0.2 s on the physics backend (DESIGN §5); both backends say so.
RENDER_FPS = 5


def resolve_arguments(scenario: str | Scenario | dict | None, kwargs: dict[str, Any]
                      ) -> tuple[Scenario, dict[str, Any]]:
    """Split keyword arguments into scenario overrides and backend options."""
    overrides = {k: v for k, v in kwargs.items() if k in SCENARIO_FIELDS}
    options = {k: v for k, v in kwargs.items() if k not in SCENARIO_FIELDS}
    return make_scenario(scenario, **overrides), options


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, "
                         f"got {render_mode!r}")
    return render_mode


def observation_bounds(scenario: Scenario | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of one pursuer's floats: unit-scaled slots, F_sep up to 6 neighbours at d=1.

    With ``scenario.memory`` the 4 memory floats follow: the remembered cell was within r_s
    when seen and the pursuer moves at most one cell a step until the memory expires. Extra
    forces follow: unit vectors (F_flank, F_search, F_herd) and F_sep^P over 4 pursuer
    slots. With ``scenario.history`` = k these bounds repeat k times, once per past
    observation.
    """
    memory = scenario is not None and scenario.memory
    extra = () if scenario is None else scenario.extra_forces
    history = 0 if scenario is None else scenario.history
    low = np.full(observation_dim(memory, extra), -1.0, np.float32)
    high = np.ones(observation_dim(memory, extra), np.float32)
    if "sep_p" in extra:  # Eq. 14 over the 4 pursuer slots at d = 1
        sep_p = observation_layout(memory, extra)["f_sep_p"]
        low[sep_p], high[sep_p] = -4.0, 4.0
    if memory:
        reach = 1.0 + MEMORY_AGE_CAP / scenario.r_s
        mem = MEMORY_LAYOUT["memory"]
        low[mem] = [-reach, -reach, 0.0, 0.0]
        high[mem] = [reach, reach, 1.0, 1.0]
    for name in ("walls", "patch"):
        low[OBS_LAYOUT[name]] = 0.0
    for s in range(6):  # presence flags of the 4 pursuer and 2 evader slots
        low[3 * s + 2] = 0.0
    low[OBS_LAYOUT["f_sep"]] = -6.0
    high[OBS_LAYOUT["f_sep"]] = 6.0
    return np.tile(low, 1 + history), np.tile(high, 1 + history)


def pursuer_observation_space(n_pursuers: int, scenario: Scenario | None = None) -> spaces.Box:
    low, high = observation_bounds(scenario)
    return spaces.Box(np.tile(low, (n_pursuers, 1)), np.tile(high, (n_pursuers, 1)),
                      dtype=np.float32)


def joint_action_space(n_pursuers: int) -> spaces.MultiDiscrete:
    """One Table 1 move (0..4) per pursuer."""
    return spaces.MultiDiscrete(np.full(n_pursuers, 5, np.int64))


def render_metadata() -> dict[str, Any]:
    """A fresh ``metadata`` dict (fronts and wrappers may change their own copy)."""
    return {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}


class FrontShell:
    """What every front's constructor does first: check ``render_mode`` and open the
    ``GameFront`` of its arguments (scenario overrides and backend options mixed)."""

    front: GameFront
    scenario: Scenario
    render_mode: str | None

    def _open_front(self, scenario: str | Scenario | dict | None, backend: str, num_envs: int,
                    render_mode: str | None, kwargs: dict[str, Any]) -> Scenario:
        self.render_mode = check_render_mode(render_mode)
        self.front = GameFront.from_arguments(scenario, backend, num_envs, kwargs)
        self.scenario = self.front.scenario
        return self.scenario


class GameFront:
    """A backend of B envs plus the observation, state and info they produce."""

    @classmethod
    def from_arguments(cls, scenario: str | Scenario | dict | None, backend: str,
                       num_envs: int, kwargs: dict[str, Any]) -> GameFront:
        """A front's constructor arguments: scenario overrides and backend options mixed."""
        sc, options = resolve_arguments(scenario, kwargs)
        return cls(sc, backend, num_envs, options)

    def __init__(self, scenario: Scenario, backend: str, num_envs: int,
                 backend_options: dict[str, Any]):
        self.scenario = scenario
        self.backend_name = backend
        self.num_envs = num_envs
        self.backend: Backend = make_backend(backend, scenario, num_envs, **backend_options)
        self.observer = Observer(num_envs, scenario.n_pursuers, scenario.r_s, scenario.r_rep,
                                 scenario.memory, scenario.extra_forces)
        self.state_dim = state_dim(scenario.n_pursuers, scenario.n_evaders)
        self.history = (ObservationHistory(num_envs, scenario.n_pursuers,
                                           self.observer.obs.shape[-1], scenario.history)
                        if scenario.history else None)

    def observe(self) -> np.ndarray:
        """(B, P, 53) observations of the current cells (a reused buffer), followed by the
        ``scenario.history`` previous ones when it is on (``observe.ObservationHistory``)."""
        b = self.backend
        s = b.sensed()
        if s is None:
            obs = self.observer.observe(b.pursuers, b.evaders, b.alive, b.occ, t=b.t)
        else:
            obs = self.observer.observe(s.pursuers, s.evaders, s.alive, s.occ, s.seen,
                                        s.noise, t=b.t, own=s.own)
        return obs if self.history is None else self.history.push(obs, b.t)

    @property
    def forces(self) -> np.ndarray:
        """(B, P, 3, 2) F_goal, F_coh, F_sep of the last observation."""
        return self.observer.forces

    def state(self) -> np.ndarray:
        """(B, 3(P+E)+1) global state (centralised critics only)."""
        b, sc = self.backend, self.scenario
        return global_state(b.pursuers, b.evaders, b.alive, b.t, sc.width, sc.height,
                            sc.max_steps)

    def infos(self, outcome: StepOutcome | None) -> dict[str, np.ndarray]:
        """Per-env info arrays, with leading axis B, of the current state."""
        b, sc = self.backend, self.scenario
        B, P = self.num_envs, sc.n_pursuers
        info: dict[str, np.ndarray] = {
            "agent_rewards": (outcome.rewards.copy() if outcome is not None
                              else np.zeros((B, P), np.float32)),
            "state": self.state(),
            "forces": self.forces.astype(np.float32),
            "captured": ~b.alive,
            "invalid_moves": (outcome.invalid.copy() if outcome is not None
                              else np.zeros((B, P), np.bool_)),
            "step": b.t.copy(),
        }
        for key, value in b.diagnostics().items():
            info[key] = value
        return info

    def close(self) -> None:
        self.backend.close()
