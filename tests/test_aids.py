"""The learner aids of DDPG and Multi-Head DDPG (DESIGN §6): the role-weight entropy bonus,
the logit bound, the twin critic and target policy smoothing. Off they are today's learner,
bit for bit; on, each is checked against its formula on a hand-built case, and a checkpoint
round trip resumes exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.nn.functional import mse_loss

from pe_mujoco.algos.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from pe_mujoco.algos.common import EnvSpec
from pe_mujoco.algos.common.learner import Transition
from pe_mujoco.algos.common.seeding import RandomStream
from pe_mujoco.algos.ddpg import DDPG, DDPGConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.config import ConfigError
from pe_mujoco.export.graph import export_policy
from pe_mujoco.observe import OBS_DIM, OBS_LAYOUT, state_dim

torch.set_num_threads(1)
SPEC = EnvSpec(obs_dim=OBS_DIM, state_dim=state_dim(3, 1), n_pursuers=3)
PLAIN_KEYS = ["actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt",
              "buffer", "noise", "env_steps", "updates"]
FORCES = OBS_LAYOUT["forces"]
SMALL = {"batch_size": 16}
# Every aid of each learner switched on.
ALL_DDPG = {"twin_critic": True, "target_noise": 0.2, "target_noise_clip": 0.3}
ALL_MH = {**ALL_DDPG, "head_entropy": 0.05, "head_entropy_updates": 40, "logit_bound": 2.0}


def _learner(algo: str, seed: int = 3, **kw):
    if algo == "ddpg":
        return DDPG(DDPGConfig(**SMALL, **kw), SPEC, seed=seed)
    return MultiHeadDDPG(MHDDPGConfig(**SMALL, **kw), SPEC, seed=seed)


def _transitions(steps: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """Random but fixed env steps (2 envs of 3 pursuers): the same data for every learner."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs = rng.normal(size=(2, 3, OBS_DIM)).astype(np.float32)
        out.append((obs, rng.random((2, SPEC.state_dim)).astype(np.float32),
                    rng.normal(size=(2, 3)).astype(np.float32),
                    rng.normal(size=(2, 3, OBS_DIM)).astype(np.float32),
                    rng.random((2, SPEC.state_dim)).astype(np.float32), rng.random(2) < 0.2))
    return out


def _feed(learner, data) -> list[dict[str, float]]:
    losses = []
    for obs, state, reward, next_obs, next_state, terminated in data:
        act = learner.act(obs, state, explore=True)
        losses.append(learner.record(Transition(obs, state, act, reward, next_obs, next_state,
                                                terminated, np.zeros(2, bool))))
    return losses


def _assert_same_state(a: dict, b: dict, path: str = "") -> None:
    assert list(a) == list(b), path
    for k, v in a.items():
        if isinstance(v, dict):
            _assert_same_state(v, b[k], f"{path}.{k}")
        elif isinstance(v, torch.Tensor):
            assert torch.equal(v, b[k]), f"{path}.{k}"
        else:
            assert v == b[k], f"{path}.{k}"


def _batch(n: int, seed: int, forces: tuple[float, ...] | None = None) -> dict[str, torch.Tensor]:
    """A replay batch; ``forces`` sets F_goal, F_coh, F_sep of every next observation."""
    g = torch.Generator().manual_seed(seed)
    b = {"state": torch.rand(n, SPEC.state_dim, generator=g),
         "obs": torch.randn(n, OBS_DIM, generator=g),
         "action": torch.rand(n, 2, generator=g) * 2 - 1,
         "reward": torch.tensor([1.0, -1.0, 0.5, 2.0] * (n // 4)),
         "next_state": torch.rand(n, SPEC.state_dim, generator=g),
         "next_obs": torch.randn(n, OBS_DIM, generator=g),
         "terminated": torch.tensor([0.0, 1.0, 0.0, 0.0] * (n // 4))}
    if forces is not None:
        b["next_obs"][:, FORCES] = torch.tensor(forces)
    return b


def _set_logits(learner, logits: list[float]) -> None:
    """Make every row's head logits ``logits`` (heads read nothing of the backbone)."""
    with torch.no_grad():
        learner.actor.heads.weight.zero_()
        learner.actor.heads.bias.copy_(torch.tensor(logits))


# --- off: today's learner ------------------------------------------------------------------

@pytest.mark.parametrize("algo,off", [
    ("ddpg", {"twin_critic": False, "target_noise": 0.0, "target_noise_clip": 0.9}),
    ("mhddpg", {"twin_critic": False, "target_noise": 0.0, "target_noise_clip": 0.9,
                "head_entropy": 0.0, "head_entropy_updates": 500, "logit_bound": 0.0})])
def test_aids_off_are_the_plain_learner_bit_for_bit(algo, off):
    # The knobs that only shape an aid (the clip, the anneal) change nothing while it is off.
    plain, explicit = _learner(algo), _learner(algo, **off)
    assert list(plain.state_dict()) == list(explicit.state_dict()) == PLAIN_KEYS
    data = _transitions(30, seed=1)
    losses = _feed(plain, data)
    assert _feed(explicit, data) == losses
    assert set(losses[-1]) == {"critic_loss", "actor_loss", "q_mean"}
    assert plain.updates == 30 - 2  # a batch of 16 needs 3 steps of 6 samples
    _assert_same_state(plain.state_dict(), explicit.state_dict())


@pytest.mark.parametrize("algo,aids,extra_keys", [
    ("ddpg", {"twin_critic": True}, ["critic2", "critic2_target"]),
    ("ddpg", {"target_noise": 0.2}, ["smoothing_rng"]),
    ("mhddpg", {"head_entropy": 0.1, "head_entropy_updates": 20}, []),
    ("mhddpg", {"logit_bound": 1.5}, []),
    ("mhddpg", ALL_MH, ["critic2", "critic2_target", "smoothing_rng"])])
def test_checkpoint_round_trip_resumes_each_aid_exactly(tmp_path, algo, aids, extra_keys):
    data = _transitions(24, seed=2)
    straight = _learner(algo, **aids)
    _feed(straight, data)
    first = _learner(algo, **aids)
    _feed(first, data[:12])
    assert list(first.state_dict()) == PLAIN_KEYS[:-2] + extra_keys + PLAIN_KEYS[-2:]
    save_checkpoint(tmp_path / "c.pt", "training", {"learner": first.state_dict()})
    resumed = _learner(algo, **aids)
    resumed.load_state_dict(load_checkpoint(tmp_path / "c.pt")["learner"])
    _feed(resumed, data[12:])
    _assert_same_state(straight.state_dict(), resumed.state_dict())
    # Each aid changes the training: the same data without it gives other weights.
    plain = _learner(algo)
    _feed(plain, data)
    assert not torch.equal(plain.actor.heads.bias if algo == "mhddpg" else
                           plain.actor.body[1].bias,
                           straight.actor.heads.bias if algo == "mhddpg" else
                           straight.actor.body[1].bias)


# --- the entropy bonus ---------------------------------------------------------------------

def test_entropy_term_and_its_gradient_on_a_known_weight_vector():
    learner = _learner("mhddpg", head_entropy=0.5)
    logits = [2.0, 0.0, -1.0]
    _set_logits(learner, logits)
    z = [math.exp(v) for v in logits]
    w = [v / sum(z) for v in z]
    entropy = -sum(p * math.log(p) for p in w)
    term, logs = learner.actor_regulariser(torch.randn(5, OBS_DIM))
    assert logs["head_entropy"] == pytest.approx(entropy, rel=1e-6)
    assert term.item() == pytest.approx(-0.5 * entropy, rel=1e-6)
    term.backward()
    grad = learner.actor.heads.bias.grad
    # d(-c H)/dz_k = c w_k (log w_k + H): descent lowers the heaviest logit, raises the lightest.
    expected = [0.5 * p * (math.log(p) + entropy) for p in w]
    np.testing.assert_allclose(grad.numpy(), expected, rtol=1e-5)
    assert grad[0] > 0 > grad[2]
    # The uniform mix is the entropy's maximum, log K, where the bonus pushes no more.
    _set_logits(learner, [0.3, 0.3, 0.3])
    learner.actor.heads.bias.grad = None
    term, logs = learner.actor_regulariser(torch.randn(5, OBS_DIM))
    term.backward()
    assert logs["head_entropy"] == pytest.approx(math.log(3), rel=1e-6)
    assert learner.actor.heads.bias.grad.abs().max() < 1e-7


def test_entropy_coefficient_anneals_to_the_plain_objective():
    learner = _learner("mhddpg", head_entropy=0.2, head_entropy_updates=100)
    assert [learner.entropy_coef(t) for t in (0, 50, 100, 150)] == pytest.approx(
        [0.2, 0.1, 0.0, 0.0])
    learner.updates = 100
    assert learner.actor_regulariser(torch.randn(4, OBS_DIM)) is None
    constant = _learner("mhddpg", head_entropy=0.2)
    assert constant.entropy_coef(10**9) == 0.2


def test_entropy_bonus_opens_a_collapsed_mix():
    data = _transitions(40, seed=4)
    entropies = {}
    for c in (0.0, 2.0):
        learner = _learner("mhddpg", actor_lr=1e-2, head_entropy=c)
        _set_logits(learner, [4.0, 0.0, 0.0])
        losses = _feed(learner, data)
        with torch.no_grad():
            w = learner.actor.role_weights(torch.from_numpy(data[0][0].reshape(-1, OBS_DIM)))
        entropies[c] = float(-(w * w.log()).sum(-1).mean())
        assert ("head_entropy" in losses[-1]) == (c > 0)
    assert entropies[2.0] > entropies[0.0] + 0.1


# --- the logit bound -----------------------------------------------------------------------

@torch.no_grad()
def test_logit_bound_values_and_the_largest_weight_it_allows():
    b = 2.0
    learner = _learner("mhddpg", logit_bound=b)
    obs = torch.randn(3, OBS_DIM)
    _set_logits(learner, [0.0, b * math.atanh(0.5), -3.0])
    np.testing.assert_allclose(learner.actor.role_logits(obs)[0].detach().numpy(),
                               [0.0, 1.0, b * math.tanh(-3.0 / b)], rtol=1e-6, atol=1e-7)
    largest = math.exp(b) / (math.exp(b) + 2 * math.exp(-b))
    _set_logits(learner, [1e4, -1e4, -1e4])
    assert torch.equal(learner.actor.role_logits(obs)[0], torch.tensor([b, -b, -b]))
    weights = learner.actor.role_weights(obs)
    assert weights.max().item() == pytest.approx(largest, rel=1e-6)
    # Unbounded, the same logits give one head the whole mix.
    plain = _learner("mhddpg")
    _set_logits(plain, [1e4, -1e4, -1e4])
    assert plain.actor.role_weights(obs).max().item() == 1.0


def test_logit_bound_holds_in_acting_and_evaluation():
    b = 1.0
    learner = _learner("mhddpg", logit_bound=b)
    largest = math.exp(b) / (math.exp(b) + 2 * math.exp(-b))
    # Observations far outside the data drive the raw logits to extremes.
    obs = np.random.default_rng(0).normal(0, 1e4, size=(2, 3, OBS_DIM)).astype(np.float32)
    raw = learner.actor.heads(learner.actor.backbone(torch.from_numpy(obs.reshape(6, -1))))
    assert raw.abs().max() > 50 * b
    acted = learner.act(obs, np.zeros((2, SPEC.state_dim), np.float32), explore=False)
    evaluated = learner.policy().explain(obs.reshape(6, -1))["weights"]
    for weights in (acted.extras["weights"], evaluated):
        assert weights.max() <= largest + 1e-6
        np.testing.assert_allclose(weights.reshape(6, -1),
                                   torch.softmax(b * torch.tanh(raw / b), -1).detach().numpy(),
                                   rtol=1e-5, atol=1e-7)


# --- twin critic and target smoothing -------------------------------------------------------

def test_twin_critic_target_is_the_smaller_target_critic():
    learner = _learner("ddpg", twin_critic=True)
    # Q2' = -Q1': rows where Q1' > 0 take Q2', the others Q1'.
    learner.critic2_target.load_state_dict(learner.critic_target.state_dict())
    with torch.no_grad():
        for p in learner.critic2_target.body[-1].parameters():
            p.neg_()
    b = _batch(16, seed=0)
    a = learner.actor_target(b["next_obs"])
    q1 = learner.critic_target(b["next_state"], b["next_obs"], a)
    q2 = learner.critic2_target(b["next_state"], b["next_obs"], a)
    assert torch.equal(q2, -q1) and (q1 > 0).any() and (q1 < 0).any()
    y = learner.td_target(b)
    expected = b["reward"] + 0.95 * (1 - b["terminated"]) * torch.minimum(q1, q2)
    torch.testing.assert_close(y, expected, rtol=0, atol=1e-6)
    assert torch.equal(y[1::4], b["reward"][1::4])  # terminated: no bootstrap
    # Both critics regress onto the one y.
    torch.testing.assert_close(learner.twin_critic_loss(b, y),
                               mse_loss(learner.critic2(b["state"], b["obs"], b["action"]), y))
    # Updates step the second critic and move its target by Eq. 25.
    fresh = _learner("ddpg", twin_critic=True)
    start = [p.clone() for p in (*fresh.critic2.parameters(), *fresh.critic2_target.parameters())]
    losses = _feed(fresh, _transitions(4, seed=5))
    assert fresh.updates == 2 and losses[-1]["critic2_loss"] > 0
    after = [*fresh.critic2.parameters(), *fresh.critic2_target.parameters()]
    assert all(not torch.equal(u, v) for u, v in zip(start, after, strict=True))


@pytest.mark.parametrize("algo", ["ddpg", "mhddpg"])
def test_target_smoothing_adds_clipped_noise_within_the_actor_range(algo):
    sigma, clip = 0.3, 0.1
    learner = _learner(algo, twin_critic=True, target_noise=sigma, target_noise_clip=clip)
    # F_goal (1, 0), F_coh (0.5, 0), F_sep (-0.2, 0): the mix reaches x in [-0.2, 1] and
    # only y = 0; the tanh actor reaches [-1, 1]², its edges on these large observations.
    b = _batch(16, seed=1, forces=(1.0, 0.0, 0.5, 0.0, -0.2, 0.0))
    b["next_obs"][:, :FORCES.start] *= 100
    low, high = ((torch.tensor([-0.2, 0.0]), torch.tensor([1.0, 0.0])) if algo == "mhddpg"
                 else (torch.tensor([-1.0, -1.0]), torch.tensor([1.0, 1.0])))
    rng = RandomStream(0)
    rng.load_state_dict(learner.smoothing_rng.state_dict())
    eps = torch.from_numpy(rng.normal(0.0, sigma, size=(16, 2)).astype(np.float32))
    assert (eps.abs() > clip).any()
    mu = learner.actor_target(b["next_obs"])
    smoothed = torch.minimum(torch.maximum(mu + eps.clamp(-clip, clip), low), high)
    before = learner.smoothing_rng.state_dict()
    with torch.no_grad():
        a = learner.target_action(b["next_obs"])
    assert torch.equal(a, smoothed)
    assert not torch.equal(smoothed, mu + eps.clamp(-clip, clip))  # the range clip acted
    assert (a - mu).abs().max() <= clip + 1e-6
    assert torch.all(a >= low) and torch.all(a <= high)
    q = [net(b["next_state"], b["next_obs"], a)
         for net in (learner.critic_target, learner.critic2_target)]
    learner.smoothing_rng.load_state_dict(before)
    torch.testing.assert_close(learner.td_target(b), b["reward"] + 0.95 * (
        1 - b["terminated"]) * torch.minimum(*q), rtol=0, atol=1e-6)
    # The stream moves on: the next target draws other noise; without noise, μ'(O') itself.
    assert not torch.equal(learner.target_action(b["next_obs"]), a)
    quiet = _learner(algo, target_noise=0.0)
    assert torch.equal(quiet.target_action(b["next_obs"]), quiet.actor_target(b["next_obs"]))


# --- settings ------------------------------------------------------------------------------

@pytest.mark.parametrize("cls,kw,message", [
    (MHDDPGConfig, {"head_entropy": -0.1}, r"--head-entropy must be in \[0.0, 100.0\]"),
    (MHDDPGConfig, {"head_entropy": "big"}, r"--head-entropy must be a number"),
    (MHDDPGConfig, {"head_entropy_updates": -1}, r"--head-entropy-updates must be >= 0"),
    (MHDDPGConfig, {"head_entropy_updates": 1.5}, r"--head-entropy-updates must be an int"),
    (MHDDPGConfig, {"logit_bound": -1.0}, r"--logit-bound must be in \[0.0, 100.0\]"),
    (MHDDPGConfig, {"logit_bound": math.inf}, r"--logit-bound must be finite"),
    (DDPGConfig, {"twin_critic": 1}, r"--twin-critic must be a bool"),
    (DDPGConfig, {"target_noise": -0.5}, r"--target-noise must be in \[0.0, 100.0\]"),
    (MHDDPGConfig, {"target_noise_clip": 0.0}, r"--target-noise-clip must be in \(0.0, 100.0\]")])
def test_bad_settings_name_the_field(cls, kw, message):
    with pytest.raises(ConfigError, match=message):
        cls(**kw)


def test_multi_head_aids_are_not_fields_of_plain_ddpg():
    for name in ("head_entropy", "head_entropy_updates", "logit_bound"):
        assert name in MHDDPGConfig.field_names() and name not in DDPGConfig.field_names()
    for name in ("twin_critic", "target_noise", "target_noise_clip"):
        assert name in DDPGConfig.field_names()


# --- a real run ----------------------------------------------------------------------------

TINY_RUN = {"scenario_overrides": {"width": 10, "height": 10, "n_pursuers": 3, "n_evaders": 1,
                                   "max_steps": 30},
            "eval_every": 0, "checkpoint_every": 2, "progress": False, "tensorboard": False}


def test_run_with_every_aid_records_them_resumes_and_exports_the_bound(tmp_path):
    run = TINY_RUN
    cfg = MHDDPGConfig(**SMALL, **ALL_MH)
    train(RunConfig(episodes=4, **run), cfg, tmp_path / "straight")
    train(RunConfig(episodes=2, **run), cfg, tmp_path / "split")
    train(RunConfig(episodes=4, **run), cfg, tmp_path / "split", resume=True)
    a, b = (load_checkpoint(tmp_path / d / "checkpoint.pt") for d in ("straight", "split"))
    assert {k: a["algo_config"][k] for k in ALL_MH} == ALL_MH
    _assert_same_state(a["learner"], b["learner"])
    exported = export_policy(tmp_path / "straight" / "checkpoint.pt", "torchscript",
                             tmp_path / "actor.pt")
    graph = torch.jit.load(str(exported.graph))
    obs = torch.randn(64, OBS_DIM) * 1e3
    _, weights = graph(obs)
    learner = _learner("mhddpg", **ALL_MH)
    learner.load_state_dict(a["learner"])
    raw = learner.actor.heads(learner.actor.backbone(obs))
    expected = torch.softmax(2.0 * torch.tanh(raw / 2.0), -1)
    torch.testing.assert_close(weights, expected, rtol=1e-5, atol=1e-6)
    assert weights.max() <= math.exp(2) / (math.exp(2) + 2 * math.exp(-2)) + 1e-6


def test_a_checkpoint_from_before_the_aids_resumes_with_them_off(tmp_path):
    train(RunConfig(episodes=2, **TINY_RUN), MHDDPGConfig(**SMALL), tmp_path / "old")
    path = tmp_path / "old" / "checkpoint.pt"
    content = load_checkpoint(path)
    for name in ALL_MH:
        del content["algo_config"][name]
    save_checkpoint(path, "training", content)
    with pytest.raises(CheckpointError, match="--twin-critic was False, now True"):
        train(RunConfig(episodes=4, **TINY_RUN), MHDDPGConfig(**SMALL, twin_critic=True),
              tmp_path / "old", resume=True)
    train(RunConfig(episodes=4, **TINY_RUN), MHDDPGConfig(**SMALL), tmp_path / "old",
          resume=True)
    assert load_checkpoint(path)["counters"]["episodes"] == 4
