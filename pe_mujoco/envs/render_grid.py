"""Top-down raster of the grid backend (``render_mode="rgb_array"``), numpy only.

Up (+y) is the top of the image. Frame sides are padded to multiples of 16 (video codecs
want macroblock-aligned frames), or the grid is fitted, centred, into ``frame_size``.
Optional overlay per pursuer: arrows ``α F_goal``, ``β F_coh``, ``γ F_sep`` and their sum
``F_total`` (from ``weights`` and ``forces``, or already scaled ``arrows`` in cells), a body
colour, a "holding" outline, a sensing circle and a trail of past cells. ``positions`` puts
bodies between cells, for the in-between frames of a video.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..grid.rules import DYNAMIC, STATIC

COLOURS = {
    "floor": (236, 236, 230),
    "grid": (210, 210, 204),
    "margin": (172, 172, 168),
    "static": (90, 90, 96),
    "dynamic": (150, 110, 60),
    "pursuer": (40, 90, 200),
    "evader": (210, 50, 40),
    "holding": (30, 30, 30),
}
ARROW_COLOURS = {  # goal, cohesion, separation, total
    "goal": (230, 160, 0),
    "coh": (0, 160, 80),
    "sep": (170, 0, 170),
    "total": (20, 20, 20),
}
OVERLAY_KEYS = ("weights", "forces", "arrows", "arrow_colours", "colours", "holding",
                "sensing", "trails")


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


def _draw_arrow(img, start, vec_px, colour, width: int = 2) -> None:
    """An arrow from pixel ``start`` along ``vec_px`` (pixels, +y up)."""
    end = (start[0] + vec_px[0], start[1] - vec_px[1])
    length = float(np.hypot(*vec_px))
    if length < 1.0:
        return
    _draw_line(img, start, end, colour, width)
    # Arrow head: two strokes back from the tip at ±30°, a third of the shaft at most.
    head = min(0.3 * length, 8.0 + 2 * width)
    ang = np.arctan2(vec_px[1], vec_px[0])
    for da in (np.pi * 5 / 6, -np.pi * 5 / 6):
        tip = (end[0] + head * np.cos(ang + da), end[1] - head * np.sin(ang + da))
        _draw_line(img, end, tip, colour, width)


def _ring(img, centre, radius: float, colour) -> None:
    """A one-pixel circle outline (clipped to the image)."""
    n = max(16, int(2 * np.pi * radius))
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    h, w = img.shape[:2]
    cx = np.rint(centre[0] + radius * np.cos(a)).astype(int)
    cy = np.rint(centre[1] + radius * np.sin(a)).astype(int)
    keep = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
    img[cy[keep], cx[keep]] = colour


class _Raster:
    """Pixel geometry of one frame: cell size, where the grid sits, cell -> pixel."""

    def __init__(self, W: int, H: int, cell_px: int, frame_size: tuple[int, int] | None):
        self.W, self.H = W, H
        if frame_size is None:
            self.cell = cell_px
            self.size = (_pad16(W * cell_px), _pad16(H * cell_px))
            self.ox = self.oy = 0
        else:
            fw, fh = frame_size
            # Half a cell of margin on every side, as the arena's walls and camera margin.
            self.cell = max(2, min(fw // (W + 1), fh // (H + 1)))
            self.size = (fw, fh)
            self.ox, self.oy = (fw - W * self.cell) // 2, (fh - H * self.cell) // 2

    def centre(self, xy) -> tuple[float, float]:
        c = self.cell
        return (self.ox + (xy[0] + 0.5) * c, self.oy + (self.H - 0.5 - xy[1]) * c)

    def box(self, xy, inset: int) -> tuple[slice, slice]:
        c = self.cell
        left = int(round(self.ox + xy[0] * c))
        top = int(round(self.oy + (self.H - 1 - xy[1]) * c))
        return slice(top + inset, top + c - inset), slice(left + inset, left + c - inset)


def render_grid(game, env_index: int = 0, overlay: dict | None = None,
                cell_px: int = 24, positions: dict[str, Any] | None = None,
                frame_size: tuple[int, int] | None = None) -> np.ndarray:
    """Frame (H_px, W_px, 3) uint8 of environment ``env_index`` of a grid game.

    ``overlay`` may hold ``weights`` (P, 3) α β γ and ``forces`` (P, 3, 2) F_goal F_coh F_sep
    (arrows 0.9 cell per unit), or ``arrows`` (P, K, 2) vectors in cells whose last row is
    the total (colours ``arrow_colours`` (K, 3), default goal, coh, sep, total); ``colours``
    (P, 3) body colours; ``holding`` (P,) bool; ``sensing`` a radius in cells; ``trails``
    (P, K, 2) past cells, oldest first. ``positions`` may hold float cells ``pursuers``,
    ``evaders``, ``dynamic`` and a bool ``alive`` for bodies between cells. ``frame_size``
    (width, height): fit the grid into exactly that frame.
    """
    sc = game.scenario
    W, H = sc.width, sc.height
    overlay = overlay or {}
    unknown = sorted(set(overlay) - set(OVERLAY_KEYS))
    if unknown:
        raise ValueError(f"unknown overlay key(s) {unknown}; allowed: {list(OVERLAY_KEYS)}")
    positions = positions or {}
    r = _Raster(W, H, cell_px, frame_size)
    c = r.cell
    img = np.empty((r.size[1], r.size[0], 3), np.uint8)
    img[:] = COLOURS["margin"] if frame_size is not None else COLOURS["floor"]
    rows, cols = slice(r.oy, r.oy + H * c), slice(r.ox, r.ox + W * c)
    img[rows, cols] = COLOURS["floor"]
    img[r.oy: r.oy + H * c: c, cols] = COLOURS["grid"]
    img[rows, r.ox: r.ox + W * c: c] = COLOURS["grid"]
    occ = game.occ[env_index]
    for x, y in np.argwhere(occ == STATIC):
        img[r.box((x, y), 1)] = COLOURS["static"]
    dynamic = positions.get("dynamic")
    if dynamic is None:
        dynamic = np.argwhere(occ == DYNAMIC)
    for xy in dynamic:
        img[r.box(xy, 1)] = COLOURS["dynamic"]
    pursuers = np.asarray(positions.get("pursuers", game.pursuers[env_index]), np.float64)
    P = len(pursuers)
    colours = overlay.get("colours")
    colours = (np.tile(COLOURS["pursuer"], (P, 1)) if colours is None
               else np.asarray(colours, np.uint8))
    centres = [r.centre(xy) for xy in pursuers]
    if overlay.get("sensing"):
        radius = float(overlay["sensing"]) * c
        for p in range(P):
            _ring(img, centres[p], radius, (colours[p].astype(int) + 2 * 236) // 3)
    trails = overlay.get("trails")
    if trails is not None:
        for p in range(P):
            points = [r.centre(xy) for xy in trails[p]] + [centres[p]]
            pale = (colours[p].astype(int) + 236) // 2
            for a, b in zip(points[:-1], points[1:], strict=True):
                _draw_line(img, a, b, pale, 2)
    holding = overlay.get("holding")
    for p, xy in enumerate(pursuers):
        if holding is not None and holding[p]:
            img[r.box(xy, 1)] = COLOURS["holding"]
        img[r.box(xy, 3)] = colours[p]
    evaders = np.asarray(positions.get("evaders", game.evaders[env_index]), np.float64)
    alive = positions.get("alive", game.alive[env_index])
    for xy, live in zip(evaders, alive, strict=True):
        if live:  # captured evaders leave the grid
            img[r.box(xy, 4)] = COLOURS["evader"]
    arrows = overlay.get("arrows")
    if arrows is None and overlay.get("forces") is not None:
        forces = np.asarray(overlay["forces"], np.float64)
        weights = overlay.get("weights")
        weights = np.full((len(forces), 3), 1.0) if weights is None else np.asarray(weights)
        parts = weights[:, :, None] * forces
        arrows = 0.9 * np.concatenate([parts, parts.sum(axis=1, keepdims=True)], axis=1)
    if arrows is not None:
        arrows = np.asarray(arrows, np.float64)
        palette = overlay.get("arrow_colours")
        palette = list(ARROW_COLOURS.values()) if palette is None else palette
        width = max(2, c // 10)
        for p in range(P):
            for k in range(arrows.shape[1]):
                # The sum is thinner and last, so a part it equals (pursuit-only) still shows.
                thin = k == arrows.shape[1] - 1
                _draw_arrow(img, centres[p], arrows[p, k] * c, tuple(palette[k]),
                            max(1, width - 1) if thin else width)
    return img
