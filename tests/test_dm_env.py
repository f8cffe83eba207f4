"""The dm_control front: a ``control.Environment`` of a Physics and a Task on both backends.

The dm_env contract (dm_env's own test mixin), dm_control's types, the MuJoCo physics bound
to the live arena (named bodies, ``physics.render``), episode ends on hand-built states,
seeding, and what dm_control's viewer drives (its ``Runtime``, which needs no display).
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import dm_env
import gymnasium as gym
import numpy as np
import pytest
from absl.testing import absltest
from conftest import UP, state_options
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import test_utils

import pe_mujoco
from pe_mujoco.envs import ENV_ID
from pe_mujoco.envs.dm_env_front import GridPhysics, PursuitEvasionTask
from pe_mujoco.policies import make_heuristic

STAY_ALL = np.full(10, 4)


class _Contract(test_utils.EnvironmentTestMixin):
    backend = "grid"

    def make_object_under_test(self):
        return pe_mujoco.dm_env(scenario="paper", backend=self.backend, seed=3, max_steps=8)

    def make_action_sequence(self):
        # 8-step episodes: 30 random joint moves cross several LAST -> FIRST boundaries.
        rng = np.random.default_rng(0)
        for _ in range(30):
            yield rng.integers(0, 5, size=10)


class GridContract(_Contract, absltest.TestCase):
    backend = "grid"


class MujocoContract(_Contract, absltest.TestCase):
    backend = "mujoco"


@pytest.fixture
def arena_env():
    env = pe_mujoco.dm_env(scenario="paper", backend="mujoco", seed=3)
    yield env
    env.close()


@pytest.mark.parametrize("backend", ["grid", "mujoco"])
def test_the_front_is_a_dm_control_environment(backend):
    env = pe_mujoco.dm_env(scenario="paper", backend=backend, seed=0)
    assert isinstance(env, control.Environment)
    assert isinstance(env.task, control.Task) and isinstance(env.task, PursuitEvasionTask)
    assert isinstance(env.physics, control.Physics)
    if backend == "mujoco":
        assert isinstance(env.physics, dm_mujoco.Physics)
        # One env step is one grid step: substeps MuJoCo steps of the arena's timestep.
        assert env.physics.timestep() == env.backend.config.timestep
    else:
        assert isinstance(env.physics, GridPhysics)
    assert env.control_timestep() == pytest.approx(0.2)
    env.reset()
    for t in range(1, 4):
        env.step(STAY_ALL)
        assert env.physics.time() == pytest.approx(0.2 * t)
    env.close()


def test_arena_physics_is_the_backends_live_model_and_data(arena_env):
    env = arena_env
    physics, backend = env.physics, env.backend
    assert physics.model.ptr is backend.model and physics.data.ptr is backend.data
    names = physics.named.data.xpos.axes.row.names
    assert {"pursuer_0/agent", "pursuer_9/agent", "evader_0/agent", "evader_1/agent"} <= set(
        names)
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(6):
        for i, (x, y) in enumerate(backend.pursuers[0]):
            body = physics.named.data.xpos[f"pursuer_{i}/agent"]
            # Each body sits on its cell (within the snap margin) after every grid step.
            assert np.hypot(body[0] - x, body[1] - y) < backend.config.snap_margin
        np.testing.assert_allclose(physics.pursuer_positions(), backend.pursuers[0], atol=0.25)
        np.testing.assert_allclose(physics.evader_positions(), backend.evaders[0], atol=0.25)
        env.step(rng.integers(0, 5, size=10))
    assert physics.data.time == pytest.approx(6 * 0.2)


def _colour_masks(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of the pursuers' blue and the evaders' red (assets/materials.xml)."""
    img = frame.astype(np.int64)
    return img[..., 2] > img[..., 0] + 80, img[..., 0] > img[..., 1] + 80


def _overlap(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def test_physics_render_shows_the_same_arena_as_the_backend(arena_env):
    env = arena_env
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.integers(0, 5, size=10))
    frame = env.physics.render(height=240, width=240, camera_id="top")
    assert frame.shape == (240, 240, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    ours = env.backend.render(camera="top", width=240, height=240)
    (blue, red), (our_blue, our_red) = _colour_masks(frame), _colour_masks(ours)
    assert blue.sum() > 100 and red.sum() > 20
    # Same bodies in the same places; the frames differ only in shadows and grid lines.
    assert _overlap(blue, our_blue) > 0.85 and _overlap(red, our_red) > 0.85
    assert env.physics.render(height=120, width=160).shape == (120, 160, 3)


def test_physics_render_is_not_limited_by_the_backends_frame_size(arena_env):
    # The backend's renderer sizes the model's off-screen buffer to its own frames.
    arena_env.reset()
    arena_env.backend.render(camera="top", width=160, height=160)
    assert arena_env.physics.render(480, 640, camera_id="top").shape == (480, 640, 3)


def test_a_capture_vanishes_in_the_dm_control_frame(arena_env):
    env = arena_env
    env.task.start_state = state_options([[0, 0]] * 1 + [[x, 19] for x in range(9)],
                                         [[0, 2], [19, 0]])
    env.reset()
    before = _colour_masks(env.physics.render(240, 240, camera_id="top"))[1].sum()
    moves = STAY_ALL.copy()
    moves[0] = UP  # next to evader 0: captured after the pursuers' phase
    ts = env.step(moves)
    assert ts.mid() and ts.reward[0] == pytest.approx(10.0)
    after = _colour_masks(env.physics.render(240, 240, camera_id="top"))[1].sum()
    assert before > 20 and 0 < after < 0.7 * before


@pytest.mark.parametrize("backend", ["grid", "mujoco"])
def test_termination_zeroes_the_discount_and_truncation_keeps_it(backend):
    # One pursuer two cells below the only evader: moving up captures it at once.
    env = pe_mujoco.dm_env(scenario="paper", backend=backend, n_pursuers=1, n_evaders=1,
                           seed=0, max_steps=3)
    env.task.start_state = state_options([[0, 0]], [[0, 2]])
    assert env.reset().first()
    last = env.step(np.array([UP]))
    assert last.last() and last.discount == 0.0
    assert last.reward.shape == (1,) and last.reward[0] == pytest.approx(10.0)
    # After LAST a step starts a new episode, from the same hand-built state.
    first = env.step(np.array([UP]))
    assert first.first() and first.reward is None and first.discount is None
    np.testing.assert_array_equal(env.physics.pursuer_cells(), [[0, 0]])
    # Far apart and standing still: max_steps ends the episode with discount 1.
    env.task.start_state = state_options([[0, 0]], [[10, 10]])
    env.reset()
    steps = [env.step(np.array([4])) for _ in range(3)]
    assert [s.step_type for s in steps] == [dm_env.StepType.MID, dm_env.StepType.MID,
                                            dm_env.StepType.LAST]
    assert steps[0].discount == 1.0 and steps[-1].discount == 1.0  # truncation bootstraps
    env.close()


def test_a_capture_on_the_last_allowed_step_is_a_termination():
    # dm_control's own time_limit would give this step discount 1; the task's gives 0.
    env = pe_mujoco.dm_env(scenario="paper", backend="grid", n_pursuers=1, n_evaders=1,
                           seed=0, max_steps=1)
    env.task.start_state = state_options([[0, 0]], [[0, 2]])
    env.reset()
    last = env.step(np.array([UP]))  # t = max_steps and the evader is caught
    assert last.last() and last.discount == 0.0


def _episode_starts(env, n_steps: int) -> list[np.ndarray]:
    starts, rewards = [], []
    for _ in range(n_steps):
        ts = env.step(np.random.default_rng(len(rewards)).integers(0, 5, size=10))
        if ts.first():
            starts.append(ts.observation["state"])
        else:
            rewards.append(ts.reward)
    return starts, np.array(rewards)


@pytest.mark.parametrize("backend", ["grid", "mujoco"])
def test_seed_fixes_the_first_episode_and_later_ones_continue_its_stream(backend):
    envs = [pe_mujoco.dm_env(scenario="paper", backend=backend, seed=s, max_steps=4)
            for s in (7, 7, 8)]
    runs = [_episode_starts(env, 15) for env in envs]
    (starts_a, rewards_a), (starts_b, rewards_b), (starts_c, _) = runs
    assert len(starts_a) == 3
    for a, b in zip(starts_a, starts_b, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(rewards_a, rewards_b)
    assert not np.array_equal(starts_a[0], starts_a[1])  # the stream moves on
    assert not np.array_equal(starts_a[0], starts_c[0])
    for env in envs:
        env.close()


@pytest.mark.parametrize("backend,options", [("grid", {}),
                                             ("mujoco", {"conflicts": "physics"})])
def test_same_game_as_the_gymnasium_front(backend, options):
    """Same seed and moves: the same observations, rewards and episode end as the gymnasium
    front (and, on MuJoCo, bit-identical bodies: the physics steps only through the backend)."""
    gym_env = gym.make(ENV_ID, backend=backend, max_steps=12, **options)
    env = pe_mujoco.dm_env(backend=backend, seed=4, max_steps=12, **options)
    obs, _ = gym_env.reset(seed=4)
    np.testing.assert_array_equal(env.reset().observation["pursuers"], obs)
    rng = np.random.default_rng(0)
    for _ in range(12):
        moves = rng.integers(0, 5, size=10)
        obs, _, terminated, truncated, info = gym_env.step(moves)
        ts = env.step(moves)
        np.testing.assert_array_equal(ts.observation["pursuers"], obs)
        np.testing.assert_array_equal(ts.reward, info["agent_rewards"])
        np.testing.assert_array_equal(ts.observation["state"], info["state"])
        if backend == "mujoco":
            np.testing.assert_array_equal(env.backend.data.qpos,
                                          gym_env.unwrapped.backend.data.qpos)
        assert ts.last() == (terminated or truncated)
        if ts.last():
            assert ts.discount == (0.0 if terminated else 1.0)
            break
    assert ts.last()
    gym_env.close()
    env.close()


def test_specs_describe_the_observation():
    env = pe_mujoco.dm_env(scenario="dense-15", backend="grid", seed=1)
    ts = env.reset()
    assert ts.observation["pursuers"].shape == (15, 53)
    env.observation_spec()["pursuers"].validate(ts.observation["pursuers"])
    env.observation_spec()["state"].validate(ts.observation["state"])
    assert env.action_spec().shape == (15,) and env.action_spec().dtype == np.int64
    assert env.action_spec().minimum == 0 and env.action_spec().maximum == 4
    assert env.reward_spec().shape == (15,) and env.reward_spec().dtype == np.float32
    with pytest.raises(ValueError, match="pursuer_2"):
        env.step(np.array([0, 0, 7] + [0] * 12))


def test_a_grid_step_cannot_be_split(arena_env):
    arena_env.reset()
    with pytest.raises(ValueError, match=r"nstep must be substeps=40"):
        arena_env.physics.step()
    grid = pe_mujoco.dm_env(backend="grid", seed=0)
    grid.reset()
    with pytest.raises(ValueError, match=r"n_sub_steps must be 1 on the grid"):
        grid.physics.step(2)


def test_dm_control_viewer_runtime_plays_the_arena(arena_env):
    """The loop of ``dm_control.viewer.launch(env, policy=...)``, without the window."""
    with warnings.catch_warnings():  # dm_control.viewer imports GLFW, which wants a display
        warnings.simplefilter("ignore")
        from dm_control.viewer import runtime
    env = arena_env
    pursuit = make_heuristic("pursuit-only")
    seen = []

    def policy(time_step):
        seen.append(time_step.step_type)
        return pursuit.act(time_step.observation["pursuers"])

    errors = []
    loop = runtime.Runtime(env, policy=policy)
    loop.on_error += errors.append
    loop.tick(0.2, False)  # starts the episode and plays one grid step
    assert loop.state == runtime.State.RUNNING and seen == [dm_env.StepType.FIRST]
    assert loop.get_time() == pytest.approx(0.2)
    while loop.state == runtime.State.RUNNING:
        loop.tick(0.2, False)
    assert not errors
    assert loop.state == runtime.State.STOPPED and len(seen) <= env.scenario.max_steps
    # What the viewer's renderer and mouse perturbation read off the environment.
    assert env.physics.model.ptr is env.backend.model and env.physics.data.ptr is env.backend.data
    assert env.action_spec().shape == (10,)


def test_physics_render_picks_an_off_screen_gl_without_a_display():
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    code = ("import pe_mujoco\n"
            "env = pe_mujoco.dm_env(backend='mujoco', seed=0)\n"
            "env.reset()\n"
            "print(env.physics.render(64, 64, camera_id='top').std() > 10)\n"
            "env.close()\n")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "True"


if __name__ == "__main__":
    absltest.main()
