"""The hand-written DDPG update (``DDPG.update``) against the plain autograd math of Eq. 22-25,
its determinism, and the checkpoints it reads and writes.

The reference below is written here, the straightforward way (autograd, ``zero_grad`` /
``backward`` / ``step``), so that it shares nothing with the fast path but the networks and
their optimisers. Along 200 updates of the fast learner, before each one the reference learner
takes the fast one's state (weights, Adam moments, the buffer's stream), both take one
step on the same batch, and every weight of the actor, the critic and both targets must agree:
rtol 1e-4, atol 1e-6. The two sides sum in other orders (bias gradients, the softmax Jacobian
written out), a few float32 ulps on weights of order 0.1 (differences up to about 5e-7 are
seen), while a wrong term (the actor loss through the critic before its step, a wrong ReLU
mask, a missing head) moves weights by about a learning rate, 1e-4 to 1e-3, in one step.

Why step by step and not two free-running trainings: this training is chaotic at the ulp level.
Two plain autograd versions of the same math (``mse_loss`` against ``((q - y) ** 2).mean()``,
or Eq. 25 rounded as ``τ θ + (1 - τ) θ'`` against ``θ' + τ (θ - θ')``) drift 1e-4 to 1e-3 apart
within 200 free steps on these batches, as Adam turns the sign of a near-zero gradient
into a full step; a free-running bound tight enough to mean something would fail for reasons
unrelated to the update.
"""

from __future__ import annotations

import copy
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from pe_mujoco.algos.common import EnvSpec
from pe_mujoco.algos.common.buffer import ReplayBuffer
from pe_mujoco.algos.common.seeding import RandomStream
from pe_mujoco.algos.ddpg import DDPG, DDPGConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
from pe_mujoco.observe import observation_dim, state_dim

SIX_HEADS = ("goal", "coh", "sep", "flank", "search", "hold")
CASES = {"mhddpg-3": (MultiHeadDDPG, ()), "mhddpg-6": (MultiHeadDDPG, SIX_HEADS),
         "ddpg": (DDPG, ()), "mhddpg-bound": (MultiHeadDDPG, ("goal", "coh", "sep")),
         "mhddpg-entropy": (MultiHeadDDPG, SIX_HEADS)}
# The aids the hand-written passes differentiate: a bound tight enough that tanh bends the
# logits; the head entropy, annealed to 0 within the test, under a bound as well.
AIDS = {"mhddpg-bound": {"logit_bound": 1.0},
        "mhddpg-entropy": {"head_entropy": 0.05, "head_entropy_updates": 150,
                           "logit_bound": 2.0}}


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """The training protocol's torch_threads=1 (and no thread pool spinning on a busy
    machine)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _learner(case: str, seed: int = 0, samples: int = 3000) -> DDPG:
    """A learner of ``case`` on the paper game's sizes, its buffer filled with seeded rows."""
    cls, heads = CASES[case]
    extra = tuple(f for f in ("flank", "search") if f in heads)
    spec = EnvSpec(obs_dim=observation_dim(False, extra), state_dim=state_dim(10, 1),
                   n_pursuers=10, extra_forces=extra)
    cfg = MHDDPGConfig(heads=heads, **AIDS.get(case, {})) if heads else (
        MHDDPGConfig() if cls is MultiHeadDDPG else DDPGConfig())
    learner = cls(cfg, spec, seed)
    rng = np.random.default_rng(seed + 1)
    rows = {k: rng.standard_normal((samples, *v.shape[1:])).astype(np.float32)
            for k, v in learner.buffer.data.items()}
    rows["terminated"] = (rng.random(samples) < 0.1).astype(np.float32)
    learner.buffer.add(**rows)
    return learner


def _reference_update(learner: DDPG) -> None:
    """Eq. 22-25 with autograd, the plain way."""
    cfg = learner.cfg
    b = learner.buffer.sample(cfg.batch_size)
    with torch.no_grad():  # Eq. 23
        next_q = learner.critic_target(b["next_state"], b["next_obs"],
                                       learner.actor_target(b["next_obs"]))
        y = b["reward"] + cfg.gamma * (1.0 - b["terminated"]) * next_q
    critic_loss = ((learner.critic(b["state"], b["obs"], b["action"]) - y) ** 2).mean()
    learner.critic_opt.zero_grad()  # Eq. 22
    critic_loss.backward()
    learner.critic_opt.step()
    actor_loss = -learner.critic(b["state"], b["obs"], learner.actor(b["obs"])).mean()
    learner.actor_opt.zero_grad()  # Eq. 24, through the critic just updated
    actor_loss.backward()
    learner.actor_opt.step()
    with torch.no_grad():  # Eq. 25
        for target, source in ((learner.critic_target, learner.critic),
                               (learner.actor_target, learner.actor)):
            for t, s in zip(target.parameters(), source.parameters(), strict=True):
                t.copy_(t + cfg.tau * (s - t))


def _take_state(ref: DDPG, fast: DDPG) -> None:
    """``ref`` gets what ``fast`` holds that an update reads: weights, Adam moments, the
    buffer's stream (both buffers hold the same rows)."""
    for part in ("actor", "critic", "actor_target", "critic_target"):
        getattr(ref, part).load_state_dict(getattr(fast, part).state_dict())
    for opt in ("actor_opt", "critic_opt"):
        getattr(ref, opt).load_state_dict(copy.deepcopy(getattr(fast, opt).state_dict()))
    ref.buffer.rng.load_state_dict(fast.buffer.rng.state_dict())


def _weights(learner: DDPG) -> dict[str, torch.Tensor]:
    return {f"{part}.{k}": v.detach().clone() for part in ("actor", "critic", "actor_target",
                                                  "critic_target")
            for k, v in getattr(learner, part).state_dict().items()}


@pytest.mark.parametrize("case", [c for c in CASES if "head_entropy" not in AIDS.get(c, {})])
def test_fast_update_follows_the_autograd_math_for_200_steps(case):
    fast, ref = _learner(case, samples=600), _learner(case, samples=600)
    start, worst = _weights(fast), 0.0
    for step in range(200):
        _take_state(ref, fast)
        fast.update()
        _reference_update(ref)
        got, want = _weights(fast), _weights(ref)
        g, w = torch.cat([v.flatten() for v in got.values()]), torch.cat(
            [v.flatten() for v in want.values()])
        if not bool(((g - w).abs() <= 1e-6 + 1e-4 * w.abs()).all()):
            for name in want:  # names the first tensor outside the tolerance
                torch.testing.assert_close(got[name], want[name], rtol=1e-4, atol=1e-6,
                                           msg=lambda m, n=name, s=step: f"step {s} {n}: {m}")
        worst = max(worst, float((g - w).abs().max()))
    assert fast.updates == 200 and worst > 0.0  # two computations, not one run twice
    # Learning happened: a path that did nothing would match a reference that did nothing.
    assert all((got[n] - start[n]).abs().max() > 1e-3 for n in got if "target" not in n)
    # The optimiser states (what checkpoints hold) have the same layout, steps and moments.
    for opt in ("actor_opt", "critic_opt"):
        a, b = getattr(fast, opt).state_dict(), getattr(ref, opt).state_dict()
        assert a["param_groups"] == b["param_groups"] and a["state"].keys() == b["state"].keys()
        for i, state in a["state"].items():
            assert int(state["step"]) == int(b["state"][i]["step"]) == 200
            torch.testing.assert_close(state["exp_avg"], b["state"][i]["exp_avg"],
                                       rtol=1e-4, atol=1e-6)


def test_the_head_entropy_follows_update_autograd_through_the_hand_written_passes():
    """The entropy term (DESIGN §6), whose gradient the passes add on the logits, against
    the learner's own autograd path, step by step as above, until it has annealed away."""
    fast, ref = _learner("mhddpg-entropy", samples=600), _learner("mhddpg-entropy", samples=600)
    assert fast._fast is not None
    for step in range(160):
        _take_state(ref, fast)
        got, want = fast.update(), ref.update_autograd()
        assert got.keys() == want.keys(), step
        assert ("head_entropy" in got) == (step < 150)
        for k in got:
            assert got[k] == pytest.approx(want[k], rel=1e-4, abs=1e-6), (step, k)
        g, w = _weights(fast), _weights(ref)
        for name in w:
            torch.testing.assert_close(g[name], w[name], rtol=1e-4, atol=1e-6,
                                       msg=lambda m, n=name, s=step: f"step {s} {n}: {m}")


def test_fast_update_reports_the_losses_of_the_autograd_path():
    fast, plain = _learner("mhddpg-3"), _learner("mhddpg-3")
    for _ in range(5):
        a, b = fast.update(), plain.update_autograd()
        assert a.keys() == b.keys() == {"critic_loss", "actor_loss", "q_mean"}
        for k in a:
            assert a[k] == pytest.approx(b[k], rel=1e-5, abs=1e-7), k


class _TanhActorDDPG(DDPG):
    """DDPG with an actor that has no output layer for the hand-written passes."""

    def make_actor(self) -> torch.nn.Module:
        return torch.nn.Sequential(torch.nn.Linear(self.spec.obs_dim, 16), torch.nn.Tanh(),
                                   torch.nn.Linear(16, 2), torch.nn.Tanh())


def test_an_actor_without_output_grad_learns_through_autograd():
    spec = EnvSpec(obs_dim=observation_dim(), state_dim=state_dim(10, 1), n_pursuers=10)
    learners = [_TanhActorDDPG(DDPGConfig(), spec, 0) for _ in range(2)]
    rows = {k: np.random.default_rng(1).standard_normal((300, *v.shape[1:])).astype(np.float32)
            for k, v in learners[0].buffer.data.items()}
    for learner in learners:
        learner.buffer.add(**rows)
    assert learners[0]._fast is None
    start = _weights(learners[0])
    for _ in range(3):
        assert learners[0].update() == learners[1].update_autograd()
    got, want = _weights(learners[0]), _weights(learners[1])
    assert all(torch.equal(got[k], want[k]) for k in got)
    assert not torch.equal(got["actor.0.weight"], start["actor.0.weight"])


def test_a_non_finite_loss_is_refused_before_any_step():
    learner = _learner("mhddpg-3", samples=200)
    learner.buffer.data["reward"][:] = np.nan
    before = _weights(learner)
    with pytest.raises(FloatingPointError, match=r"critic loss nan \(Eq. 22\)"):
        learner.update()
    after = _weights(learner)
    assert all(torch.equal(before[k], after[k]) for k in before)


_CHILD = """
import hashlib, json, sys
import torch
torch.set_num_threads(1)
sys.path.insert(0, {tests!r})
from test_fast_update import _learner
learner = _learner("mhddpg-3", seed=7, samples=500)
for _ in range(30):
    learner.update()
digest = hashlib.sha256()
for part in ("actor", "critic", "actor_target", "critic_target"):
    for k, v in getattr(learner, part).state_dict().items():
        digest.update(k.encode()); digest.update(v.numpy().tobytes())
print(json.dumps(digest.hexdigest()))
"""


def test_two_learners_with_one_seed_end_with_identical_weights():
    a, b = _learner("mhddpg-3", seed=7, samples=500), _learner("mhddpg-3", seed=7, samples=500)
    for _ in range(30):
        assert a.update() == b.update()
    wa, wb = _weights(a), _weights(b)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


@pytest.mark.slow
def test_two_processes_with_one_seed_end_with_identical_weights():
    code = _CHILD.format(tests=str(Path(__file__).parent))
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _, err in outs]
    digests = [json.loads(out.strip().splitlines()[-1]) for out, _ in outs]
    assert digests[0] == digests[1]


def test_save_and_load_midway_gives_the_same_next_updates():
    a = _learner("mhddpg-3", seed=3, samples=1000)
    for _ in range(10):
        a.update()
    blob = io.BytesIO()
    torch.save(a.state_dict(), blob)
    blob.seek(0)
    b = _learner("mhddpg-3", seed=11, samples=300)  # other weights, buffer and streams
    b.load_state_dict(torch.load(blob, weights_only=True))
    for _ in range(10):
        assert a.update() == b.update()
    wa, wb = _weights(a), _weights(b)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


class _MainBuffer:
    """The replay buffer's checkpoint as the code before the one float32 store wrote it: one
    array per field, only the filled part, the stream's state."""

    def __init__(self, capacity: int, fields: dict, seed: int):
        self.capacity, self.pos, self.size = capacity, 0, 0
        self.data = {k: np.zeros((capacity, *shape), dtype) for k, (shape, dtype)
                     in fields.items()}
        self.rng = RandomStream(seed)

    def add(self, **batch: np.ndarray) -> None:
        n = len(next(iter(batch.values())))
        idx = (self.pos + np.arange(n)) % self.capacity
        for k, v in batch.items():
            self.data[k][idx] = v
        self.pos, self.size = (self.pos + n) % self.capacity, min(self.size + n, self.capacity)

    def sample(self, batch_size: int) -> dict:
        idx = self.rng.integers(0, self.size, size=batch_size)
        return {k: torch.as_tensor(v[idx]) for k, v in self.data.items()}

    def state_dict(self) -> dict:
        return {"data": {k: torch.as_tensor(v[: self.size]) for k, v in self.data.items()},
                "pos": self.pos, "size": self.size, "capacity": self.capacity,
                "rng": self.rng.state_dict()}


def test_checkpoints_of_the_per_field_buffer_load_and_draw_the_same_batches():
    fields = {"state": ((4,), np.float32), "obs": ((3,), np.float32),
              "action": ((2,), np.float32), "reward": ((), np.float32),
              "terminated": ((), np.float32)}
    old = _MainBuffer(50, fields, seed=5)
    rng = np.random.default_rng(0)
    for n in (30, 30):  # wraps around the ring
        old.add(**{k: rng.standard_normal((n, *shape)).astype(np.float32)
                   for k, (shape, _) in fields.items()})
    old.sample(8)
    blob = io.BytesIO()
    torch.save(old.state_dict(), blob)
    blob.seek(0)
    new = ReplayBuffer(50, fields, seed=99)
    new.load_state_dict(torch.load(blob, weights_only=True))
    assert new.size == old.size and new.pos == old.pos
    for _ in range(3):
        a, b = old.sample(16), new.sample(16)
        assert a.keys() == b.keys()
        assert all(torch.equal(a[k], b[k]) and a[k].shape == b[k].shape for k in a)
    # ... and what the buffer writes now is the same format, field by field.
    mine, theirs = new.state_dict(), old.state_dict()
    assert mine.keys() == theirs.keys() and mine["data"].keys() == theirs["data"].keys()
    for k, v in theirs["data"].items():
        assert mine["data"][k].shape == v.shape and torch.equal(mine["data"][k], v)
        assert mine["data"][k].untyped_storage().nbytes() == v.numel() * 4  # no whole store


def test_bench_update_refuses_a_checkout_without_the_package(tmp_path):
    from pe_mujoco.commands.bench import benchmark_parser

    parser, module = benchmark_parser("update")
    with pytest.raises(SystemExit, match="--against .*no pe_mujoco/ package there"):
        module.run(parser.parse_args(["--against", str(tmp_path), "--episodes", "0"]))


@pytest.mark.slow
def test_bench_update_measures_both_sides_and_judges_the_ratio(capsys):
    from pe_mujoco.commands.cli import main

    root = Path(__file__).resolve().parents[1]
    assert main(["bench", "update", "--against", str(root), "--updates", "20",
                 "--episodes", "0", "--rounds", "1"]) == 0
    out = capsys.readouterr().out
    assert "update alone (CPU ms/update)" in out and "update time, this / other" in out
    assert "its matrix products alone" in out


def _mlp_and_twin(seed: int) -> tuple[torch.nn.Module, torch.nn.Module]:
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 3))
    return net, copy.deepcopy(net)


def _set_grads(net: torch.nn.Module, step: int) -> None:
    gen = torch.Generator().manual_seed(100 + step)
    for p in net.parameters():
        p.grad.copy_(torch.randn(p.shape, generator=gen))


def test_flat_adam_steps_as_the_optimiser_does_and_binds_a_loaded_state_again():
    from pe_mujoco.algos.common.nets import flatten_parameters
    from pe_mujoco.algos.common.persistence import FlatAdam, adam

    flat_net, plain_net = _mlp_and_twin(0)
    params = flatten_parameters(flat_net)
    grads = torch.zeros_like(params)
    offset = 0
    for p in flat_net.parameters():
        p.grad = grads[offset:offset + p.numel()].view_as(p)
        offset += p.numel()
    for p in plain_net.parameters():
        p.grad = torch.zeros_like(p)
    flat_opt, plain_opt = adam([(flat_net, 1e-2)]), adam([(plain_net, 1e-2)])
    stepper = FlatAdam(flat_opt, params, grads)
    assert flat_opt.state_dict()["state"] == {}  # fresh, as Adam's own, until a first step
    for step in range(5):
        _set_grads(flat_net, step)
        _set_grads(plain_net, step)
        stepper.step()
        plain_opt.step()
    for a, b in zip(flat_net.parameters(), plain_net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)
    state = flat_opt.state_dict()  # Adam's own layout, each parameter's step counted once
    assert [float(s["step"]) for s in state["state"].values()] == [5.0] * 4
    # A loaded state is copied into the flat moments and the kernel goes on from it.
    saved = copy.deepcopy(plain_opt.state_dict())
    stepper.exp_avg.zero_()
    flat_opt.load_state_dict(saved)
    _set_grads(flat_net, 8)
    _set_grads(plain_net, 8)
    stepper.step()
    plain_opt.step()
    assert all(s["exp_avg"].data_ptr() >= stepper.exp_avg.data_ptr()
               for s in flat_opt.state.values())
    torch.testing.assert_close(stepper.exp_avg, torch.cat(
        [s["exp_avg"].flatten() for s in plain_opt.state.values()]), rtol=1e-6, atol=1e-7)
    # opt.step() on the bound state counts each step once and keeps the views.
    _set_grads(flat_net, 9)
    _set_grads(plain_net, 9)
    flat_opt.step()
    plain_opt.step()
    assert stepper.steps.tolist() == [7.0] * 4
    for a, b in zip(flat_net.parameters(), plain_net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)


def test_flat_adam_refuses_parameters_that_are_not_the_flat_views():
    from pe_mujoco.algos.common.persistence import FlatAdam, adam

    net, _ = _mlp_and_twin(1)
    flat = torch.cat([p.detach().flatten() for p in net.parameters()])
    with pytest.raises(ValueError, match="not the flat tensor's views"):
        FlatAdam(adam([(net, 1e-3)]), flat, torch.zeros_like(flat))


def test_spare_columns_ride_in_each_batch_but_never_in_the_checkpoint():
    fields = {"a": ((2,), np.float32), "b": ((3,), np.float32)}
    buf = ReplayBuffer(20, fields, seed=1, spare={"c": 2})
    buf.add(a=np.ones((5, 2), np.float32), b=np.full((5, 3), 2.0, np.float32))
    batch = buf.sample(4)
    assert batch["c"].shape == (4, 2) and set(buf.data) == {"a", "b"}
    batch["c"].copy_(torch.full((4, 2), 7.0))
    block = buf.span("b", "c")
    assert block.shape == (4, 5) and torch.equal(block[:, :3], batch["b"])
    assert bool((block[:, 3:] == 7.0).all()) and buf.span("a", "a").shape == (4, 2)
    assert set(buf.state_dict()["data"]) == {"a", "b"}
    with pytest.raises(ValueError, match="comes before"):
        buf.span("c", "a")
    with pytest.raises(ValueError, match="new names"):
        ReplayBuffer(20, fields, seed=1, spare={"a": 2})


def test_the_hand_written_passes_refuse_to_run_with_autograd_on():
    from pe_mujoco.algos.common.nets import MLPPass

    net, _ = _mlp_and_twin(2)
    passes = MLPPass(net)
    with pytest.raises(RuntimeError, match="torch.no_grad"):
        passes.forward(torch.zeros(4, 5))
    with torch.no_grad():
        torch.testing.assert_close(passes.forward(torch.ones(4, 5)), net(torch.ones(4, 5)))
