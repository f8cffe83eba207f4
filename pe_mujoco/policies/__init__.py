"""Policies: the ``Policy`` protocol and the heuristic references of DESIGN §6 (numpy only).

Trained runs are policies too; ``pe_mujoco.algos.make_policy`` loads them (the learners
live above this layer).
"""

from __future__ import annotations

from ..config import Scenario, make_scenario
from .base import DEFAULT_HEADS, Policy, explained_heads, observed_scenario, start_episodes
from .encircle import EncirclePolicy, HerdPolicy
from .heuristics import (
    HEURISTICS,
    FixedWeightsPolicy,
    ObservationLayout,
    RandomPolicy,
    equal_weights,
    pursuit_only,
)

__all__ = ["DEFAULT_HEADS", "HEURISTICS", "EncirclePolicy", "FixedWeightsPolicy", "HerdPolicy",
           "ObservationLayout", "Policy", "RandomPolicy", "equal_weights", "explained_heads",
           "make_heuristic", "observed_scenario", "pursuit_only", "start_episodes"]


def make_heuristic(name: str, scenario: str | Scenario | dict | None = "paper",
                   seed: int = 0) -> Policy:
    """A heuristic by name: ``pursuit-only``, ``equal-weights``, ``random``, ``encircle`` or
    ``herd`` (the last three seeded), reading the observation of ``scenario`` (its ``memory`` and
    ``extra_forces``)."""
    sc = make_scenario(scenario)
    layout = ObservationLayout(sc.memory, sc.extra_forces, sc.history)
    if name == "pursuit-only":
        return pursuit_only(sc.stay_norm, layout)
    if name == "equal-weights":
        return equal_weights(sc.stay_norm, layout)
    if name == "random":
        return RandomPolicy(seed, layout)
    if name == "encircle":
        return EncirclePolicy(sc.r_s, seed, layout)
    if name == "herd":
        return HerdPolicy(sc.r_s, seed, layout)
    raise ValueError(f"unknown heuristic {name!r}; allowed: {list(HEURISTICS)}")
