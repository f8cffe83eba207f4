"""Multi-Head DDPG (paper Eq. 15-25, DESIGN §6): actor, acting, storing, updates, state."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from pe_mujoco.algos.common import EnvSpec, Transition
from pe_mujoco.algos.common.nets import MultiHeadActor
from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.vector_env import PursuitEvasionVectorEnv
from pe_mujoco.forces import angular_action, mix_forces
from pe_mujoco.observe import OBS_DIM, observation_forces, state_dim

torch.set_num_threads(1)
SPEC = EnvSpec(obs_dim=OBS_DIM, state_dim=state_dim(3, 1), n_pursuers=3)


def _obs_batch(seed=0, B=4):
    env = PursuitEvasionVectorEnv(B, make_scenario("paper", width=8, height=8, n_pursuers=3,
                                                   n_evaders=1), autoreset_mode="SameStep")
    obs, info = env.reset(seed=seed)
    return env, obs, info["state"]


def test_actor_weights_lie_on_the_simplex_and_mix_the_observed_forces():
    torch.manual_seed(0)
    actor = MultiHeadActor(OBS_DIM)
    _, obs, _ = _obs_batch()
    flat = torch.as_tensor(obs.reshape(-1, OBS_DIM))
    flat[:, 47:53] = torch.randn(len(flat), 6)  # any forces, not only the env's
    a, w, f = actor.explained(flat)
    assert torch.all(w >= 0) and torch.allclose(w.sum(-1), torch.ones(len(w)))
    expect = mix_forces(w.detach().double().numpy(),
                        observation_forces(flat.numpy()).astype(np.float64))
    np.testing.assert_allclose(a.detach().numpy(), expect, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(actor(flat), a)
    torch.testing.assert_close(f, flat[:, 47:53].reshape(-1, 3, 2))


def test_gradients_reach_backbone_and_heads_but_forces_are_inputs():
    torch.manual_seed(1)
    actor = MultiHeadActor(OBS_DIM)
    obs = torch.randn(32, OBS_DIM, requires_grad=True)
    actor(obs).pow(2).sum().backward()
    for name, p in actor.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name
    # The action is built only from the observed forces: without forces there is no move.
    no_forces = obs.detach().clone()
    no_forces[:, 47:53] = 0.0
    assert torch.count_nonzero(actor(no_forces)) == 0


def test_config_defaults_are_table2_and_errors_name_flags():
    cfg = MHDDPGConfig()
    assert (cfg.actor_lr, cfg.critic_lr, cfg.buffer_size, cfg.tau, cfg.gamma, cfg.batch_size,
            cfg.hidden) == (1e-4, 1e-3, 100_000, 0.005, 0.95, 128, (128, 128))
    for kwargs, flag in [({"tau": 0.0}, "--tau"), ({"actor_lr": -1.0}, "--actor-lr"),
                         ({"noise": "pink"}, "--noise"), ({"buffer_size": 10}, "--buffer-size"),
                         ({"gamma": 1.5}, "--gamma"), ({"batch_size": 0}, "--batch-size"),
                         ({"noise_sigma": float("nan")}, "--noise-sigma")]:
        with pytest.raises(ConfigError, match=flag):
            MHDDPGConfig(**kwargs)


def test_act_stores_the_noisy_vector_and_executes_it_through_eq19():
    learner = MultiHeadDDPG(MHDDPGConfig(noise_sigma=0.5), SPEC, seed=0)
    _, obs, state = _obs_batch()
    out = learner.act(obs, state, explore=True)
    assert out.moves.shape == (4, 3) and out.stored.shape == (4, 3, 2)
    np.testing.assert_array_equal(out.moves, angular_action(out.stored.astype(np.float64),
                                                            SPEC.stay_norm))
    w = out.extras["weights"]
    clean = mix_forces(w.astype(np.float64), observation_forces(obs).astype(np.float64))
    noise = out.stored - clean
    assert 0.3 < noise.std() < 0.7  # σ = 0.5 was added ...
    greedy = learner.act(obs, state, explore=False)  # ... and is absent without exploring
    np.testing.assert_allclose(greedy.stored, clean, atol=1e-6)
    np.testing.assert_array_equal(learner.policy().act(obs.reshape(-1, OBS_DIM)),
                                  greedy.moves.reshape(-1))


def _step(learner, env, obs, state):
    out = learner.act(obs, state, True)
    nobs, _, term, trunc, info = env.step(out.moves)
    losses = learner.record(Transition.from_vector_step(obs, state, out, nobs, term, trunc,
                                                        info))
    return losses, nobs, info["state"]


def test_record_stores_per_pursuer_samples_and_updates_once_per_step():
    learner = MultiHeadDDPG(MHDDPGConfig(batch_size=24), SPEC, seed=0)
    env, obs, state = _obs_batch(B=4)
    actor0 = copy.deepcopy(learner.actor.state_dict())
    losses, obs, state = _step(learner, env, obs, state)
    assert len(learner.buffer) == 12 and losses == {} and learner.updates == 0
    losses, obs, state = _step(learner, env, obs, state)
    assert len(learner.buffer) == 24 and set(losses) == {"critic_loss", "actor_loss", "q_mean"}
    assert learner.updates == 1
    for _ in range(3):
        _step(learner, env, obs, state)
    assert learner.updates == 4
    changed = [not torch.equal(actor0[k], v) for k, v in learner.actor.state_dict().items()]
    assert all(changed)
    # Target networks move by Eq. 25 (a little), never jump to the online weights.
    for t, s in zip(learner.actor_target.parameters(), learner.actor.parameters(),
                    strict=True):
        assert not torch.equal(t, s)


def test_termination_stops_bootstrap_and_truncation_does_not():
    learner = MultiHeadDDPG(MHDDPGConfig(batch_size=8, buffer_size=100), SPEC, seed=0)
    env, obs, state = _obs_batch(B=2)
    out = learner.act(obs, state, True)
    tr = Transition(obs, state, out, np.ones((2, 3), np.float32), obs, state,
                    terminated=np.array([True, False]), truncated=np.array([False, True]))
    learner.record(tr)
    assert learner.buffer.data["terminated"][:6].tolist() == [1, 1, 1, 0, 0, 0]


def test_state_dict_round_trip_continues_identically():
    a = MultiHeadDDPG(MHDDPGConfig(batch_size=16, noise="ou"), SPEC, seed=3)
    env, obs, state = _obs_batch(B=2)
    for _ in range(12):
        _, obs, state = _step(a, env, obs, state)
    b = MultiHeadDDPG(MHDDPGConfig(batch_size=16, noise="ou"), SPEC, seed=99)
    b.load_state_dict(copy.deepcopy(a.state_dict()))
    assert b.updates == a.updates and len(b.buffer) == len(a.buffer)
    out_a, out_b = a.act(obs, state, True), b.act(obs, state, True)
    np.testing.assert_array_equal(out_a.stored, out_b.stored)  # noise state carried over
    assert a.update() == b.update()
    for pa, pb in zip(a.critic.parameters(), b.critic.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_mismatched_state_is_refused_without_a_partial_load():
    a = MultiHeadDDPG(MHDDPGConfig(), SPEC, seed=0)
    b = MultiHeadDDPG(MHDDPGConfig(hidden=(64, 64)), SPEC, seed=1)
    before = copy.deepcopy(b.actor.state_dict())
    with pytest.raises(RuntimeError, match="size mismatch"):
        b.load_state_dict(a.state_dict())
    for k, v in b.actor.state_dict().items():
        assert torch.equal(v, before[k])
    state = a.state_dict()
    del state["critic_opt"]
    with pytest.raises(KeyError, match="critic_opt"):
        a.load_state_dict(state)


def test_same_seed_same_networks_different_seed_different():
    w = [MultiHeadDDPG(MHDDPGConfig(), SPEC, seed=s).actor.heads.weight for s in (5, 5, 6)]
    assert torch.equal(w[0], w[1]) and not torch.equal(w[0], w[2])


def test_policy_explain_matches_act():
    learner = MultiHeadDDPG(MHDDPGConfig(), SPEC, seed=0)
    _, obs, _ = _obs_batch()
    policy = learner.policy()
    flat = obs.reshape(-1, OBS_DIM)
    info = policy.explain(flat)
    assert info["weights"].shape == (12, 3) and info["forces"].shape == (12, 3, 2)
    np.testing.assert_array_equal(policy.act(flat), angular_action(info["action"]))
    with pytest.raises(ValueError, match=r"\(N, 53\)"):
        policy.act(obs)
