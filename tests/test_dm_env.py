"""The dm_env front (issue 3): the dm_env contract on both backends, episode ends, specs."""

from __future__ import annotations

import dm_env
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

import pe_mujoco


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


def test_truncation_keeps_discount_and_termination_zeroes_it():
    env = pe_mujoco.dm_env(scenario="paper", backend="grid", seed=0, max_steps=3)
    first = env.reset()
    assert first.first() and first.reward is None
    steps = [env.step(np.full(10, 4)) for _ in range(3)]
    assert [s.step_type for s in steps] == [dm_env.StepType.MID, dm_env.StepType.MID,
                                            dm_env.StepType.LAST]
    assert steps[-1].discount == 1.0  # truncation bootstraps
    assert env.step(np.full(10, 4)).first()
    # One pursuer two cells below the only evader: moving up captures it at once, and a
    # termination has discount 0.
    env = pe_mujoco.dm_env(scenario="paper", backend="grid", n_pursuers=1, n_evaders=1,
                           seed=0)
    env.reset()
    env.backend.reset(options=[{"pursuers": [[0, 0]], "evaders": [[0, 2]]}])
    last = env.step(np.array([0]))  # up: now adjacent -> captured after the pursuers' phase
    assert last.last() and last.discount == 0.0
    assert last.reward[0] == pytest.approx(10.0)


def test_specs_describe_the_observation():
    env = pe_mujoco.dm_env(scenario="dense-15", backend="grid", seed=1)
    ts = env.reset()
    assert ts.observation["pursuers"].shape == (15, 53)
    env.observation_spec()["pursuers"].validate(ts.observation["pursuers"])
    env.observation_spec()["state"].validate(ts.observation["state"])
    assert env.action_spec().shape == (15,) and env.action_spec().maximum == 4
    with pytest.raises(ValueError, match="pursuer_2"):
        env.step(np.array([0, 0, 7] + [0] * 12))


if __name__ == "__main__":
    absltest.main()
