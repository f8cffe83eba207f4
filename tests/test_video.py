"""Episode videos: frames from inside the grid step on both backends, the HUD, role colours,
side-by-side comparisons, camera framing, and the render command's flags."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from pe_mujoco.commands.cli import main
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.core import GameFront
from pe_mujoco.physics.backend import MujocoBackend
from pe_mujoco.physics.render import project_to_pixels
from pe_mujoco.policies import make_heuristic
from pe_mujoco.video.compose import side_by_side
from pe_mujoco.video.palette import ROLE_COLOURS, display_arrows, dominant_roles
from pe_mujoco.video.player import EpisodePlayer, VideoStyle
from tests.conftest import RIGHT, role_state_colours, scenario_for, state_options

BACKENDS = ("grid", "mujoco")
SMALL = {"width": 96, "height": 96}


class Rightward:
    """Every pursuer asks to move right (a policy without role weights)."""

    name = "rightward"

    def act(self, obs, state=None):
        return np.full(len(obs), RIGHT, np.int64)

    def explain(self, obs):
        return None


def play(player: EpisodePlayer) -> list[np.ndarray]:
    frames = [player.start()]
    while not player.done:
        frames += player.step()
    return frames


def _blue_centroid(frame: np.ndarray) -> np.ndarray:
    """(column, row) centre of the bluish pixels (the one pursuer of these tests)."""
    f = frame.astype(int)
    mask = (f[..., 2] > f[..., 0] + 60) & (f[..., 2] > f[..., 1] + 30)
    rows, cols = np.nonzero(mask)
    assert len(rows), "no pursuer in the frame"
    return np.array([cols.mean(), rows.mean()])


# ------------------------------------------------------------------ frames and motion
@pytest.mark.parametrize("backend", BACKENDS)
def test_frame_count_is_steps_times_frames_per_step_plus_one(backend):
    sc = make_scenario("paper")
    player = EpisodePlayer(sc, backend, {}, make_heuristic("random", sc, 1), 0, 4,
                           VideoStyle(frames_per_step=3, **SMALL))
    try:
        frames = play(player)
    finally:
        player.close()
    assert player.t == 4 and player.outcome is None
    assert len(frames) == 4 * 3 + 1
    assert len({f.shape for f in frames}) == 1


@pytest.mark.parametrize("backend", BACKENDS)
def test_within_a_step_the_body_slides_monotonically_to_its_target(backend):
    sc = scenario_for([[5, 10]], [[18, 2]], width=20, height=20)
    start = state_options([[5, 10]], [[18, 2]])
    n = 5
    player = EpisodePlayer(sc, backend, {}, Rightward(), 0, 2,
                           VideoStyle(frames_per_step=n, hud=False, width=480, height=480),
                           start_state=start)
    try:
        frames = play(player)
        if backend == "mujoco":
            arena = player.backend.arenas[0]
            target = project_to_pixels(arena.model, arena.data, "top",
                                       np.array([[6.0, 10.0, 0.55]]), 480, 480)[0]
    finally:
        player.close()
    assert len(frames) == 2 * n + 1
    xs = np.array([_blue_centroid(f)[0] for f in frames[: n + 1]])  # the first step
    assert np.all(np.diff(xs) > 0), xs  # always moving right
    if backend == "grid":
        cell = 480 // 21
        target = np.array([(480 - 20 * cell) // 2 + 6.5 * cell])
    gaps = np.abs(target[0] - xs)
    assert np.all(np.diff(gaps) < 0), gaps  # always nearer the target cell
    assert gaps[-1] < 3  # and on it at the end of the step
    assert np.ptp([_blue_centroid(f)[1] for f in frames[: n + 1]]) < 2  # on its row


# ------------------------------------------------------------------------------ HUD
def _game_captures(sc, policy, seed, steps):
    """Captured evaders at every state s_0 .. s_T of the episode, and whether it was won."""
    front = GameFront(sc, "grid", 1, {})
    front.backend.reset(seeds=[seed])
    counts, won = [int((~front.backend.alive[0]).sum())], False
    for _ in range(steps):
        out = front.backend.step(np.asarray(policy.act(front.observe()[0].copy()))[None])
        counts.append(int((~front.backend.alive[0]).sum()))
        if out.terminated[0] or out.truncated[0]:
            won = bool(out.terminated[0])
            break
    front.close()
    return counts, won


@pytest.mark.parametrize("backend", BACKENDS)
def test_hud_captured_count_follows_the_game(backend):
    sc = make_scenario("paper")
    policy = make_heuristic("pursuit-only", sc)
    seed, steps = 10003, 30
    counts, won = _game_captures(sc, policy, seed, steps)
    assert won and counts[-1] == sc.n_evaders and counts[len(counts) // 2] > 0
    player = EpisodePlayer(sc, backend, {}, policy, seed, steps,
                           VideoStyle(frames_per_step=2, **SMALL))
    try:
        frames = play(player)
    finally:
        player.close()
    log = player.hud_log
    assert len(log) == len(frames) == 2 * (len(counts) - 1) + 1
    for text in log:
        assert text.captured == counts[text.step], text
        assert f"captured {counts[text.step]}/{sc.n_evaders}" in text.status_line()
    assert log[-1].outcome == "success" and all(t.outcome is None for t in log[:-1])
    assert log[-1].time == pytest.approx(0.2 * (len(counts) - 1))


# ----------------------------------------------------------------------- role colours
def _untrained_mhddpg(sc, seed):
    from pe_mujoco.algos.common.learner import EnvSpec
    from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
    from pe_mujoco.observe import OBS_DIM, state_dim

    spec = EnvSpec(obs_dim=OBS_DIM, state_dim=state_dim(sc.n_pursuers, sc.n_evaders),
                   n_pursuers=sc.n_pursuers)
    policy = MultiHeadDDPG(MHDDPGConfig(), spec, seed).policy()
    policy.name = "mhddpg"
    return policy


def _nearest_role(rgb) -> int:
    """Index of the role colour nearest in hue to a (lit, shaded) pixel."""
    table = np.array([c for _, c in ROLE_COLOURS.values()], np.float64)
    unit = lambda v: v / max(np.linalg.norm(v), 1e-9)  # noqa: E731
    return int(np.argmax([unit(rgb - rgb.mean()) @ unit(c - c.mean()) for c in table]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_role_colours_are_the_dominant_traced_weights(backend):
    colours, obs, policy = role_state_colours(backend, lambda sc: _untrained_mhddpg(sc, 0))
    roles = dominant_roles(policy.explain(obs)["weights"])
    assert len(set(roles.tolist())) >= 2  # the state tells colours apart
    for p, rgb in enumerate(colours.astype(np.float64)):
        expected = list(ROLE_COLOURS.values())[roles[p]][1]
        if backend == "grid":
            assert tuple(rgb.astype(int)) == expected, (p, rgb, expected)
        else:
            assert _nearest_role(rgb) == roles[p], (p, rgb, expected)


def test_display_arrows_keep_direction_on_the_documented_scale():
    from pe_mujoco.video.palette import ARROW_GAIN, ARROW_MAX, TOTAL_MIN

    weights = np.array([[1.0, 0.1, 0.0]])
    forces = np.array([[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]])
    arrows = display_arrows(weights, forces)
    assert arrows.shape == (1, 4, 2)
    np.testing.assert_allclose(arrows[0, 0], [ARROW_GAIN, 0.0])
    np.testing.assert_allclose(arrows[0, 1], [0.0, ARROW_GAIN * np.sqrt(0.1)])
    np.testing.assert_array_equal(arrows[0, 2], [0.0, 0.0])
    total = arrows[0, 3]
    assert total[1] / total[0] == pytest.approx(0.1)
    big = display_arrows(np.ones((1, 3)), np.full((1, 3, 2), 5.0))
    assert np.linalg.norm(big[0], axis=1).max() == pytest.approx(ARROW_MAX)
    # A pursuer moving on a tiny β F_coh (no evader in range) still shows where it goes.
    tiny = display_arrows(np.array([[1.0, 1e-9, 0.0]] * 2),
                          np.array([[[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]]] * 2),
                          moving=np.array([True, False]))
    np.testing.assert_allclose(tiny[0, 3], [0.0, TOTAL_MIN])
    np.testing.assert_array_equal(tiny[1, 3], [0.0, 0.0])


# ----------------------------------------------------------------------- side by side
@pytest.mark.parametrize("backend", BACKENDS)
def test_side_by_side_halves_equal_the_single_renders(backend):
    sc = make_scenario("paper")
    style = VideoStyle(frames_per_step=2, panel=True, trails=2, **SMALL)

    def player(name):
        return EpisodePlayer(sc, backend, {}, make_heuristic(name, sc), 10003, 3, style,
                             title=f"paper · {backend} · {name}")

    singles = []
    for name in ("pursuit-only", "equal-weights"):
        p = player(name)
        try:
            singles.append(play(p))
        finally:
            p.close()
    pair = [player("pursuit-only"), player("equal-weights")]
    try:
        joint = [side_by_side([a.start() for a in pair])]
        while not all(a.done for a in pair):
            joint += [side_by_side(fs) for fs in zip(*(a.step() for a in pair), strict=True)]
    finally:
        for a in pair:
            a.close()
    assert len(joint) == len(singles[0]) == len(singles[1]) == 3 * 2 + 1
    width = singles[0][0].shape[1]
    for k, frame in enumerate(joint):
        assert frame.shape[1] == 2 * width
        np.testing.assert_array_equal(frame[:, :width], singles[0][k])
        np.testing.assert_array_equal(frame[:, width:], singles[1][k])


def test_compare_command_writes_a_video_twice_as_wide(tmp_path, capsys):
    one, two = tmp_path / "one.mp4", tmp_path / "two.mp4"
    common = ["--backend", "grid", "--seed", "3", "--steps", "3", "--frames-per-step", "2",
              "--width", "96", "--height", "96"]
    assert main(["render", "--policy", "pursuit-only", *common, "--out", str(one)]) == 0
    assert main(["render", "--compare", "pursuit-only", "equal-weights", *common,
                 "--out", str(two)]) == 0
    a, b = iio.imread(one, index=None), iio.imread(two, index=None)
    assert a.shape[0] == b.shape[0] == 7
    assert b.shape[2] == 2 * a.shape[2] and b.shape[1] == a.shape[1]
    assert "pursuit-only on grid, equal-weights on grid" in capsys.readouterr().out


# -------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("argv,message", [
    (["--policy", "pursuit-only", "--camera", "side"], "--camera"),
    (["--policy", "pursuit-only", "--panel", "--agent", "10"], "--agent must be in [0, 10)"),
    (["--policy", "pursuit-only", "--agent", "1"], "--agent"),
    (["--compare", "pursuit-only"], "--compare needs exactly two policies"),
    (["--compare", "pursuit-only", "equal-weights", "random"], "--compare needs exactly two"),
    (["--frames-per-step", "0", "--policy", "pursuit-only"], "--frames-per-step"),
    (["--policy", "pursuit-only", "--backend", "mujoco", "--frames-per-step", "41"],
     "--frames-per-step must be at most"),
    (["--policy", "pursuit-only", "--compare-backends", "grid"], "--compare-backends needs"),
    (["--policy", "pursuit-only", "--compare-backends", "grid", "mujoco:stormy"],
     "unknown physics profile 'stormy'"),
    (["--policy", "pursuit-only", "--compare-backends", "grid", "bullet"],
     "--compare-backends: unknown side 'bullet'"),
    (["--policy", "pursuit-only", "--width", "100"], "--width must be a multiple of 16"),
    (["--policy", "random", "--panel"], "--panel: policy 'random' has no role weights"),
    (["--policy", "pursuit-only", "--trails", "-1"], "--trails"),
    (["--policy", "pursuit-only", "--backend-option", "frame_width=64"],
     "give the video's --width"),
    (["--compare", "pursuit-only", "equal-weights", "--policy", "random"], "--compare names"),
])
def test_bad_flags_are_errors_naming_the_flag(argv, message, tmp_path, capsys):
    try:
        rc = main(["render", *argv, "--backend", "grid", "--steps", "1",
                   "--out", str(tmp_path / "x.gif")] if "--backend" not in argv else
                  ["render", *argv, "--steps", "1", "--out", str(tmp_path / "x.gif")])
    except SystemExit as exit_info:
        rc = exit_info.code
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


# ------------------------------------------------------------------- the frame hook
def _states(sc, options, actions, filmed):
    backend = MujocoBackend(sc, 1, **options)
    backend.reset(seeds=[5])
    seen = []
    if filmed:
        arena = backend.arenas[0]
        backend.set_frame_hook(lambda: seen.append(arena.positions.copy()), 5)
    states = []
    for a in actions:
        out = backend.step(a)
        diag = backend.diagnostics()
        states.append([backend.data.qpos.copy(), backend.data.qvel.copy(),
                       backend.pursuers.copy(), backend.evaders.copy(), backend.alive.copy(),
                       out.rewards.copy(), out.invalid.copy(), diag["max_penetration"],
                       diag["contacts"]])
        if out.terminated[0] or out.truncated[0]:
            backend.reset(seeds=[6])
    backend.close()
    return states, seen


@pytest.mark.parametrize("scenario,options", [
    ("paper", {}),
    ("paper", {"conflicts": "physics"}),
    ("dynamic-obstacles", {}),
    ("dynamic-obstacles", {"conflicts": "physics", "monitor_substeps": True}),
    ("paper", {"conflicts": "physics", "physics_profile": "harsh"}),
    ("paper", {"body": "diffdrive"}),
])
def test_filming_leaves_the_physics_bit_identical(scenario, options):
    sc = make_scenario(scenario)
    steps = 3 if options.get("body") == "diffdrive" else 8
    actions = np.random.default_rng(0).integers(0, 5, size=(steps, 1, sc.n_pursuers))
    plain, _ = _states(sc, options, actions, filmed=False)
    filmed, seen = _states(sc, options, actions, filmed=True)
    assert len(seen) == steps * 4  # frames 1..4 of every step come from inside it
    for a, b in zip(plain, filmed, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_frame_hook_needs_frames_that_fit_the_substeps():
    from pe_mujoco.config import ConfigError

    backend = MujocoBackend(make_scenario("paper"), 1)
    with pytest.raises(ConfigError, match=r"frames_per_step must be an int in \[1, 40\]"):
        backend.set_frame_hook(lambda: None, 41)
    with pytest.raises(ConfigError, match="frames_per_step"):
        backend.set_frame_hook(lambda: None, 0)
    backend.close()


# ------------------------------------------------------------------------- framing
@pytest.mark.parametrize("grid", [(8, 8), (20, 20), (30, 12)])
@pytest.mark.parametrize("camera", ["top", "perspective"])
@pytest.mark.parametrize("frame", [(96, 96), (160, 96), (96, 160)])
def test_cameras_show_the_whole_arena_with_a_margin(grid, camera, frame):
    from pe_mujoco.physics.framing import arena_corners

    W, H = grid
    w, h = frame
    sc = make_scenario("paper", width=W, height=H, n_pursuers=2, n_evaders=1)
    backend = MujocoBackend(sc, 1, frame_width=w, frame_height=h)
    backend.reset(seeds=[0])
    backend.render(0, camera=camera)  # fits the field to the frame's shape
    arena = backend.arenas[0]
    walls = arena_corners(W, H, 0.25, 0.8, margin=0.0)  # outer faces, floor to wall top
    px = project_to_pixels(arena.model, arena.data, camera, walls, w, h)
    backend.close()
    assert px[:, 0].min() > 0 and px[:, 0].max() < w  # nothing cut...
    assert px[:, 1].min() > 0 and px[:, 1].max() < h
    fill = max(np.ptp(px[:, 0]) / w, np.ptp(px[:, 1]) / h)
    assert fill > 0.85  # ...and little left empty along the tighter side
    centre = (px.min(axis=0) + px.max(axis=0)) / 2
    np.testing.assert_allclose(centre, [w / 2, h / 2], atol=0.03 * max(w, h))


def _red_centroid(frame):
    f = frame.astype(int)
    rows, cols = np.nonzero((f[..., 0] > f[..., 1] + 80) & (f[..., 0] > f[..., 2] + 80))
    return np.array([cols.mean(), rows.mean()])


def test_follow_camera_keeps_the_evader_in_the_middle():
    sc = scenario_for([[2, 2], [3, 2]], [[15, 14]], width=20, height=20)
    backend = MujocoBackend(sc, 1, frame_width=160, frame_height=160)
    backend.reset(seeds=[0], options=[state_options([[2, 2], [3, 2]], [[15, 14]])])
    for _ in range(3):
        frame = backend.render(0, camera="follow")
        np.testing.assert_allclose(_red_centroid(frame), [80, 80], atol=12)
        backend.step(np.array([[RIGHT, RIGHT]]))
    top = _red_centroid(backend.render(0, camera="top"))
    assert np.abs(top - 80).max() > 30  # the arena's own view has it far off-centre
    backend.close()


def test_bench_video_times_both_videos_of_one_episode():
    from pe_mujoco.bench.video import bench_video

    report = bench_video(steps=3, frames_per_step=2, width=96, height=96, rounds=1)
    assert report["frames"] == 3 * 2 + 1 and report["steps"] == 3
    assert report["plain_frame"] == [96, 96, 3]
    assert report["hud_panel_frame"][0] > 96 and report["hud_panel_frame"][1] > 96
    assert report["ratio"] == pytest.approx(report["hud_panel_s"] / report["plain_s"])


def test_scene_marks_land_where_they_should():
    sc = scenario_for([[10, 10]], [[2, 2]], width=20, height=20)
    backend = MujocoBackend(sc, 1)
    backend.reset(seeds=[0], options=[state_options([[10, 10]], [[2, 2]])])
    arena = backend.arenas[0]

    def changed(overlay, cells, z=0.01):
        plain = backend.render(0).astype(int)
        marked = backend.render(0, overlay=overlay).astype(int)
        points = np.c_[np.asarray(cells, float), np.full(len(cells), z)]
        px = np.rint(project_to_pixels(arena.model, arena.data, "top", points, 480, 480))
        diff = np.abs(marked - plain).sum(axis=2) > 40
        return [bool(diff[r - 1:r + 2, c - 1:c + 2].any()) for c, r in px.astype(int)]

    assert changed({"sensing": 3.0}, [[13, 10], [10, 7], [11.5, 10]]) == [True, True, False]
    assert changed({"trails": np.array([[[7.0, 10.0], [8.0, 10.0]]])},
                   [[7.5, 10], [9, 10], [7.5, 12]]) == [True, True, False]
    assert changed({"holding": np.array([True])}, [[10.4, 10], [10.8, 10]]) == [True, False]
    backend.close()
