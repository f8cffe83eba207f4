"""Colours and arrow lengths shared by both backends' videos.

Role colours: each pursuer is drawn in the colour of its dominant role weight (the largest
of its heads' weights: α pursuit, β cohesion, γ separation for the paper's three, and
flank, search, hold, separation from pursuers for the others). ``ROLE_COLOURS`` maps each
head of ``nets.HEADS`` to its label and colour; a policy's weights are read in the order of
its own heads, any subset. The hues are spread apart and kept off the scene's own colours
(blue pursuers without weights, red evaders, grey and brown obstacles, the near-black
holding ring and total arrow), so a body's colour names one head. The arrows of the weighted
forces share the hues of their heads (α F_goal orange, β F_coh green, γ F_sep purple, ...)
and their sum is near-black, so one legend reads both.

Arrow scale (for visibility): an arrow of magnitude m = |w F| is drawn
``ARROW_GAIN * sqrt(m)`` cells long, at most ``ARROW_MAX`` cells. The square root keeps a
small weight visible (w = 0.1 on a unit force draws 0.38 cells instead of 0.12) while larger
contributions stay longer, and the cap keeps F_sep, which is not normalised (Eq. 13-14),
inside its neighbourhood. The total (the control vector, whose direction alone picks the
move, Eq. 19) is drawn at least ``TOTAL_MIN`` cells long whenever the pursuer moves: a
pursuer with no evader in range moves on a tiny β F_coh, and its arrow still shows where.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..policies import DEFAULT_HEADS

# Head name -> (label, RGB), one entry per head of nets.HEADS (the learners' layer above).
ROLE_COLOURS: dict[str, tuple[str, tuple[int, int, int]]] = {
    "goal": ("α pursuit", (235, 140, 0)),
    "coh": ("β cohesion", (0, 155, 75)),
    "sep": ("γ separation", (150, 50, 200)),
    "flank": ("flank", (0, 175, 200)),
    "search": ("search", (225, 50, 165)),
    "hold": ("hold", (225, 205, 0)),
    "sep_p": ("separation from pursuers", (120, 200, 20)),
    "herd": ("herd", (0, 30, 250)),
}
TOTAL_COLOUR = (25, 25, 25)  # F_total, the control vector of Eq. 18/20
HOLDING_COLOUR = (30, 30, 30)  # the ring of a pursuer that stays this step
NEUTRAL_COLOUR = (40, 90, 200)  # pursuers of a policy without role weights
EVADER_COLOUR = (210, 50, 40)
ARROW_GAIN = 1.2  # cells of arrow at |w F| = 1
ARROW_MAX = 2.5  # cells
TOTAL_MIN = 0.6  # cells, the shortest total arrow drawn


def head_names(heads: Sequence[str] | None, n_heads: int) -> tuple[str, ...]:
    """The heads of ``n_heads`` weight columns: ``heads`` (an ``explain`` result's names),
    or the paper's three when a policy names none; an error when they disagree or a head
    has no colour."""
    names = tuple(DEFAULT_HEADS if heads is None else heads)
    if len(names) != n_heads:
        raise ValueError(f"weights have {n_heads} columns for heads {list(names)}")
    missing = [h for h in names if h not in ROLE_COLOURS]
    if missing:
        raise ValueError(f"heads {missing} have no colour; ROLE_COLOURS names "
                         f"{list(ROLE_COLOURS)}")
    return names


def head_colours(heads: Sequence[str]) -> list[tuple[int, int, int]]:
    """The RGB colour of each head, in order."""
    return [ROLE_COLOURS[h][1] for h in heads]


def dominant_roles(weights: np.ndarray) -> np.ndarray:
    """(P,) index of each pursuer's largest weight (the first one on a tie)."""
    return np.argmax(np.asarray(weights, np.float64), axis=1)


def role_colours(weights: np.ndarray, heads: Sequence[str] | None = None) -> np.ndarray:
    """(P, 3) uint8: each pursuer's dominant-head colour; ``heads`` names the weights'
    columns (default the paper's three)."""
    weights = np.asarray(weights, np.float64)
    table = np.array(head_colours(head_names(heads, weights.shape[1])), np.uint8)
    return table[dominant_roles(weights)]


def display_arrows(weights: np.ndarray, forces: np.ndarray,
                   moving: np.ndarray | None = None) -> np.ndarray:
    """(P, K + 1, 2) arrow vectors in cells: each ``w_k F_k`` and their sum, on the
    documented visibility scale (direction kept, length ``ARROW_GAIN sqrt(m)`` capped).
    With ``moving`` (P,) bool, the sum is at least ``TOTAL_MIN`` long where the pursuer
    moves and absent where it stays."""
    weights = np.asarray(weights, np.float64)
    forces = np.asarray(forces, np.float64)
    if forces.ndim != 3 or forces.shape[:2] != weights.shape or forces.shape[2] != 2:
        raise ValueError(f"forces must have shape {(*weights.shape, 2)} beside weights "
                         f"{weights.shape}, got {forces.shape}")
    parts = weights[:, :, None] * forces
    vecs = np.concatenate([parts, parts.sum(axis=1, keepdims=True)], axis=1)
    norm = np.linalg.norm(vecs, axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(norm > 0, vecs / norm, 0.0)
    length = np.minimum(ARROW_MAX, ARROW_GAIN * np.sqrt(norm))
    if moving is not None:
        moving = np.asarray(moving, bool)[:, None]
        length[:, -1] = np.where(moving, np.maximum(length[:, -1], TOTAL_MIN), 0.0)
    return unit * length
