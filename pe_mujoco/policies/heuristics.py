"""Heuristic reference policies (DESIGN §6): fixed role weights through Eq. 19, and random.

``pursuit-only`` (α = 1) and ``equal-weights`` (α = β = γ = 1/3) mix the forces stored in
the observation (Eq. 18/20) and map the resulting vector to a move with the angular
mapping of Eq. 19, exactly as a trained Multi-Head actor's output is executed. They read
nothing but the observation, so they run unchanged on either backend.
"""

from __future__ import annotations

import numpy as np

from ..forces import angular_action, mix_forces
from ..grid.game import N_ACTIONS
from ..observe import OBS_DIM, OBS_DIM_MEMORY, observation_forces


def _check_obs(obs: np.ndarray, who: str) -> np.ndarray:
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1] not in (OBS_DIM, OBS_DIM_MEMORY):
        raise ValueError(f"{who}: obs must have shape (N, {OBS_DIM}) or (N, {OBS_DIM_MEMORY}) "
                         f"(one row per pursuer), got {obs.shape}")
    return obs


class FixedWeightsPolicy:
    """Constant role weights (α, β, γ) on F_goal, F_coh, F_sep (Eq. 18-20, then Eq. 19)."""

    def __init__(self, name: str, weights: tuple[float, float, float], stay_norm: float):
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"{name}: weights must be three finite numbers (α, β, γ), "
                             f"got {weights!r}")
        self.name = name
        self.weights = w
        self.stay_norm = float(stay_norm)

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        forces = observation_forces(_check_obs(obs, self.name)).astype(np.float64)
        return angular_action(mix_forces(self.weights, forces), self.stay_norm)

    def explain(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        obs = _check_obs(obs, self.name)
        forces = observation_forces(obs).astype(np.float64)
        return {"weights": np.broadcast_to(self.weights, (len(obs), 3)).copy(),
                "forces": forces}


class RandomPolicy:
    """Uniform random moves from a seeded generator (Table 1 order, stay included)."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        return self.rng.integers(0, N_ACTIONS, size=len(_check_obs(obs, self.name)))

    def explain(self, obs: np.ndarray) -> None:
        return None


def pursuit_only(stay_norm: float = 1e-8) -> FixedWeightsPolicy:
    """α = 1, β = γ = 0: step towards the nearest sensed evader."""
    return FixedWeightsPolicy("pursuit-only", (1.0, 0.0, 0.0), stay_norm)


def equal_weights(stay_norm: float = 1e-8) -> FixedWeightsPolicy:
    """α = β = γ = 1/3."""
    third = 1.0 / 3.0
    return FixedWeightsPolicy("equal-weights", (third, third, third), stay_norm)


HEURISTICS = ("pursuit-only", "equal-weights", "random", "encircle")
