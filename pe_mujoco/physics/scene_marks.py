"""Marks drawn into a frame's ``MjvScene`` on top of the arena: they exist only in the
scene of one frame, never in the model or the simulation.

What an overlay may ask for (all optional; ``pursuer_xy`` are the bodies' live positions):
``arrows`` (P, K, 2) vectors in cells, drawn as given, coloured by ``arrow_colours`` (K, 3)
(the last, the total, thinner and on top); ``colours`` (P, 3) RGB 0-255 of the pursuers'
bodies; ``holding`` (P,) bool, a dark ring under a pursuer that stays; ``sensing`` a radius
in cells, a circle around every pursuer; ``trails`` (P, K, 2) past cells, oldest
first, joined to the body by a fading pale line.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

MARK_KEYS = ("arrows", "arrow_colours", "colours", "holding", "sensing", "trails")
ARROW_Z = 0.7  # above the agents' visuals
ARROW_WIDTHS = (0.14, 0.08)  # a part, the total
HOLDING_RGBA = np.array([0.1, 0.1, 0.1, 1.0], np.float32)
HOLDING_RADIUS = 0.46  # cells: a ring around the 0.3-cell body
SENSING_WIDTH = 2.0  # pixels: lines render far cheaper than capsules (48 per pursuer)
SENSING_SEGMENTS = 48
TRAIL_WIDTH = 0.04
_FLAT = np.eye(3).ravel()
_ZERO3, _ZERO9 = np.zeros(3), np.zeros(9)


def _room(scene: mujoco.MjvScene) -> bool:
    return scene.ngeom < scene.maxgeom


def init_decor(geom: mujoco.MjvGeom, kind: int, size: np.ndarray, pos: np.ndarray,
               mat: np.ndarray, rgba: np.ndarray) -> None:
    """``mjv_initGeom`` and the owner fields it leaves as they were. A scene's geom slots
    past those of the model are never cleared, so they hold whatever the heap held: an
    ``objtype`` / ``objid`` left from there would make a mark pass for a pursuer's geom
    (``recolour``) or change how MuJoCo draws it, and a frame would depend on what the
    process allocated before."""
    mujoco.mjv_initGeom(geom, kind, size, pos, mat, rgba)
    geom.objtype = mujoco.mjtObj.mjOBJ_UNKNOWN
    geom.objid = -1
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    geom.segid = -1


def add_disc(scene: mujoco.MjvScene, xy, radius: float, z: float, rgba) -> None:
    """A flat disc on the floor (a cylinder two millimetres high: size = radius, half-height)."""
    if not _room(scene):
        return
    init_decor(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_CYLINDER,
               np.array([radius, 0.001, 0.0]), np.array([float(xy[0]), float(xy[1]), z]),
               _FLAT, np.asarray(rgba, np.float32))
    scene.ngeom += 1


def add_connector(scene: mujoco.MjvScene, kind: int, start: np.ndarray, end: np.ndarray,
                  width: float, rgba: np.ndarray) -> None:
    """A capsule, line or arrow from ``start`` to ``end``; ``rgba`` float32 (4,)."""
    if not _room(scene) or math.dist(start, end) < 1e-3:
        return
    geom = scene.geoms[scene.ngeom]
    init_decor(geom, kind, _ZERO3, _ZERO3, _ZERO9, rgba)
    mujoco.mjv_connector(geom, kind, width, start, end)
    scene.ngeom += 1


def add_arrow_cells(scene: mujoco.MjvScene, start: np.ndarray, vec, width: float,
                    rgba: np.ndarray) -> None:
    """An arrow ``vec`` cells long (x, y) from ``start`` (x, y, z)."""
    # An mjGEOM_ARROW connector is drawn over half the from-to distance (render.py).
    end = start.copy()
    end[0] += 2.0 * vec[0]
    end[1] += 2.0 * vec[1]
    add_connector(scene, mujoco.mjtGeom.mjGEOM_ARROW, start, end, width, rgba)


def recolour(scene: mujoco.MjvScene, geom_owner: dict[int, int], colours: np.ndarray) -> None:
    """Paint the scene copies of the pursuers' geoms (``geom_owner``: geom id -> pursuer)."""
    rgb = np.asarray(colours, np.float32) / 255.0
    obj_geom = mujoco.mjtObj.mjOBJ_GEOM
    for i in range(scene.ngeom):
        geom = scene.geoms[i]
        if geom.objtype == obj_geom:
            p = geom_owner.get(geom.objid)
            if p is not None:
                geom.rgba[:3] = rgb[p]


def _rgba(colour, alpha: float) -> np.ndarray:
    return np.array([*(np.asarray(colour, np.float32) / 255.0), alpha], np.float32)


def draw_marks(scene: mujoco.MjvScene, pursuer_xy: np.ndarray, overlay: dict,
               geom_owner: dict[int, int]) -> None:
    """Everything ``overlay`` asks for (see the module docstring) into ``scene``."""
    P = len(pursuer_xy)
    colours = overlay.get("colours")
    if colours is not None:
        colours = np.asarray(colours)
        if colours.shape != (P, 3):
            raise ValueError(f"overlay['colours'] must have shape ({P}, 3), got "
                             f"{colours.shape}")
        recolour(scene, geom_owner, colours)
    body = colours if colours is not None else np.tile([40, 90, 200], (P, 1))
    if overlay.get("sensing"):
        radius = float(overlay["sensing"])
        a = np.linspace(0.0, 2 * np.pi, SENSING_SEGMENTS + 1)
        ring = radius * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
        for p in range(P):
            points = ring + np.array([pursuer_xy[p, 0], pursuer_xy[p, 1], 0.004])
            rgba = _rgba((body[p].astype(float) + 255) / 2, 0.8)
            for k in range(SENSING_SEGMENTS):
                add_connector(scene, mujoco.mjtGeom.mjGEOM_LINE, points[k],
                              points[k + 1], SENSING_WIDTH, rgba)
    trails = overlay.get("trails")
    if trails is not None:
        trails = np.asarray(trails, np.float64)
        for p in range(P):
            points = np.vstack([trails[p], pursuer_xy[p][None]])
            n = len(points) - 1
            for k in range(n):
                a = np.array([*points[k], 0.01])
                b = np.array([*points[k + 1], 0.01])
                add_connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, a, b, TRAIL_WIDTH,
                              _rgba((body[p].astype(float) + 255) / 2,
                                    0.3 + 0.6 * (k + 1) / n))
    holding = overlay.get("holding")
    if holding is not None:
        for p in np.flatnonzero(np.asarray(holding, bool)):
            add_disc(scene, pursuer_xy[p], HOLDING_RADIUS, 0.006, HOLDING_RGBA)
    arrows = overlay.get("arrows")
    if arrows is not None:
        arrows = np.asarray(arrows, np.float64)
        if arrows.ndim != 3 or arrows.shape[0] != P or arrows.shape[2] != 2:
            raise ValueError(f"overlay['arrows'] must have shape ({P}, K, 2), got "
                             f"{arrows.shape}")
        palette = np.asarray(overlay.get("arrow_colours"), np.float64)
        if palette.shape != (arrows.shape[1], 3):
            raise ValueError(f"overlay['arrow_colours'] must have shape "
                             f"({arrows.shape[1]}, 3), got {palette.shape}")
        rgba = [_rgba(c, 1.0) for c in palette]
        last = arrows.shape[1] - 1
        for p in range(P):
            for k in range(arrows.shape[1]):
                # The sum is thinner and on top, so a part it equals still shows.
                lift, width = (0.1, ARROW_WIDTHS[1]) if k == last else (0.0, ARROW_WIDTHS[0])
                start = np.array([pursuer_xy[p, 0], pursuer_xy[p, 1], ARROW_Z + lift])
                add_arrow_cells(scene, start, arrows[p, k], width, rgba[k])
