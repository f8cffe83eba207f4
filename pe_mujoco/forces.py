"""Behavioural force primitives (paper Eq. 9-14) and the angular mapping (Eq. 19).

Pure functions over any leading batch shape. Inputs are the *observed* neighbours of a
pursuer (DESIGN §3): relative positions ``rel`` (..., K, 2) in cells with a ``present`` mask
(..., K); absent slots are ignored. Because they read only what the observation holds, a
policy recomputes exactly the env's forces from the observation alone.

Each primitive is written once, for one agent, as a compiled function (``*_one``); the
observation builder calls those directly and the public functions map them over the batch.
(Vectorised numpy versions cost 135 µs per single-env step, more than the whole game.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .grid.rules import MOVES, STAY

__all__ = [
    "pursuit_force", "cohesion_force", "separation_force", "behaviour_forces",
    "mix_forces", "angular_action", "action_vectors", "MOVES",
]


@njit(cache=True)
def pursuit_one(rel_e, pres_e, out):
    """Eq. 9-10: unit vector to the nearest present evader; zero if none (or on it)."""
    out[0] = 0.0
    out[1] = 0.0
    best = math.inf
    for j in range(rel_e.shape[0]):
        if pres_e[j]:
            d = math.sqrt(rel_e[j, 0] * rel_e[j, 0] + rel_e[j, 1] * rel_e[j, 1])
            if d < best:
                best = d
                if d > 0:
                    out[0] = rel_e[j, 0] / d
                    out[1] = rel_e[j, 1] / d
                else:
                    out[0] = 0.0
                    out[1] = 0.0


@njit(cache=True)
def cohesion_one(rel_p, pres_p, r_rep, out):
    """Eq. 11-12: mean unit vector to pursuers with r_rep < d <= r_s; zero if none.

    ``present`` already means "sensed within r_s", so only r_rep is tested here.
    """
    sx, sy, n = 0.0, 0.0, 0
    for j in range(rel_p.shape[0]):
        if pres_p[j]:
            d = math.sqrt(rel_p[j, 0] * rel_p[j, 0] + rel_p[j, 1] * rel_p[j, 1])
            if d > r_rep:
                sx += rel_p[j, 0] / d
                sy += rel_p[j, 1] / d
                n += 1
    out[0] = sx / n if n else 0.0
    out[1] = sy / n if n else 0.0


@njit(cache=True)
def separation_one(rel, pres, r_rep, out):
    """Eq. 13-14: ``out -= Σ (p_j - p_a)/d²`` over agents with 0 < d <= r_rep (accumulates).

    Not normalised, as written in the paper; call once for pursuers and once for evaders.
    """
    r2 = r_rep * r_rep
    for j in range(rel.shape[0]):
        if pres[j]:
            d2 = rel[j, 0] * rel[j, 0] + rel[j, 1] * rel[j, 1]
            if 0 < d2 <= r2:
                out[0] -= rel[j, 0] / d2
                out[1] -= rel[j, 1] / d2


@njit(cache=True)
def forces_one(rel_p, pres_p, rel_e, pres_e, r_rep, out):
    """Fill ``out`` (3, 2) with F_goal, F_coh, F_sep of one pursuer."""
    pursuit_one(rel_e, pres_e, out[0])
    cohesion_one(rel_p, pres_p, r_rep, out[1])
    out[2, 0] = 0.0
    out[2, 1] = 0.0
    separation_one(rel_p, pres_p, r_rep, out[2])
    separation_one(rel_e, pres_e, r_rep, out[2])


@njit(cache=True)
def _forces_flat(rel_p, pres_p, rel_e, pres_e, r_rep, out):
    for i in range(out.shape[0]):
        forces_one(rel_p[i], pres_p[i], rel_e[i], pres_e[i], r_rep, out[i])


def _flat(rel, present):
    rel = np.ascontiguousarray(rel, dtype=np.float64)
    present = np.ascontiguousarray(present, dtype=np.bool_)
    if rel.shape[-1] != 2 or rel.shape[:-1] != present.shape:
        raise ValueError(f"rel must be (..., K, 2) and present (..., K); got {rel.shape} and "
                         f"{present.shape}")
    lead = rel.shape[:-2]
    # An explicit row count: reshape(-1, 0, 2) cannot infer -1 when there are no slots.
    n = int(np.prod(lead))
    return lead, rel.reshape(n, *rel.shape[-2:]), present.reshape(n, present.shape[-1])


def behaviour_forces(rel_pursuers: np.ndarray, pursuers_present: np.ndarray,
                     rel_evaders: np.ndarray, evaders_present: np.ndarray,
                     r_rep: float) -> np.ndarray:
    """``(F_goal, F_coh, F_sep)`` as (..., 3, 2) from the observed neighbours (Eq. 9-14)."""
    lead, rp, pp = _flat(rel_pursuers, pursuers_present)
    lead_e, re, pe = _flat(rel_evaders, evaders_present)
    if lead != lead_e:
        raise ValueError(f"pursuer and evader batch shapes differ: {lead} vs {lead_e}")
    out = np.zeros((rp.shape[0], 3, 2))
    _forces_flat(rp, pp, re, pe, float(r_rep), out)
    return out.reshape(*lead, 3, 2)


def _no_slots(lead_shape):
    return np.zeros((*lead_shape, 0, 2)), np.zeros((*lead_shape, 0), np.bool_)


def pursuit_force(rel_evaders: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Eq. 9-10 over a batch: (..., K, 2), (..., K) -> (..., 2)."""
    rel_p, pres_p = _no_slots(np.shape(present)[:-1])
    return behaviour_forces(rel_p, pres_p, rel_evaders, present, 1.0)[..., 0, :]


def cohesion_force(rel_pursuers: np.ndarray, present: np.ndarray, r_rep: float) -> np.ndarray:
    """Eq. 11-12 over a batch: (..., K, 2), (..., K) -> (..., 2)."""
    rel_e, pres_e = _no_slots(np.shape(present)[:-1])
    return behaviour_forces(rel_pursuers, present, rel_e, pres_e, r_rep)[..., 1, :]


def separation_force(rel_agents: np.ndarray, present: np.ndarray, r_rep: float) -> np.ndarray:
    """Eq. 13-14 over a batch: (..., K, 2), (..., K) -> (..., 2)."""
    rel_e, pres_e = _no_slots(np.shape(present)[:-1])
    return behaviour_forces(rel_agents, present, rel_e, pres_e, r_rep)[..., 2, :]


def mix_forces(weights: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Eq. 18/20: ``a = α F_goal + β F_coh + γ F_sep``; weights (..., 3), forces (..., 3, 2)."""
    return np.einsum("...k,...kd->...d", weights, forces)


_SECTOR_TO_ACTION = np.array([3, 0, 2, 1], dtype=np.int64)  # right, up, left, down


def angular_action(vec: np.ndarray, stay_norm: float = 1e-8) -> np.ndarray:
    """Eq. 19 with Table 1: control vectors (..., 2) -> moves 0 up 1 down 2 left 3 right 4 stay.

    θ = atan2(F_y, F_x) in degrees mod 360: right [315, 360) ∪ [0, 45), up [45, 135),
    left [135, 225), down [225, 315); ``stay`` when ‖F‖ < stay_norm.
    """
    vec = np.asarray(vec, dtype=np.float64)
    theta = np.mod(np.degrees(np.arctan2(vec[..., 1], vec[..., 0])), 360.0)
    sector = np.minimum(np.mod(theta + 45.0, 360.0) // 90.0, 3).astype(np.int64)
    action = _SECTOR_TO_ACTION[sector]
    return np.where(np.hypot(vec[..., 0], vec[..., 1]) < stay_norm, STAY, action)


def action_vectors(actions: np.ndarray) -> np.ndarray:
    """Unit move vector of each discrete action (stay is the zero vector)."""
    return MOVES[np.asarray(actions)].astype(np.float64)
