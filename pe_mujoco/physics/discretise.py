"""The discretisation layer (DESIGN §5): from body positions to the cells the game sees.

Each agent holds a cell. It switches to another cell only once its body is within
``snap_margin`` of that cell's centre and no other agent holds that cell, so two bodies
pressed together at a border never share a cell (their centres are >= 2 x 0.3 apart, two
bodies within 0.25 of one centre would be < 0.5 apart).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..grid.rules import DYNAMIC, EVADER, FREE, PURSUER, STATIC


@njit(cache=True)
def snap_cells(pos: np.ndarray, cells: np.ndarray, snaps: np.ndarray, holds: np.ndarray,
               margin: float, width: int, height: int) -> float:
    """Update ``cells`` (N, 2) int64 in place from ``pos`` (N, 2); return the max snap error.

    Agents with ``snaps`` may switch cell; agents with ``holds`` keep others out of theirs.
    Snap error = distance from a snapping body to its cell centre.
    """
    n = pos.shape[0]
    m2 = margin * margin
    changed = True
    # A chain move (i enters the cell j leaves) needs j updated first: repeat until stable.
    while changed:
        changed = False
        for i in range(n):
            if not snaps[i]:
                continue
            x, y = pos[i, 0], pos[i, 1]
            cx, cy = int(np.rint(x)), int(np.rint(y))
            if cx == cells[i, 0] and cy == cells[i, 1]:
                continue
            if not (0 <= cx < width and 0 <= cy < height):
                continue
            dx, dy = x - cx, y - cy
            if dx * dx + dy * dy >= m2:
                continue
            held = False
            for j in range(n):
                if j != i and holds[j] and cells[j, 0] == cx and cells[j, 1] == cy:
                    held = True
                    break
            if not held:
                cells[i, 0] = cx
                cells[i, 1] = cy
                changed = True
    worst = 0.0
    for i in range(n):
        if snaps[i]:
            dx, dy = pos[i, 0] - cells[i, 0], pos[i, 1] - cells[i, 1]
            err = np.sqrt(dx * dx + dy * dy)
            if err > worst:
                worst = err
    return worst


@njit(cache=True)
def cells_differ(cells: np.ndarray, pursuers: np.ndarray, evaders: np.ndarray) -> bool:
    """True when the layer's cells (N, 2) differ from the referee's pursuers then evaders."""
    n_p = pursuers.shape[0]
    for i in range(cells.shape[0]):
        ref = pursuers[i] if i < n_p else evaders[i - n_p]
        if cells[i, 0] != ref[0] or cells[i, 1] != ref[1]:
            return True
    return False


@njit(cache=True, nogil=True)
def fill_occupancy(occ: np.ndarray, static: np.ndarray, dynamic: np.ndarray,
                   pursuers: np.ndarray, evaders: np.ndarray, alive: np.ndarray) -> None:
    """Write one env's occupancy grid (W, H) from its cells (codes of ``grid.rules``)."""
    occ[:, :] = FREE
    for i in range(static.shape[0]):
        occ[static[i, 0], static[i, 1]] = STATIC
    for i in range(dynamic.shape[0]):
        occ[dynamic[i, 0], dynamic[i, 1]] = DYNAMIC
    for i in range(pursuers.shape[0]):
        occ[pursuers[i, 0], pursuers[i, 1]] = PURSUER
    for i in range(evaders.shape[0]):
        if alive[i]:
            occ[evaders[i, 0], evaders[i, 1]] = EVADER


@njit(cache=True, nogil=True)
def settle_agents(pos: np.ndarray, cells: np.ndarray, alive_before: np.ndarray,
                  alive_now: np.ndarray, pursuers: np.ndarray, evaders: np.ndarray,
                  margin: float, width: int, height: int, snaps: np.ndarray,
                  holds: np.ndarray) -> tuple[float, bool]:
    """One env after a step: pursuers and the evaders live at its start snap, live agents
    hold; return (max snap error, whether the cells differ from the referee's)."""
    n_p = pursuers.shape[0]
    for i in range(cells.shape[0]):
        snaps[i] = True if i < n_p else alive_before[i - n_p]
        holds[i] = True if i < n_p else alive_now[i - n_p]
    error = snap_cells(pos, cells, snaps, holds, margin, width, height)
    return error, cells_differ(cells, pursuers, evaders)
