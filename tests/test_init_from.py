"""Fine-tuning (--init-from): the networks taken over, the architecture check, the lineage."""

from __future__ import annotations

import json

import pytest
import torch

from pe_mujoco.algos.checkpoint import load_checkpoint
from pe_mujoco.algos.ddpg import DDPGConfig
from pe_mujoco.algos.dqn import DQNConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig
from pe_mujoco.algos.ppo import PPOConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.commands import cli
from pe_mujoco.config import ConfigError
from pe_mujoco.observe import observation_dim

torch.set_num_threads(1)
TINY = {"width": 8, "height": 8, "n_pursuers": 3, "n_evaders": 1, "max_steps": 20}
NETWORKS = ("actor", "critic", "actor_target", "critic_target")


def _run(episodes: int = 2, **kw) -> RunConfig:
    base = {"scenario_overrides": TINY, "episodes": episodes, "eval_every": 0,
            "checkpoint_every": 2, "progress": False, "tensorboard": False}
    return RunConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A grid run of 4 episodes, trained with updates."""
    out = tmp_path_factory.mktemp("source") / "src"
    result = train(_run(episodes=4, eval_every=4, eval_episodes=2), MHDDPGConfig(batch_size=8),
                   out)
    assert result.updates > 0
    return out


def _networks(path) -> dict[str, torch.Tensor]:
    learner = load_checkpoint(path)["learner"]
    return {f"{n}.{k}": v for n in NETWORKS for k, v in learner[n].items()}


def test_fine_tune_starts_from_the_sources_networks_and_records_the_lineage(source, tmp_path):
    # A batch larger than the episode's transitions: no update, so the weights after one
    # episode are those the run started from.
    out = tmp_path / "ft"
    result = train(_run(episodes=1, seed=7, init_from=str(source), backend="mujoco",
                        backend_options={"conflicts": "physics", "physics_profile": "harsh"}),
                   MHDDPGConfig(batch_size=256), out)
    assert result.updates == 0
    theirs, ours = _networks(source / "best.pt"), _networks(out / "final.pt")
    assert theirs.keys() == ours.keys()
    assert all(torch.equal(theirs[k], ours[k]) for k in theirs)
    # From scratch, the same run starts elsewhere.
    train(_run(episodes=1, seed=7), MHDDPGConfig(batch_size=256), tmp_path / "scratch")
    scratch = _networks(tmp_path / "scratch" / "final.pt")
    assert not torch.equal(scratch["actor.heads.weight"], ours["actor.heads.weight"])
    # A fresh optimiser: no Adam moments are taken over.
    assert load_checkpoint(out / "final.pt")["learner"]["actor_opt"]["state"] == {}
    lineage = json.loads((out / "config.json").read_text())["init_from"]
    assert lineage == {"path": str(source), "file": str(source / "best.pt"), "algo": "mhddpg",
                       "backend": "grid", "backend_options": {}, "scenario": "paper",
                       "scenario_overrides": TINY, "episode": 4, "init_from": None}
    for name in ("checkpoint.pt", "final.pt"):
        assert load_checkpoint(out / name)["init_from"] == lineage


def test_resume_of_a_fine_tuned_run_keeps_its_lineage(source, tmp_path):
    train(_run(episodes=4, init_from=str(source)), MHDDPGConfig(batch_size=8),
          tmp_path / "straight")
    train(_run(episodes=2, init_from=str(source)), MHDDPGConfig(batch_size=8),
          tmp_path / "split")
    train(_run(episodes=4, init_from=str(source)), MHDDPGConfig(batch_size=8),
          tmp_path / "split", resume=True)
    a, b = (_networks(tmp_path / d / "checkpoint.pt") for d in ("straight", "split"))
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert json.loads((tmp_path / "split" / "config.json").read_text())["init_from"][
        "path"] == str(source)


@pytest.mark.parametrize("algo,cfg,kw,message", [
    ("mhddpg", MHDDPGConfig(batch_size=8), {"scenario_overrides": {**TINY, "memory": True}},
     rf"obs_dim {observation_dim(False, ())} vs {observation_dim(True, ())}; memory False vs "
     r"True"),
    ("mhddpg", MHDDPGConfig(batch_size=8), {"scenario_overrides": {**TINY, "n_pursuers": 4}},
     r"state_dim \d+ vs \d+; n_pursuers 3 vs 4"),
    ("mhddpg", MHDDPGConfig(batch_size=8, hidden=(64, 64)), {},
     r"hidden \[128, 128\] vs \[64, 64\]"),
    ("mhddpg", MHDDPGConfig(batch_size=8, heads=("goal", "coh", "sep", "flank")), {},
     r"obs_dim \d+ vs \d+; extra_forces \[\] vs \['flank'\]; heads \['goal', 'coh', 'sep'\] vs "
     r"\['goal', 'coh', 'sep', 'flank'\]"),
    ("dqn", DQNConfig(), {}, r"algo mhddpg vs dqn"),
])
def test_a_mismatched_architecture_says_what_differs(source, tmp_path, algo, cfg, kw, message):
    with pytest.raises(ConfigError, match=r"--init-from .*do not fit this run \(" + message):
        train(_run(algo=algo, init_from=str(source), **kw), cfg, tmp_path / "ft")
    assert not (tmp_path / "ft" / "checkpoint.pt").exists()


def test_cli_init_from_and_a_missing_source(source, tmp_path, capsys):
    out = tmp_path / "ft"
    argv = ["train", "--out", str(out), "--init-from", str(source / "final.pt"),
            "--episodes", "1", "--checkpoint-every", "1", "--batch-size", "8", "--eval-every", "0",
            "--no-progress", "--no-tensorboard", *[f"--set={k}={v}" for k, v in TINY.items()]]
    assert cli.main(argv) == 0
    assert "fine-tuning the networks of" in capsys.readouterr().err
    assert json.loads((out / "config.json").read_text())["init_from"]["file"] == \
        str(source / "final.pt")
    argv[argv.index("--init-from") + 1] = str(tmp_path / "nowhere")
    argv[argv.index("--out") + 1] = str(tmp_path / "ft2")
    assert cli.main(argv) == 2
    assert "--init-from" in capsys.readouterr().err


@pytest.mark.parametrize("algo,cfg,nets", [
    ("ddpg", DDPGConfig(batch_size=256), NETWORKS),
    ("ppo", PPOConfig(), ("actor", "critic")),
    ("dqn", DQNConfig(learning_starts=256, buffer_size=1024), ("q_net", "target_net")),
])
def test_every_learner_takes_over_its_networks(tmp_path, algo, cfg, nets):
    # No update within one short episode, so each run's final.pt holds its start.
    for name, extra in (("src", {}), ("ft", {"init_from": str(tmp_path / "src")})):
        result = train(_run(episodes=1, algo=algo, seed=len(name), **extra), cfg,
                       tmp_path / name)
        assert result.updates == 0
    theirs, ours = (load_checkpoint(tmp_path / d / "final.pt")["learner"] for d in ("src", "ft"))
    for net in nets:
        assert all(torch.equal(theirs[net][k], v) for k, v in ours[net].items()), net
