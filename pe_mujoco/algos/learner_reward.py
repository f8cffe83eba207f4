"""What the learner is paid: the env's Eq. 6 reward plus the opt-in learning aids (DESIGN §6).

- **Shaping** (``RunConfig.shaping`` = c > 0): potential-based (Ng, Harada and Russell 1999),
  so the optimal policy is unchanged. Per pursuer, ``Φ(o) = -c d(o) / r_s`` with ``d`` the
  Manhattan length of its flank target offset (``forces.flank_target_one``: a free side of the
  nearest visible evader, or the evader itself when no side is left to it) and, with no evader
  visible, ``d = NO_EVADER_DISTANCE(r_s) = √2 r_s + 1``: no visible evader gives a larger
  distance than any evader within r_s can (``‖e‖₁ ≤ √2 ‖e‖₂ ≤ √2 r_s``, and a side is one cell
  further), so seeing one never lowers Φ. With ``RunConfig.shaping_target = "herd"``, ``d``
  is the Manhattan length of the ``herd`` heuristic's target offset instead: the beater cell
  b (``forces.herd_target_one``) for the pursuer that F_herd makes the beater, the flank
  target for every other. The learner's reward is
  ``r + γ Φ(o') - Φ(o)``, with ``Φ(o') = 0`` when the episode terminated (truncation
  bootstraps, so it keeps ``Φ(o')``).
- **Penalty warm-up** (``RunConfig.penalty_warmup`` = N > 0): while fewer than N training
  episodes have ended, ``r_m`` is added back for every invalid move, so penalties paid before
  any capture do not push the separation weight up early.

Logged returns and evaluations always use the env's own reward.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from ..config import Scenario
from ..observe import row_scratch, row_target
from .common.learner import Transition
from .run_config import SHAPING_TARGETS


def no_evader_distance(r_s: float) -> float:
    """The flank distance ``d`` (cells) of a pursuer that sees no evader: √2 r_s + 1."""
    return math.sqrt(2.0) * float(r_s) + 1.0


@njit(cache=True)
def _flank_distances(obs, r_s, none_distance, herd, out):
    """``out[i]`` = Manhattan length of row i's flank target offset (``herd``: its beater
    cell's when row i is the beater; ``none_distance`` when the row sees no evader);
    ``obs`` (N, D)."""
    rel_p, pres_p, rel_e, pres_e, patch, walls, target = row_scratch()
    for i in range(obs.shape[0]):
        if row_target(obs[i], r_s, herd, rel_p, pres_p, rel_e, pres_e, patch, walls, target):
            out[i] = abs(target[0]) + abs(target[1])
        else:
            out[i] = none_distance


def flank_distance(obs: np.ndarray, r_s: float, target: str = "flank") -> np.ndarray:
    """The shaping distance ``d`` (cells) of every observation row to its ``target`` cell
    (``flank`` or ``herd``, module docstring): (..., D) -> (...)."""
    if target not in SHAPING_TARGETS:
        raise ValueError(f"target must be one of {SHAPING_TARGETS}, got {target!r}")
    obs = np.asarray(obs)
    flat = np.ascontiguousarray(obs.reshape(-1, obs.shape[-1]))
    out = np.empty(len(flat), np.float64)
    _flank_distances(flat, float(r_s), no_evader_distance(r_s), target == "herd", out)
    return out.reshape(obs.shape[:-1])


def flank_potential(obs: np.ndarray, r_s: float, coef: float,
                    target: str = "flank") -> np.ndarray:
    """``Φ(o) = -coef d(o) / r_s`` of every observation row (module docstring)."""
    return -float(coef) * flank_distance(obs, r_s, target) / float(r_s)


class LearnerReward:
    """Turns the env's transition into the one the learner records (module docstring)."""

    def __init__(self, shaping: float, penalty_warmup: int, gamma: float,
                 shaping_target: str = "flank"):
        self.shaping = float(shaping)
        self.target = shaping_target
        self.penalty_warmup = int(penalty_warmup)
        self.gamma = float(gamma)

    @property
    def shaped(self) -> bool:
        return self.shaping > 0

    def __call__(self, transition: Transition, invalid: np.ndarray, scenario: Scenario,
                 episodes_done: int) -> tuple[Transition, np.ndarray | None]:
        """(the learner's transition, the shaping terms (B, P) or None when shaping is off).

        ``invalid`` (B, P) marks this step's invalid moves, ``scenario`` is the env's (the
        curriculum stage's during the stage), ``episodes_done`` the training episodes ended
        before this step. With every aid off the env's transition is returned as it is.
        """
        warm = episodes_done < self.penalty_warmup
        if not (self.shaped or warm):
            return transition, None
        reward = transition.reward
        if warm:
            # In the reward's own precision, so that a lone invalid move's -r_m becomes 0.
            dtype = reward.dtype
            reward = reward + dtype.type(scenario.invalid_move_penalty) * np.asarray(
                invalid, dtype)
        shaping = None
        if self.shaped:
            phi = flank_potential(transition.obs, scenario.r_s, self.shaping, self.target)
            phi_next = flank_potential(transition.next_obs, scenario.r_s, self.shaping,
                                       self.target)
            alive = ~np.asarray(transition.terminated, np.bool_)
            shaping = self.gamma * phi_next * alive[:, None] - phi
            reward = (reward + shaping).astype(transition.reward.dtype)
        return dataclasses.replace(transition, reward=reward), shaping
