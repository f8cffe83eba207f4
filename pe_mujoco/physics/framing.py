"""Camera framing: the whole arena in view with a margin, at any grid size and frame shape.

The arena to show is the box from the floor to the top of the walls, ``MARGIN`` cells
beyond the walls' outer faces. The top camera is orthographic (its ``fovy`` is the visible
height in metres); the perspective camera looks from the south, ``ELEVATION`` degrees
down, from the nearest point at which every corner of the box is inside the frustum, with
equal margins on opposite sides. The follow view is a free camera over one point.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

MARGIN = 0.5  # cells beyond the walls on every side
ELEVATION = 62.0  # degrees below the horizon, perspective camera
FOLLOW_SPAN = 12.0  # cells across the follow view
FOLLOW_ELEVATION = -65.0  # degrees (MuJoCo's sign: looking down)


def arena_corners(W: int, H: int, wall: float, wall_height: float,
                  margin: float = MARGIN) -> np.ndarray:
    """(8, 3) corners of the box to show: floor to wall top, ``margin`` beyond the walls."""
    lo = -0.5 - 2 * wall - margin
    xs = (lo, W - 0.5 + 2 * wall + margin)
    ys = (lo, H - 0.5 + 2 * wall + margin)
    return np.array([(x, y, z) for x in xs for y in ys for z in (0.0, wall_height)])


def top_extent(corners: np.ndarray, aspect: float) -> float:
    """Orthographic visible height (m) that shows ``corners`` in a ``aspect`` = w/h frame."""
    span = corners.max(axis=0) - corners.min(axis=0)
    return float(max(span[1], span[0] / aspect))


def south_view(elevation: float = ELEVATION) -> np.ndarray:
    """3x3 camera axes (columns x, y, z; the camera looks along -z) from the south,
    ``elevation`` degrees down, image x along world +x."""
    e = math.radians(elevation)
    x = np.array([1.0, 0.0, 0.0])
    z = np.array([0.0, -math.cos(e), math.sin(e)])
    return np.column_stack([x, np.cross(z, x), z])


def fit_perspective(corners: np.ndarray, axes: np.ndarray, fovy: float, aspect: float,
                    rounds: int = 20) -> np.ndarray:
    """The eye position from which a camera with ``axes`` and vertical field ``fovy``
    (degrees) sees all ``corners`` in a ``aspect`` = w/h frame, as close as possible and
    centred (equal margins left and right, top and bottom)."""
    a = corners @ axes  # the corners in camera axes (about the world origin)
    tv = math.tan(math.radians(fovy) / 2)
    th = tv * aspect
    # A corner is in view when |a_x - e_x| <= th (e_z - a_z), and alike for y with tv:
    # the nearest such eye in closed form first...
    hi_x, lo_x = (a[:, 2] + a[:, 0] / th).max(), (a[:, 2] - a[:, 0] / th).max()
    hi_y, lo_y = (a[:, 2] + a[:, 1] / tv).max(), (a[:, 2] - a[:, 1] / tv).max()
    eye = np.array([th * (hi_x - lo_x) / 2, tv * (hi_y - lo_y) / 2,
                    max(hi_x + lo_x, hi_y + lo_y) / 2])
    # ...then sideways shifts that centre the picture (the corners lie at different
    # depths, so equal slack is not equal margins), each followed by the nearest eye.
    for _ in range(rounds):
        depth = eye[2] - a[:, 2]
        u = (a[:, 0] - eye[0]) / (th * depth)
        v = (a[:, 1] - eye[1]) / (tv * depth)
        eye[0] += th * depth.mean() * (u.max() + u.min()) / 2
        eye[1] += tv * depth.mean() * (v.max() + v.min()) / 2
        eye[2] = (a[:, 2] + np.maximum(np.abs(a[:, 0] - eye[0]) / th,
                                       np.abs(a[:, 1] - eye[1]) / tv)).max()
    return axes @ eye


def fovy_to_fit(eye: np.ndarray, axes: np.ndarray, corners: np.ndarray, aspect: float
                ) -> float:
    """The vertical field (degrees) a camera at ``eye`` with ``axes`` needs to see every
    corner in a frame of ``aspect`` (its pose fitted for another shape)."""
    q = (corners - eye) @ axes
    depth = -q[:, 2]
    need = max(float((np.abs(q[:, 1]) / depth).max()),
               float((np.abs(q[:, 0]) / depth).max()) / aspect)
    return math.degrees(2 * math.atan(need))


def quat_of(axes: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).ravel())
    return quat


def follow_camera(camera: mujoco.MjvCamera, xy, fovy: float, span: float = FOLLOW_SPAN
                  ) -> None:
    """Point a free camera at ``xy`` from the south, ``span`` cells across the view."""
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (float(xy[0]), float(xy[1]), 0.0)
    camera.distance = span / 2 / math.tan(math.radians(fovy) / 2)
    camera.azimuth = 90.0
    camera.elevation = FOLLOW_ELEVATION
