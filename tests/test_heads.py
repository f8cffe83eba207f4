"""``--heads``: the Multi-Head actor over any subset of behaviours (DESIGN §3.1, §6), and the
observation's extra forces (Scenario field ``extra_forces``) those heads read."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import cli_error
from torch import nn

from pe_mujoco.algos import ALGORITHMS, make_policy
from pe_mujoco.algos.checkpoint import digest, load_checkpoint
from pe_mujoco.algos.common import EnvSpec
from pe_mujoco.algos.common.nets import (
    HEADS,
    PAPER_HEADS,
    MultiHeadActor,
    head_forces,
    hidden_layers,
)
from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.vector_env import PursuitEvasionVectorEnv
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.forces import (
    angular_action,
    flank_force,
    herd_force,
    separation_pursuers_force,
)
from pe_mujoco.grid.rules import STAY
from pe_mujoco.observe import (
    OBS_DIM,
    OBS_LAYOUT,
    Observer,
    decode_neighbours,
    observation_dim,
    observation_layout,
    state_dim,
)

torch.set_num_threads(1)
TINY = {"width": 10, "height": 10, "n_pursuers": 3, "n_evaders": 1, "max_steps": 30}


def _tiny_run(**changes) -> RunConfig:
    base = dict(algo="mhddpg", scenario="paper", scenario_overrides=dict(TINY), episodes=6,
                eval_every=3, eval_episodes=5, checkpoint_every=3, progress=False,
                tensorboard=False, seed=3)
    return RunConfig(**{**base, **changes})


# ------------------------------------------------------------------ observation layout
def test_default_layout_and_dim_are_unchanged():
    assert make_scenario("paper").extra_forces == ()
    assert observation_layout() == OBS_LAYOUT and observation_dim() == OBS_DIM == 53
    lay = observation_layout(True, ("flank", "search", "sep_p"))
    assert (lay["memory"], lay["f_flank"], lay["f_search"], lay["f_sep_p"]) == (
        slice(53, 57), slice(57, 59), slice(59, 61), slice(61, 63))
    assert observation_layout(False, ("sep_p",))["f_sep_p"] == slice(53, 55)
    assert observation_dim(True, ("flank", "sep_p")) == 61
    assert observation_layout(True, ("herd", "flank"))["f_herd"] == slice(59, 61)  # last


def test_extra_forces_are_stored_in_canonical_order():
    a = make_scenario("paper", extra_forces=["sep_p", "flank"])
    b = make_scenario("paper", extra_forces=("flank", "sep_p"))
    assert a == b and a.extra_forces == ("flank", "sep_p")


def test_extra_force_slots_equal_the_forces_of_the_decoded_neighbours():
    env = PursuitEvasionVectorEnv(4, "surround-k3", memory=True,
                                  extra_forces=["flank", "search", "sep_p", "herd"])
    obs, _ = env.reset(seed=[1, 2, 3, 4])
    rng = np.random.default_rng(0)
    lay = observation_layout(True, env.scenario.extra_forces)
    herding = False
    for _ in range(12):
        obs, *_ = env.step(rng.integers(0, 5, (4, 10)))
        rel_p, pres_p, rel_e, pres_e = decode_neighbours(obs, 5.0)
        patch = obs[..., OBS_LAYOUT["patch"]].reshape(4, 10, 5, 5)
        np.testing.assert_allclose(obs[..., lay["f_flank"]],
                                   flank_force(rel_p, pres_p, rel_e, pres_e, patch), atol=1e-6)
        np.testing.assert_allclose(obs[..., lay["f_sep_p"]],
                                   separation_pursuers_force(rel_p, pres_p, 1.5), atol=1e-6)
        walls = obs[..., OBS_LAYOUT["walls"]].astype(np.float64) * 5.0
        herd = herd_force(rel_p, pres_p, rel_e, pres_e, patch, walls, 5.0)
        np.testing.assert_allclose(obs[..., lay["f_herd"]], herd, atol=1e-6)
        herding |= bool(np.abs(herd).sum(-1).astype(bool).any())
        assert env.observation_space.contains(obs)
    assert herding  # some pursuer was a beater
    env.close()


def _observe_one(observer, pursuers, evaders, t, width=12, height=12):
    occ = np.zeros((1, width, height), np.int8)
    alive = np.ones((1, len(evaders)), np.bool_)
    return observer.observe(np.asarray([pursuers], np.int64), np.asarray([evaders], np.int64),
                            alive, occ, t=np.asarray([t]))


def test_wander_heading_starts_at_the_index_and_turns_clockwise_when_blocked():
    obs_ = Observer(1, 4, r_s=5.0, r_rep=1.5, extra_forces=("search",))
    search = observation_layout(False, ("search",))["f_search"]
    # Far apart, no evader in range: headings are the pursuer index mod 4 (up, down, left,
    # right), i.e. the unit moves (0, 1), (0, -1), (-1, 0), (1, 0).
    pursuers = [(5, 6), (6, 1), (11, 3), (0, 11)]
    o = _observe_one(obs_, pursuers, [(0, 0)], t=0)
    # Pursuer 0 at (5, 6) heads up (free); pursuer 2 at (11, 3) heads left (free); pursuer 3
    # at (0, 11) heads right (free); pursuer 1 at (6, 1) heads down (free).
    np.testing.assert_array_equal(o[0, :, search], [[0, 1], [0, -1], [-1, 0], [1, 0]])
    # Next step: pursuer 0 now at the top wall (5, 11): up is blocked -> clockwise to right.
    pursuers = [(5, 11), (6, 0), (10, 3), (1, 11)]
    o = _observe_one(obs_, pursuers, [(0, 0)], t=1)
    # Pursuer 1 at (6, 0): down is blocked -> left (clockwise from down).
    np.testing.assert_array_equal(o[0, :, search], [[1, 0], [-1, 0], [-1, 0], [1, 0]])
    # The heading persists: pursuer 0 keeps going right though up is free again.
    o = _observe_one(obs_, [(6, 10), (5, 0), (9, 3), (2, 11)], [(0, 0)], t=2)
    np.testing.assert_array_equal(o[0, 0, search], [1, 0])
    # An episode start resets every heading to the index.
    o = _observe_one(obs_, [(6, 6), (5, 5), (9, 3), (2, 8)], [(0, 0)], t=0)
    np.testing.assert_array_equal(o[0, :, search], [[0, 1], [0, -1], [-1, 0], [1, 0]])


def test_search_points_at_the_remembered_evader():
    obs_ = Observer(1, 1, r_s=5.0, r_rep=1.5, memory=True, extra_forces=("search",))
    search = observation_layout(True, ("search",))["f_search"]
    o = _observe_one(obs_, [(5, 5)], [(8, 9)], t=0)  # seen at (3, 4): memory = that cell
    np.testing.assert_allclose(o[0, 0, search], [0.6, 0.8], atol=1e-6)
    o = _observe_one(obs_, [(5, 5)], [(11, 11)], t=1)  # out of range now: the memory leads
    np.testing.assert_allclose(o[0, 0, search], [0.6, 0.8], atol=1e-6)


# ------------------------------------------------------------------ actor
def _spec(memory=False, extra=()):
    return EnvSpec(obs_dim=observation_dim(memory, extra), state_dim=state_dim(3, 1),
                   n_pursuers=3, memory=memory, extra_forces=extra)


def test_default_actor_mixes_the_paper_forces_exactly():
    torch.manual_seed(0)
    actor = MultiHeadActor(OBS_DIM)
    obs = torch.randn(64, OBS_DIM)
    weights = torch.softmax(actor.heads(actor.backbone(obs)), dim=-1)
    expect = (weights.unsqueeze(-1) * obs[:, 47:53].reshape(-1, 3, 2)).sum(dim=-2)
    assert torch.equal(actor(obs), expect)
    assert actor.head_names == PAPER_HEADS and actor.heads.out_features == 3


class ThreeHeadActor(nn.Module):
    """The paper's actor as it was before heads could be chosen: three fixed heads mixing the
    three contiguous forces of the observation (Eq. 15-20 written out)."""

    def __init__(self, obs_dim: int, hidden=(128, 128)):
        super().__init__()
        self.backbone = nn.Sequential(*hidden_layers(obs_dim, hidden))
        self.heads = nn.Linear(hidden[-1], 3)

    def explained(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        weights = torch.softmax(self.heads(self.backbone(obs)), dim=-1)
        forces = obs[..., 47:53].reshape(*obs.shape[:-1], 3, 2)
        return torch.einsum("nk,nkd->nd", weights, forces), weights, forces

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        weights = torch.softmax(self.heads(self.backbone(obs)), dim=-1)
        return (weights.unsqueeze(-1) * obs[..., 47:53].reshape(*obs.shape[:-1], 3, 2)).sum(-2)

    def output(self, logits: torch.Tensor, obs: torch.Tensor):
        """Eq. 17-20 from the logits, for DDPG's hand-written update."""
        weights = torch.softmax(logits, dim=-1)
        forces = obs[..., 47:53].reshape(*obs.shape[:-1], 3, 2)
        return torch.bmm(weights.unsqueeze(-2), forces).squeeze(-2), (weights, forces)

    @staticmethod
    def output_grad(saved, grad_a: torch.Tensor) -> torch.Tensor:
        weights, forces = saved
        grad_w = torch.bmm(forces, grad_a.unsqueeze(-1)).squeeze(-1)
        return torch._softmax_backward_data(grad_w, weights, -1, weights.dtype)


class ThreeHeadDDPG(MultiHeadDDPG):
    """Multi-Head DDPG with the fixed three-head actor: the reference run."""

    def make_actor(self) -> nn.Module:
        return ThreeHeadActor(self.spec.obs_dim, self.cfg.hidden)


def test_default_training_is_bit_identical_to_the_three_head_actor(tmp_path, monkeypatch):
    """The default heads reproduce a run of the fixed three-head actor bit for bit (same
    process, so the same CPU kernels), and naming the paper's heads explicitly is the same
    run."""
    monkeypatch.setitem(ALGORITHMS, "three-head", (__name__, "ThreeHeadDDPG", "MHDDPGConfig"))
    train(_tiny_run(algo="three-head"), MHDDPGConfig(batch_size=16), tmp_path / "reference")
    reference = load_checkpoint(tmp_path / "reference" / "final.pt")["learner"]
    train(_tiny_run(), MHDDPGConfig(batch_size=16), tmp_path / "run")
    learner = load_checkpoint(tmp_path / "run" / "final.pt")["learner"]
    assert learner["actor"].keys() == reference["actor"].keys()
    assert digest(learner) == digest(reference)
    train(_tiny_run(), MHDDPGConfig(batch_size=16, heads=PAPER_HEADS), tmp_path / "named")
    named = load_checkpoint(tmp_path / "named" / "final.pt")["learner"]
    assert digest(named) == digest(learner)


@pytest.mark.parametrize("heads", [("goal",), ("flank", "hold"), ("search", "sep_p", "coh"),
                                   HEADS])
def test_any_subset_mixes_its_own_forces(heads):
    extra = head_forces(heads)
    spec = _spec(True, extra)
    learner = MultiHeadDDPG(MHDDPGConfig(heads=heads), spec, seed=0)
    lay = observation_layout(True, extra)
    obs = torch.randn(32, spec.obs_dim)
    a, w, f = learner.actor.explained(obs)
    assert w.shape == (32, len(heads)) and torch.allclose(w.sum(-1), torch.ones(32))
    for k, name in enumerate(heads):
        want = torch.zeros(32, 2) if name == "hold" else obs[:, lay[f"f_{name}"]]
        assert torch.equal(f[:, k], want), name
    torch.testing.assert_close(a, (w.unsqueeze(-1) * f).sum(1))


def test_a_dominant_hold_head_stays_with_a_raised_stay_norm():
    actor = MultiHeadActor(observation_dim(False, ("flank",)), heads=("flank", "hold"),
                           layout=observation_layout(False, ("flank",)))
    with torch.no_grad():
        actor.heads.weight.zero_()
        actor.heads.bias.copy_(torch.tensor([0.0, 3.0]))  # w_hold = e^3 / (1 + e^3) = 0.95
        obs = torch.zeros(1, actor.backbone[0].in_features)
        obs[0, 53:55] = torch.tensor([1.0, 0.0])  # F_flank points right
        a = actor(obs).numpy()
    assert np.linalg.norm(a) < 0.5
    assert angular_action(a, 0.5)[0] == STAY and angular_action(a, 1e-8)[0] == 3


@pytest.mark.parametrize("heads", [("goal", "flank", "search", "hold"), ("sep_p",)])
def test_subsets_train_on_the_tiny_preset_and_reload(tmp_path, heads):
    run = _tiny_run(scenario_overrides={**TINY, "memory": True, "stay_norm": 0.5})
    result = train(run, MHDDPGConfig(batch_size=16, heads=heads), tmp_path / "run")
    assert result.episodes == 6
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert tuple(saved["scenario"]["extra_forces"]) == head_forces(heads)
    policy = make_policy(tmp_path / "run", "paper")
    assert policy.heads == heads
    # Eq. 19 keeps the trained stay_norm on a preset that leaves it at its default ...
    assert policy.stay_norm == 0.5
    # ... and takes one the caller chooses.
    assert make_policy(tmp_path / "run", make_scenario("paper", stay_norm=0.2)).stay_norm == 0.2
    assert policy.observation_fields == {"memory": True, "extra_forces": head_forces(heads),
                                         "history": 0}
    # Evaluated on a preset without the extra forces: the evaluator adds what it reads.
    res = evaluate(policy, scenario=make_scenario("surround-k3", **TINY), episodes=4)
    assert res.scenario["memory"] and tuple(res.scenario["extra_forces"]) == head_forces(heads)
    info = policy.explain(np.zeros((2, observation_dim(True, head_forces(heads))), np.float32))
    assert info["heads"] == heads and info["weights"].shape == (2, len(heads))
    log = (tmp_path / "run" / "episodes.csv").read_text().splitlines()[0].split(",")
    assert all(f"w_{h}" in log and f"w_{h}_in_range" in log for h in heads)


def test_actor_refuses_heads_whose_forces_the_observation_lacks():
    with pytest.raises(ConfigError, match=r"--heads goal,flank reads F_flank"):
        MultiHeadDDPG(MHDDPGConfig(heads=("goal", "flank")), _spec(), seed=0)


@pytest.mark.parametrize(("heads", "pattern"), [
    (("goal", "orbit"), r"--heads: unknown name\(s\) orbit; allowed: goal,coh,sep,flank"),
    (("goal", "goal"), r"--heads: duplicate name\(s\) goal"),
    ((), r"--heads must be a non-empty list"),
    ("", r"--heads must be a non-empty list"),
])
def test_bad_heads_name_the_flag(heads, pattern):
    with pytest.raises(ConfigError, match=pattern):
        MHDDPGConfig(heads=heads)


@pytest.mark.parametrize(("arg", "pattern"), [
    ("goal,fly", "--heads: unknown name"), ("goal,goal", "--heads: duplicate"),
    (",", "--heads must be a non-empty list")])
def test_bad_heads_on_the_command_line(tmp_path, capsys, arg, pattern):
    err = cli_error(["train", "--algo", "mhddpg", "--heads", arg, "--out", str(tmp_path / "r")],
                    capsys)
    assert pattern in err
    assert not (tmp_path / "r").exists()


def test_explain_gives_the_action_act_maps_bit_for_bit():
    """The trace checks explain() against act(); with stay_norm 0.5 a last-float difference
    between the two would flip a pursuer between hold and a move."""
    from pe_mujoco.algos.common.policy import ActorPolicy

    extra = ("flank", "search")
    torch.manual_seed(0)
    actor = MultiHeadActor(observation_dim(True, extra), heads=HEADS[:6],
                           layout=observation_layout(True, extra))
    policy = ActorPolicy("six", actor, 0.5, observation_dim(True, extra))
    obs = np.random.default_rng(0).normal(size=(5000, observation_dim(True, extra)))
    info = policy.explain(obs.astype(np.float32))
    assert np.array_equal(info["action"], policy.control(obs))
    assert np.array_equal(angular_action(info["action"], 0.5), policy.act(obs))
