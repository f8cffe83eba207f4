"""Property-based tests (hypothesis) over random scenarios and action sequences:
DESIGN §2 invariants, and a B-batch equal to B single envs run with the same seeds and
actions (``GridGame(sc, B)`` and ``gymnasium.make_vec``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from conftest import assert_consistent
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.config import Scenario
from pe_mujoco.envs import ENV_ID
from pe_mujoco.grid.game import GridGame

SETTINGS = settings(max_examples=50, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@st.composite
def scenarios(draw) -> Scenario:
    width, height = draw(st.integers(3, 9)), draw(st.integers(3, 9))
    cells = width * height
    n_p = draw(st.integers(1, min(6, cells - 1)))
    n_e = draw(st.integers(1, min(3, cells - n_p)))
    free = cells - n_p - n_e
    n_s = draw(st.integers(0, min(5, free)))
    n_d = draw(st.integers(0, min(3, free - n_s)))
    r_s = draw(st.sampled_from([1.0, 2.5, 5.0]))
    return Scenario(
        width=width, height=height, n_pursuers=n_p, n_evaders=n_e,
        max_steps=draw(st.integers(1, 25)), r_s=r_s, r_rep=draw(st.sampled_from([0.5, 0.99])),
        capture=draw(st.sampled_from(["adjacent", "surround"])), k=draw(st.integers(1, 4)),
        walls_count=draw(st.booleans()), evader_speed=draw(st.integers(1, 2)),
        n_static_obstacles=n_s, n_dynamic_obstacles=n_d)


def action_stream(seed: int, shape: tuple[int, ...], steps: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 5, size=(steps, *shape))


@SETTINGS
@given(sc=scenarios(), seed=st.integers(0, 2**31), act_seed=st.integers(0, 2**31))
def test_invariants_hold_over_random_play(sc, seed, act_seed):
    B = 3
    game = GridGame(sc, B)
    game.reset(seeds=[seed + i for i in range(B)])
    assert_consistent(game)
    statics = game.static_obstacles.copy()
    captured = (~game.alive).sum(axis=1)
    for actions in action_stream(act_seed, (B, sc.n_pursuers), 40):
        out = game.step(actions)
        assert_consistent(game)  # one body per cell, all inside, obstacle cells hold no agent
        np.testing.assert_array_equal(game.static_obstacles, statics)
        now = (~game.alive).sum(axis=1)
        assert (now >= captured).all(), "the captured count never falls within an episode"
        # Eq. 6: every reward is (captures contributed to) * R_c - (invalid) * r_m.
        paid = (out.rewards + out.invalid * np.float32(sc.invalid_move_penalty))
        contrib = paid / sc.capture_reward
        np.testing.assert_allclose(contrib, np.rint(contrib), atol=1e-4)
        assert (np.rint(contrib) >= 0).all() and (np.rint(contrib) <= sc.n_evaders).all()
        assert not out.invalid[actions == 4].any(), "stay is never invalid"
        np.testing.assert_array_equal(out.terminated, ~game.alive.any(axis=1))
        assert not (out.terminated & out.truncated).any()
        ended = np.flatnonzero(out.terminated | out.truncated)
        if len(ended):
            game.reset(envs=ended)
            statics[ended] = game.static_obstacles[ended]
        captured = np.where(np.isin(np.arange(B), ended), 0, now)


@SETTINGS
@given(sc=scenarios(), seed=st.integers(0, 2**31), act_seed=st.integers(0, 2**31),
       B=st.integers(2, 4))
def test_batched_game_equals_single_games(sc, seed, act_seed, B):
    batch = GridGame(sc, B)
    singles = [GridGame(sc, 1) for _ in range(B)]
    seeds = [seed + 7 * i for i in range(B)]
    batch.reset(seeds=seeds)
    for game, s in zip(singles, seeds, strict=True):
        game.reset(seeds=[s])
    names = ("pursuers", "evaders", "alive", "dynamic_obstacles", "occ", "t")
    for actions in action_stream(act_seed, (B, sc.n_pursuers), 30):
        out = batch.step(actions)
        for b, game in enumerate(singles):
            one = game.step(actions[b][None])
            for name in names:
                np.testing.assert_array_equal(getattr(batch, name)[b], getattr(game, name)[0],
                                              err_msg=name)
            np.testing.assert_array_equal(out.rewards[b], one.rewards[0])
            np.testing.assert_array_equal(out.evader_trace[b], one.evader_trace[0])
            assert out.terminated[b] == one.terminated[0]
            assert out.truncated[b] == one.truncated[0]
            if one.terminated[0] or one.truncated[0]:
                game.reset()
        ended = np.flatnonzero(out.terminated | out.truncated)
        if len(ended):
            batch.reset(envs=ended)



@SETTINGS
@given(sc=scenarios(), seed=st.integers(0, 2**20), act_seed=st.integers(0, 2**31),
       B=st.integers(1, 3))
def test_make_vec_equals_single_envs_with_next_step_autoreset(sc, seed, act_seed, B):
    venv = gym.make_vec(ENV_ID, num_envs=B, scenario=sc)
    envs = [gym.make(ENV_ID, scenario=sc) for _ in range(B)]
    vobs, vinfo = venv.reset(seed=seed)
    done = np.zeros(B, bool)
    for b, env in enumerate(envs):
        obs, info = env.reset(seed=seed + b)
        np.testing.assert_array_equal(vobs[b], obs)
        np.testing.assert_array_equal(vinfo["state"][b], info["state"])
    for actions in action_stream(act_seed, (B, sc.n_pursuers), 30):
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for b, env in enumerate(envs):
            if done[b]:  # NextStep: this step only resets, reward 0, not done
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
            else:
                obs, rew, term, trunc, info = env.step(actions[b])
            np.testing.assert_array_equal(vobs[b], obs)
            assert vrew[b] == np.float64(rew)
            assert (vterm[b], vtrunc[b]) == (term, trunc)
            for key in ("agent_rewards", "state", "forces", "captured", "invalid_moves", "step"):
                np.testing.assert_array_equal(vinfo[key][b], info[key], err_msg=key)
            done[b] = term or trunc
    venv.close()
    for env in envs:
        env.close()
