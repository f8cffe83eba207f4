"""``ArenaPhysics``: a ``dm_control.mujoco.Physics`` bound to the MuJoCo backend's arena.

The physics wraps the backend's own ``MjModel`` / ``MjData`` (no copy), so dm_control's named
indexing (``physics.named.data.xpos["evader_0/agent"]``), ``physics.render`` and the viewer
show the live game, captured evaders vanished and all. One ``step`` is one whole grid step
of the backend: the referee, then ``substeps`` MuJoCo steps with the phases' targets
(DESIGN §5); the environment asks for exactly ``substeps`` steps, so
``control_timestep()`` is T. MuJoCo warnings are counted in the backend's diagnostics
(``mujoco_warnings``), not raised as ``PhysicsError``, as on the other fronts.

dm_control chooses its OpenGL backend when ``dm_control.mujoco`` is first imported (GLFW
first, which needs a display). So that ``physics.render`` works headless as the backend's
own renderer does, this module picks the first off-screen backend that starts
(``pe_mujoco.physics.render.select_gl``) when ``MUJOCO_GL`` is unset and there is no
display, before importing dm_control's.
"""

from __future__ import annotations

import contextlib
import os
import sys
from typing import Any


def _choose_gl() -> None:
    if os.environ.get("MUJOCO_GL") or "dm_control._render" in sys.modules:
        return  # the user's choice, or dm_control's already made
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return  # GLFW will work, and the viewer needs it
    from ..physics.render import RenderError, select_gl

    # Stepping needs no GL; without one a render fails with dm_control's own message.
    with contextlib.suppress(RenderError):
        select_gl()


_choose_gl()

import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.mujoco import wrapper  # noqa: E402

from ..physics.backend import MujocoBackend  # noqa: E402
from .game_world import GameWorld  # noqa: E402


class ArenaPhysics(GameWorld, dm_mujoco.Physics):
    """dm_control's MuJoCo ``Physics`` over a one-env ``MujocoBackend``."""

    def __init__(self, backend: MujocoBackend):
        self._bind(backend)
        self.substeps = backend.config.substeps
        sc = backend.scenario
        self._pursuer_bodies = [f"pursuer_{i}/agent" for i in range(sc.n_pursuers)]
        self._evader_bodies = [f"evader_{e}/agent" for e in range(sc.n_evaders)]
        # The backend's renderer shrinks the model's off-screen buffer to its own frame size;
        # dm_control checks frames against it and sizes its own buffer from it when it first
        # renders, so its frames use the arena's size (assets/arena.xml).
        buffer = backend.model.vis.global_
        self._offscreen_size = (int(buffer.offwidth), int(buffer.offheight))
        dm_mujoco.Physics.__init__(self, wrapper.MjData(backend.data))

    def render(self, *args: Any, **kwargs: Any) -> np.ndarray:
        """dm_control's ``Physics.render`` (same arguments), with the arena's buffer size."""
        buffer = self.model.vis.global_
        shown = (buffer.offwidth, buffer.offheight)
        buffer.offwidth, buffer.offheight = self._offscreen_size
        try:
            return super().render(*args, **kwargs)
        finally:
            buffer.offwidth, buffer.offheight = shown

    def step(self, nstep: int = 1) -> None:
        """One grid step; ``nstep`` must be ``substeps`` (the referee's phases are spread
        over all of them, so a grid step cannot be cut or repeated with one move)."""
        if nstep != self.substeps:
            raise ValueError(f"nstep must be substeps={self.substeps} (one grid step of the "
                             f"arena), got {nstep}")
        self.play_grid_step()

    def pursuer_positions(self) -> np.ndarray:
        """(P, 2) world x, y of the pursuers' bodies (cell (x, y) is centred at (x, y))."""
        return self.named.data.xpos[self._pursuer_bodies, :2].copy()

    def evader_positions(self) -> np.ndarray:
        """(E, 2) world x, y of the evaders' bodies (a captured one stays where it was)."""
        return self.named.data.xpos[self._evader_bodies, :2].copy()

    def close(self) -> None:
        GameWorld.close(self)
        self.free()
