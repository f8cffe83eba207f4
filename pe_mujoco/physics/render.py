"""Off-screen frames of an arena with ``mujoco.Renderer`` (DESIGN §5 rendering).

GL: ``MUJOCO_GL=egl`` first, ``osmesa`` as fallback (a value the user set is tried first).
Each candidate is probed in a child process; the first that starts is set (``MUJOCO_GL``,
and ``PYOPENGL_PLATFORM`` if PyOpenGL is not loaded yet) before this process makes its first
context, and ``mujoco.rendering.classic.gl_context``, which reads the variable when
imported, is re-read. Fast settings by default (shadows, reflections, anti-aliasing, the
floor texture and the skybox off: far faster on software GL); ``quality="high"``
turns them on. Overlays: per pursuer, arrows ``α F_goal``, ``β F_coh``, ``γ F_sep`` and
``F_total`` (Eq. 18/20) drawn in the scene, and the video marks of ``scene_marks`` (role
colours, arrows on a given scale, holding rings, sensing discs, trails). Cameras: ``top``
and ``perspective`` frame the whole arena (``framing``; a frame that is not square gets
the field that fits it), ``follow`` is a free camera over a point the caller gives.
"""

from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
import weakref
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from .config import CAMERAS, PhysicsConfig, check_camera
from .framing import arena_corners, follow_camera, fovy_to_fit, top_extent
from .scene_marks import MARK_KEYS, draw_marks, init_decor

GL_BACKENDS = ("egl", "osmesa")
DEBIAN_PACKAGES = {"egl": "libegl1 libgl1-mesa-dri", "osmesa": "libosmesa6"}
ARROW_RGBA = {  # goal, cohesion, separation, total (as the grid raster)
    "goal": (0.90, 0.63, 0.0, 1.0),
    "coh": (0.0, 0.63, 0.31, 1.0),
    "sep": (0.67, 0.0, 0.67, 1.0),
    "total": (0.08, 0.08, 0.08, 1.0),
}
GRID_LINE_WIDTH = 0.035  # half-width in cells
ARROW_HEIGHT = 0.7  # above the agents' visuals
ARROW_WIDTH = 0.1
ARROW_SCALE = 1.5  # cells of arrow per unit of force
FOLLOW = "follow"  # the free camera of ``ArenaRenderer.render(camera="follow", look_at=)``
_working_gl: str | None = None


class RenderError(RuntimeError):
    """No OpenGL backend could start; the message names what was tried and what to install."""


# A probe makes a context in a child process: a backend that fails half-way in this
# process would leave PyOpenGL bound to its platform and block the fallback.
_PROBE = ("import mujoco; ctx = mujoco.GLContext(16, 16); ctx.make_current(); "
          "mujoco.MjrContext(mujoco.MjModel.from_xml_string('<mujoco/>'), 150); ctx.free()")


def _probe_gl(name: str) -> str | None:
    """None if ``MUJOCO_GL=name`` starts a context in a fresh process, else why not."""
    env = {**os.environ, "MUJOCO_GL": name}
    env.pop("PYOPENGL_PLATFORM", None)
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                              text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"{type(err).__name__}: {err}"
    if proc.returncode == 0:
        return None
    lines = proc.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit status {proc.returncode}"


def _select_gl(name: str) -> None:
    os.environ["MUJOCO_GL"] = name
    if "OpenGL" not in sys.modules:  # PyOpenGL reads its platform once, at first import
        os.environ["PYOPENGL_PLATFORM"] = name
    from mujoco.rendering.classic import gl_context

    importlib.reload(gl_context)


def gl_candidates() -> tuple[str, ...]:
    """GL backends to try, in order: the user's ``MUJOCO_GL`` (if set), egl, osmesa."""
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    return tuple(dict.fromkeys(([user] if user else []) + list(GL_BACKENDS)))


def select_gl(candidates: Sequence[str] | None = None) -> str:
    """The first GL backend of ``candidates`` that starts, made current for this process
    (one error naming every value tried and the packages to install if none does)."""
    global _working_gl
    if candidates is None and _working_gl is not None:
        return _working_gl
    tried = list(candidates) if candidates is not None else list(gl_candidates())
    failures = []
    for name in tried:
        problem = _probe_gl(name)
        if problem is None:
            if name != _working_gl:
                _select_gl(name)
            _working_gl = name
            return name
        failures.append(f"MUJOCO_GL={name}: {problem}")
    packages = "; ".join(f"{k}: {v}" for k, v in DEBIAN_PACKAGES.items())
    raise RenderError(
        f"no OpenGL backend started for off-screen rendering; tried MUJOCO_GL values "
        f"{tried} ({' | '.join(failures)}). On Debian/Ubuntu install "
        f"`apt-get install -y libegl1 libgl1-mesa-dri` (egl) or `apt-get install -y "
        f"libosmesa6` (osmesa) [{packages}]")


def open_renderer(model: mujoco.MjModel, height: int, width: int,
                  candidates: Sequence[str] | None = None) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` on the first GL backend that starts (``select_gl``)."""
    name = select_gl(candidates)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as err:  # the probe passed, so this is not a missing library
        raise RenderError(f"MUJOCO_GL={name} started in a probe but mujoco.Renderer "
                          f"failed: {type(err).__name__}: {err}") from err


def project_to_pixels(model: mujoco.MjModel, data: mujoco.MjData, camera: str,
                      points: np.ndarray, width: int, height: int) -> np.ndarray:
    """(N, 2) pixel (column, row) of world ``points`` (N, 3) seen by ``camera`` (pinhole)."""
    cam = model.camera(check_camera(camera)).id
    pos, rot = data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3)
    local = (np.asarray(points, np.float64) - pos) @ rot  # camera frame: looks along -z
    fovy = float(model.cam_fovy[cam])
    if model.cam_projection[cam] == mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC:  # fovy: metres
        scale = np.full(len(local), height / fovy)
    else:
        scale = 0.5 * height / math.tan(math.radians(fovy) / 2) / -local[:, 2]
    col = width / 2 + scale * local[:, 0]
    row = height / 2 - scale * local[:, 1]
    return np.stack([col, row], axis=1)


def _add_arrow(scene: mujoco.MjvScene, start: np.ndarray, vec: np.ndarray, rgba,
               width: float = ARROW_WIDTH) -> None:
    if scene.ngeom >= scene.maxgeom or float(np.hypot(vec[0], vec[1])) < 1e-3:
        return
    geom = scene.geoms[scene.ngeom]
    init_decor(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
               np.asarray(rgba, np.float32))
    # An mjGEOM_ARROW connector is drawn over half the from-to distance (measured with
    # MuJoCo 4.0.1; tests/test_render.py checks where the tip lands).
    end = start + 2.0 * ARROW_SCALE * np.array([vec[0], vec[1], 0.0])
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, width, start, end)
    scene.ngeom += 1


def draw_grid_lines(scene: mujoco.MjvScene, width: int, height: int, rgba) -> None:
    """Cell borders as thin boxes in the scene (the model holds no line geoms: as world geoms
    they would add to every physics step)."""
    cx, cy = (width - 1) / 2, (height - 1) / 2
    lines = [((i - 0.5, cy), (GRID_LINE_WIDTH, height / 2)) for i in range(width + 1)]
    lines += [((cx, j - 0.5), (width / 2, GRID_LINE_WIDTH)) for j in range(height + 1)]
    rot = np.eye(3).ravel()
    for (x, y), (sx, sy) in lines:
        if scene.ngeom >= scene.maxgeom:
            return
        init_decor(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                   np.array([sx, sy, 0.001]), np.array([x, y, 0.002]), rot, rgba)
        scene.ngeom += 1


def draw_overlay(scene: mujoco.MjvScene, pursuer_xy: np.ndarray, overlay: dict) -> None:
    """Arrows per pursuer: ``weights`` (P, 3) α β γ times ``forces`` (P, 3, 2), and the sum."""
    forces = overlay.get("forces")
    if forces is None:
        return
    forces = np.asarray(forces, np.float64)
    P = len(pursuer_xy)
    if forces.shape != (P, 3, 2):
        raise ValueError(f"overlay['forces'] must have shape ({P}, 3, 2), got {forces.shape}")
    weights = overlay.get("weights")
    weights = np.ones((P, 3)) if weights is None else np.asarray(weights, np.float64)
    if weights.shape != (P, 3):
        raise ValueError(f"overlay['weights'] must have shape ({P}, 3), got {weights.shape}")
    parts = weights[:, :, None] * forces
    for p in range(P):
        start = np.array([pursuer_xy[p, 0], pursuer_xy[p, 1], ARROW_HEIGHT])
        for vec, kind in zip(parts[p], ("goal", "coh", "sep"), strict=True):
            _add_arrow(scene, start, vec, ARROW_RGBA[kind])
        # The sum is thinner and on top, so a part it equals (pursuit-only) still shows.
        _add_arrow(scene, start + np.array([0, 0, 0.1]), parts[p].sum(axis=0),
                   ARROW_RGBA["total"], ARROW_WIDTH / 2)


def _close_all(renderers: dict) -> None:
    for renderer in renderers.values():
        renderer.close()
    renderers.clear()


class ArenaRenderer:
    """Frames of one arena; one ``mujoco.Renderer`` per (width, height, quality) used."""

    def __init__(self, arena, cfg: PhysicsConfig):
        self.arena = arena
        self.config = cfg
        self._renderers: dict[tuple[int, int, str], mujoco.Renderer] = {}
        # Contexts freed at interpreter exit by __del__ find their GL library unloaded.
        self._finalizer = weakref.finalize(self, _close_all, self._renderers)
        model = arena.model
        self._floor = model.geom("floor").id
        self._floor_materials = {False: model.material("floor_plain").id,
                                 True: model.material("floor").id}
        self._line_rgba = model.mat_rgba[model.material("grid_line").id].copy()
        self._grid = arena.grid_size
        n_pursuers = arena.index.n_agents - len(arena.index.evader_geoms)
        self._pursuer_visuals = {int(model.geom(f"pursuer_{p}/visual").id): p
                                 for p in range(n_pursuers)}
        self._cameras = {name: model.camera(name).id for name in CAMERAS}
        self._fovy: dict[tuple[str, float], float] = {}
        self._follow = mujoco.MjvCamera()

    def _field(self, camera: str, aspect: float) -> float:
        """The camera's field for a frame of ``aspect`` = w/h: as built for a square frame,
        refitted for other shapes so that the whole arena shows and fills the frame."""
        key = (camera, aspect)
        if key not in self._fovy:
            model, cam = self.arena.model, self._cameras[camera]
            base = self._fovy.setdefault((camera, 1.0), float(model.cam_fovy[cam]))
            if aspect == 1.0:
                self._fovy[key] = base
            else:
                wall = model.geom("wall_north").size
                corners = arena_corners(*self._grid, float(wall[1]), 2 * float(wall[2]))
                if camera == "top":
                    self._fovy[key] = top_extent(corners, aspect)
                else:
                    axes = np.empty(9)
                    mujoco.mju_quat2Mat(axes, model.cam_quat[cam])
                    self._fovy[key] = fovy_to_fit(model.cam_pos[cam], axes.reshape(3, 3),
                                                  corners, aspect)
        return self._fovy[key]

    def render(self, overlay: dict | None = None, pursuer_xy: np.ndarray | None = None,
               look_at: np.ndarray | None = None, **kwargs: Any) -> np.ndarray:
        """(height, width, 3) uint8 frame; keywords ``camera``, ``width``, ``height``,
        ``quality`` override the config (validated, errors name the field); ``camera=
        "follow"`` looks down at the point ``look_at`` (x, y)."""
        unknown = sorted(set(kwargs) - {"camera", "width", "height", "quality"})
        if unknown:
            raise ValueError(f"unknown render keyword(s) {unknown}; allowed: camera, width, "
                             f"height, quality")
        follow = kwargs.get("camera") == FOLLOW
        if follow:
            if look_at is None:
                raise ValueError(f"camera={FOLLOW!r} needs look_at, the (x, y) to follow")
            del kwargs["camera"]
        renames = {"width": "frame_width", "height": "frame_height"}
        cfg = (self.config.replace(**{renames.get(k, k): v for k, v in kwargs.items()})
               if kwargs else self.config)
        width, height = cfg.frame_width, cfg.frame_height
        key = (width, height, cfg.quality)
        renderer = self._renderers.get(key)
        model = self.arena.model
        high = cfg.quality == "high"
        if renderer is None:
            # The MjrContext reads these when it is made: anti-aliasing samples, the
            # tessellation of spheres and cylinders, the size of the off-screen buffer
            # (clearing a buffer much larger than the frame costs time on every frame).
            quality = model.vis.quality
            quality.offsamples = 4 if high else 0
            quality.numslices, quality.numstacks = (28, 16) if high else (12, 6)
            model.vis.global_.offwidth, model.vis.global_.offheight = width, height
            renderer = open_renderer(model, height, width)
            self._renderers[key] = renderer
        model.geom_matid[self._floor] = self._floor_materials[high]
        if follow:
            follow_camera(self._follow, look_at, float(model.vis.global_.fovy))
            renderer.update_scene(self.arena.data, camera=self._follow)
        else:
            model.cam_fovy[self._cameras[cfg.camera]] = self._field(cfg.camera,
                                                                    width / height)
            renderer.update_scene(self.arena.data, camera=cfg.camera)
        scene = renderer.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = high
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = high
        # The skybox is a full-frame textured fill even where the floor hides it.
        scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = high
        draw_grid_lines(scene, *self._grid, self._line_rgba)
        if overlay and pursuer_xy is not None:
            xy = np.asarray(pursuer_xy)
            if not set(overlay).isdisjoint(MARK_KEYS):
                draw_marks(scene, xy, overlay, self._pursuer_visuals)
            if "arrows" not in overlay:
                draw_overlay(scene, xy, overlay)
        return renderer.render()

    def close(self) -> None:
        self._finalizer()
