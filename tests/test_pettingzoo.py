"""The PettingZoo front: API conformance and equality with the gymnasium front (DESIGN §1-§3)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import parallel_api_test

import pe_mujoco
from pe_mujoco.envs.gym_env import PursuitEvasionEnv
from pe_mujoco.grid.game import ActionError, GameStateError
from pe_mujoco.observe import OBS_DIM, global_state


@pytest.mark.parametrize("scenario", ["paper", "dynamic-obstacles"])
def test_parallel_api_test_passes(scenario):
    env = pe_mujoco.parallel_env(scenario=scenario)
    with warnings.catch_warnings():
        # the API test passes options={"options": 1}; the front warns that it ignores them
        warnings.filterwarnings("ignore", message="reset options")
        parallel_api_test(env, num_cycles=150)


def test_agents_and_spaces():
    env = pe_mujoco.parallel_env(n_pursuers=3)
    assert env.possible_agents == ["pursuer_0", "pursuer_1", "pursuer_2"]
    assert env.agents == []
    env.reset(seed=0)
    assert env.agents == env.possible_agents
    for agent in env.possible_agents:
        obs_space = env.observation_space(agent)
        assert isinstance(obs_space, spaces.Box) and obs_space.shape == (OBS_DIM,)
        assert obs_space.dtype == np.float32
        assert env.observation_space(agent) is obs_space
        assert env.action_space(agent) == spaces.Discrete(5)
        assert env.action_space(agent) is env.action_space(agent)
    with pytest.raises(KeyError, match="pursuer_0 .. pursuer_2"):
        env.observation_space("evader_0")
    assert env.state().shape == env.state_space.shape


@pytest.mark.parametrize("scenario", ["paper", "fast-evaders", "static-obstacles"])
def test_same_game_as_gymnasium_front(scenario):
    """Same seed and actions: per-agent obs, rewards, ends and state equal the gym env's."""
    par = pe_mujoco.parallel_env(scenario=scenario)
    gym_env = PursuitEvasionEnv(scenario=scenario)
    rng = np.random.default_rng(7)
    total_steps = 0
    for episode in range(3):
        obs, infos = par.reset(seed=100 + episode)
        g_obs, g_info = gym_env.reset(seed=100 + episode)
        for i, agent in enumerate(par.possible_agents):
            np.testing.assert_array_equal(obs[agent], g_obs[i])
            np.testing.assert_array_equal(infos[agent]["forces"], g_info["forces"][i])
        while par.agents:
            moves = rng.integers(0, 5, size=len(par.possible_agents))
            obs, rewards, terms, truncs, infos = par.step(
                {a: int(moves[i]) for i, a in enumerate(par.possible_agents)})
            g_obs, g_rew, g_term, g_trunc, g_info = gym_env.step(moves)
            total_steps += 1
            for i, agent in enumerate(par.possible_agents):
                np.testing.assert_array_equal(obs[agent], g_obs[i])
                assert rewards[agent] == pytest.approx(float(g_info["agent_rewards"][i]))
                assert terms[agent] == g_term and truncs[agent] == g_trunc
                assert infos[agent]["invalid_move"] == bool(g_info["invalid_moves"][i])
                assert infos[agent]["step"] == g_info["step"]
            assert sum(rewards.values()) == pytest.approx(g_rew, abs=1e-5)
            np.testing.assert_array_equal(par.state(), g_info["state"])
        assert g_term or g_trunc
    assert total_steps > 50


def test_state_is_the_global_state_of_the_cells():
    env = pe_mujoco.parallel_env(scenario="dense-15")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    sc = env.scenario
    for _ in range(60):
        if not env.agents:
            env.reset()
        env.step({a: int(rng.integers(0, 5)) for a in env.agents})
        b = env.backend
        expect = global_state(b.pursuers, b.evaders, b.alive, b.t, sc.width, sc.height,
                              sc.max_steps)[0]
        np.testing.assert_array_equal(env.state(), expect)


def test_episode_end_removes_every_agent_and_blocks_steps():
    env = pe_mujoco.parallel_env(max_steps=3)
    env.reset(seed=1)
    stay = dict.fromkeys(env.possible_agents, 4)
    for step in range(3):
        _, _, terms, truncs, _ = env.step(stay)
        if step < 2:
            assert env.agents == env.possible_agents
    assert any(truncs.values()) or any(terms.values())
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(stay)


def test_scripted_start_and_capture_reward():
    """``options`` fixes the state; the capturing pursuer alone gets R_c (Eq. 6)."""
    env = pe_mujoco.parallel_env(n_pursuers=2, n_evaders=1, width=8, height=8)
    obs, _ = env.reset(seed=0, options={"pursuers": [[3, 5], [7, 7]], "evaders": [[3, 3]]})
    np.testing.assert_array_equal(env.backend.pursuers[0], [[3, 5], [7, 7]])
    # evader 2 cells below pursuer_0: first evader slot holds (0, -2/r_s, present)
    assert obs["pursuer_0"][12:15] == pytest.approx([0.0, -2 / 5, 1.0])
    _, rewards, terms, _, infos = env.step({"pursuer_0": 1, "pursuer_1": 4})
    assert rewards == {"pursuer_0": 10.0, "pursuer_1": 0.0}
    assert terms["pursuer_0"] and terms["pursuer_1"]
    assert infos["pursuer_0"]["captured"].tolist() == [True]


def test_unknown_reset_options_warn_but_state_keys_apply():
    env = pe_mujoco.parallel_env(n_pursuers=1, n_evaders=1, width=5, height=5)
    with pytest.warns(UserWarning, match="ignored"):
        env.reset(seed=0, options={"pursuers": [[0, 0]], "evaders": [[4, 4]], "speed": 2})
    np.testing.assert_array_equal(env.backend.pursuers[0], [[0, 0]])
    with pytest.raises(ValueError, match="overlaps"):
        env.reset(seed=0, options={"pursuers": [[1, 1]], "evaders": [[1, 1]]})


def test_bad_actions_name_the_agent():
    env = pe_mujoco.parallel_env(n_pursuers=3)
    env.reset(seed=0)
    with pytest.raises(KeyError, match="pursuer_2"):
        env.step({"pursuer_0": 0, "pursuer_1": 0})
    with pytest.raises(KeyError, match="evader_0"):
        env.step({"pursuer_0": 0, "pursuer_1": 0, "pursuer_2": 0, "evader_0": 1})
    with pytest.raises(ActionError, match="pursuer_1.*allowed: 0 up"):
        env.step({"pursuer_0": 0, "pursuer_1": 5, "pursuer_2": 0})
    with pytest.raises(ActionError, match="integers"):
        env.step({"pursuer_0": 0.5, "pursuer_1": 0, "pursuer_2": 0})


def test_step_before_reset_is_refused():
    env = pe_mujoco.parallel_env(n_pursuers=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"pursuer_0": 0, "pursuer_1": 0})
    env.agents = list(env.possible_agents)  # even if a caller forces agents in
    with pytest.raises(GameStateError, match="before reset"):
        env.step({"pursuer_0": 0, "pursuer_1": 0})


def test_render_and_arguments():
    env = pe_mujoco.parallel_env(scenario="static-obstacles", render_mode="rgb_array")
    env.reset(seed=2)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] % 16 == 0 and frame.shape[1] % 16 == 0
    quiet = pe_mujoco.parallel_env()
    quiet.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert quiet.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        pe_mujoco.parallel_env(render_mode="human")
    with pytest.raises(ValueError, match="backend must be one of"):
        pe_mujoco.parallel_env(backend="unity")
    with pytest.raises(ValueError, match="n_pursuers"):
        pe_mujoco.parallel_env(n_pursuers=0)
