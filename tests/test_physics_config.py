"""Bad input to the MuJoCo backend: constants, options, assets, cameras; and the
MJCF export that ``python -m mujoco.viewer`` opens."""

from __future__ import annotations

import argparse
import shutil

import gymnasium
import mujoco
import numpy as np
import pytest

import pe_mujoco.envs  # noqa: F401
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.registration import ENV_ID
from pe_mujoco.physics.arena import ASSET_DIR, AssetError, build_arena
from pe_mujoco.physics.backend import MujocoBackend
from pe_mujoco.physics.config import CAMERAS, PhysicsConfig


@pytest.mark.parametrize("field, value", [
    ("substeps", 0), ("substeps", -3), ("substeps", 2.5),
    ("timestep", 0.0), ("timestep", -0.005), ("timestep", float("nan")),
    ("snap_margin", 0.0), ("snap_margin", 0.5), ("snap_margin", 0.7),
    ("collider_radius", 0.4), ("contact_margin", 0.2), ("dampratio", 0),
    ("solref", (0.001, 1.0)), ("conflicts", "collide"), ("quality", "ultra"),
    ("frame_width", 100), ("frame_height", 0), ("phase_gap", 0),
])
def test_invalid_constant_names_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        PhysicsConfig(**{field: value})
    with pytest.raises(ConfigError, match=field):
        gymnasium.make(ENV_ID, backend="mujoco", **{field: value})


def test_defaults_are_the_design_constants():
    cfg = PhysicsConfig()
    assert (cfg.timestep, cfg.substeps, cfg.snap_margin, cfg.collider_radius) == (
        0.005, 40, 0.25, 0.3)
    assert cfg.step_duration == pytest.approx(0.2)
    kp, kv = cfg.gains(1.0)
    assert kp == pytest.approx((5.8 / 0.2) ** 2) and kv == pytest.approx(2 * np.sqrt(kp))
    backend = MujocoBackend(make_scenario("paper"), 1)
    model = backend.model
    assert model.opt.timestep == 0.005
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.actuator_gainprm[0, 0] == pytest.approx(kp)
    assert model.actuator_biasprm[0, 2] == pytest.approx(-kv)
    collider = model.geom("pursuer_0/collider")
    assert collider.size[0] == pytest.approx(0.3) and collider.condim[0] == 1
    np.testing.assert_allclose(collider.solref, (0.01, 1.0))
    assert model.geom("floor").contype[0] == 0 and model.geom("floor").conaffinity[0] == 0


@pytest.mark.parametrize("scenario, substeps", [("fast-evaders", 3), ("paper", 1),
                                                ("fast-evaders", 7)])
def test_substeps_too_few_for_phases_or_stability_names_substeps(scenario, substeps):
    with pytest.raises(ConfigError, match="substeps"):
        MujocoBackend(make_scenario(scenario), 1, substeps=substeps)


def test_unknown_option_lists_the_fields():
    with pytest.raises(ConfigError, match="snap_margin"):
        MujocoBackend(make_scenario("paper"), 1, snap_marginn=0.2)


def test_unknown_camera_lists_the_cameras():
    with pytest.raises(ConfigError, match="perspective") as err:
        MujocoBackend(make_scenario("paper"), 1, camera="side")
    assert all(name in str(err.value) for name in CAMERAS)
    backend = MujocoBackend(make_scenario("paper"), 1)
    backend.reset(seeds=[0])
    with pytest.raises(ConfigError, match="top"):
        backend.render(0, camera="side")


def _copy_assets(tmp_path):
    target = tmp_path / "assets"
    shutil.copytree(ASSET_DIR, target)
    return target


@pytest.mark.parametrize("piece", ["pursuer", "arena", "materials", "dynamic_obstacle"])
def test_missing_asset_names_the_file(tmp_path, piece):
    assets = _copy_assets(tmp_path)
    (assets / f"{piece}.xml").unlink()
    with pytest.raises(AssetError, match=f"{piece}.xml"):
        build_arena(make_scenario("dynamic-obstacles"), PhysicsConfig(), asset_dir=assets)


def test_malformed_asset_names_the_file(tmp_path):
    assets = _copy_assets(tmp_path)
    (assets / "evader.xml").write_text("<mujoco><worldbody><body name='agent'>")
    with pytest.raises(AssetError, match="evader.xml"):
        build_arena(make_scenario("paper"), PhysicsConfig(), asset_dir=assets)
    (assets / "evader.xml").write_text("<mujoco><worldbody><body name='x'/></worldbody>"
                                       "</mujoco>")
    with pytest.raises(AssetError, match="evader.xml.*body 'agent'"):  # lacks named parts
        build_arena(make_scenario("paper"), PhysicsConfig(), asset_dir=assets)


def test_export_xml_reloads_with_the_bodies_on_their_cells(tmp_path):
    from pe_mujoco.commands import export_xml as export_xml_cmd
    from pe_mujoco.grid.game import GridGame

    parser = argparse.ArgumentParser()
    export_xml_cmd.add_arguments(parser)
    out = tmp_path / "arena.xml"
    args = parser.parse_args(["--scenario", "static-obstacles", "--seed", "4",
                              "--out", str(out)])
    assert export_xml_cmd.run(args) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    game = GridGame(make_scenario("static-obstacles"), 1)
    game.reset(seeds=[4])
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qpos[:20].reshape(10, 2), game.pursuers[0])
    box = model.geom("static_0/box").id
    np.testing.assert_allclose(data.geom_xpos[box, :2], game.static_obstacles[0, 0])
    mujoco.mj_step(model, data, nstep=200)  # ctrl = 0 holds every agent on its cell
    np.testing.assert_allclose(data.qpos, model.qpos0, atol=1e-9)
    with pytest.raises(ValueError, match="--out"):
        export_xml_cmd.run(parser.parse_args(["--out", str(tmp_path / "arena.txt")]))


@pytest.mark.parametrize("conflicts", ["reserve", "physics"])
def test_bad_steps_are_the_referee_errors(conflicts):
    from pe_mujoco.grid.game import ActionError, GameStateError

    backend = MujocoBackend(make_scenario("paper", max_steps=1), 1, conflicts=conflicts)
    with pytest.raises(GameStateError, match="before reset"):
        backend.step(np.zeros((1, 10), np.int64))
    backend.reset(seeds=[0])
    with pytest.raises(ActionError, match="shape"):
        backend.step(np.zeros((1, 9), np.int64))
    with pytest.raises(ActionError, match="pursuer_3"):
        backend.step(np.array([[0, 0, 0, 9, 0, 0, 0, 0, 0, 0]]))
    assert backend.step(np.full((1, 10), 4)).truncated[0]
    with pytest.raises(GameStateError, match="ended"):
        backend.step(np.full((1, 10), 4))
