"""Third-party clients on the fronts: gymnasium's and SB3's env checkers, SB3 PPO learning
through ``FlattenPursuers``, the vector env's spaces and autoreset semantics, and
``AngularActions`` through Eq. 19.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.envs import ENV_ID, AngularActions, FlattenPursuers, PursuitEvasionVectorEnv
from pe_mujoco.forces import angular_action
from pe_mujoco.observe import OBS_DIM

SMALL = {"width": 8, "height": 8, "n_pursuers": 3, "n_evaders": 1, "max_steps": 12}


@pytest.mark.parametrize("scenario", ["paper", "dynamic-obstacles", "static-obstacles"])
def test_gymnasium_check_env(scenario):
    env = gym.make(ENV_ID, scenario=scenario, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure here
        gym_check_env(env.unwrapped, skip_render_check=False)
    frame = env.unwrapped.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3
    assert frame.shape[0] % 16 == 0 and frame.shape[1] % 16 == 0


def test_sb3_check_env_on_flattened_env():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = FlattenPursuers(gym.make(ENV_ID))
    assert env.observation_space.shape == (10 * OBS_DIM,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env, warn=True, skip_render_check=True)


def test_sb3_ppo_learns_a_few_hundred_steps():
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = FlattenPursuers(gym.make(ENV_ID, max_steps=50))
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, seed=0,
                device="cpu", verbose=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) >= 4  # 256 steps of 50-step episodes, seen by Monitor
    assert all(ep["l"] <= 50 for ep in model.ep_info_buffer)
    changed = [not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(),
                                                       strict=True)]
    assert any(changed), "the update changed the policy"
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.step(action)


# --------------------------------------------------------------------- vector env
def test_vector_env_spaces_and_shapes():
    B = 4
    venv = gym.make_vec(ENV_ID, num_envs=B, **SMALL)
    assert isinstance(venv, PursuitEvasionVectorEnv)
    assert venv.single_observation_space.shape == (3, OBS_DIM)
    assert venv.observation_space.shape == (B, 3, OBS_DIM)
    assert venv.single_action_space == gym.spaces.MultiDiscrete([5, 5, 5])
    assert venv.action_space.shape == (B, 3)
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (B, 3, OBS_DIM) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (B,)
    assert infos["agent_rewards"].shape == (B, 3) and infos["state"].shape == (B, 13)
    assert infos["forces"].shape == (B, 3, 3, 2) and infos["step"].tolist() == [1] * B
    np.testing.assert_allclose(rew, infos["agent_rewards"].sum(axis=1), rtol=1e-6)
    assert venv.observation_space.contains(obs)


def _run_until_done(venv, B):
    """Step with 'stay' until some env is done; return that step's outputs."""
    for _ in range(SMALL["max_steps"]):
        out = venv.step(np.full((B, 3), 4))
        if (out[2] | out[3]).any():
            return out
    raise AssertionError("no env ended by max_steps")


def test_next_step_autoreset():
    B = 3
    venv = gym.make_vec(ENV_ID, num_envs=B, **SMALL)
    single = gym.make(ENV_ID, **SMALL)
    venv.reset(seed=5)
    single.reset(seed=5)  # env 0 of the vector env is seeded seed + 0
    for _ in range(SMALL["max_steps"]):
        single.step(np.full(3, 4))
    obs, rew, term, trunc, infos = _run_until_done(venv, B)
    assert (term | trunc).all()  # stay-only play ends by truncation, all at once
    obs, rew, term, trunc, infos = venv.step(np.zeros((B, 3), int))  # actions are ignored
    assert (rew == 0).all() and not term.any() and not trunc.any()
    assert infos["step"].tolist() == [0] * B
    assert not infos["invalid_moves"].any()
    first, _ = single.reset()  # the same generator continues in both
    np.testing.assert_array_equal(obs[0], first)
    venv.step(np.full((B, 3), 4))
    assert venv.unwrapped.backend.t.tolist() == [1] * B


def test_same_step_autoreset():
    B = 2
    venv = gym.make_vec(ENV_ID, num_envs=B, autoreset_mode="SameStep", **SMALL)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    venv.reset(seed=5)
    single = gym.make(ENV_ID, **SMALL)
    single.reset(seed=5)
    for _ in range(SMALL["max_steps"] - 1):
        venv.step(np.full((B, 3), 4))
        single.step(np.full(3, 4))
    obs, rew, term, trunc, infos = venv.step(np.full((B, 3), 4))
    final, *_, final_single_info = single.step(np.full(3, 4))
    assert trunc.all()
    assert infos["_final_obs"].tolist() == [True, True]
    np.testing.assert_array_equal(infos["final_obs"][0], final)
    np.testing.assert_array_equal(infos["final_info"]["state"][0], final_single_info["state"])
    first, _ = single.reset()
    np.testing.assert_array_equal(obs[0], first)  # already the new episode
    assert infos["step"].tolist() == [0] * B
    obs, rew, term, trunc, infos = venv.step(np.full((B, 3), 4))
    assert infos["step"].tolist() == [1] * B and "final_obs" not in infos


# -------------------------------------------------------------------- AngularActions
def test_angular_actions_maps_box_actions_through_eq19():
    env = AngularActions(gym.make(ENV_ID, **SMALL))
    assert env.action_space == gym.spaces.Box(-1, 1, shape=(3, 2), dtype=np.float32)
    plain = gym.make(ENV_ID, **SMALL)
    opts = {"pursuers": [[3, 3], [0, 0], [7, 7]], "evaders": [[5, 6]]}
    env.reset(seed=2, options=opts)
    plain.reset(seed=2, options=opts)
    vec = np.array([[0.2, 0.9], [-1.0, 0.3], [0.0, 0.0]], np.float32)  # up, left, stay
    assert env.action(vec).tolist() == [0, 2, 4]
    obs, reward, *_, info = env.step(vec)
    assert env.unwrapped.backend.pursuers[0].tolist() == [[3, 4], [0, 0], [7, 7]]
    assert info["invalid_moves"].tolist() == [False, True, False]  # left from x = 0
    rng = np.random.default_rng(0)
    plain_out = plain.step(np.array([0, 2, 4]))
    np.testing.assert_array_equal(obs, plain_out[0])
    for _ in range(8):
        vec = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        a = env.step(vec)
        b = plain.step(angular_action(vec))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
        if a[2] or a[3]:
            break
