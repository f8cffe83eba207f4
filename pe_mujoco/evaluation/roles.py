"""Which head dominates where: a policy's role weights averaged per situation of a pursuer.

A pursuer's *situation* at a step is read from the game state it acts on:

- ``none``: no live evader within r_s (Euclidean, as the observation senses, DESIGN §3);
- ``visible``: a live evader within r_s, none adjacent;
- ``adjacent``: a live evader at Manhattan distance 1 (a von Neumann neighbour cell).

``situation_weights`` plays noise-free evaluation episodes and, per situation, counts the
pursuer-steps, averages every head's weight over them, names the head of the largest mean
(the dominant head) and gives the share of pursuer-steps on which each head holds the
largest weight. The plain mean over all steps hides the split: with no evader in range the
pursuit weight multiplies a zero force and says nothing about pursuit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import Scenario
from ..observe import OBS_DIM
from ..policies import Policy, explained_heads, make_heuristic
from .episodes import SEED_SETS, evaluate

SITUATIONS = ("none", "visible", "adjacent")
"""Situation names, indexed by the codes ``situations`` returns."""
NONE, VISIBLE, ADJACENT = range(len(SITUATIONS))


def situations(pursuers: np.ndarray, evaders: np.ndarray, alive: np.ndarray,
               r_s: float) -> np.ndarray:
    """(..., P) int8 situation codes (``SITUATIONS``) of pursuers (..., P, 2) beside
    evaders (..., E, 2) of which ``alive`` (..., E) are still in the game."""
    pursuers = np.asarray(pursuers, np.int64)
    evaders = np.asarray(evaders, np.int64)
    alive = np.asarray(alive, bool)[..., None, :]
    offset = pursuers[..., :, None, :] - evaders[..., None, :, :]  # (..., P, E, 2)
    visible = alive & ((offset ** 2).sum(axis=-1) <= float(r_s) ** 2)
    adjacent = alive & (np.abs(offset).sum(axis=-1) == 1)
    return np.where(adjacent.any(axis=-1), ADJACENT,
                    np.where(visible.any(axis=-1), VISIBLE, NONE)).astype(np.int8)


def heuristic_has_role_weights(name: str) -> bool:
    """Whether heuristic ``name`` explains its moves with role weights (``pursuit-only`` and
    ``equal-weights`` do, ``random`` and ``encircle`` give none), asked of one all-zero
    observation: whether there are weights does not depend on what it observes."""
    info = make_heuristic(name).explain(np.zeros((1, OBS_DIM), np.float32))
    return info is not None and info.get("weights") is not None


class _NoRoleWeightsError(Exception):
    """The policy's ``explain`` gives no weights: there is nothing to tally."""


class SituationTally:
    """Pursuer-step counts, weight sums and largest-weight counts per situation."""

    def __init__(self, policy: Policy, r_s: float):
        self.policy, self.r_s = policy, float(r_s)
        self.heads: tuple[str, ...] | None = None
        self.count = np.zeros(len(SITUATIONS), np.int64)
        self.weight_sum: np.ndarray | None = None  # (S, K)
        self.largest: np.ndarray | None = None  # (S, K) pursuer-steps where head k is largest

    def watch(self, obs: np.ndarray, live: np.ndarray, backend: Any) -> None:
        """``evaluation.StepWatch``: tally the games still playing."""
        if not len(live):
            return
        info = self.policy.explain(obs[live].reshape(-1, obs.shape[-1]))
        if info is None or info.get("weights") is None:
            raise _NoRoleWeightsError
        heads = explained_heads(info)
        weights = np.asarray(info["weights"], np.float64)
        if weights.shape != (len(live) * obs.shape[1], len(heads)):
            raise ValueError(f"policy {self.policy.name!r}: explain() weights have shape "
                             f"{weights.shape} for {len(live) * obs.shape[1]} observations "
                             f"and heads {list(heads)}")
        if self.heads is None:
            self.heads = heads
            self.weight_sum = np.zeros((len(SITUATIONS), len(heads)))
            self.largest = np.zeros((len(SITUATIONS), len(heads)), np.int64)
        elif heads != self.heads:
            raise ValueError(f"policy {self.policy.name!r}: explain() named heads "
                             f"{list(self.heads)}, then {list(heads)}")
        where = situations(backend.pursuers[live], backend.evaders[live],
                           backend.alive[live], self.r_s).ravel()
        # Ties go to the first head, as the video's role colours (palette.dominant_roles).
        top = np.argmax(weights, axis=1)
        S, K = len(SITUATIONS), len(heads)
        self.count += np.bincount(where, minlength=S)
        np.add.at(self.weight_sum, where, weights)
        self.largest += np.bincount(where * K + top, minlength=S * K).reshape(S, K)

    def summary(self) -> dict[str, Any]:
        """``{"heads", "pursuer_steps", "situations": {name: row}}``, rows as documented
        in ``situation_weights``."""
        assert self.heads is not None and self.weight_sum is not None
        rows = {name: _row(self.heads, int(self.count[s]), self.weight_sum[s],
                           self.largest[s]) for s, name in enumerate(SITUATIONS)}
        rows["all"] = _row(self.heads, int(self.count.sum()), self.weight_sum.sum(axis=0),
                           self.largest.sum(axis=0))
        return {"heads": list(self.heads), "pursuer_steps": int(self.count.sum()),
                "situations": rows}


def _row(heads: tuple[str, ...], n: int, weight_sum: np.ndarray, largest: np.ndarray
         ) -> dict[str, Any]:
    if n == 0:
        return {"pursuer_steps": 0, "mean_weights": {h: None for h in heads},
                "dominant": None, "largest_share": {h: None for h in heads}}
    mean = weight_sum / n
    return {"pursuer_steps": n,
            "mean_weights": {h: float(v) for h, v in zip(heads, mean, strict=True)},
            "dominant": heads[int(np.argmax(mean))],
            "largest_share": {h: float(c) / n for h, c in zip(heads, largest, strict=True)}}


def situation_weights(policy: Policy | str, scenario: Scenario,
                      episodes: int = 100, seeds: str = "evaluation", backend: str = "grid",
                      num_envs: int | None = None, reset_options: dict | None = None,
                      **backend_options: Any) -> dict[str, Any] | None:
    """A policy's role weights per situation over ``episodes`` noise-free episodes of the
    ``seeds`` block (as ``evaluation.evaluate``); None when ``explain`` gives no weights.

    Returns ``{"policy", "heads", "scenario" (its fields), "backend", "seeds",
    "first_seed", "episodes", "success_rate", "pursuer_steps", "situations"}`` where
    ``situations`` maps each of ``none``, ``visible``, ``adjacent`` and ``all`` (every
    pursuer-step) to ``{"pursuer_steps": n, "mean_weights": {head: mean},
    "dominant": head of the largest mean, "largest_share": {head: share of the n
    pursuer-steps on which it is the largest weight}}`` (means, dominant and shares None
    when n = 0). Every pursuer-step of every game still playing counts once, in the state
    the policy acts on.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    if seeds not in SEED_SETS:
        raise ValueError(f"seeds must be one of {list(SEED_SETS)}, got {seeds!r}")
    if isinstance(policy, str):
        policy = make_heuristic(policy, scenario)
    tally = SituationTally(policy, scenario.r_s)
    try:
        result = evaluate(policy, scenario, episodes=episodes, backend=backend, seeds=seeds,
                          num_envs=num_envs, reset_options=reset_options, watch=tally.watch,
                          **backend_options)
    except _NoRoleWeightsError:
        return None
    return {"policy": policy.name, "scenario": result.scenario, "backend": backend,
            "seeds": seeds, "first_seed": result.first_seed, "episodes": episodes,
            "success_rate": result.success_rate, **tally.summary()}
