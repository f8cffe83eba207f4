"""Laying frames out: the HUD strips around the arena, the panel beside, videos side by side.

Plain numpy concatenation, so each part of a composed frame is exactly the part drawn alone
(the side-by-side halves equal the single videos, pixel for pixel).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def stack_frame(arena: np.ndarray, header: np.ndarray | None = None,
                footer: np.ndarray | None = None, panel: np.ndarray | None = None
                ) -> np.ndarray:
    """``header`` over ``arena`` over ``footer``, then ``panel`` to the right of all three."""
    column = [part for part in (header, arena, footer) if part is not None]
    frame = column[0] if len(column) == 1 else np.concatenate(column, axis=0)
    if panel is None:
        return frame
    if panel.shape[0] != frame.shape[0]:
        raise ValueError(f"panel is {panel.shape[0]} pixels high beside a {frame.shape[0]} "
                         f"pixel column")
    return np.concatenate([frame, panel], axis=1)


def side_by_side(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Frames of one height next to each other, left to right."""
    heights = {f.shape[0] for f in frames}
    if len(heights) != 1:
        raise ValueError(f"side-by-side frames must share a height, got {sorted(heights)}")
    return np.concatenate(list(frames), axis=1)
