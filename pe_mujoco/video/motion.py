"""Cell-to-cell motion of the grid backend between two grid steps, for in-between frames.

The MuJoCo arena's frames come from inside the physics step; the grid has only the cells
before and after. Here every body slides along the cells it visited within the step
(pursuers one cell; an evader through each of its sub-moves, read from the referee's
``evader_trace``; dynamic obstacles one cell), with a smoothstep ease, so the grid video has
as many frames per step as the arena's and the same kind of motion: zero speed at the cells,
monotone in between.
"""

from __future__ import annotations

import numpy as np

from ..grid.game import StepOutcome
from ..grid.rules import CAPTURED_AFTER_PURSUERS


def _ease(s: float) -> float:
    return s * s * (3.0 - 2.0 * s)


def _along(path: np.ndarray, s: float) -> np.ndarray:
    """The point at fraction ``s`` of the time along a polyline of equal-time segments."""
    if len(path) == 1:
        return path[0]
    u = _ease(s) * (len(path) - 1)
    i = min(int(u), len(path) - 2)
    return path[i] + (u - i) * (path[i + 1] - path[i])


class GridMotion:
    """Where each body is at fraction ``s`` in [0, 1] of one grid step of env 0."""

    def __init__(self, pursuers0: np.ndarray, pursuers1: np.ndarray, evaders0: np.ndarray,
                 alive0: np.ndarray, outcome: StepOutcome, dynamic0: np.ndarray,
                 dynamic1: np.ndarray):
        self.p0 = np.asarray(pursuers0, np.float64)
        self.p1 = np.asarray(pursuers1, np.float64)
        self.d0 = np.asarray(dynamic0, np.float64)
        self.d1 = np.asarray(dynamic1, np.float64)
        trace = outcome.evader_trace[0]  # (slots, E, 2): every evader after each slot
        self.paths = []
        for e in range(len(evaders0)):
            path = [np.asarray(evaders0[e], np.float64)]
            for row in trace:
                if not np.array_equal(row[e], path[-1]):
                    path.append(row[e].astype(np.float64))
            self.paths.append(np.array(path))
        # Evaders caught by the pursuers' moves vanish before any evader moves.
        self.alive = np.asarray(alive0, bool) & (outcome.captured_phase[0]
                                                 != CAPTURED_AFTER_PURSUERS)

    def at(self, s: float) -> dict[str, np.ndarray]:
        """``positions`` for ``render_grid`` at fraction ``s`` of the step."""
        k = _ease(s)
        evaders = np.array([_along(path, s) for path in self.paths]).reshape(-1, 2)
        return {"pursuers": self.p0 + k * (self.p1 - self.p0),
                "evaders": evaders,
                "dynamic": self.d0 + k * (self.d1 - self.d0),
                "alive": self.alive}
