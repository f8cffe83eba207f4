"""The weights panel: every head's weight of every pursuer (or of one) over the episode,
drawn up to the current frame, the paper's Figures 7 and 10 as one moving picture. A legend
under the title names the heads in their colours (kept as text, ``WeightsPanel.legend``).

A weight holds for the whole grid step it chose the move of, so each series is a step
function of time. The lines are drawn once onto a persistent canvas as time advances (a
frame costs a few segments, not a new plot); the cursor is drawn on each frame's copy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw

from ..policies import DEFAULT_HEADS
from .hud import BACKGROUND, INK, MUTED, font, font_size
from .palette import head_colours, head_names

AXIS = (200, 200, 196)
CURSOR = (120, 120, 120)


class WeightsPanel:
    """A ``width`` x ``height`` panel of the weight series of ``heads`` (default the
    paper's three) of the pursuers in ``agents`` over ``steps`` grid steps."""

    def __init__(self, width: int, height: int, agents: list[int], steps: int,
                 heads: Sequence[str] | None = None):
        if not agents:
            raise ValueError("the weights panel needs at least one pursuer")
        self.width, self.height, self.steps = width, height, max(1, steps)
        self.agents = list(agents)
        self.heads = head_names(heads, 3 if heads is None else len(heads))
        self.colours = head_colours(self.heads)
        size = font_size(2 * width)
        self.font = font(max(9, size - 2))
        self.canvas = Image.new("RGB", (width, height), BACKGROUND)
        draw = ImageDraw.Draw(self.canvas)
        one = len(self.agents) == 1
        what = "α β γ" if self.heads == DEFAULT_HEADS else "role weights"
        title = f"{what} of pursuer {self.agents[0]}" if one else f"{what} per pursuer"
        draw.text((6, 4), title, font=font(size), fill=INK)
        self.legend = list(self.heads)
        title_h = self._draw_legend(draw, size + 10)
        label_w = int(self.font.getlength("p00")) + 8
        self.left, self.right = label_w, width - 8
        rows = len(self.agents)
        row_h = (height - title_h - 6) / rows
        gap = min(6.0, row_h * 0.2)
        # (top, bottom) pixel rows of each plot: y = 1 at the top, 0 at the bottom.
        self.bands = [(title_h + r * row_h + gap / 2, title_h + (r + 1) * row_h - gap / 2)
                      for r in range(rows)]
        for agent, (top, bottom) in zip(self.agents, self.bands, strict=True):
            draw.rectangle((self.left, top, self.right, bottom), outline=AXIS)
            mid = (top + bottom) / 2
            draw.line((self.left, mid, self.right, mid), fill=AXIS)
            draw.text((4, mid - self.font.size / 2 - 1), f"p{agent}", font=self.font,
                      fill=MUTED)
        self._draw = draw
        self.width_line = 2 if row_h > 30 else 1
        self._last: tuple[float, np.ndarray] | None = None  # time and weights drawn to
        self._pixels: np.ndarray | None = None  # the canvas as an array, while unchanged

    def _draw_legend(self, draw: ImageDraw.ImageDraw, top: int) -> int:
        """Each head's name after a stroke of its colour, wrapped into rows from ``top``;
        returns the first pixel row below them."""
        line_h = self.font.size + 4
        mark = self.font.size
        x, y = 6, top
        for head, colour in zip(self.heads, self.colours, strict=True):
            w = mark + 4 + int(self.font.getlength(head)) + 10
            if x + w > self.width and x > 6:
                x, y = 6, y + line_h
            mid = y + self.font.size // 2 + 1
            draw.line((x, mid, x + mark, mid), fill=colour, width=3)
            draw.text((x + mark + 4, y), head, font=self.font, fill=MUTED)
            x += w
        return y + line_h + 2

    def x_of(self, time_steps: float) -> float:
        """Pixel column of a time in grid steps."""
        frac = min(1.0, max(0.0, time_steps / self.steps))
        return self.left + frac * (self.right - self.left)

    def _y(self, band: tuple[float, float], w: np.ndarray) -> np.ndarray:
        top, bottom = band
        inner = 1.5
        return bottom - inner - np.clip(w, 0.0, 1.0) * (bottom - top - 2 * inner)

    def advance(self, time_steps: float, weights: np.ndarray) -> None:
        """Extend every series to ``time_steps`` at the weights held since the last call,
        then switch to ``weights`` (P, K), which hold from now on (a vertical jump)."""
        weights = np.asarray(weights, np.float64)[self.agents]
        if self._last is None:
            self._last = (time_steps, weights)
            return
        t0, before = self._last
        x0, x1 = self.x_of(t0), self.x_of(time_steps)
        moved = int(x1) != int(x0) or round(x1) != round(x0)
        if moved or not np.array_equal(before, weights):
            self._pixels = None  # a frame advances a fraction of a pixel: most change none
        for band, old, new in zip(self.bands, before, weights, strict=True):
            y_old, y_new = self._y(band, old), self._y(band, new)
            for k, colour in enumerate(self.colours):
                if x1 > x0:
                    self._draw.line((x0, y_old[k], x1, y_old[k]), fill=colour,
                                    width=self.width_line)
                if y_old[k] != y_new[k]:
                    self._draw.line((x1, y_old[k], x1, y_new[k]), fill=colour,
                                    width=self.width_line)
        self._last = (time_steps, weights)

    def frame(self) -> np.ndarray:
        """(height, width, 3) uint8: the series so far and a cursor at the current time."""
        if self._pixels is None:
            self._pixels = np.asarray(self.canvas)
        out = self._pixels.copy()
        if self._last is not None:
            x = int(round(self.x_of(self._last[0])))
            for top, bottom in self.bands:
                out[int(top) + 1: int(bottom), x] = CURSOR
        return out
