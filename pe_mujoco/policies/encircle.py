"""The ``encircle`` and ``herd`` heuristics (DESIGN §6): pursuers take the free sides of an
evader; with ``herd``, one of them first takes its wall side.

Each pursuer reads only its own observation. With an evader in sight it heads for its
``F_flank`` target (``forces.flank_target_one``: the nearest visible evader's free von
Neumann cells, allocated nearest pair first among itself and the teammates it sees). With
none in sight it searches: toward its remembered evader when its observation layout has the
memory (Scenario field ``memory``), else along a wander heading of its own, kept until the
next cell that way is blocked. The heading and its redraws come from the row's stream
(``streams.RowStreams``: the policy's seed, the episode's seed and the pursuer's index), so an
episode plays the same whatever the batch it is evaluated in.

Moves (``step_toward``): Eq. 19 on the vector to the target; if that cell is blocked (patch,
or a visible pursuer or evader on it), the other axis that also shortens the Manhattan
distance; when the target lies straight along one axis and that way is blocked, a sidestep
(right then left, or up then down); ``stay`` when nothing is free or the pursuer is on its
target.

``herd`` is ``encircle`` with a beater: the pursuer that ``forces.herd_target_one`` makes the
nearest visible evader's beater heads for its cell between the evader and its nearest known
wall instead (and holds there), so the evader flees into the open rather than along the wall
into a corner, where walls do not count toward a surround.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..forces import move_free
from ..grid.rules import STAY
from ..observe import MEMORY_LAYOUT, row_scratch, row_target
from .heuristics import ObservationLayout
from .streams import RowStreams

_SECTOR_TO_ACTION = np.array([3, 0, 2, 1], dtype=np.int64)  # right, up, left, down
_MEM0 = MEMORY_LAYOUT["memory"].start


@njit(cache=True)
def sector_move(vx, vy):
    """Eq. 19 for a vector that is not zero: the move of its 90° sector (Table 1 order)."""
    theta = math.degrees(math.atan2(vy, vx)) % 360.0
    return _SECTOR_TO_ACTION[min(int(((theta + 45.0) % 360.0) // 90.0), 3)]


@njit(cache=True)
def step_toward(tx, ty, rel_p, pres_p, rel_e, pres_e, patch):
    """The move toward the target offset (tx, ty) in cells (module docstring)."""
    if tx == 0 and ty == 0:
        return STAY
    first = sector_move(float(tx), float(ty))
    if first <= 1:  # vertical; the other axis helps only if tx is not zero
        second = -1 if tx == 0 else (3 if tx > 0 else 2)
    else:
        second = -1 if ty == 0 else (0 if ty > 0 else 1)
    if move_free(first, rel_p, pres_p, rel_e, pres_e, patch):
        return first
    if second >= 0 and move_free(second, rel_p, pres_p, rel_e, pres_e, patch):
        return second
    if second < 0:  # straight line blocked: sidestep, so the pursuer goes round the obstacle
        side = (3, 2) if first <= 1 else (0, 1)
        for m in side:
            if move_free(m, rel_p, pres_p, rel_e, pres_e, patch):
                return m
    return STAY


@njit(cache=True)
def _encircle_rows(obs, r_s, has_memory, herd, heading, actions, free_dirs):
    """Moves of every row of ``obs`` (``herd``: with a beater); -1 marks a wanderer whose
    heading must be redrawn among ``free_dirs`` (N, 4)."""
    rel_p, pres_p, rel_e, pres_e, patch, walls, target = row_scratch()
    for i in range(obs.shape[0]):
        row = obs[i]
        if row_target(row, r_s, herd, rel_p, pres_p, rel_e, pres_e, patch, walls, target):
            actions[i] = step_toward(round(target[0]), round(target[1]), rel_p, pres_p, rel_e,
                                     pres_e, patch)
            continue
        if has_memory and row[_MEM0 + 3] > 0.5:
            tx, ty = round(row[_MEM0] * r_s), round(row[_MEM0 + 1] * r_s)
            if tx != 0 or ty != 0:
                actions[i] = step_toward(tx, ty, rel_p, pres_p, rel_e, pres_e, patch)
                continue
        for m in range(4):
            free_dirs[i, m] = move_free(m, rel_p, pres_p, rel_e, pres_e, patch)
        h = heading[i]
        actions[i] = h if free_dirs[i, h] else -1


class EncirclePolicy:
    """The ``encircle`` heuristic (module docstring). Each observation row keeps its own
    wander heading across calls, drawn from its stream (``reset_rows`` starts a row's episode;
    without it a row is keyed by ``seed`` and its index). ``layout``: the observation it
    reads (the memory is used when the layout has it)."""

    name = "encircle"
    herd = False

    def __init__(self, r_s: float, seed: int = 0, layout: ObservationLayout | None = None):
        self.r_s = float(r_s)
        self.seed = seed
        self.streams = RowStreams(seed)
        self.heading = np.zeros(0, np.int64)
        self.layout = layout or ObservationLayout()

    def reset_rows(self, rows: np.ndarray, seeds: np.ndarray, agents: np.ndarray) -> None:
        """Rows ``rows`` begin pursuer ``agents[i]`` of the episode of seed ``seeds[i]``: a
        fresh wander heading from that episode's stream (``policies.base.Policy``)."""
        old = len(self.heading)
        self.streams.reset(rows, seeds, agents)
        self.heading = np.concatenate([self.heading,
                                       np.zeros(len(self.streams) - old, np.int64)])
        added = np.setdiff1d(np.arange(old, len(self.streams)), rows)  # keyed by index
        self.heading[added] = self.streams.draw(added, 4)
        self.heading[rows] = self.streams.draw(rows, 4)

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        obs = self.layout.check(obs, self.name)
        n = len(obs)
        if self.streams.fit(n) or len(self.heading) != n:  # rows no episode was announced for
            self.heading = self.streams.draw(np.arange(n), 4)
        actions = np.empty(n, np.int64)
        free_dirs = np.zeros((n, 4), np.bool_)
        _encircle_rows(np.ascontiguousarray(obs, dtype=np.float64), self.r_s,
                       self.layout.memory, self.herd, self.heading, actions, free_dirs)
        blocked = np.flatnonzero(actions < 0)
        n_free = free_dirs[blocked].sum(axis=1)
        actions[blocked[n_free == 0]] = STAY
        redraw = blocked[n_free > 0]  # heading blocked: redrawn among the free ones
        if len(redraw):
            pick = self.streams.draw(redraw, n_free[n_free > 0])
            # The pick-th free direction of each row: its index among the row's True cells.
            rank = np.cumsum(free_dirs[redraw], axis=1) - 1
            chosen = np.argmax(free_dirs[redraw] & (rank == pick[:, None]), axis=1)
            self.heading[redraw] = chosen
            actions[redraw] = chosen
        return actions

    def explain(self, obs: np.ndarray) -> None:
        return None


class HerdPolicy(EncirclePolicy):
    """The ``herd`` heuristic: ``encircle`` with the beater of ``forces.herd_target_one``
    (module docstring)."""

    name = "herd"
    herd = True
