"""Local observation of each pursuer (DESIGN §3) and the global state of centralised critics.

The observation has a fixed size whatever the number of agents (53 floats), so a policy trained
with 10 pursuers runs with 15. Its named slices are ``OBS_LAYOUT``. The opt-in memory
(Scenario field ``memory``) appends 4 floats, ``observation_layout(memory=True)``; the opt-in
history (Scenario field ``history`` = k) follows the current observation with the k before it
(``ObservationHistory``, ``observation_layout(history=k)["history"]``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .config import EXTRA_FORCES
from .forces import (
    FLANK_NONE,
    behaviour_forces,
    flank_one,
    flank_target_one,
    forces_one,
    herd_one,
    herd_target_one,
    move_free,
    search_one,
    separation_pursuers_one,
)
from .grid.rules import is_obstacle

N_OBS_PURSUERS = 4
N_OBS_EVADERS = 2
PATCH_RADIUS = 2
PATCH_SIDE = 2 * PATCH_RADIUS + 1

OBS_LAYOUT: dict[str, slice] = {
    # (dx/r_s, dy/r_s, present) of the 4 nearest other pursuers within r_s, nearest first.
    "pursuers": slice(0, 12),
    # (dx/r_s, dy/r_s, present) of the 2 nearest live evaders within r_s, nearest first.
    "evaders": slice(12, 18),
    # min(d, r_s)/r_s to the walls up, down, left, right.
    "walls": slice(18, 22),
    # 5x5 blocked cells (1 = obstacle or outside), row-major, first row dy=+2, first col dx=-2.
    "patch": slice(22, 47),
    # F_goal, F_coh, F_sep (Eq. 9-14) as (x, y) each.
    "forces": slice(47, 53),
    "f_goal": slice(47, 49),
    "f_coh": slice(49, 51),
    "f_sep": slice(51, 53),
}
OBS_DIM = 53

MEMORY_AGE_CAP = 20
"""Steps a pursuer remembers an evader it no longer sees; older memories are forgotten."""
MEMORY_LAYOUT: dict[str, slice] = {
    # Last-seen evader (DESIGN §3): (dx/r_s, dy/r_s) from the pursuer now, age/MEMORY_AGE_CAP,
    # present.
    "memory": slice(53, 57),
}
OBS_DIM_MEMORY = 57


def observation_layout(memory: bool = False, extra_forces: tuple[str, ...] = (),
                       history: int = 0) -> dict[str, slice]:
    """Named slices of the observation: ``OBS_LAYOUT``, plus ``"memory"`` when it is on, plus
    ``"f_<name>"`` (2 floats) per extra force, in ``EXTRA_FORCES`` order, plus ``"history"``
    (the ``history`` past observations of that width, newest first) when it is on. Every
    other slice points into the current observation, which comes first."""
    layout = {**OBS_LAYOUT, **MEMORY_LAYOUT} if memory else dict(OBS_LAYOUT)
    start = OBS_DIM_MEMORY if memory else OBS_DIM
    for name in EXTRA_FORCES:
        if name in extra_forces:
            layout[f"f_{name}"] = slice(start, start + 2)
            start += 2
    if history:
        layout["history"] = slice(start, start * (1 + history))
    return layout


def observation_dim(memory: bool = False, extra_forces: tuple[str, ...] = (),
                    history: int = 0) -> int:
    """Floats per pursuer observation: 53, +4 with the memory, +2 per extra force, all of it
    times 1 + ``history``."""
    return ((OBS_DIM_MEMORY if memory else OBS_DIM) + 2 * len(extra_forces)) * (1 + history)


def state_dim(n_pursuers: int, n_evaders: int) -> int:
    """Size of the global state: (x, y, alive) per agent, then t/max_steps."""
    return 3 * (n_pursuers + n_evaders) + 1


@njit(cache=True)
def _offset(cells, b, j, x, y, a, first, noise):
    """(dx, dy) of body ``j`` of ``cells[b]`` as pursuer ``a`` at (x, y) senses it: the cell
    offset, plus ``noise[b, a, first + j]`` when there is sensor noise."""
    dx, dy = float(cells[b, j, 0] - x), float(cells[b, j, 1] - y)
    if noise is not None:
        dx += noise[b, a, first + j, 0]
        dy += noise[b, a, first + j, 1]
    return dx, dy


@njit(cache=True)
def _nearest(cells, live, b, x, y, skip, r_s2, k, best_d, best_j, a, first, seen, noise):
    """The ``k`` nearest bodies of ``cells[b]`` within r_s of (x, y), leaving out ``skip``,
    those ``live`` marks dead (None: none) and those pursuer ``a`` does not see (``seen[b, a,
    first + j]``; None: all seen), into ``best_j`` nearest first (insertion into a sorted top
    list; strict < keeps index order on ties). Returns how many."""
    n_best = 0
    for j in range(cells.shape[1]):
        if j == skip or (live is not None and not live[b, j]):
            continue
        if seen is not None and not seen[b, a, first + j]:
            continue
        dx, dy = _offset(cells, b, j, x, y, a, first, noise)
        d2 = dx * dx + dy * dy
        if d2 > r_s2:
            continue
        pos = n_best
        while pos > 0 and d2 < best_d[pos - 1]:
            best_d[pos] = best_d[pos - 1]
            best_j[pos] = best_j[pos - 1]
            pos -= 1
        best_d[pos] = d2
        best_j[pos] = j
        if n_best < k:
            n_best += 1
    return n_best


@njit(cache=True)
def _write_slots(cells, b, a, x, y, best_j, n_best, k, r_s, rel, pres, obs, slot0, first,
                 noise):
    """``(dx/r_s, dy/r_s, present)`` slots of pursuer ``a`` from ``obs[b, a, slot0]`` on,
    and the raw offsets."""
    for s in range(k):
        present = s < n_best
        pres[b, a, s] = present
        if present:
            dx, dy = _offset(cells, b, best_j[s], x, y, a, first, noise)
        else:
            dx, dy = 0.0, 0.0
        rel[b, a, s, 0] = dx
        rel[b, a, s, 1] = dy
        obs[b, a, slot0 + 3 * s] = dx / r_s
        obs[b, a, slot0 + 3 * s + 1] = dy / r_s
        obs[b, a, slot0 + 3 * s + 2] = 1.0 if present else 0.0


@njit(cache=True)
def _fill_local(pursuers, own, evaders, alive, occ, r_s, r_rep, obs, rel_p, pres_p, rel_e,
                pres_e, forces, seen, noise):
    """Neighbour slots, wall distances, obstacle patch and forces of every pursuer.

    ``own`` (B, P, 2): the cell each pursuer takes itself to be on, which every offset, range
    test, wall distance and patch is relative to (``pursuers`` itself, or its dead-reckoned
    cell). ``seen`` (B, P, P + E) and ``noise`` (B, P, P + E, 2), or None: what each
    pursuer's sensors miss and their error on each body's offset (pursuers first, then
    evaders).
    """
    n_b, n_p = pursuers.shape[0], pursuers.shape[1]
    W, H = occ.shape[1], occ.shape[2]
    r_s2 = r_s * r_s
    best_d = np.empty(N_OBS_PURSUERS + 1, np.float64)
    best_j = np.empty(N_OBS_PURSUERS + 1, np.int64)
    for b in range(n_b):
        for a in range(n_p):
            x, y = own[b, a, 0], own[b, a, 1]
            row = obs[b, a]
            row[:] = 0.0
            n = _nearest(pursuers, None, b, x, y, a, r_s2, N_OBS_PURSUERS, best_d, best_j,
                         a, 0, seen, noise)
            _write_slots(pursuers, b, a, x, y, best_j, n, N_OBS_PURSUERS, r_s, rel_p, pres_p,
                         obs, 0, 0, noise)
            n = _nearest(evaders, alive, b, x, y, -1, r_s2, N_OBS_EVADERS, best_d, best_j,
                         a, n_p, seen, noise)
            _write_slots(evaders, b, a, x, y, best_j, n, N_OBS_EVADERS, r_s, rel_e, pres_e,
                         obs, 12, n_p, noise)
            row[18] = min(H - 1 - y, r_s) / r_s
            row[19] = min(y, r_s) / r_s
            row[20] = min(x, r_s) / r_s
            row[21] = min(W - 1 - x, r_s) / r_s
            i = 22
            for dy in range(PATCH_RADIUS, -PATCH_RADIUS - 1, -1):
                for dx in range(-PATCH_RADIUS, PATCH_RADIUS + 1):
                    cx, cy = x + dx, y + dy
                    if not (0 <= cx < W and 0 <= cy < H):
                        row[i] = 1.0
                    else:
                        c = occ[b, cx, cy]
                        row[i] = 1.0 if is_obstacle(c) else 0.0
                    i += 1
            f = forces[b, a]
            forces_one(rel_p[b, a], pres_p[b, a], rel_e[b, a], pres_e[b, a], r_rep, f)
            for i in range(3):
                row[47 + 2 * i] = f[i, 0]
                row[48 + 2 * i] = f[i, 1]


@njit(cache=True)
def _fill_memory(own, rel_e, pres_e, t, r_s, cap, mem_pos, mem_t, mem_on, obs):
    """Each pursuer's last-seen evader, from its own observation only (DESIGN §3).

    The remembered cell is kept in the pursuer's own frame of reference (its cell ``own``,
    i.e. the sum of its own moves) and read out relative to where it is now. Seeing an evader (its
    nearest, slot 0) overwrites the memory with age 0; an episode start (t = 0, or t below the
    sighting's step), an age above ``cap`` or reaching the remembered cell forgets it.
    """
    for b in range(obs.shape[0]):
        for a in range(obs.shape[1]):
            x, y = float(own[b, a, 0]), float(own[b, a, 1])
            if t[b] == 0 or t[b] < mem_t[b, a]:
                mem_on[b, a] = False
            if pres_e[b, a, 0]:
                mem_pos[b, a, 0] = x + rel_e[b, a, 0, 0]
                mem_pos[b, a, 1] = y + rel_e[b, a, 0, 1]
                mem_t[b, a] = t[b]
                mem_on[b, a] = True
            elif mem_on[b, a]:
                dx, dy = mem_pos[b, a, 0] - x, mem_pos[b, a, 1] - y
                if t[b] - mem_t[b, a] > cap or dx * dx + dy * dy < 0.25:
                    mem_on[b, a] = False
            row = obs[b, a]
            if mem_on[b, a]:
                row[53] = (mem_pos[b, a, 0] - x) / r_s
                row[54] = (mem_pos[b, a, 1] - y) / r_s
                row[55] = (t[b] - mem_t[b, a]) / cap
                row[56] = 1.0  # otherwise the slot stays as _fill_local cleared it: zeros


@njit(cache=True)
def _fill_extra(pursuers, rel_p, pres_p, rel_e, pres_e, t, r_s, r_rep, memory, flank,
                search, sep_p, herd, heading, obs, out, extra):
    """F_flank, F_search, F_sep^P and F_herd (DESIGN §3.1) of every pursuer into its slots.

    The wander heading of F_search starts at an episode start (t = 0) as the pursuer's index
    mod 4 (Table 1 order: up, down, left, right) and is kept while the next cell that way is
    free; when it is blocked (patch, or a visible agent on it) the pursuer turns clockwise to
    the first free way. ``extra`` is the forces' (B, P, 4, 2) float64 copy.
    """
    patch = np.zeros((PATCH_SIDE, PATCH_SIDE))
    mem = np.zeros(3)
    walls = np.zeros(4)
    f = np.zeros(2)
    for b in range(obs.shape[0]):
        for a in range(obs.shape[1]):
            row = obs[b, a]
            for r in range(PATCH_SIDE):
                for c in range(PATCH_SIDE):
                    patch[r, c] = row[22 + PATCH_SIDE * r + c]
            slot = out
            if flank:
                flank_one(rel_p[b, a], pres_p[b, a], rel_e[b, a], pres_e[b, a], patch, f)
                extra[b, a, 0, 0], extra[b, a, 0, 1] = f[0], f[1]
                row[slot], row[slot + 1] = f[0], f[1]
                slot += 2
            if search:
                if t[b] == 0:
                    heading[b, a] = a % 4
                for _ in range(4):
                    if move_free(heading[b, a], rel_p[b, a], pres_p[b, a], rel_e[b, a],
                                 pres_e[b, a], patch):
                        break
                    heading[b, a] = _CLOCKWISE[heading[b, a]]
                mem[:] = 0.0
                if memory and row[56] > 0.5:
                    mem[0], mem[1], mem[2] = round(row[53] * r_s), round(row[54] * r_s), 1.0
                search_one(mem, heading[b, a], f)
                extra[b, a, 1, 0], extra[b, a, 1, 1] = f[0], f[1]
                row[slot], row[slot + 1] = f[0], f[1]
                slot += 2
            if sep_p:
                separation_pursuers_one(rel_p[b, a], pres_p[b, a], r_rep, f)
                extra[b, a, 2, 0], extra[b, a, 2, 1] = f[0], f[1]
                row[slot], row[slot + 1] = f[0], f[1]
                slot += 2
            if herd:
                read_walls(row, r_s, walls)
                herd_one(rel_p[b, a], pres_p[b, a], rel_e[b, a], pres_e[b, a], patch, walls,
                         r_s, f)
                extra[b, a, 3, 0], extra[b, a, 3, 1] = f[0], f[1]
                row[slot], row[slot + 1] = f[0], f[1]


# Clockwise turn of a wander heading (Table 1 order): up->right, down->left, left->up,
# right->down.
_CLOCKWISE = np.array([3, 2, 0, 1], dtype=np.int64)


class Observer:
    """Builds the (B, P, 53) observations and (B, P, 3, 2) forces into reused buffers.

    With ``memory`` the observations are (B, P, 57): each pursuer's last-seen evader follows
    (``MEMORY_LAYOUT``). Each name of ``extra_forces`` (``config.EXTRA_FORCES``) appends its
    force, 2 floats, after that (``observation_layout``); ``self.extra`` (B, P, 4, 2) holds
    F_flank, F_search, F_sep^P, F_herd in float64. Either needs the envs' step counters ``t``.
    """

    def __init__(self, num_envs: int, n_pursuers: int, r_s: float, r_rep: float,
                 memory: bool = False, extra_forces: tuple[str, ...] = ()):
        B, P = num_envs, n_pursuers
        self.r_s, self.r_rep = float(r_s), float(r_rep)
        self.memory = bool(memory)
        self.extra_forces = tuple(extra_forces)
        unknown = set(self.extra_forces) - set(EXTRA_FORCES)
        if unknown:
            raise ValueError(f"extra_forces: unknown {sorted(unknown)}; allowed: "
                             f"{list(EXTRA_FORCES)}")
        self.obs = np.zeros((B, P, observation_dim(self.memory, self.extra_forces)),
                            np.float32)
        # F_flank, F_search, F_sep^P, F_herd in float64 (rows of the forces left out stay
        # zero), and each pursuer's wander heading.
        self.extra = np.zeros((B, P, len(EXTRA_FORCES), 2), np.float64)
        self.heading = np.zeros((B, P), np.int64)
        self.mem_pos = np.zeros((B, P, 2), np.float64)
        self.mem_t = np.zeros((B, P), np.int64)
        self.mem_on = np.zeros((B, P), np.bool_)
        self.rel_p = np.zeros((B, P, N_OBS_PURSUERS, 2), np.float64)
        self.pres_p = np.zeros((B, P, N_OBS_PURSUERS), np.bool_)
        self.rel_e = np.zeros((B, P, N_OBS_EVADERS, 2), np.float64)
        self.pres_e = np.zeros((B, P, N_OBS_EVADERS), np.bool_)
        self.forces = np.zeros((B, P, 3, 2), np.float64)

    def observe(self, pursuers: np.ndarray, evaders: np.ndarray, alive: np.ndarray,
                occ: np.ndarray, seen: np.ndarray | None = None,
                noise: np.ndarray | None = None, t: np.ndarray | None = None,
                own: np.ndarray | None = None) -> np.ndarray:
        """Fill and return ``self.obs``; ``self.forces`` holds the same forces in float64.

        ``seen`` (B, P, P + E) bool and ``noise`` (B, P, P + E, 2) cells model imperfect
        sensors (``None``: perfect): pursuer a misses body j where ``seen[b, a, j]`` is
        False and reads its offset with the error ``noise[b, a, j]``; bodies are indexed
        pursuers first, then evaders. ``t`` (B,) is each env's step counter (the memory's
        clock; required with ``memory``, ignored without). ``own`` (B, P, 2), like
        ``pursuers``: the cell each pursuer takes itself to be on (Scenario field
        ``dead_reckoning``, DESIGN §5.1), which everything it observes is relative to; None:
        its cell in ``pursuers``. The other pursuers stay at their cells in ``pursuers``.
        """
        # Without an estimate the pursuers' own cells are passed in its place: one compiled
        # signature serves both.
        me = pursuers if own is None else own
        _fill_local(pursuers, me, evaders, alive, occ, self.r_s, self.r_rep, self.obs,
                    self.rel_p, self.pres_p, self.rel_e, self.pres_e, self.forces, seen, noise)
        if self.memory:
            if t is None:
                raise ValueError("Observer(memory=True).observe needs the step counters t")
            _fill_memory(me, self.rel_e, self.pres_e,
                         np.ascontiguousarray(t, dtype=np.int64), self.r_s, MEMORY_AGE_CAP,
                         self.mem_pos, self.mem_t, self.mem_on, self.obs)
        if self.extra_forces:
            if t is None:
                raise ValueError("Observer(extra_forces=...).observe needs the step counters t")
            ef = self.extra_forces
            _fill_extra(pursuers, self.rel_p, self.pres_p, self.rel_e, self.pres_e,
                        np.ascontiguousarray(t, dtype=np.int64), self.r_s, self.r_rep,
                        self.memory, "flank" in ef, "search" in ef, "sep_p" in ef,
                        "herd" in ef, self.heading, self.obs, observation_dim(self.memory),
                        self.extra)
        return self.obs


@njit(cache=True)
def _set_frame(frames, b, i, rows):
    """``frames[b, :, i] = rows`` (P, D) as a loop: a slice assignment would make numba
    compile the formatting of its shape-mismatch error on a cold cache."""
    for p in range(rows.shape[0]):
        for d in range(rows.shape[1]):
            frames[b, p, i, d] = rows[p, d]


@njit(cache=True)
def _push_frames(frames, current, t, last_t):
    """One ``ObservationHistory.push``: per env, start afresh (t = 0 or the clock went back),
    shift one frame back (a step later), or only rewrite the current frame (the same step
    observed again)."""
    n_frames = frames.shape[2]
    for b in range(frames.shape[0]):
        if t[b] == 0 or t[b] < last_t[b]:
            for i in range(n_frames):
                _set_frame(frames, b, i, current[b])
        else:
            if t[b] != last_t[b]:
                for i in range(n_frames - 1, 0, -1):
                    _set_frame(frames, b, i, frames[b, :, i - 1])
            _set_frame(frames, b, 0, current[b])
        last_t[b] = t[b]


class ObservationHistory:
    """Each env's current observation followed by its ``k`` previous ones (Scenario field
    ``history``; DESIGN §3).

    A pursuer's row is ``[o_t, o_{t-1}, ..., o_{t-k}]``, each the whole observation of that
    pursuer as sensed (faults and delay included). The frames are keyed to the step counter
    ``t``, so the fronts need no reset hook: at an episode's start (t = 0, which every reset
    and autoreset sets) all k past frames are copies of the first observation, as in frame
    stacking's usual "reset" padding; an observation of a step already seen (an env held still
    by a ``NextStep`` autoreset, a repeated ``observe``) replaces the current frame only. One
    frame is kept per step observed, so the history is a pure function of the env's own
    episode, whatever the batch.
    """

    def __init__(self, num_envs: int, n_pursuers: int, obs_dim: int, k: int):
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"history must be an int >= 1, got {k!r}")
        self.k = k
        self.frames = np.zeros((num_envs, n_pursuers, 1 + k, obs_dim), np.float32)
        self.last_t = np.full(num_envs, -1, np.int64)
        # The stacked rows are a view of the frames: (B, P, (1 + k) * obs_dim).
        self.obs = self.frames.reshape(num_envs, n_pursuers, (1 + k) * obs_dim)

    def push(self, current: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Record ``current`` (B, P, obs_dim), observed at step counters ``t`` (B,), and
        return the stacked rows (a reused buffer)."""
        _push_frames(self.frames, current, np.ascontiguousarray(t, dtype=np.int64),
                     self.last_t)
        return self.obs


# Slot starts as plain ints: compiled code cannot read the OBS_LAYOUT dict.
_P0, _E0, _WALLS0, _PATCH0 = (OBS_LAYOUT[k].start
                              for k in ("pursuers", "evaders", "walls", "patch"))


@njit(cache=True)
def read_row(row, r_s, rel_p, pres_p, rel_e, pres_e, patch):
    """The neighbour slots (offsets rounded back to cells, presence) and the blocked-cell
    patch of one observation row, into the given arrays: what the coordination rules
    (``forces.flank_target_one``) take, read from the observation alone."""
    for s in range(N_OBS_PURSUERS):
        rel_p[s, 0] = round(row[_P0 + 3 * s] * r_s)
        rel_p[s, 1] = round(row[_P0 + 3 * s + 1] * r_s)
        pres_p[s] = row[_P0 + 3 * s + 2] > 0.5
    for s in range(N_OBS_EVADERS):
        rel_e[s, 0] = round(row[_E0 + 3 * s] * r_s)
        rel_e[s, 1] = round(row[_E0 + 3 * s + 1] * r_s)
        pres_e[s] = row[_E0 + 3 * s + 2] > 0.5
    for r in range(PATCH_SIDE):
        for c in range(PATCH_SIDE):
            patch[r, c] = row[_PATCH0 + PATCH_SIDE * r + c]


@njit(cache=True)
def read_walls(row, r_s, walls):
    """The wall distances up, down, left, right of one observation row, back in cells, into
    ``walls`` (4,): what ``forces.herd_target_one`` takes (``r_s`` where capped)."""
    for w in range(4):
        walls[w] = row[_WALLS0 + w] * r_s


@njit(cache=True)
def row_scratch():
    """Empty arrays for ``row_target``: (rel_p, pres_p, rel_e, pres_e, patch, walls,
    target)."""
    return (np.zeros((N_OBS_PURSUERS, 2)), np.zeros(N_OBS_PURSUERS, np.bool_),
            np.zeros((N_OBS_EVADERS, 2)), np.zeros(N_OBS_EVADERS, np.bool_),
            np.zeros((PATCH_SIDE, PATCH_SIDE)), np.zeros(4), np.zeros(2))


@njit(cache=True)
def row_target(row, r_s, herd, rel_p, pres_p, rel_e, pres_e, patch, walls, target):
    """Reads one observation row into the ``row_scratch`` arrays and puts into ``target`` the
    offset the ``encircle`` heuristic heads for (``forces.flank_target_one``); with ``herd``
    the beater's cell instead when ``forces.herd_target_one`` makes the row the beater.
    False when the row sees no evader (``target`` then means nothing)."""
    read_row(row, r_s, rel_p, pres_p, rel_e, pres_e, patch)
    if herd:
        read_walls(row, r_s, walls)
        if herd_target_one(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s, target):
            return True
    return flank_target_one(rel_p, pres_p, rel_e, pres_e, patch, target) != FLANK_NONE


def decode_neighbours(obs: np.ndarray, r_s: float):
    """Relative neighbour positions (cells) and presence masks read back from observations.

    Neighbours sit on cells, so positions are rounded back to integers: float32 scaling
    must not move a neighbour across the r_rep boundary.
    """
    obs = np.asarray(obs, dtype=np.float64)
    p = obs[..., OBS_LAYOUT["pursuers"]].reshape(*obs.shape[:-1], N_OBS_PURSUERS, 3)
    e = obs[..., OBS_LAYOUT["evaders"]].reshape(*obs.shape[:-1], N_OBS_EVADERS, 3)
    return (np.rint(p[..., :2] * r_s), p[..., 2] > 0.5, np.rint(e[..., :2] * r_s),
            e[..., 2] > 0.5)


def forces_from_observation(obs: np.ndarray, r_s: float, r_rep: float) -> np.ndarray:
    """Recompute (F_goal, F_coh, F_sep) (..., 3, 2) from observations alone (Eq. 9-14)."""
    rel_p, pres_p, rel_e, pres_e = decode_neighbours(obs, r_s)
    return behaviour_forces(rel_p, pres_p, rel_e, pres_e, r_rep)


def observation_forces(obs: np.ndarray) -> np.ndarray:
    """The forces stored in observations, (..., 3, 2)."""
    obs = np.asarray(obs)
    return obs[..., OBS_LAYOUT["forces"]].reshape(*obs.shape[:-1], 3, 2)


@njit(cache=True)
def _fill_state(pursuers, evaders, alive, t, x_scale, y_scale, max_steps, out):
    n_p, n_e = pursuers.shape[1], evaders.shape[1]
    for b in range(out.shape[0]):
        for i in range(n_p):
            out[b, 3 * i] = pursuers[b, i, 0] / x_scale
            out[b, 3 * i + 1] = pursuers[b, i, 1] / y_scale
            out[b, 3 * i + 2] = 1.0
        for j in range(n_e):
            k = 3 * (n_p + j)
            out[b, k] = evaders[b, j, 0] / x_scale
            out[b, k + 1] = evaders[b, j, 1] / y_scale
            out[b, k + 2] = 1.0 if alive[b, j] else 0.0
        out[b, 3 * (n_p + n_e)] = t[b] / max_steps


def global_state(pursuers: np.ndarray, evaders: np.ndarray, alive: np.ndarray,
                 t: np.ndarray, width: int, height: int, max_steps: int) -> np.ndarray:
    """(B, 3(P+E)+1) float32: (x/(W-1), y/(H-1), alive) per pursuer then evader, t/max_steps.

    A captured evader keeps its last cell with alive = 0. One compiled pass: the numpy
    version cost a fifth of a single-env step.
    """
    out = np.empty((pursuers.shape[0], state_dim(pursuers.shape[1], evaders.shape[1])),
                   np.float32)
    _fill_state(pursuers, evaders, alive, np.asarray(t), float(width - 1), float(height - 1),
                float(max_steps), out)
    return out
