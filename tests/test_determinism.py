"""Determinism: the same seed gives identical trajectories (observations, rewards, infos),
in one process and across processes; different seeds give different ones.
"""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.envs import ENV_ID

PRESETS = ["paper", "surround-k2", "fast-evaders", "dynamic-obstacles", "static-obstacles"]


def trajectory(seed: int, scenario: str = "paper", steps: int = 150, action_seed: int = 0,
               options: dict | None = None) -> list:
    """Every output of ``steps`` env steps (resetting without a seed after an episode)."""
    env = gym.make(ENV_ID, scenario=scenario)
    actions = np.random.default_rng(action_seed).integers(
        0, 5, size=(steps, env.unwrapped.scenario.n_pursuers))
    obs, info = env.reset(seed=seed, options=options)
    record = [("reset", obs, info)]
    for a in actions:
        obs, reward, term, trunc, info = env.step(a)
        record.append(("step", obs, reward, term, trunc, info))
        if term or trunc:
            obs, info = env.reset(options=options)
            record.append(("reset", obs, info))
    env.close()
    return record


def assert_same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert type(x) is type(y)
        if isinstance(x, dict):
            assert x.keys() == y.keys()
            for key in x:
                np.testing.assert_array_equal(x[key], y[key], err_msg=key)
        elif isinstance(x, tuple):
            assert_same(x, y)
        else:
            np.testing.assert_array_equal(x, y)


def differs(a, b) -> bool:
    try:
        assert_same(a, b)
    except AssertionError:
        return True
    return False


@pytest.mark.parametrize("scenario", PRESETS)
def test_same_seed_same_trajectory(scenario):
    assert_same(trajectory(3, scenario), trajectory(3, scenario))


@pytest.mark.parametrize("scenario", PRESETS)
def test_different_seeds_differ(scenario):
    a, b = trajectory(3, scenario, steps=20), trajectory(4, scenario, steps=20)
    assert not np.array_equal(a[0][1], b[0][1]), "initial placements differ"
    assert differs(a, b)


def test_seed_drives_the_referee_not_only_the_placement():
    # A fixed state: only the referee's draws (permutation, evader choices) can differ.
    opts = {"pursuers": [[x, 10] for x in range(10)], "evaders": [[5, 12], [15, 3]]}
    same = trajectory(1, steps=30, options=opts), trajectory(1, steps=30, options=opts)
    assert_same(*same)
    assert differs(same[0], trajectory(2, steps=30, options=opts))


def test_reset_seed_restarts_the_stream():
    env = gym.make(ENV_ID)
    first = env.reset(seed=9)[0]
    a = [env.step(np.full(10, 3))[0] for _ in range(5)]
    env.reset(seed=123)
    env.step(np.full(10, 3))
    again = env.reset(seed=9)[0]
    b = [env.step(np.full(10, 3))[0] for _ in range(5)]
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(np.stack(a), np.stack(b))


DIGEST = """
import hashlib, numpy as np, gymnasium as gym, pe_mujoco.envs
env = gym.make("pe_mujoco/PursuitEvasion-v0", scenario="dynamic-obstacles")
h = hashlib.sha256()
obs, _ = env.reset(seed=5)
h.update(obs.tobytes())
for a in np.random.default_rng(0).integers(0, 5, size=(120, 10)):
    obs, r, term, trunc, info = env.step(a)
    h.update(obs.tobytes()); h.update(np.float64(r).tobytes()); h.update(info["state"].tobytes())
    if term or trunc:
        h.update(env.reset()[0].tobytes())
print(h.hexdigest())
"""


def test_same_seed_same_trajectory_across_processes():
    digests = {subprocess.run([sys.executable, "-c", DIGEST], capture_output=True, text=True,
                              check=True, env={**os.environ, "PYTHONHASHSEED": str(i)}).stdout
               for i in (1, 2)}
    assert len(digests) == 1 and len(next(iter(digests))) == 65
