"""Frames from inside a grid step: a hook called at fixed substeps of every step.

A ``FrameTap`` on an arena (``MujocoBackend.set_frame_hook``) splits the substeps of each
grid step at ``round(j * substeps / N)``, j = 1 .. N-1, and calls ``capture()`` there, so a
video gets N frames per grid step with the first one taken between steps. The physics is
the same calls in the same order, only cut at those substeps (``mj_step(nstep=a + b)`` is
``a`` steps then ``b``), and the hook only reads: a filmed episode is bit-identical to an
unfilmed one. With no tap the arena runs exactly its usual code.
"""

from __future__ import annotations

from collections.abc import Callable

from ..config import ConfigError


class FrameTap:
    """Calls ``capture`` after substeps ``round(j * substeps / frames_per_step)`` of every
    grid step, j = 1 .. frames_per_step - 1."""

    def __init__(self, substeps: int, frames_per_step: int, capture: Callable[[], None]):
        if isinstance(frames_per_step, bool) or not isinstance(frames_per_step, int) or not (
                1 <= frames_per_step <= substeps):
            raise ConfigError(f"frames_per_step must be an int in [1, {substeps}] (at most "
                              f"one frame per substep of the grid step), got "
                              f"{frames_per_step!r}")
        self.substeps = substeps
        self.frames_per_step = frames_per_step
        self.capture = capture
        self.offsets = [round(j * substeps / frames_per_step)
                        for j in range(1, frames_per_step)]
        self.position = 0  # substeps done in the current grid step

    def until_next(self) -> int:
        """Substeps to the next capture, or to the end of the grid step."""
        for at in self.offsets:
            if at > self.position:
                return at - self.position
        return self.substeps - self.position

    def advance(self, nstep: int) -> None:
        """``nstep`` substeps were run (never past the next capture)."""
        self.position += nstep
        if self.position in self.offsets:
            self.capture()
        if self.position >= self.substeps:
            self.position -= self.substeps
