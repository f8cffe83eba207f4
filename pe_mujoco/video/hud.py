"""The heads-up display of a video: a header strip above the arena and a legend below it.

Header: step and simulated time, evaders captured / total, and once the episode is over
"success" or "timeout"; then scenario, backend, policy and seed. Legend: the colour of each
of the policy's heads (``palette.ROLE_COLOURS``), the holding ring and the total arrow, kept
as text too (``Hud.legend``). Text is drawn with Pillow
in DejaVu Sans (shipped with matplotlib; it has the Greek letters), and every header drawn
is also kept as text (``HudText``), so what a frame says can be checked without reading
pixels. The strips sit outside the arena frame, which therefore stays exactly the
renderer's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .palette import HOLDING_COLOUR, ROLE_COLOURS, TOTAL_COLOUR, head_names

BACKGROUND = (248, 248, 245)
INK = (20, 20, 20)
MUTED = (90, 90, 90)
OUTCOME_COLOURS = {"success": (0, 140, 60), "timeout": (200, 40, 30)}


@lru_cache(maxsize=8)
def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans at ``size`` pixels (Pillow's own font where matplotlib's is missing)."""
    import matplotlib

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    try:
        return ImageFont.truetype(str(path), size)
    except OSError:
        return ImageFont.load_default(size)


def font_size(width: int) -> int:
    """Text size for a strip ``width`` pixels wide (14 px at 480)."""
    return int(np.clip(round(width / 34), 9, 28))


@dataclass(frozen=True)
class HudText:
    """What one header said."""

    step: int
    max_steps: int
    time: float  # simulated seconds
    captured: int
    evaders: int
    outcome: str | None  # "success", "timeout", or None while the episode runs
    title: str  # scenario · backend · policy · seed

    def status_line(self) -> str:
        return (f"step {self.step}/{self.max_steps}   t = {self.time:.2f} s   "
                f"captured {self.captured}/{self.evaders}")


class Hud:
    """Header and legend strips for an arena ``width`` pixels wide; the legend names
    ``heads`` (default the paper's three)."""

    def __init__(self, width: int, title: str, heads: Sequence[str] | None = None):
        self.heads = head_names(heads, 3 if heads is None else len(heads))
        self.width = width
        self.title = title
        self.size = font_size(width)
        self.font = font(self.size)
        self.line = self.size + self.size // 3
        pad = max(3, self.size // 3)
        self.pad = pad
        self.header_height = 2 * self.line + 2 * pad
        legend, rows = self._legend_items(self.heads)
        self.legend = [label for _, _, label, _, _ in legend]  # what the footer says
        # Arena frames are multiples of 16 high; the strips together keep the video so.
        footer = rows * self.line + 2 * pad
        total = -(-(self.header_height + footer) // 16) * 16
        self.footer_height = total - self.header_height
        self.footer = self._draw_legend(legend)
        self._title_strip = self._draw_title()

    # --------------------------------------------------------------- legend
    def _legend_items(self, heads: tuple[str, ...]
                      ) -> tuple[list[tuple[str, tuple, str, int, int]], int]:
        items = [("swatch", ROLE_COLOURS[h][1], ROLE_COLOURS[h][0]) for h in heads]
        items += [("ring", HOLDING_COLOUR, "holding"), ("arrow", TOTAL_COLOUR, "F_total")]
        placed, x, row = [], self.pad, 0
        mark = self.size + self.size // 3
        for kind, colour, label in items:
            w = mark + int(self.font.getlength(label)) + self.size
            if x + w > self.width and x > self.pad:
                x, row = self.pad, row + 1
            placed.append((kind, colour, label, x, row))
            x += w
        return placed, row + 1

    def _draw_legend(self, items) -> np.ndarray:
        img = Image.new("RGB", (self.width, self.footer_height), BACKGROUND)
        draw = ImageDraw.Draw(img)
        s = self.size
        for kind, colour, label, x, row in items:
            y = self.pad + row * self.line
            box = (x, y + 2, x + s - 2, y + s)
            if kind == "swatch":
                draw.ellipse(box, fill=colour)
            elif kind == "ring":
                draw.ellipse(box, outline=colour, width=max(2, s // 6))
            else:
                mid = y + s // 2 + 1
                draw.line((x, mid, x + s - 2, mid), fill=colour, width=max(2, s // 7))
                draw.polygon([(x + s - 2, mid), (x + s - 7, mid - 4), (x + s - 7, mid + 4)],
                             fill=colour)
            draw.text((x + s + s // 3, y), label, font=self.font, fill=INK)
        return np.asarray(img).copy()

    # --------------------------------------------------------------- header
    def _draw_title(self) -> np.ndarray:
        img = Image.new("RGB", (self.width, self.header_height), BACKGROUND)
        room = self.width - 2 * self.pad
        size = self.size
        # A long policy name (a run's checkpoint path) gets a smaller type, then an ellipsis.
        while size > 8 and font(size).getlength(self.title) > room:
            size -= 1
        title = self.title
        while len(title) > 1 and font(size).getlength(title) > room:
            title = title[:-2] + "…"
        ImageDraw.Draw(img).text((self.pad, self.pad + self.line + (self.size - size)),
                                 title, font=font(size), fill=MUTED)
        return np.asarray(img).copy()

    def header(self, text: HudText) -> np.ndarray:
        """(header_height, width, 3) strip saying ``text`` (the title line is drawn once)."""
        band = Image.new("RGB", (self.width, self.line + self.pad), BACKGROUND)
        draw = ImageDraw.Draw(band)
        draw.text((self.pad, self.pad), text.status_line(), font=self.font, fill=INK)
        if text.outcome is not None:
            label = text.outcome.upper()
            w = int(self.font.getlength(label))
            draw.text((self.width - self.pad - w, self.pad), label, font=self.font,
                      fill=OUTCOME_COLOURS[text.outcome])
        out = self._title_strip.copy()
        out[: self.line + self.pad] = np.asarray(band)
        return out
