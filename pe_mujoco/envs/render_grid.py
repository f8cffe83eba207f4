"""Top-down raster of the grid backend (``render_mode="rgb_array"``), numpy only.

Up (+y) is the top of the image. Frame sides are padded to multiples of 16 (video codecs
want macroblock-aligned frames). Optional overlay arrows per pursuer: ``α F_goal``,
``β F_coh``, ``γ F_sep`` and their sum ``F_total``.
"""

from __future__ import annotations

import numpy as np

from ..grid.rules import DYNAMIC, STATIC

COLOURS = {
    "floor": (236, 236, 230),
    "grid": (210, 210, 204),
    "static": (90, 90, 96),
    "dynamic": (150, 110, 60),
    "pursuer": (40, 90, 200),
    "evader": (210, 50, 40),
}
ARROW_COLOURS = {  # goal, cohesion, separation, total
    "goal": (230, 160, 0),
    "coh": (0, 160, 80),
    "sep": (170, 0, 170),
    "total": (20, 20, 20),
}


def _pad16(n: int) -> int:
    return -(-n // 16) * 16


def _draw_line(img: np.ndarray, p0, p1, colour, width: int = 2) -> None:
    n = int(max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1]))) + 1
    xs = np.linspace(p0[0], p1[0], n)
    ys = np.linspace(p0[1], p1[1], n)
    h, w = img.shape[:2]
    r = width // 2
    for ox in range(-r, width - r):
        for oy in range(-r, width - r):
            cx = np.clip(np.rint(xs).astype(int) + ox, 0, w - 1)
            cy = np.clip(np.rint(ys).astype(int) + oy, 0, h - 1)
            img[cy, cx] = colour


def _draw_arrow(img, start, vec, colour, scale):
    end = (start[0] + vec[0] * scale, start[1] - vec[1] * scale)
    if abs(end[0] - start[0]) + abs(end[1] - start[1]) < 1.0:
        return
    _draw_line(img, start, end, colour)
    # Arrow head: two short strokes back from the tip at ±30°.
    ang = np.arctan2(-(end[1] - start[1]), end[0] - start[0])
    for da in (np.pi * 5 / 6, -np.pi * 5 / 6):
        tip = (end[0] + 0.3 * scale * np.cos(ang + da), end[1] - 0.3 * scale * np.sin(ang + da))
        _draw_line(img, end, tip, colour)


def render_grid(game, env_index: int = 0, overlay: dict | None = None,
                cell_px: int = 24) -> np.ndarray:
    """Frame (H_px, W_px, 3) uint8 of environment ``env_index`` of a grid game.

    ``overlay`` may hold ``weights`` (P, 3) α β γ and ``forces`` (P, 3, 2) F_goal F_coh F_sep.
    """
    sc = game.scenario
    W, H = sc.width, sc.height
    img = np.empty((_pad16(H * cell_px), _pad16(W * cell_px), 3), np.uint8)
    img[:] = COLOURS["floor"]
    img[: H * cell_px: cell_px, : W * cell_px] = COLOURS["grid"]
    img[: H * cell_px, : W * cell_px: cell_px] = COLOURS["grid"]
    occ = game.occ[env_index]

    def cell_box(x, y, inset):
        top = (H - 1 - y) * cell_px
        left = x * cell_px
        return slice(top + inset, top + cell_px - inset), slice(left + inset,
                                                                left + cell_px - inset)

    for code, name in ((STATIC, "static"), (DYNAMIC, "dynamic")):
        for x, y in np.argwhere(occ == code):
            img[cell_box(x, y, 1)] = COLOURS[name]
    for x, y in game.pursuers[env_index]:
        img[cell_box(x, y, 3)] = COLOURS["pursuer"]
    for (x, y), alive in zip(game.evaders[env_index], game.alive[env_index], strict=True):
        if alive:  # captured evaders leave the grid
            img[cell_box(x, y, 4)] = COLOURS["evader"]
    if overlay and overlay.get("forces") is not None:
        forces = np.asarray(overlay["forces"], np.float64)
        weights = overlay.get("weights")
        weights = np.full((len(forces), 3), 1.0) if weights is None else np.asarray(weights)
        scale = 0.9 * cell_px
        for p, (x, y) in enumerate(game.pursuers[env_index]):
            centre = (x * cell_px + cell_px / 2, (H - 1 - y) * cell_px + cell_px / 2)
            parts = weights[p][:, None] * forces[p]
            for vec, name in zip(parts, ("goal", "coh", "sep"), strict=True):
                _draw_arrow(img, centre, vec, ARROW_COLOURS[name], scale)
            _draw_arrow(img, centre, parts.sum(axis=0), ARROW_COLOURS["total"], scale)
    return img
