"""Frames to an H.264 MP4 or a GIF, streamed to ffmpeg through imageio-ffmpeg.

Frames go one at a time (never the whole episode in memory). MP4: libx264, yuv420p. GIF:
one palette for the whole video, made from its first ``PALETTE_FRAMES`` frames (which hold
the arena, the legend with every role colour and the first moves), so ffmpeg buffers only
those before it encodes; with one palette, the GIF stores only the rectangle of pixels
that changed since the previous frame (``diff_mode=rectangle``), which on these mostly
still pictures is a tenth of the size of a palette per frame. No dithering: the flat
colours of the arena and the overlay stay flat. ffmpeg speaks only on errors.
"""

from __future__ import annotations

from pathlib import Path

import imageio_ffmpeg
import numpy as np

VIDEO_SUFFIXES = (".mp4", ".gif")
GIF_COLOURS = 96
PALETTE_FRAMES = 25


class VideoWriter:
    """Streams RGB frames of one size to ``path`` (``.mp4`` or ``.gif``) at ``fps``."""

    def __init__(self, path: Path, fps: float, width: int, height: int):
        if path.suffix.lower() == ".mp4":
            kwargs = {"codec": "libx264", "pix_fmt_out": "yuv420p", "quality": 6,
                      "output_params": ["-preset", "medium", "-movflags", "+faststart"]}
        else:
            kwargs = {"codec": "gif", "pix_fmt_out": "pal8", "output_params": [
                "-filter_complex", f"split[a][b];[a]trim=end_frame={PALETTE_FRAMES},"
                f"palettegen=max_colors={GIF_COLOURS}:reserve_transparent=1[p];"
                "[b][p]paletteuse=dither=none:diff_mode=rectangle", "-loop", "0"]}
        self.size = (width, height)
        self.frames = 0
        self._gen = imageio_ffmpeg.write_frames(str(path), self.size, fps=fps,
                                                macro_block_size=16, ffmpeg_log_level="error",
                                                input_params=["-hide_banner"], **kwargs)
        self._gen.send(None)

    def append_data(self, frame: np.ndarray) -> None:
        if frame.shape != (self.size[1], self.size[0], 3) or frame.dtype != np.uint8:
            raise ValueError(f"frames must be ({self.size[1]}, {self.size[0]}, 3) uint8, "
                             f"got {frame.shape} {frame.dtype}")
        self._gen.send(np.ascontiguousarray(frame))
        self.frames += 1

    def close(self) -> None:
        self._gen.close()
