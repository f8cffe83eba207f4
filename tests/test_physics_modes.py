"""The cell-snapping arena: crowding in physics mode, snapping, determinism,
invalid moves when collisions decide, and the fronts taking ``backend="mujoco"``."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from conftest import DOWN, LEFT, RIGHT, UP, scenario_for, state_options

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.registration import ENV_ID
from pe_mujoco.physics.backend import MujocoBackend

STAY = 4


def _backend(pursuers, evaders, obstacles=(), **options) -> MujocoBackend:
    sc = scenario_for(pursuers, evaders, obstacles)
    backend = MujocoBackend(sc, 1, **options)
    backend.reset(seeds=[0], options=[state_options(pursuers, evaders, obstacles)])
    return backend


@pytest.mark.slow
def test_physics_mode_under_crowding_keeps_bodies_apart_and_inside():
    """>= 5,000 random grid steps, 15 pursuers among 20 static obstacles."""
    sc = make_scenario("dense-15", n_static_obstacles=20)
    backend = MujocoBackend(sc, 1, conflicts="physics", monitor_substeps=True)
    backend.reset(seeds=[11])
    rng = np.random.default_rng(11)
    P, W, H = sc.n_pursuers, sc.width, sc.height
    radius = backend.config.collider_radius
    steps = contacts = invalid = 0
    while steps < 5000:
        out = backend.step(rng.integers(0, 5, size=(1, P)))
        steps += 1
        invalid += int(out.invalid.sum())
        diag = backend.diagnostics()
        contacts += int(diag["contacts"][0])
        assert diag["mujoco_warnings"][0] == 0, f"step {steps}: {backend.data.warning}"
        assert diag["max_penetration"][0] < 0.1, f"step {steps}: {diag}"
        live = np.concatenate([np.ones(P, bool), backend.alive[0]])
        pos = backend.arenas[0].positions[live]
        assert (pos > -0.5).all() and (pos[:, 0] < W - 0.5).all(), f"step {steps}"
        assert (pos[:, 1] < H - 0.5).all(), f"step {steps}"
        # No body centre comes closer to an obstacle centre than box half-size + radius
        # minus the allowed penetration.
        gap = np.abs(pos[:, None, :] - backend.game.static_obstacles[0][None]).max(axis=2)
        assert gap.min() > 0.5 + radius - 0.1, f"step {steps}: a body entered an obstacle"
        cells = backend.cells[0][live]
        assert len({tuple(c) for c in cells.tolist()}) == len(cells), f"step {steps}"
        blocked = {tuple(c) for c in backend.game.static_obstacles[0].tolist()}
        assert not blocked & {tuple(c) for c in cells.tolist()}, f"step {steps}"
        if out.terminated[0] or out.truncated[0]:
            backend.reset()
    assert contacts > 100 and invalid > 1000  # the crowd really pushed


@pytest.mark.parametrize("conflicts", ["reserve", "physics"])
@pytest.mark.parametrize("move, target", [(RIGHT, (6, 5)), (UP, (5, 6)), (LEFT, (4, 5)),
                                          (DOWN, (5, 4))])
def test_unobstructed_move_snaps_within_005_of_the_centre(conflicts, move, target):
    backend = _backend([[5, 5], [15, 15]], [[0, 19]], conflicts=conflicts)
    out = backend.step(np.array([[move, STAY]]))
    assert not out.invalid.any()
    assert tuple(backend.pursuers[0, 0]) == target
    error = np.linalg.norm(backend.arenas[0].positions[0] - np.array(target))
    assert error < 0.05
    assert backend.diagnostics()["max_snap_error"][0] < 0.05


def test_fast_evader_covers_two_cells_in_one_step():
    """evader_speed 2: a cornered-free evader far from threats ends two sub-moves away."""
    sc = scenario_for([[0, 0]], [[10, 10]], evader_speed=2, r_s=3.0, r_rep=1.0)
    backend = MujocoBackend(sc, 1)
    opts = state_options([[0, 0]], [[10, 10]])
    travelled = []
    for seed in range(12):
        backend.reset(seeds=[seed], options=[opts])
        backend.step(np.array([[STAY]]))
        cell = backend.evaders[0, 0]
        travelled.append(int(np.abs(cell - 10).sum()))
        assert np.linalg.norm(backend.arenas[0].positions[1] - cell) < backend.config.snap_margin
    assert max(travelled) == 2  # two cells in one grid step happen


def test_same_seed_gives_identical_physics_trajectories():
    sc = make_scenario("static-obstacles")
    runs = []
    for _ in range(2):
        backend = MujocoBackend(sc, 1, conflicts="physics")
        backend.reset(seeds=[5])
        rng = np.random.default_rng(5)
        trajectory = []
        for _ in range(40):
            backend.step(rng.integers(0, 5, size=(1, sc.n_pursuers)))
            trajectory.append(backend.data.qpos.copy())
            trajectory.append(backend.data.qvel.copy())
        runs.append(np.array(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(np.diff(runs[0][::2], axis=0)).max() > 0.5  # bodies moved


def test_physics_mode_wall_obstacle_and_head_on_moves_are_invalid():
    # pursuer 0 into the wall, 1 into an obstacle, 2 and 3 swap head-on, 4 moves freely.
    backend = _backend([[0, 10], [5, 5], [10, 10], [11, 10], [15, 2]], [[19, 19]],
                       obstacles=[[6, 5]], conflicts="physics")
    out = backend.step(np.array([[LEFT, RIGHT, RIGHT, LEFT, UP]]))
    np.testing.assert_array_equal(out.invalid[0], [True, True, True, True, False])
    np.testing.assert_allclose(out.rewards[0], [-0.1, -0.1, -0.1, -0.1, 0.0], atol=1e-6)
    assert backend.pursuers[0].tolist() == [[0, 10], [5, 5], [10, 10], [11, 10], [15, 3]]
    assert backend.diagnostics()["max_penetration"][0] < 0.1


def test_physics_mode_capture_uses_the_referee_rule():
    backend = _backend([[5, 3]], [[5, 5]], conflicts="physics")
    out = backend.step(np.array([[UP]]))  # lands next to the evader (if it stays close)
    adjacent = np.abs(backend.pursuers[0, 0] - backend.evaders[0, 0]).sum() == 1
    assert out.captured_phase[0, 0] == (2 if adjacent else 0)
    assert backend.alive[0, 0] == (not adjacent)
    if adjacent:
        assert out.rewards[0, 0] == pytest.approx(10.0) and out.terminated[0]
        evader_geoms = backend.index.evader_geoms[0]
        assert (backend.model.geom_contype[evader_geoms] == 0).all()  # it left the arena


def test_fronts_take_the_mujoco_backend_unchanged():
    env = gymnasium.make(ENV_ID, backend="mujoco", scenario="paper", conflicts="physics")
    obs, info = env.reset(seed=0)
    assert obs.shape == (10, 53)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    for key in ("contacts", "max_penetration", "max_snap_error", "mujoco_warnings"):
        assert key in info
    assert env.unwrapped.backend.model.nu == 2 * 12
    env.close()
    vec = gymnasium.make_vec(ENV_ID, num_envs=2, backend="mujoco", scenario="paper")
    obs, infos = vec.reset(seed=0)
    assert obs.shape == (2, 10, 53) and len(vec.unwrapped.backend.model) == 2
    obs, rewards, terminated, truncated, infos = vec.step(vec.action_space.sample())
    assert infos["max_snap_error"].shape == (2,)
    vec.close()
    pytest.importorskip("pettingzoo")
    from pe_mujoco.envs.pettingzoo_env import parallel_env

    par = parallel_env(scenario="paper", backend="mujoco")
    observations, _ = par.reset(seed=1)
    actions = {a: 4 for a in par.agents}
    observations, rewards, terms, truncs, infos = par.step(actions)
    assert set(rewards) == set(par.possible_agents)
    par.close()


def test_single_cell_move_error_and_overshoot_match_design():
    """DESIGN §5: < 1.5 % cell error at the end of a grid step, < 0.1 % overshoot."""
    import mujoco

    backend = _backend([[5, 5]], [[15, 15]])
    arena = backend.arenas[0]
    arena.targets[0] = (6, 5)
    xs = []
    for _ in range(2 * backend.config.substeps):
        mujoco.mj_step(arena.model, arena.data)
        xs.append(arena.positions[0, 0])
    assert abs(xs[backend.config.substeps - 1] - 6) < 0.015
    assert max(xs) - 6 < 0.001


def test_bench_physics_reports_both_loops():
    from pe_mujoco.bench.physics import bench_stepping, goals

    row = bench_stepping("paper", "physics", steps=3, rounds=1, seed=0)
    assert row["backend_steps_per_s"] > 0 and row["bare_steps_per_s"] > 0
    assert row["ratio"] == pytest.approx(row["bare_steps_per_s"] / row["backend_steps_per_s"])
    assert row["bare_physics_steps_per_s"] == pytest.approx(40 * row["bare_steps_per_s"])
    assert any("paper physics" in g["goal"] for g in goals({"stepping": [row]}))


@pytest.mark.parametrize("wall_colliders", [False, True])
def test_walls_hold_bodies_as_joint_limits_or_as_colliding_boxes(wall_colliders):
    """Both wall models stop a pursuer pushing into every side of the arena."""
    sc_pursuers = [[0, 10], [19, 10], [10, 0], [10, 19]]
    backend = _backend(sc_pursuers, [[5, 5]], conflicts="physics", monitor_substeps=True,
                       wall_colliders=wall_colliders)
    walls = [c for c in backend.model.geom_contype[
        [backend.model.geom(f"wall_{s}").id for s in ("north", "south", "east", "west")]]]
    assert all(walls) == wall_colliders
    for _ in range(3):
        out = backend.step(np.array([[LEFT, RIGHT, DOWN, UP]]))
        assert out.invalid[0].all()
        assert backend.diagnostics()["max_penetration"][0] < 0.1
    assert backend.pursuers[0].tolist() == sc_pursuers
    pos = backend.arenas[0].positions[:4]
    assert (pos > -0.5 + 0.25).all() and (pos < 19.5 - 0.25).all()
