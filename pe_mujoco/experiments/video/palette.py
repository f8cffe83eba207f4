"""Colours and arrow lengths shared by both backends' videos.

Role colours: each pursuer is drawn in the colour of its dominant role weight (the largest
of α pursuit, β cohesion, γ separation). ``ROLE_COLOURS`` maps a head's name to its colour,
in the order of the policy's weights, so a policy with more heads needs only more entries.
The arrows of the weighted forces share the hues of their roles (α F_goal orange, β F_coh
green, γ F_sep purple) and their sum is near-black, so one legend reads both.

Arrow scale (for visibility): an arrow of magnitude m = |w F| is drawn
``ARROW_GAIN * sqrt(m)`` cells long, at most ``ARROW_MAX`` cells. The square root keeps a
small weight visible (w = 0.1 on a unit force draws 0.38 cells instead of 0.12) while larger
contributions stay longer, and the cap keeps F_sep, which is not normalised (Eq. 13-14),
inside its neighbourhood. The total (the control vector, whose direction alone picks the
move, Eq. 19) is drawn at least ``TOTAL_MIN`` cells long whenever the pursuer moves: a
pursuer with no evader in range moves on a tiny β F_coh, and its arrow still shows where.
"""

from __future__ import annotations

import numpy as np

# Head name -> (label, RGB). Insertion order is the order of the weights' columns.
ROLE_COLOURS: dict[str, tuple[str, tuple[int, int, int]]] = {
    "alpha": ("α pursuit", (235, 140, 0)),
    "beta": ("β cohesion", (0, 155, 75)),
    "gamma": ("γ separation", (150, 50, 200)),
}
TOTAL_COLOUR = (25, 25, 25)  # F_total, the control vector of Eq. 18/20
HOLDING_COLOUR = (30, 30, 30)  # the ring of a pursuer that stays this step
NEUTRAL_COLOUR = (40, 90, 200)  # pursuers of a policy without role weights
EVADER_COLOUR = (210, 50, 40)
ARROW_GAIN = 1.2  # cells of arrow at |w F| = 1
ARROW_MAX = 2.5  # cells
TOTAL_MIN = 0.6  # cells, the shortest total arrow drawn


def role_names(n_heads: int) -> list[str]:
    """The names of the first ``n_heads`` roles (an error when the palette has fewer)."""
    names = list(ROLE_COLOURS)
    if not 1 <= n_heads <= len(names):
        raise ValueError(f"weights have {n_heads} heads; ROLE_COLOURS names "
                         f"{len(names)} ({names}): add a colour per head")
    return names[:n_heads]


def dominant_roles(weights: np.ndarray) -> np.ndarray:
    """(P,) index of each pursuer's largest weight (the first one on a tie)."""
    return np.argmax(np.asarray(weights, np.float64), axis=1)


def role_colours(weights: np.ndarray) -> np.ndarray:
    """(P, 3) uint8: each pursuer's dominant-role colour."""
    weights = np.asarray(weights, np.float64)
    table = np.array([ROLE_COLOURS[n][1] for n in role_names(weights.shape[1])], np.uint8)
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
