"""Standard DDPG baseline (DESIGN §6): Multi-Head DDPG's learner with a plain tanh actor."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pe_mujoco.algos.common import EnvSpec
from pe_mujoco.algos.common.nets import MultiHeadActor, PlainActor
from pe_mujoco.algos.ddpg import DDPG, DDPGConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.vector_env import PursuitEvasionVectorEnv
from pe_mujoco.forces import angular_action
from pe_mujoco.observe import OBS_DIM, state_dim

torch.set_num_threads(1)
SPEC = EnvSpec(obs_dim=OBS_DIM, state_dim=state_dim(3, 1), n_pursuers=3)


def _obs():
    env = PursuitEvasionVectorEnv(3, make_scenario("paper", width=8, height=8, n_pursuers=3,
                                                   n_evaders=1), autoreset_mode="SameStep")
    obs, info = env.reset(seed=0)
    return obs, info["state"]


def test_defaults_equal_multi_head_ddpg_table2():
    heads = MHDDPGConfig().__dict__
    assert heads.pop("heads") == ("goal", "coh", "sep")
    # The Multi-Head actor's own aids (DESIGN §6), off by default.
    assert [heads.pop(k) for k in ("head_entropy", "head_entropy_updates", "logit_bound")] \
        == [0.0, 0, 0.0]
    assert DDPGConfig().__dict__ == heads
    with pytest.raises(ConfigError, match="--critic-lr"):
        DDPGConfig(critic_lr=0)


def test_actor_is_a_plain_tanh_mlp_bounded_in_the_unit_square():
    learner = DDPG(DDPGConfig(), SPEC, seed=0)
    assert isinstance(learner.actor, PlainActor)
    assert not isinstance(learner.actor, MultiHeadActor)
    torch.manual_seed(0)
    big = torch.randn(256, OBS_DIM) * 100
    a = learner.actor(big)
    before_tanh = learner.actor.body[:-1](big)
    assert a.shape == (256, 2)
    # The MLP alone leaves the unit square; its tanh brings it back, onto all four edges.
    assert before_tanh.abs().max() > 2
    assert torch.equal(a, torch.tanh(before_tanh))
    assert torch.all(a.amax(0) > 0.99) and torch.all(a.amin(0) < -0.99)
    # Unlike the Multi-Head actor, it moves without any force in the observation.
    no_forces = big.clone()
    no_forces[:, 47:53] = 0
    assert torch.count_nonzero(learner.actor(no_forces)) > 0


def test_act_and_policy():
    learner = DDPG(DDPGConfig(noise_sigma=0.2), SPEC, seed=1)
    obs, state = _obs()
    out = learner.act(obs, state, explore=True)
    assert out.extras == {}
    np.testing.assert_array_equal(out.moves, angular_action(out.stored.astype(np.float64)))
    greedy = learner.act(obs, state, explore=False)
    policy = learner.policy()
    flat = obs.reshape(-1, OBS_DIM)
    np.testing.assert_array_equal(policy.act(flat), greedy.moves.reshape(-1))
    np.testing.assert_allclose(policy.control(flat), greedy.stored.reshape(-1, 2), atol=1e-6)
    assert policy.explain(flat) is None
    assert np.abs(out.stored - greedy.stored).max() > 0.05


def test_checkpoint_of_ddpg_does_not_load_into_mhddpg():
    from pe_mujoco.algos.mhddpg import MultiHeadDDPG

    state = DDPG(DDPGConfig(), SPEC, seed=0).state_dict()
    with pytest.raises(RuntimeError, match="Missing key"):
        MultiHeadDDPG(MHDDPGConfig(), SPEC, seed=0).load_state_dict(state)
