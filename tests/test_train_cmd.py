"""``pe-mujoco train`` settings: a ``--config`` file written for another algorithm than
``--algo`` lends the hyperparameters they share and stops on the others; a resumed run keeps
its own."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pe_mujoco.algos.ddpg import DDPGConfig
from pe_mujoco.algos.dqn import DQNConfig
from pe_mujoco.algos.ppo import PPOConfig
from pe_mujoco.commands import cli
from pe_mujoco.commands.train import resolve_configs
from pe_mujoco.config import ConfigError

PAPER = Path(__file__).resolve().parents[1] / "train" / "paper.toml"
# Keys of train/paper.toml that PPO has no field for.
NOT_PPO = ("buffer_size", "noise", "noise_sigma", "tau", "updates_per_step")
TINY_FLAGS = ["--set=width=10", "--set=height=10", "--set=n_pursuers=3", "--set=n_evaders=1",
              "--set=max_steps=30"]


def _resolve(*argv: str):
    parser = cli.build_parser(["train"])
    return resolve_configs(parser.parse_args(["train", *argv]))


def _mhddpg_file(tmp_path: Path, hyper: str) -> str:
    path = tmp_path / "mh.toml"
    path.write_text(f'algo = "mhddpg"\nepisodes = 9\n[hyperparameters]\n{hyper}')
    return str(path)


def test_paper_file_with_ppo_names_every_key_ppo_lacks(tmp_path):
    with pytest.raises(ConfigError) as err:
        _resolve("--out", str(tmp_path / "o"), "--config", str(PAPER), "--algo", "ppo")
    message = str(err.value)
    assert "--algo ppo" in message and "paper.toml" in message and "mhddpg" in message
    listed = message.split("[hyperparameters] ")[1].split(" are not")[0]
    assert listed == ", ".join(NOT_PPO)
    assert "actor_lr" not in message and "remove them" in message


def test_shared_keys_of_another_algorithms_file_reach_the_chosen_config(tmp_path):
    path = _mhddpg_file(tmp_path, "gamma = 0.9\nbatch_size = 64\nhidden = [32, 32]\n"
                                  "actor_lr = 2e-4\ncritic_lr = 5e-4\n")
    run, cfg = _resolve("--out", str(tmp_path / "o"), "--config", path, "--algo", "ppo")
    assert run.algo == "ppo" and run.episodes == 9
    assert cfg == PPOConfig(gamma=0.9, batch_size=64, hidden=(32, 32), actor_lr=2e-4,
                            critic_lr=5e-4)
    # Flags still win over the file.
    _, cfg = _resolve("--out", str(tmp_path / "o"), "--config", path, "--algo", "ppo",
                      "--actor-lr", "1e-3")
    assert (cfg.actor_lr, cfg.critic_lr) == (1e-3, 5e-4)


def test_ddpg_takes_every_key_of_an_mhddpg_file(tmp_path):
    path = _mhddpg_file(tmp_path, "noise_sigma = 0.2\ntau = 0.01\nbuffer_size = 5000\n")
    _, cfg = _resolve("--out", str(tmp_path / "o"), "--config", path, "--algo", "ddpg")
    assert cfg == DDPGConfig(noise_sigma=0.2, tau=0.01, buffer_size=5000)


def test_dqn_refuses_the_actor_and_critic_rates_of_an_mhddpg_file(tmp_path):
    path = _mhddpg_file(tmp_path, "gamma = 0.9\nactor_lr = 2e-4\ncritic_lr = 5e-4\n")
    with pytest.raises(ConfigError, match=r"\[hyperparameters\] actor_lr, critic_lr are not "
                                          r"hyperparameters of --algo dqn"):
        _resolve("--out", str(tmp_path / "o"), "--config", path, "--algo", "dqn")
    path = _mhddpg_file(tmp_path, "gamma = 0.9\nbuffer_size = 5000\n")
    _, cfg = _resolve("--out", str(tmp_path / "o"), "--config", path, "--algo", "dqn")
    assert cfg == DQNConfig(gamma=0.9, buffer_size=5000)


def test_cli_stops_before_writing_the_run(tmp_path, capsys):
    out = tmp_path / "ppo"
    rc = cli.main(["train", "--config", str(PAPER), "--algo", "ppo", "--out", str(out),
                   "--episodes", "1", "--eval-every", "0", "--no-progress", "--no-tensorboard"])
    assert rc == 2
    err = capsys.readouterr().err
    assert re.search(r"noise_sigma.* are not hyperparameters of --algo ppo", err), err
    assert not out.exists()


def test_resumed_run_keeps_its_own_hyperparameters(tmp_path, capsys):
    out = tmp_path / "mh"
    base = ["train", "--out", str(out), "--episodes", "2", "--eval-every", "0",
            "--no-progress", "--no-tensorboard", *TINY_FLAGS]
    assert cli.main([*base, "--noise-sigma", "0.3", "--tau", "0.01"]) == 0
    run, cfg = _resolve("--out", str(out), "--resume")
    assert run.algo == "mhddpg" and (cfg.noise_sigma, cfg.tau) == (0.3, 0.01)
    # Another algorithm cannot continue it: the refusal names the algorithms, not the
    # saved mhddpg keys that ppo lacks.
    capsys.readouterr()
    assert cli.main(["train", "--out", str(out), "--resume", "--algo", "ppo",
                     "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "trains 'mhddpg', not --algo ppo" in err and "noise_sigma" not in err
