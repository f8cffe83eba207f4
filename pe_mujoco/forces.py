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
    "mix_forces", "angular_action", "action_vectors", "MOVES", "flank_force", "search_force",
    "hold_force", "separation_pursuers_force", "FLANK_NONE", "FLANK_SIDE", "FLANK_CHASE",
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


# --- Coordination primitives (DESIGN §3.1): F_flank, F_search, F_hold, F_sep^P, F_herd ----
# ``patch`` is the observation's blocked-cell patch as a (2R+1, 2R+1) array in the same
# row-major order (row 0 is dy = +R, column 0 is dx = -R; 1 = obstacle or outside the grid).
# Cells beyond the patch are unknown and treated as free.

FLANK_NONE = 0
"""``flank_target_one``: no evader is visible (target (0, 0))."""
FLANK_SIDE = 1
"""``flank_target_one``: the target is a free side cell of the nearest visible evader."""
FLANK_CHASE = 2
"""``flank_target_one``: every free side went to a teammate (or none is free): the evader."""


@njit(cache=True)
def patch_blocked(patch, cx, cy):
    """Whether the cell at offset (cx, cy) is blocked according to ``patch`` (unknown: free)."""
    r = patch.shape[0] // 2
    if abs(cx) > r or abs(cy) > r:
        return False
    return patch[r - cy, cx + r] > 0.5


@njit(cache=True)
def move_free(m, rel_p, pres_p, rel_e, pres_e, patch):
    """Whether move ``m`` (0-3) lands on a cell that is neither blocked by the patch nor
    holds a visible pursuer or evader (offsets in cells)."""
    cx, cy = MOVES[m, 0], MOVES[m, 1]
    if patch_blocked(patch, cx, cy):
        return False
    for j in range(rel_p.shape[0]):
        if pres_p[j] and round(rel_p[j, 0]) == cx and round(rel_p[j, 1]) == cy:
            return False
    for j in range(rel_e.shape[0]):
        if pres_e[j] and round(rel_e[j, 0]) == cx and round(rel_e[j, 1]) == cy:
            return False
    return True


@njit(cache=True)
def _nearest_present(rel, pres):
    """Index of the nearest present slot (first on ties), -1 if none."""
    best, best_j = math.inf, -1
    for j in range(rel.shape[0]):
        if pres[j]:
            d2 = rel[j, 0] * rel[j, 0] + rel[j, 1] * rel[j, 1]
            if d2 < best:
                best, best_j = d2, j
    return best_j


@njit(cache=True)
def _nearest_evader_cell(rel_e, pres_e, out):
    """Zero the target ``out`` and return (seen, ex, ey): the nearest visible evader's cell
    offset, or seen False when none is visible."""
    out[0] = 0.0
    out[1] = 0.0
    e = _nearest_present(rel_e, pres_e)
    if e < 0:
        return False, 0, 0
    return True, round(rel_e[e, 0]), round(rel_e[e, 1])


@njit(cache=True)
def _before(ax, ay, bx, by):
    """Pursuer order of the allocation's ties: lower x first, then lower y. Every pursuer
    ranks two cells the same way, because relative offsets keep the absolute order."""
    return ax < bx or (ax == bx and ay < by)


@njit(cache=True)
def flank_target_one(rel_p, pres_p, rel_e, pres_e, patch, out):
    """The ``encircle`` target cell of one pursuer, as an offset (cells) into ``out`` (2,).

    The sides of the nearest visible evader E are its von Neumann cells in Table 1 order
    (up, down, left, right); a side is free unless the patch marks it blocked. The free sides
    are allocated greedily, nearest pair first, among this pursuer (at (0, 0)) and its visible
    teammates, by Manhattan distance: a side a pursuer already holds goes to it at distance 0;
    equal distances go to the pursuer with the lower x, then lower y, then to the earlier
    side. This pursuer's target is the side it is allocated. Returns FLANK_SIDE, FLANK_CHASE
    (no side left for it: the target is E itself) or FLANK_NONE (no evader visible: (0, 0)).
    """
    seen, ex, ey = _nearest_evader_cell(rel_e, pres_e, out)
    if not seen:
        return FLANK_NONE
    n_p = rel_p.shape[0]
    # pursuer 0 is this one, 1.. the present teammates
    px = np.zeros(n_p + 1, np.int64)
    py = np.zeros(n_p + 1, np.int64)
    n = 1
    for j in range(n_p):
        if pres_p[j]:
            px[n], py[n] = round(rel_p[j, 0]), round(rel_p[j, 1])
            n += 1
    side_free = np.zeros(4, np.bool_)
    for s in range(4):
        side_free[s] = not patch_blocked(patch, ex + MOVES[s, 0], ey + MOVES[s, 1])
    assigned = np.zeros(n, np.bool_)
    while True:
        best_d, best_i, best_s = 1 << 62, -1, -1
        for s in range(4):
            if not side_free[s]:
                continue
            cx, cy = ex + MOVES[s, 0], ey + MOVES[s, 1]
            for i in range(n):
                if assigned[i]:
                    continue
                d = abs(cx - px[i]) + abs(cy - py[i])
                if d < best_d or (d == best_d and _before(px[i], py[i], px[best_i], py[best_i])):
                    best_d, best_i, best_s = d, i, s
        if best_i < 0:
            out[0], out[1] = float(ex), float(ey)
            return FLANK_CHASE
        if best_i == 0:
            out[0] = float(ex + MOVES[best_s, 0])
            out[1] = float(ey + MOVES[best_s, 1])
            return FLANK_SIDE
        assigned[best_i] = True
        side_free[best_s] = False


@njit(cache=True)
def _unit_into(x, y, out):
    d = math.sqrt(x * x + y * y)
    out[0] = x / d if d > 0 else 0.0
    out[1] = y / d if d > 0 else 0.0


@njit(cache=True)
def flank_one(rel_p, pres_p, rel_e, pres_e, patch, out):
    """F_flank: unit vector toward the ``encircle`` target cell; zero when no evader is
    visible or the pursuer stands on its target."""
    flank_target_one(rel_p, pres_p, rel_e, pres_e, patch, out)
    _unit_into(out[0], out[1], out)


@njit(cache=True)
def search_one(memory, heading, out):
    """F_search: unit vector toward the remembered evader ``memory`` = (dx, dy, present) in
    cells, else the unit move of the wander ``heading`` (0-3, Table 1), else zero (-1)."""
    if memory[2] > 0.5 and (memory[0] != 0.0 or memory[1] != 0.0):
        _unit_into(memory[0], memory[1], out)
    elif 0 <= heading < 4:
        out[0] = float(MOVES[heading, 0])
        out[1] = float(MOVES[heading, 1])
    else:
        out[0] = 0.0
        out[1] = 0.0


@njit(cache=True)
def hold_one(out):
    """F_hold: the zero vector; Eq. 19 maps any mix dominated by it to ``stay`` once the
    mixed vector is shorter than ``stay_norm``."""
    out[0] = 0.0
    out[1] = 0.0


@njit(cache=True)
def separation_pursuers_one(rel_p, pres_p, r_rep, out):
    """F_sep^P: Eq. 13-14 over the other pursuers only (evaders do not repel)."""
    out[0] = 0.0
    out[1] = 0.0
    separation_one(rel_p, pres_p, r_rep, out)


@njit(cache=True)
def herd_target_one(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s, out):
    """The herding cell of one pursuer, as an offset (cells) into ``out`` (2,); returns
    whether this pursuer is the nearest evader's beater (else ``out`` is (0, 0)).

    ``walls`` are the pursuer's wall distances up, down, left, right in cells (the
    observation's, capped at ``r_s``: a capped wall is unknown). The nearest visible evader
    E's distance to a known wall w is ``walls[w] - <E, m_w>``; of the walls at least one cell
    from E, the nearest (first in Table 1 order on ties) gives the beater cell b = E + m_w,
    between E and that wall. Unless b is blocked, the beater is the pursuer nearest to b
    among this one and its visible teammates (ties as ``flank_target_one``): an evader flees
    from its nearest pursuer, so a beater on its wall side drives it into the open, where
    every side of it can be taken."""
    seen, ex, ey = _nearest_evader_cell(rel_e, pres_e, out)
    if not seen:
        return False
    best_d, best_w = 1 << 62, -1
    for w in range(4):
        if walls[w] > r_s - 1e-3:  # capped: that wall is r_s or more away, unknown
            continue
        d = round(walls[w]) - (ex * MOVES[w, 0] + ey * MOVES[w, 1])
        if 1 <= d < best_d:
            best_d, best_w = d, w
    if best_w < 0:
        return False
    bx, by = ex + MOVES[best_w, 0], ey + MOVES[best_w, 1]
    if patch_blocked(patch, bx, by):
        return False
    mine = abs(bx) + abs(by)
    for j in range(rel_p.shape[0]):
        if pres_p[j]:
            px, py = round(rel_p[j, 0]), round(rel_p[j, 1])
            d = abs(bx - px) + abs(by - py)
            if d < mine or (d == mine and _before(px, py, 0, 0)):
                return False
    out[0], out[1] = float(bx), float(by)
    return True


@njit(cache=True)
def herd_one(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s, out):
    """F_herd: unit vector toward the beater cell for the beater; zero for every other
    pursuer, with no evader or known wall in sight, and on the cell itself."""
    herd_target_one(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s, out)
    _unit_into(out[0], out[1], out)


@njit(cache=True)
def _herd_flat(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s, out):
    for i in range(out.shape[0]):
        herd_one(rel_p[i], pres_p[i], rel_e[i], pres_e[i], patch[i], walls[i], r_s, out[i])


@njit(cache=True)
def _flank_flat(rel_p, pres_p, rel_e, pres_e, patch, out):
    for i in range(out.shape[0]):
        flank_one(rel_p[i], pres_p[i], rel_e[i], pres_e[i], patch[i], out[i])


@njit(cache=True)
def _search_flat(memory, heading, out):
    for i in range(out.shape[0]):
        search_one(memory[i], heading[i], out[i])


@njit(cache=True)
def _sep_p_flat(rel_p, pres_p, r_rep, out):
    for i in range(out.shape[0]):
        separation_pursuers_one(rel_p[i], pres_p[i], r_rep, out[i])


def flank_force(rel_pursuers: np.ndarray, pursuers_present: np.ndarray,
                rel_evaders: np.ndarray, evaders_present: np.ndarray,
                patch: np.ndarray) -> np.ndarray:
    """F_flank over a batch: neighbours as in ``behaviour_forces``, ``patch`` (..., S, S)
    -> (..., 2)."""
    lead, rp, pp = _flat(rel_pursuers, pursuers_present)
    lead_e, re, pe = _flat(rel_evaders, evaders_present)
    patch = np.ascontiguousarray(patch, dtype=np.float64)
    if lead != lead_e or patch.shape[:-2] != lead or patch.shape[-1] != patch.shape[-2]:
        raise ValueError(f"batch shapes differ or patch is not square: pursuers {lead}, "
                         f"evaders {lead_e}, patch {patch.shape}")
    out = np.zeros((rp.shape[0], 2))
    _flank_flat(rp, pp, re, pe, patch.reshape(rp.shape[0], *patch.shape[-2:]), out)
    return out.reshape(*lead, 2)


def search_force(memory: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """F_search over a batch: ``memory`` (..., 3) = (dx, dy, present) in cells, ``heading``
    (...) ints in -1..3 -> (..., 2)."""
    memory = np.ascontiguousarray(memory, dtype=np.float64)
    heading = np.ascontiguousarray(heading, dtype=np.int64)
    if memory.shape[-1] != 3 or memory.shape[:-1] != heading.shape:
        raise ValueError(f"memory must be (..., 3) and heading (...); got {memory.shape} and "
                         f"{heading.shape}")
    out = np.zeros((heading.size, 2))
    _search_flat(memory.reshape(-1, 3), heading.reshape(-1), out)
    return out.reshape(*heading.shape, 2)


def hold_force(lead_shape: tuple[int, ...]) -> np.ndarray:
    """F_hold over a batch: zeros (*lead_shape, 2)."""
    return np.zeros((*lead_shape, 2))


def separation_pursuers_force(rel_pursuers: np.ndarray, present: np.ndarray,
                              r_rep: float) -> np.ndarray:
    """F_sep^P over a batch: (..., K, 2), (..., K) -> (..., 2)."""
    lead, rp, pp = _flat(rel_pursuers, present)
    out = np.zeros((rp.shape[0], 2))
    _sep_p_flat(rp, pp, float(r_rep), out)
    return out.reshape(*lead, 2)


def herd_force(rel_pursuers: np.ndarray, pursuers_present: np.ndarray,
               rel_evaders: np.ndarray, evaders_present: np.ndarray, patch: np.ndarray,
               walls: np.ndarray, r_s: float) -> np.ndarray:
    """F_herd over a batch: neighbours and ``patch`` as in ``flank_force``, ``walls``
    (..., 4) wall distances in cells (up, down, left, right; ``r_s`` = unknown) -> (..., 2)."""
    lead, rp, pp = _flat(rel_pursuers, pursuers_present)
    lead_e, re, pe = _flat(rel_evaders, evaders_present)
    patch = np.ascontiguousarray(patch, dtype=np.float64)
    walls = np.ascontiguousarray(walls, dtype=np.float64)
    if (lead != lead_e or patch.shape[:-2] != lead or patch.shape[-1] != patch.shape[-2]
            or walls.shape != (*lead, 4)):
        raise ValueError(f"batch shapes differ, patch is not square or walls is not (..., 4): "
                         f"pursuers {lead}, evaders {lead_e}, patch {patch.shape}, walls "
                         f"{walls.shape}")
    out = np.zeros((rp.shape[0], 2))
    _herd_flat(rp, pp, re, pe, patch.reshape(rp.shape[0], *patch.shape[-2:]),
               walls.reshape(-1, 4), float(r_s), out)
    return out.reshape(*lead, 2)
