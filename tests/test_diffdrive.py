"""Wheeled robots (``body="diffdrive"``, DESIGN §5): the same game on two-wheeled robots.

Reserve mode under the ideal profile plays the grid game exactly (every commanded cell is
reached, cells equal an independent grid backend's step for step); the crowd stays sound in
physics mode; a robot drives along the move's axis; captured robots keep standing; bad values
are refused with errors naming the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pe_mujoco.algos import make_policy
from pe_mujoco.bench.bodies import block_pattern, doc_blocks, write_doc
from pe_mujoco.commands.cli import main
from pe_mujoco.commands.export_xml import export_arena
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.core import GameFront
from pe_mujoco.grid.rules import is_obstacle
from pe_mujoco.physics.backend import MujocoBackend
from pe_mujoco.physics.config import DEFAULT_SUBSTEPS, PhysicsConfig
from pe_mujoco.physics.diffdrive import yaw_of

ROBOTS = {"body": "diffdrive"}
AXLE_HEIGHT = 0.1  # the wheel radius of assets/diffdrive_*.xml


def _lockstep(scenario: str, driver: str, seed: int, **options) -> int:
    """One episode on the grid and on robots in reserve mode; return the steps compared."""
    sc = make_scenario(scenario)
    grid = GameFront(sc, "grid", 1, {})
    robots = GameFront(sc, "mujoco", 1, {**ROBOTS, **options})
    P = sc.n_pursuers
    rng = np.random.default_rng(seed)
    policy = make_policy("pursuit-only", sc)
    grid.backend.reset(seeds=[seed])
    robots.backend.reset(seeds=[seed])
    backend = robots.backend
    steps = 0
    for _ in range(sc.max_steps):
        acts = (rng.integers(0, 5, size=(1, P)) if driver == "random"
                else policy.act(grid.observe()[0])[None])
        g = grid.backend.step(acts)
        g_rewards, g_end = g.rewards.copy(), (g.terminated[0], g.truncated[0])
        m = backend.step(acts)
        steps += 1
        where = f"{scenario} {driver} seed {seed} step {steps}"
        cells, alive = backend.cells[0], grid.backend.alive[0]
        np.testing.assert_array_equal(cells[:P], grid.backend.pursuers[0], err_msg=where)
        np.testing.assert_array_equal(backend.alive[0], alive, err_msg=where)
        np.testing.assert_array_equal(cells[P:][alive], grid.backend.evaders[0][alive],
                                      err_msg=where)
        np.testing.assert_array_equal(m.rewards, g_rewards, err_msg=where)
        assert (m.terminated[0], m.truncated[0]) == g_end, where
        diag = backend.diagnostics()
        assert diag["cell_mismatch"][0] == 0, where
        # Every commanded cell reached, and well inside it: the bodies sit on their targets.
        live = np.concatenate([np.ones(P, np.bool_), alive])
        arena = backend.arenas[0]
        error = np.linalg.norm(arena.positions - arena.targets, axis=1)[live]
        assert error.max() < 0.1, (where, error.max())
        assert diag["mujoco_warnings"][0] == 0, where
        if any(g_end):
            break
    robots.close()
    return steps


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "dense-15", "dynamic-obstacles"])
def test_reserve_mode_robots_play_the_grid_game_step_for_step(scenario):
    compared = _lockstep(scenario, "heuristic", 12)
    seeds = iter(range(11, 100, 2))
    while compared < 200:  # random moves: chain moves, blocked moves, captures by chance
        compared += _lockstep(scenario, "random", next(seeds))


def test_chain_moves_keep_parity_on_a_short_episode():
    """Random moves on ``paper`` for 30 steps: dozens of chain moves among the pursuers."""
    assert _lockstep("paper", "random", 5) > 0


def test_robot_drives_along_the_move_axis():
    """After a move east a robot faces +x or -x; after a move north, +y or -y."""
    sc = make_scenario("paper")
    backend = MujocoBackend(sc, 1, **ROBOTS)
    backend.reset(seeds=[3])
    arena, P = backend.arenas[0], sc.n_pursuers
    occ = backend.occ[0]
    # A pursuer with free cells east of it and north of that (evaders stand still: stay).
    p = next(p for p, (x, y) in enumerate(backend.pursuers[0])
             if x + 1 < sc.width and y + 1 < sc.height and occ[x + 1, y] == 0
             and occ[x + 1, y + 1] == 0)
    root = arena.model.joint(f"pursuer_{p}/root").qposadr[0]
    for action, axis in ((3, (1, 0)), (0, (0, 1))):
        start = backend.cells[0, p].copy()
        acts = np.full((1, P), 4)
        acts[0, p] = action
        backend.step(acts)
        assert (backend.cells[0, p] - start).tolist() == list(axis)  # the move was made
        yaw = float(yaw_of(arena.headings)[p])
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        assert abs(float(heading @ np.array(axis))) > 0.999, math.degrees(yaw)
        # On the cell centre, standing on its wheels.
        assert np.linalg.norm(arena.positions[p] - backend.cells[0, p]) < 0.02
        assert abs(arena.data.qpos[root + 2] - AXLE_HEIGHT) < 0.005
    backend.close()


def test_positions_are_views_of_the_chassis_free_joints():
    backend = MujocoBackend(make_scenario("paper"), 1, **ROBOTS)
    backend.reset(seeds=[0])
    arena = backend.arenas[0]
    chassis = backend.index.agent_bodies
    np.testing.assert_allclose(arena.positions, arena.data.xpos[chassis, :2], atol=1e-12)
    assert arena.positions.shape == (backend.index.n_agents, 2)
    assert np.shares_memory(arena.positions, arena.data.qpos)
    arena.positions[3] += 0.25  # writing the view moves the chassis
    mujoco.mj_forward(arena.model, arena.data)
    np.testing.assert_allclose(arena.data.xpos[chassis[3], :2], arena.positions[3])
    backend.close()


def _captured_evader(backend, seed: int):
    """Step pursuit-only pursuers until an evader is captured; return its index."""
    sc = backend.scenario
    front_policy = make_policy("pursuit-only", sc)
    grid = GameFront(sc, "grid", 1, {})
    grid.backend.reset(seeds=[seed])
    backend.reset(seeds=[seed])
    for _ in range(sc.max_steps):
        acts = front_policy.act(grid.observe()[0])[None]
        grid.backend.step(acts)
        backend.step(acts)
        if not backend.alive[0].all():
            return int(np.flatnonzero(~backend.alive[0])[0])
    pytest.fail("no capture within an episode")


def test_captured_robot_vanishes_but_keeps_standing_on_the_floor():
    backend = MujocoBackend(make_scenario("paper"), 1, **ROBOTS)
    e = _captured_evader(backend, seed=10003)
    arena, model = backend.arenas[0], backend.arenas[0].model
    geoms = backend.index.evader_geoms[e]
    assert (model.geom_rgba[geoms, 3] == 0).all()  # invisible, wheels included
    collider = model.geom(f"evader_{e}/collider").id
    assert model.geom_contype[collider] == model.geom_conaffinity[collider] == 0
    tyre = model.geom(f"evader_{e}/tyre_left").id
    assert model.geom_conaffinity[tyre] & 2  # still on the floor
    chassis = arena.positions[backend.scenario.n_pursuers + e].copy()
    backend.step(np.full((1, backend.scenario.n_pursuers), 4))
    root = model.joint(f"evader_{e}/root").qposadr[0]
    assert abs(arena.data.qpos[root + 2] - AXLE_HEIGHT) < 0.005  # it did not fall
    np.testing.assert_allclose(arena.positions[backend.scenario.n_pursuers + e], chassis,
                               atol=0.01)
    backend.close()


def _crowded_run(seed: int, steps: int) -> tuple[int, float, int]:
    """dense-15 with 20 static obstacles, ``steps`` random moves in physics mode, asserting at
    every step that no two agents share a cell and none stands on an obstacle; returns the
    MuJoCo warnings, the deepest penetration and the number of moves made."""
    sc = make_scenario("dense-15", n_static_obstacles=20)
    backend = MujocoBackend(sc, 1, conflicts="physics", **ROBOTS)
    backend.reset(seeds=[seed])
    rng = np.random.default_rng(seed)
    warnings, deepest, moved = 0, 0.0, 0
    for step in range(steps):
        before = backend.cells[0].copy()
        out = backend.step(rng.integers(0, 5, size=(1, sc.n_pursuers)))
        diag = backend.diagnostics()
        deepest = max(deepest, float(diag["max_penetration"][0]))
        cells = [tuple(c) for c in backend.pursuers[0]]
        cells += [tuple(c) for c, live in zip(backend.evaders[0], backend.alive[0],
                                               strict=True) if live]
        assert len(set(cells)) == len(cells), f"step {step}: two agents share a cell"
        assert not any(is_obstacle(int(backend.occ[0, x, y])) for x, y in cells), step
        moved += int((backend.cells[0] != before).any(axis=1).sum())
        if out.terminated[0] or out.truncated[0]:
            warnings += int(diag["mujoco_warnings"][0])
            backend.reset()
    warnings += int(backend.diagnostics()["mujoco_warnings"][0])
    backend.close()
    return warnings, deepest, moved


@pytest.mark.slow
def test_crowded_robots_stay_sound_in_physics_mode():
    """dense-15 with 20 static obstacles, 2,000 steps of random moves: no MuJoCo warning,
    never two agents on one cell (or one on an obstacle), penetration < 0.1 cell."""
    warnings, deepest, moved = _crowded_run(0, 2000)
    assert warnings == 0
    assert deepest < 0.1
    assert moved > 2000  # the robots really moved


@pytest.mark.parametrize("seed", [1, 2])
def test_crowded_robots_stay_sound_on_a_short_run(seed):
    """The soak above at 150 steps on two other seeds."""
    warnings, deepest, moved = _crowded_run(seed, 150)
    assert warnings == 0
    assert deepest < 0.1
    assert moved > 150


def test_body_and_substeps_are_validated():
    with pytest.raises(ConfigError, match=r"^body must be one of \('holonomic', "
                                          r"'diffdrive'\), got 'tank'"):
        PhysicsConfig(body="tank")
    with pytest.raises(ConfigError, match="^body must be one of"):
        MujocoBackend(make_scenario("paper"), 1, body=3)
    with pytest.raises(ConfigError, match=r"^substeps must be >= \d+ for body='diffdrive'"):
        MujocoBackend(make_scenario("paper"), 1, body="diffdrive", substeps=40)
    # Fast evaders need two robot moves per grid step.
    with pytest.raises(ConfigError, match=r"substeps must be >= (\d+) for body='diffdrive'"
                                          r".*evader_speed=2") as err:
        MujocoBackend(make_scenario("fast-evaders"), 1, body="diffdrive", conflicts="physics")
    least = int(str(err.value).split(">= ")[1].split()[0])
    backend = MujocoBackend(make_scenario("fast-evaders"), 1, body="diffdrive",
                            conflicts="physics", substeps=least)
    backend.reset(seeds=[1])
    backend.step(np.full((1, 10), 3))
    backend.close()


def test_substeps_default_follows_the_body():
    assert PhysicsConfig().substeps == DEFAULT_SUBSTEPS["holonomic"] == 40
    robots = PhysicsConfig(body="diffdrive")
    assert robots.substeps == DEFAULT_SUBSTEPS["diffdrive"]
    assert PhysicsConfig().replace(body="diffdrive").substeps == robots.substeps
    assert robots.replace(body="holonomic").substeps == 40
    given = PhysicsConfig(substeps=600, body="diffdrive")
    assert given.replace(body="holonomic").substeps == 600  # given, so kept


def test_realism_draws_reach_the_robots():
    """Under ``realistic`` each robot's chassis mass, motor and tyre grip vary per episode,
    the same for the same seed; the wheel servos stay velocity servos."""
    def drawn(seed):
        backend = MujocoBackend(make_scenario("paper"), 1, physics_profile="realistic",
                                **ROBOTS)
        backend.reset(seeds=[seed])
        model, index = backend.arenas[0].model, backend.index
        tyres = [model.geom(f"{n}/tyre_left").id for n in index.names]
        out = (model.body_mass[index.agent_bodies].copy(), model.actuator_gainprm[:, 0].copy(),
               model.actuator_forcerange[:, 1].copy(), model.geom_friction[tyres, 0].copy(),
               model.actuator_biasprm[:, :2].copy())
        backend.close()
        return out

    mass, kv, torque, grip, bias = drawn(4)
    assert np.ptp(mass) > 0 and np.ptp(kv) > 0 and np.ptp(torque) > 0
    assert ((grip >= 0.4 - 1e-12) & (grip <= 1.0 + 1e-12)).all() and np.ptp(grip) > 0
    assert (bias == 0).all()
    for a, b in zip(drawn(4), (mass, kv, torque, grip, bias), strict=True):
        np.testing.assert_array_equal(a, b)


def test_exported_robot_arena_rests():
    """``export-xml`` with ``body=diffdrive``: robots stand still on the floor at ctrl 0."""
    sc = make_scenario("paper")
    text = export_arena(sc, PhysicsConfig(body="diffdrive"), seed=2)
    model = mujoco.MjModel.from_xml_string(text)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    start = data.qpos.copy()
    mujoco.mj_step(model, data, nstep=400)
    roots = [model.joint(f"pursuer_{i}/root").qposadr[0] for i in range(sc.n_pursuers)]
    for adr in roots:
        np.testing.assert_allclose(data.qpos[adr:adr + 3], start[adr:adr + 3], atol=2e-3)
    assert data.warning.number.sum() == 0


def test_renderer_shows_the_heading():
    """The nose is drawn ahead of the chassis: in a top view, the pixel over the nose is
    the pale heading colour, the pixel as far behind the centre the robot's own colour."""
    backend = MujocoBackend(make_scenario("paper"), 1, frame_width=480, frame_height=480,
                            **ROBOTS)
    backend.reset(seeds=[0])
    arena = backend.arenas[0]
    frame = backend.render(0)
    from pe_mujoco.physics.render import project_to_pixels

    model, data = arena.model, arena.data
    nose = data.geom_xpos[model.geom("pursuer_0/nose").id]
    centre = data.xpos[model.body("pursuer_0/agent").id]
    behind = 2 * centre - nose
    behind[2] = nose[2]
    cols_rows = project_to_pixels(model, data, "top", np.stack([nose, behind]), 480, 480)
    (c1, r1), (c2, r2) = np.rint(cols_rows).astype(int)
    front, back = frame[r1, c1].astype(int), frame[r2, c2].astype(int)
    assert front.min() > 180, front  # the pale nose
    assert back[2] > back[0] + 40, back  # the pursuer blue
    backend.close()


def test_bench_bodies_reports_both_bodies(tmp_path, capsys):
    out = tmp_path / "bodies.json"
    assert main(["bench", "bodies", "--steps", "2", "--rounds", "1", "--reach-steps", "3",
                 "--profiles", "ideal", "--scenarios", "paper", "--budget", "40",
                 "--crowd-steps", "2", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("pe-mujoco bench bodies on this machine, now: ")
    report = json.loads(out.read_text())
    assert {r["conflicts"] for r in report["speed"]} == {"reserve", "physics"}
    for row in report["speed"]:
        assert row["holonomic"]["substeps"] == 40
        assert row["diffdrive"]["substeps"] == DEFAULT_SUBSTEPS["diffdrive"]
        assert row["ratio"] == pytest.approx(row["holonomic"]["steps_per_s"]
                                             / row["diffdrive"]["steps_per_s"])
    bodies = {(r["body"], r["conflicts"]) for r in report["reach"]}
    assert bodies == {(b, m) for b in ("holonomic", "diffdrive") for m in ("reserve", "physics")}
    assert all(r["moves"] > 0 for r in report["reach"])
    assert all("refused" in r and "substeps must be >=" in r["refused"]
               for r in report["budget"])  # 40 substeps are too few for a robot
    assert [(r["conflicts"], r["body"], r["steps"]) for r in report["crowd"]] == [
        ("reserve", "diffdrive", 2), ("physics", "diffdrive", 2)]
    reach_goal = next(g for g in report["goals"] if "moves short of their cell" in g["goal"])
    assert reach_goal["met"] and reach_goal["value"] == 0
    assert "robots' harsh crowd" in text


def test_design_tables_are_the_bench_report():
    """DESIGN §5.2's budget, reach and crowd tables are what ``bench bodies --doc`` writes
    from the committed report."""
    root = Path(__file__).resolve().parents[1]
    report = json.loads((root / "docs/results/bench-bodies.json").read_text())
    design = (root / "docs/DESIGN.md").read_text()
    blocks = doc_blocks(report)
    assert set(blocks) == {"budget", "reach", "crowd"}
    for name, table in blocks.items():
        found = block_pattern(name).search(design)
        assert found, name
        assert found.group(2) == table + "\n", name
    # The chosen default is measured: every robot move reached its cell in reserve mode.
    default = [r for r in report["budget"] if r["substeps"] == DEFAULT_SUBSTEPS["diffdrive"]]
    assert default and all(r["reach"] == 1.0 for r in default if r["conflicts"] == "reserve")


def test_doc_blocks_are_replaced_in_place(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("a\n<!-- bench-bodies:crowd:start -->\nold\n"
                   "<!-- bench-bodies:crowd:end -->\nb\n")
    write_doc(doc, {"crowd": "| new |"})
    assert doc.read_text() == ("a\n<!-- bench-bodies:crowd:start -->\n| new |\n"
                               "<!-- bench-bodies:crowd:end -->\nb\n")
    with pytest.raises(ValueError, match="has no bench-bodies:reach block"):
        write_doc(doc, {"reach": "x"})
