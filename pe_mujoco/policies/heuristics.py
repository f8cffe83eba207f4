"""Heuristic reference policies (DESIGN §6): fixed role weights through Eq. 19, and random.

``pursuit-only`` (α = 1) and ``equal-weights`` (α = β = γ = 1/3) mix the forces stored in
the observation (Eq. 18/20) and map the resulting vector to a move with the angular
mapping of Eq. 19, exactly as a trained Multi-Head actor's output is executed. They read
nothing but the observation, so they run unchanged on either backend.

Every heuristic is built for one observation layout (Scenario fields ``memory`` and
``extra_forces``; ``make_heuristic`` takes the scenario's) and refuses rows of another
width: 57 floats are 53 + the memory or 53 + two extra forces, and only the layout tells.
"""

from __future__ import annotations

import numpy as np

from ..forces import angular_action, mix_forces
from ..grid.game import N_ACTIONS
from ..observe import observation_dim, observation_forces
from .streams import RowStreams


class ObservationLayout:
    """The observation a heuristic is built for: ``memory``, ``extra_forces`` and ``history``
    (Scenario fields), hence its width; ``check`` refuses rows of any other. Heuristics read
    the current observation only, which leads the row."""

    def __init__(self, memory: bool = False, extra_forces: tuple[str, ...] = (),
                 history: int = 0):
        self.memory = bool(memory)
        self.extra_forces = tuple(extra_forces)
        self.history = int(history)
        self.obs_dim = observation_dim(self.memory, self.extra_forces, self.history)

    def check(self, obs: np.ndarray, who: str) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            parts = ["53"] + (["4 memory"] if self.memory else []) + [
                f"2 f_{f}" for f in self.extra_forces]
            times, history = ((f" times {1 + self.history}", f", history = {self.history}")
                              if self.history else ("", ""))
            raise ValueError(f"{who}: obs must have shape (N, {self.obs_dim}) (one row per "
                             f"pursuer: {' + '.join(parts)}{times}, the scenario's memory = "
                             f"{self.memory}, extra_forces = {list(self.extra_forces)}"
                             f"{history}), got {obs.shape}")
        return obs


class FixedWeightsPolicy:
    """Constant role weights (α, β, γ) on F_goal, F_coh, F_sep (Eq. 18-20, then Eq. 19)."""

    def __init__(self, name: str, weights: tuple[float, float, float], stay_norm: float,
                 layout: ObservationLayout | None = None):
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"{name}: weights must be three finite numbers (α, β, γ), "
                             f"got {weights!r}")
        self.name = name
        self.weights = w
        self.stay_norm = float(stay_norm)
        self.layout = layout or ObservationLayout()

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        forces = observation_forces(self.layout.check(obs, self.name)).astype(np.float64)
        return angular_action(mix_forces(self.weights, forces), self.stay_norm)

    def explain(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        obs = self.layout.check(obs, self.name)
        forces = observation_forces(obs).astype(np.float64)
        return {"weights": np.broadcast_to(self.weights, (len(obs), 3)).copy(),
                "forces": forces}


class RandomPolicy:
    """Uniform random moves (Table 1 order, stay included), each row's from its own stream
    (``streams.RowStreams``: ``seed``, and the episode's seed and pursuer once ``reset_rows``
    has started them)."""

    name = "random"

    def __init__(self, seed: int = 0, layout: ObservationLayout | None = None):
        self.seed = seed
        self.streams = RowStreams(seed)
        self.layout = layout or ObservationLayout()

    def reset_rows(self, rows: np.ndarray, seeds: np.ndarray, agents: np.ndarray) -> None:
        """Rows ``rows`` begin pursuer ``agents[i]`` of the episode of seed ``seeds[i]``
        (``policies.base.Policy``)."""
        self.streams.reset(rows, seeds, agents)

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        n = len(self.layout.check(obs, self.name))
        self.streams.fit(n)
        return self.streams.draw(np.arange(n), N_ACTIONS)

    def explain(self, obs: np.ndarray) -> None:
        return None


def pursuit_only(stay_norm: float = 1e-8, layout: ObservationLayout | None = None
                 ) -> FixedWeightsPolicy:
    """α = 1, β = γ = 0: step towards the nearest sensed evader."""
    return FixedWeightsPolicy("pursuit-only", (1.0, 0.0, 0.0), stay_norm, layout)


def equal_weights(stay_norm: float = 1e-8, layout: ObservationLayout | None = None
                  ) -> FixedWeightsPolicy:
    """α = β = γ = 1/3."""
    third = 1.0 / 3.0
    return FixedWeightsPolicy("equal-weights", (third, third, third), stay_norm, layout)


HEURISTICS = ("pursuit-only", "equal-weights", "random", "encircle", "herd")
