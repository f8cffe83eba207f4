"""The grid referee (DESIGN §2), compiled: one step of B environments.

The rules are sequential by nature (pursuers move one at a time in a random order, each seeing
the cells the previous ones left), so they are written as plain loops over agents and compiled
with numba; numpy's per-call overhead on arrays of ten agents cost more than the rule itself
(see ``pe-mujoco bench env``). Everything here is the single source of truth for both backends:
the MuJoCo backend replays the trace this module records.

Occupancy codes of the ``occ`` grid (B, W, H): see ``FREE`` ... ``EVADER``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .rng import randbelow

FREE, STATIC, DYNAMIC, PURSUER, EVADER = 0, 1, 2, 3, 4
STAY = 4
# Table 1 order: up, down, left, right, stay.
MOVES = np.array([[0, 1], [0, -1], [-1, 0], [1, 0], [0, 0]], dtype=np.int64)

# Capture phases recorded per evader: when in the step it was captured.
NOT_CAPTURED, CAPTURED_AFTER_PURSUERS, CAPTURED_AFTER_EVADERS = 0, 1, 2


@njit(cache=True, inline="always")
def _inside(x: int, y: int, W: int, H: int) -> bool:
    return 0 <= x < W and 0 <= y < H


@njit(cache=True, inline="always")
def is_obstacle(code: int) -> bool:
    """A cell code that blocks like a wall (static or dynamic obstacle)."""
    return code == STATIC or code == DYNAMIC  # noqa: SIM109 (numba: no tuple membership)


@njit(cache=True, inline="always")
def shuffle(order, n, rng, b):
    """Fisher-Yates on ``order[:n]`` with env ``b``'s stream (the referee's only shuffle)."""
    for i in range(n - 1, 0, -1):
        j = randbelow(rng, b, i + 1)
        order[i], order[j] = order[j], order[i]


@njit(cache=True)
def relocate(occ, cells, b, i, tx, ty, kind):
    """Move body ``i`` of ``cells[b]`` to (tx, ty), keeping the occupancy grid in step."""
    occ[b, cells[b, i, 0], cells[b, i, 1]] = FREE
    occ[b, tx, ty] = kind
    cells[b, i, 0] = tx
    cells[b, i, 1] = ty


@njit(cache=True)
def capture_check(b, occ, pursuers, evaders, alive, surround, k, walls_count,
                   capture_reward, rewards, captured_phase, phase):
    """Capture every live evader that meets the rule; pay its contributors (Eq. 6)."""
    W, H = occ.shape[1], occ.shape[2]
    n_p, n_e = pursuers.shape[1], evaders.shape[1]
    captured = np.zeros(n_e, dtype=np.bool_)
    for e in range(n_e):
        if not alive[b, e]:
            continue
        ex, ey = evaders[b, e, 0], evaders[b, e, 1]
        n_pursuer_sides = 0
        n_wall_sides = 0
        for m in range(4):
            nx, ny = ex + MOVES[m, 0], ey + MOVES[m, 1]
            if not _inside(nx, ny, W, H):
                n_wall_sides += 1
            else:
                c = occ[b, nx, ny]
                if c == PURSUER:
                    n_pursuer_sides += 1
                elif is_obstacle(c):
                    n_wall_sides += 1
        if surround:
            sides = n_pursuer_sides + (n_wall_sides if walls_count else 0)
            captured[e] = sides >= k
        else:
            captured[e] = n_pursuer_sides >= 1
    # All evaders are judged on the same board, then removed together.
    for e in range(n_e):
        if not captured[e]:
            continue
        ex, ey = evaders[b, e, 0], evaders[b, e, 1]
        for p in range(n_p):
            if abs(pursuers[b, p, 0] - ex) + abs(pursuers[b, p, 1] - ey) == 1:
                rewards[b, p] += capture_reward
        alive[b, e] = False
        occ[b, ex, ey] = FREE
        captured_phase[b, e] = phase


@njit(cache=True)
def move_pursuers(b, occ, pursuers, actions, rng, penalty, rewards, invalid):
    """Step 1: pursuers move one at a time in a fresh random permutation."""
    W, H = occ.shape[1], occ.shape[2]
    n_p = pursuers.shape[1]
    order = np.arange(n_p)
    shuffle(order, n_p, rng, b)
    for i in range(n_p):
        p = order[i]
        a = actions[b, p]
        if a == STAY:
            continue
        x, y = pursuers[b, p, 0], pursuers[b, p, 1]
        tx, ty = x + MOVES[a, 0], y + MOVES[a, 1]
        if _inside(tx, ty, W, H) and occ[b, tx, ty] == FREE:
            relocate(occ, pursuers, b, p, tx, ty, PURSUER)
        else:
            invalid[b, p] = True
            rewards[b, p] -= penalty


@njit(cache=True)
def evader_submove(b, e, occ, pursuers, evaders, rng, r_s2):
    """One evader sub-move: flee the nearest sensed pursuer, ties and no-threat at random."""
    W, H = occ.shape[1], occ.shape[2]
    n_p = pursuers.shape[1]
    ex, ey = evaders[b, e, 0], evaders[b, e, 1]
    threat = np.empty(n_p, dtype=np.int64)
    n_threat = 0
    for p in range(n_p):
        dx, dy = pursuers[b, p, 0] - ex, pursuers[b, p, 1] - ey
        if dx * dx + dy * dy <= r_s2:
            threat[n_threat] = p
            n_threat += 1
    cand = np.empty(5, dtype=np.int64)
    n_cand = 0
    best = -1
    for m in range(5):
        tx, ty = ex + MOVES[m, 0], ey + MOVES[m, 1]
        if m != STAY and not (_inside(tx, ty, W, H) and occ[b, tx, ty] == FREE):
            continue
        # Squared distances are integers, so ties are exact.
        score = 0
        if n_threat > 0:
            score = 1 << 40
            for i in range(n_threat):
                p = threat[i]
                dx, dy = pursuers[b, p, 0] - tx, pursuers[b, p, 1] - ty
                d2 = dx * dx + dy * dy
                if d2 < score:
                    score = d2
        if score > best:
            best = score
            n_cand = 0
        if score == best:
            cand[n_cand] = m
            n_cand += 1
    m = cand[randbelow(rng, b, n_cand)]
    if m != STAY:
        tx, ty = ex + MOVES[m, 0], ey + MOVES[m, 1]
        relocate(occ, evaders, b, e, tx, ty, EVADER)


@njit(cache=True)
def move_dynamic_obstacles(b, occ, dynamic, heading, rng):
    """Step 4: keep heading while the next cell is free, else a random free heading."""
    W, H = occ.shape[1], occ.shape[2]
    free = np.empty(4, dtype=np.int64)
    for o in range(dynamic.shape[1]):
        x, y = dynamic[b, o, 0], dynamic[b, o, 1]
        h = heading[b, o]
        tx, ty = x + MOVES[h, 0], y + MOVES[h, 1]
        if not (_inside(tx, ty, W, H) and occ[b, tx, ty] == FREE):
            n_free = 0
            for m in range(4):
                cx, cy = x + MOVES[m, 0], y + MOVES[m, 1]
                if _inside(cx, cy, W, H) and occ[b, cx, cy] == FREE:
                    free[n_free] = m
                    n_free += 1
            if n_free == 0:
                continue
            h = free[randbelow(rng, b, n_free)]
            heading[b, o] = h
            tx, ty = x + MOVES[h, 0], y + MOVES[h, 1]
        relocate(occ, dynamic, b, o, tx, ty, DYNAMIC)


# The two copies below are loops rather than ``dst[:] = src``: an array-to-array slice
# assignment makes numba compile the formatting of its shape-mismatch error, which was most
# of the referee's compile time on a cold cache.
@njit(cache=True, nogil=True)
def copy_cells(dst, src):
    """``dst[:] = src`` for (N, 2) cell arrays."""
    for i in range(src.shape[0]):
        dst[i, 0] = src[i, 0]
        dst[i, 1] = src[i, 1]


@njit(cache=True, nogil=True)
def copy_board(dst, src):
    """``dst[:] = src`` for (W, H) occupancy boards."""
    for x in range(src.shape[0]):
        for y in range(src.shape[1]):
            dst[x, y] = src[x, y]


@njit(cache=True)
def step_batch(occ, pursuers, evaders, alive, dynamic, heading, rng, actions, active,
               evader_speed, surround, k, walls_count, r_s2, capture_reward, penalty,
               rewards, invalid, captured_phase, evader_trace, evader_slot):
    """Advance every ``active`` environment by one step of DESIGN §2, in place.

    Outputs (written): ``rewards`` (B, P), ``invalid`` (B, P), ``captured_phase`` (B, E),
    ``evader_trace`` (B, E*speed, E, 2) evader cells after each sub-move slot and
    ``evader_slot`` (B, E*speed) the evader that moved in that slot (-1: none).
    """
    n_b, n_e = evaders.shape[0], evaders.shape[1]
    order = np.empty(n_e, dtype=np.int64)
    for b in range(n_b):
        rewards[b, :] = 0.0
        invalid[b, :] = False
        captured_phase[b, :] = NOT_CAPTURED
        evader_slot[b, :] = -1
        if not active[b]:
            for s in range(evader_trace.shape[1]):
                copy_cells(evader_trace[b, s], evaders[b])
            continue
        move_pursuers(b, occ, pursuers, actions, rng, penalty, rewards, invalid)
        capture_check(b, occ, pursuers, evaders, alive, surround, k, walls_count,
                       capture_reward, rewards, captured_phase, CAPTURED_AFTER_PURSUERS)
        # Step 3: live evaders in random order, each making all its sub-moves.
        n_live = 0
        for e in range(n_e):
            if alive[b, e]:
                order[n_live] = e
                n_live += 1
        shuffle(order, n_live, rng, b)
        slot = 0
        for i in range(n_live):
            e = order[i]
            for _ in range(evader_speed):
                evader_submove(b, e, occ, pursuers, evaders, rng, r_s2)
                evader_slot[b, slot] = e
                copy_cells(evader_trace[b, slot], evaders[b])
                slot += 1
        for s in range(slot, evader_trace.shape[1]):
            copy_cells(evader_trace[b, s], evaders[b])
        move_dynamic_obstacles(b, occ, dynamic, heading, rng)
        capture_check(b, occ, pursuers, evaders, alive, surround, k, walls_count,
                       capture_reward, rewards, captured_phase, CAPTURED_AFTER_EVADERS)
