"""Rendering: frames, colours where the agents are, overlays, captured evaders,
the GL error, and written MP4 / GIF files that decode to the expected frame count."""

from __future__ import annotations

import argparse

import imageio.v3 as iio
import numpy as np
import pytest

from pe_mujoco.config import make_scenario
from pe_mujoco.physics.backend import MujocoBackend
from pe_mujoco.physics.render import RenderError, open_renderer, project_to_pixels


@pytest.fixture(scope="module")
def backend():
    sc = make_scenario("static-obstacles")
    b = MujocoBackend(sc, 1)
    b.reset(seeds=[2])
    yield b
    b.close()


def _pixels(backend, cells, camera="top", size=(480, 480), z=0.55):
    points = np.c_[np.asarray(cells, float), np.full(len(cells), z)]
    arena = backend.arenas[0]
    return np.rint(project_to_pixels(arena.model, arena.data, camera, points, *size)
                   ).astype(int)


@pytest.mark.parametrize("camera", ["top", "perspective"])
@pytest.mark.parametrize("quality", ["fast", "high"])
def test_frame_size_and_dtype(backend, camera, quality):
    frame = backend.render(0, camera=camera, quality=quality, width=320, height=240)
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image


def test_agents_colours_at_their_projected_cells(backend):
    frame = backend.render(0).astype(int)
    for col, row in _pixels(backend, backend.pursuers[0]):
        r, g, b = frame[row, col]
        assert b > r + 60 and b > g + 30, (col, row, frame[row, col])  # pursuer blue
    for col, row in _pixels(backend, backend.evaders[0][backend.alive[0]]):
        r, g, b = frame[row, col]
        assert r > g + 80 and r > b + 80, (col, row, frame[row, col])  # evader red
    free = [c for c in [(x, y) for x in range(20) for y in range(20)]
            if backend.occ[0][c] == 0][:20]
    for col, row in _pixels(backend, free, z=0.0):
        r, g, b = frame[row, col]
        assert min(r, g, b) > 150 and max(r, g, b) - min(r, g, b) < 30  # pale floor


def test_perspective_projection_finds_the_agents(backend):
    frame = backend.render(0, camera="perspective").astype(int)
    blue = 0
    for col, row in _pixels(backend, backend.pursuers[0], camera="perspective", z=0.3):
        r, g, b = frame[row, col]
        blue += b > r + 60
    assert blue >= 8  # a few may hide behind obstacles


def test_captured_evader_disappears():
    sc = make_scenario("paper", n_pursuers=1, n_evaders=2)
    b = MujocoBackend(sc, 1)
    b.reset(seeds=[0], options=[{"pursuers": [[4, 2]], "evaders": [[4, 4], [15, 15]]}])
    (col, row), = _pixels(b, [[4, 4]])
    assert b.render(0)[row, col, 0] > 180  # red evader there
    b.step(np.array([[0]]))  # up: adjacent, captured after the pursuers' phase
    assert not b.alive[0, 0]
    r, g, bl = b.render(0)[row, col].astype(int)
    assert abs(r - bl) < 30  # floor again, no red
    b.close()


def test_overlay_draws_arrows_along_the_forces():
    sc = make_scenario("paper", n_pursuers=1, n_evaders=1)
    b = MujocoBackend(sc, 1)
    b.reset(seeds=[0], options=[{"pursuers": [[10, 10]], "evaders": [[2, 2]]}])
    plain = b.render(0).astype(int)
    forces = np.zeros((1, 3, 2))
    forces[0, 0] = (1.0, 0.0)  # F_goal to the right
    forces[0, 1] = (0.0, 1.0)  # F_coh up
    drawn = b.render(0, overlay={"weights": np.array([[1.0, 1.0, 0.0]]),
                                 "forces": forces}).astype(int)
    # Arrows are ARROW_SCALE = 1.5 cells per unit force: drawn 1.3 cells out, not 1.8.
    changed = np.abs(drawn - plain).sum(axis=2) > 60
    (c_right, r_right), (c_far, r_far), (c_up, r_up), (c_left, r_left) = _pixels(
        b, [[11.3, 10.0], [11.8, 10.0], [10.0, 11.3], [9.0, 10.0]], z=0.7)
    assert changed[r_right, c_right] and changed[r_up, c_up]
    assert not changed[r_far - 3:r_far + 4, c_far].any()
    assert not changed[r_left, c_left]
    # The total (1, 1) points up-right: its middle is on the diagonal.
    (c_diag, r_diag), = _pixels(b, [[10.5, 10.5]], z=0.8)
    assert changed[r_diag - 1:r_diag + 2, c_diag - 1:c_diag + 2].any()
    with pytest.raises(ValueError, match="forces"):
        b.render(0, overlay={"forces": np.zeros((2, 3, 2))})
    b.close()


def test_no_gl_backend_is_one_error_naming_values_and_packages(backend):
    with pytest.raises(RenderError) as err:
        open_renderer(backend.model, 64, 64, candidates=("nogl-one", "nogl-two"))
    text = str(err.value)
    for needle in ("MUJOCO_GL", "nogl-one", "nogl-two", "libosmesa6", "libegl1"):
        assert needle in text
    assert backend.render(0).shape == (480, 480, 3)  # the working backend comes back


@pytest.mark.parametrize("backend_name, suffix", [("mujoco", ".gif"), ("grid", ".mp4"),
                                                  ("mujoco", ".mp4")])
def test_written_video_decodes_to_the_frame_count(tmp_path, capsys, backend_name, suffix):
    from pe_mujoco.commands import render as render_cmd

    parser = argparse.ArgumentParser()
    render_cmd.add_arguments(parser)
    out = tmp_path / f"episode{suffix}"
    args = parser.parse_args(["--policy", "random", "--backend", backend_name, "--steps", "6",
                              "--out", str(out), "--width", "160", "--height", "160"])
    assert render_cmd.run(args) == 0
    frames = iio.imread(out, index=None)
    expected = 6 * 5 + 1  # 5 frames per step (the default) and one after (random never ends)
    assert frames.shape[0] == expected
    if backend_name == "mujoco":
        assert frames.shape[2] == 160  # the arena's width; the HUD strips add height
    assert f"{expected} frames" in capsys.readouterr().out
    with pytest.raises(ValueError, match="--out"):
        render_cmd.run(parser.parse_args(["--policy", "random", "--out", "x.avi"]))


def test_osmesa_takes_over_when_egl_cannot_start():
    """A child process whose EGL device does not exist renders through OSMesa."""
    import os
    import subprocess
    import sys

    from pe_mujoco.physics.render import _probe_gl

    if _probe_gl("osmesa") is not None:
        pytest.skip("OSMesa is not installed here (apt-get install -y libosmesa6)")
    code = ("from pe_mujoco.config import make_scenario\n"
            "from pe_mujoco.physics.backend import MujocoBackend\n"
            "from pe_mujoco.physics import render\n"
            "b = MujocoBackend(make_scenario('paper'), 1)\n"
            "b.reset(seeds=[0])\n"
            "frame = b.render(0, width=64, height=64)\n"
            "print(render._working_gl, frame.shape, int(frame.std() > 5))\n"
            "b.close()\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["MUJOCO_EGL_DEVICE_ID"] = "99"  # no such device: EGL fails to start
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["osmesa", "(64,", "64,", "3)", "1"]


def test_a_frame_does_not_depend_on_what_the_scene_slots_held():
    """The marks take scene slots past the model's, which MuJoCo never clears: what a slot
    held before (here a pursuer's geom, as a freed scene of an earlier renderer may leave in
    the heap) leaves the frame as it was."""
    import mujoco

    sc = make_scenario("paper")
    backend = MujocoBackend(sc, 1, frame_width=96, frame_height=96)
    try:
        backend.reset(seeds=[3])
        P = sc.n_pursuers
        cells = backend.pursuers[0].astype(np.float64)
        overlay = {"colours": np.tile([200, 40, 30], (P, 1)), "holding": np.ones(P, bool),
                   "trails": np.stack([cells + 1, cells], axis=1), "sensing": 2.0,
                   "forces": np.ones((P, 3, 2))}
        first = backend.render(0, overlay=overlay)
        arena = backend._renderers[0]
        (renderer,) = arena._renderers.values()
        owner = next(iter(arena._pursuer_visuals))
        for geom in renderer.scene.geoms:
            geom.objtype, geom.objid = mujoco.mjtObj.mjOBJ_GEOM, owner
        np.testing.assert_array_equal(backend.render(0, overlay=overlay), first)
    finally:
        backend.close()
