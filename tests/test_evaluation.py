"""Evaluation metrics (DESIGN §2 Metrics), seeds, heuristics (DESIGN §6) and make_policy."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pe_mujoco
from pe_mujoco.algos import make_policy
from pe_mujoco.config import ConfigError
from pe_mujoco.envs.gym_env import PursuitEvasionEnv
from pe_mujoco.evaluation.episodes import evaluate, summarise, wilson_interval
from pe_mujoco.forces import angular_action
from pe_mujoco.observe import OBS_DIM, OBS_LAYOUT
from pe_mujoco.policies import HEURISTICS, RandomPolicy, start_episodes

UP, DOWN, LEFT, RIGHT, STAY = 0, 1, 2, 3, 4

# One pursuer walks down a column to an evader boxed into the corner by an obstacle; a
# second pursuer, out of sensing range, senses nothing and stays. The evader's only moves
# are stay and up (towards the pursuer), so it stays: capture on step 3, contributor
# pursuer_0 alone, no invalid moves.
CORNER = dict(width=20, height=20, n_pursuers=2, n_evaders=1, n_static_obstacles=1)
CORNER_START = {"pursuers": [[0, 4], [19, 19]], "evaders": [[0, 0]], "obstacles": [[1, 0]]}


class ConstantMoves:
    """A test policy: every pursuer always takes the same move."""

    def __init__(self, move: int):
        self.name = f"always-{move}"
        self.move = move

    def act(self, obs, state=None):
        return np.full(len(obs), self.move, np.int64)

    def explain(self, obs):
        return None


def test_wilson_interval_known_values():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson_interval(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert wilson_interval(50, 100) == pytest.approx((0.40383, 0.59617), abs=1e-5)
    assert wilson_interval(978, 1000) == pytest.approx((0.96691, 0.98543), abs=1e-5)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)
    with pytest.raises(ValueError, match="n must be"):
        wilson_interval(0, 0)


def test_summarise_hand_made_episodes():
    # 4 episodes, 2 pursuers: two successes at steps 10 and 30, two truncated at 100.
    success = [True, False, True, False]
    steps = [10, 100, 30, 100]
    returns = [[10.0, 0.0], [-0.5, -0.1], [20.0, 10.0], [0.0, 0.0]]
    invalid = [0, 6, 0, 0]
    m = summarise(success, steps, returns, invalid)
    assert m["success_rate"] == 0.5
    assert m["success_ci95"] == wilson_interval(2, 4)
    per_episode = np.array([5.0, -0.3, 15.0, 0.0])
    np.testing.assert_allclose(m["episode_avg_reward"], per_episode)
    assert m["avg_reward_mean"] == pytest.approx(per_episode.mean())
    assert m["avg_reward_std"] == pytest.approx(per_episode.std(ddof=1))
    assert m["steps_to_capture_mean"] == 20.0  # successful episodes only
    assert m["steps_to_capture_std"] == pytest.approx(np.std([10, 30], ddof=1))
    assert m["invalid_move_rate"] == pytest.approx(6 / (240 * 2))
    none = summarise([False], [100], [[0.0]], [0])
    assert none["steps_to_capture_mean"] is None and none["success_ci95"][0] == 0.0


def test_pursuit_only_captures_the_cornered_evader_in_three_steps():
    result = evaluate("pursuit-only", CORNER, episodes=6, num_envs=4, reset_options=CORNER_START)
    assert result.policy == "pursuit-only"
    assert result.success_rate == 1.0
    assert result.steps_to_capture_mean == 3.0 and result.steps_to_capture_std == 0.0
    np.testing.assert_array_equal(result.episode_steps, [3] * 6)
    assert result.avg_reward_mean == pytest.approx(5.0)  # (R_c + 0) / 2 pursuers
    assert result.avg_reward_std == 0.0
    assert result.invalid_move_rate == 0.0
    assert result.success_ci95 == pytest.approx(wilson_interval(6, 6))


def test_invalid_move_rate_and_truncation():
    """Both pursuers press into the left wall every step: all moves invalid, no capture."""
    sc = dict(width=10, height=10, n_pursuers=2, n_evaders=1, capture="surround", k=4)
    start = {"pursuers": [[0, 2], [0, 6]], "evaders": [[9, 9]]}
    result = evaluate(ConstantMoves(LEFT), sc, episodes=3, reset_options=start)
    assert result.success_rate == 0.0 and result.steps_to_capture_mean is None
    np.testing.assert_array_equal(result.episode_steps, [100, 100, 100])
    assert result.invalid_move_rate == 1.0
    assert result.avg_reward_mean == pytest.approx(-0.1 * 100, rel=1e-5)


def _replay(policy_name: str, seed: int, scenario: str = "paper"):
    """One episode on the single gymnasium env: (success, steps, mean return, invalid)."""
    env = PursuitEvasionEnv(scenario)
    policy = make_policy(policy_name, scenario)
    obs, _ = env.reset(seed=seed)
    start_episodes(policy, [seed], env.scenario.n_pursuers)
    returns = np.zeros(env.scenario.n_pursuers)
    invalid = 0
    while True:
        obs, _, term, trunc, info = env.step(policy.act(obs))
        returns += info["agent_rewards"]
        invalid += int(info["invalid_moves"].sum())
        if term or trunc:
            return term, info["step"], returns.mean(), invalid


@pytest.mark.parametrize("seeds,first,policy", [("evaluation", 10_000, "equal-weights"),
                                                 ("validation", 20_000, "herd")])
def test_episodes_use_the_named_seed_block(seeds, first, policy):
    """Each episode replays alone on the gymnasium env from its seed (``herd``: its wander
    headings too, once told of the episode)."""
    result = evaluate(policy, "paper", episodes=5, seeds=seeds, num_envs=2)
    assert result.seeds == seeds and result.first_seed == first
    for i in range(5):
        success, steps, mean_return, _ = _replay(policy, first + i)
        assert result.episode_success[i] == success
        assert result.episode_steps[i] == steps
        assert result.episode_avg_reward[i] == pytest.approx(mean_return, abs=1e-4)
    with pytest.raises(ValueError, match="seeds must be one of"):
        evaluate("equal-weights", "paper", episodes=2, seeds="training")


def test_invalid_move_rate_matches_a_replay():
    result = evaluate("random", "paper", episodes=1, num_envs=1)
    env = PursuitEvasionEnv("paper")
    obs, _ = env.reset(seed=10_000)
    policy = RandomPolicy(0)
    start_episodes(policy, [10_000], env.scenario.n_pursuers)
    invalid = steps = 0
    while True:
        obs, _, term, trunc, info = env.step(policy.act(obs))
        invalid += int(info["invalid_moves"].sum())
        steps += 1
        if term or trunc:
            break
    assert result.invalid_move_rate == pytest.approx(invalid / (steps * 10))
    assert result.invalid_move_rate > 0


def test_result_to_json_and_overrides():
    result = evaluate("pursuit-only", "paper", episodes=4, n_pursuers=4)
    assert result.scenario["n_pursuers"] == 4 and result.episodes == 4
    data = json.loads(json.dumps(result.to_dict(per_episode=True)))
    assert data["success_rate"] == result.success_rate
    assert data["success_ci95"] == list(result.success_ci95)
    assert len(data["episode_steps"]) == 4
    assert "episode_steps" not in result.to_dict()
    assert pe_mujoco.evaluate is evaluate


def test_bad_arguments_name_the_field():
    with pytest.raises(ValueError, match="episodes must be"):
        evaluate("pursuit-only", "paper", episodes=0)
    with pytest.raises(ValueError, match="num_envs must be"):
        evaluate("pursuit-only", "paper", episodes=2, num_envs=0)
    with pytest.raises(ConfigError, match="backend must be one of"):
        evaluate("pursuit-only", "paper", episodes=2, backend="unity")
    with pytest.raises(ConfigError, match="unexpected keyword argument 'conflicts'"):
        evaluate("pursuit-only", "paper", episodes=2, conflicts="physics")

    class WrongShape(ConstantMoves):
        def act(self, obs, state=None):
            return np.zeros((len(obs), 2), np.int64)

    with pytest.raises(ValueError, match="act\\(\\) must return"):
        evaluate(WrongShape(STAY), "paper", episodes=1)


def _obs_with_forces(goal, coh, sep):
    obs = np.zeros((1, OBS_DIM), np.float32)
    obs[0, OBS_LAYOUT["f_goal"]] = goal
    obs[0, OBS_LAYOUT["f_coh"]] = coh
    obs[0, OBS_LAYOUT["f_sep"]] = sep
    return obs


def test_fixed_weight_heuristics_follow_eq19():
    pursuit = make_policy("pursuit-only", "paper")
    equal = make_policy("equal-weights", "paper")
    obs = _obs_with_forces((0.6, -0.8), (-1.0, 0.0), (0.0, 3.0))
    assert pursuit.act(obs).tolist() == [DOWN]  # F_goal alone points down-right, 307°
    assert equal.act(obs).tolist() == [UP]  # (-0.4, 2.2) / 3 points up, 100°
    explained = equal.explain(obs)
    np.testing.assert_allclose(explained["weights"], [[1 / 3, 1 / 3, 1 / 3]])
    np.testing.assert_allclose(explained["forces"][0], [[0.6, -0.8], [-1.0, 0.0], [0.0, 3.0]],
                               rtol=1e-6)
    np.testing.assert_allclose(pursuit.explain(obs)["weights"], [[1.0, 0.0, 0.0]])
    assert pursuit.act(_obs_with_forces((0, 0), (1, 0), (0, 1))).tolist() == [STAY]
    with pytest.raises(ValueError, match="shape \\(N, 53\\)"):
        pursuit.act(np.zeros((2, 52)))


def test_heuristics_read_the_env_forces():
    env = PursuitEvasionEnv("paper")
    obs, _ = env.reset(seed=4)
    moves = make_policy("pursuit-only", "paper").act(obs)
    np.testing.assert_array_equal(moves, angular_action(env.front.forces[0, :, 0, :]))


def test_random_policy_is_seeded_and_uniform():
    obs = np.zeros((5000, OBS_DIM), np.float32)
    a = make_policy("random", "paper", seed=3).act(obs)
    b = make_policy("random", "paper", seed=3).act(obs)
    c = make_policy("random", "paper", seed=4).act(obs)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    counts = np.bincount(a, minlength=5)
    assert counts.shape == (5,) and counts.min() > 900
    assert make_policy("random", "paper").explain(obs) is None


def test_make_policy_rejects_unknown_specs(tmp_path):
    with pytest.raises(ValueError, match="pursuit-only.*equal-weights.*random"):
        make_policy("greedy", "paper")
    with pytest.raises(ValueError, match="not a heuristic .*, a run directory or a checkpoint"):
        make_policy(str(tmp_path / "missing-run"), "paper")
    assert HEURISTICS == ("pursuit-only", "equal-weights", "random", "encircle", "herd")
    assert pe_mujoco.make_policy is make_policy


def test_mujoco_backend_gives_the_grid_metrics():
    """``backend`` passes straight through: reserve-mode physics plays the referee's game."""
    kwargs = dict(episodes=2, num_envs=2, max_steps=15)
    physics = evaluate("pursuit-only", "paper", backend="mujoco", **kwargs)
    grid = evaluate("pursuit-only", "paper", backend="grid", **kwargs)
    assert physics.backend == "mujoco" and physics.scenario["max_steps"] == 15
    np.testing.assert_array_equal(physics.episode_steps, grid.episode_steps)
    np.testing.assert_array_equal(physics.episode_success, grid.episode_success)
    np.testing.assert_allclose(physics.episode_avg_reward, grid.episode_avg_reward)
