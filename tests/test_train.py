"""The trainer and its commands: determinism, resume, checkpoints, divergence, bad input,
learning on a tiny preset, ``load_run_policy``, ``pe-mujoco train`` / ``trace``."""

from __future__ import annotations

import csv
import os
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import episode_rows, kill_after_first_checkpoint

from pe_mujoco.algos import load_run_learner, load_run_policy
from pe_mujoco.algos.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from pe_mujoco.algos.ddpg import DDPGConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import TrainingDivergedError, env_spec, train
from pe_mujoco.commands import cli
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.evaluation.episodes import evaluate

torch.set_num_threads(1)
# 10x10, 3 pursuers, 1 evader, 30 steps: the untrained Multi-Head actor (about equal
# weights) catches the evader far less often than pursuit-only, so learning shows.
TINY = {"width": 10, "height": 10, "n_pursuers": 3, "n_evaders": 1, "max_steps": 30}
TINY_FLAGS = [f"--set={k}={v}" for k, v in TINY.items()]


def _run(episodes=4, **kw) -> RunConfig:
    base = {"scenario_overrides": TINY, "episodes": episodes, "eval_every": 0,
            "checkpoint_every": 2, "progress": False, "tensorboard": False}
    return RunConfig(**{**base, **kw})


def _weights(path: Path) -> dict[str, torch.Tensor]:
    learner = load_checkpoint(path)["learner"]
    return {f"{net}.{k}": v for net in ("actor", "critic", "actor_target", "critic_target")
            for k, v in learner[net].items()}


def _assert_same_weights(a: Path, b: Path) -> None:
    wa, wb = _weights(a), _weights(b)
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k


def test_two_trainings_with_one_seed_give_identical_weights(tmp_path):
    train(_run(), MHDDPGConfig(), tmp_path / "a")
    train(_run(), MHDDPGConfig(), tmp_path / "b")
    _assert_same_weights(tmp_path / "a" / "checkpoint.pt", tmp_path / "b" / "checkpoint.pt")
    assert episode_rows(tmp_path / "a") == episode_rows(tmp_path / "b")
    train(_run(seed=1), MHDDPGConfig(), tmp_path / "c")
    with pytest.raises(AssertionError):
        _assert_same_weights(tmp_path / "a" / "checkpoint.pt", tmp_path / "c" / "checkpoint.pt")


def test_resume_equals_straight_run(tmp_path):
    train(_run(episodes=6), MHDDPGConfig(), tmp_path / "straight")
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "split")
    result = train(_run(episodes=6), MHDDPGConfig(), tmp_path / "split", resume=True)
    assert result.episodes == 6
    _assert_same_weights(tmp_path / "straight" / "checkpoint.pt",
                         tmp_path / "split" / "checkpoint.pt")
    assert episode_rows(tmp_path / "straight") == episode_rows(tmp_path / "split")
    straight = load_checkpoint(tmp_path / "straight" / "checkpoint.pt")
    split = load_checkpoint(tmp_path / "split" / "checkpoint.pt")
    assert straight["counters"] == split["counters"]
    buf_a, buf_b = straight["learner"]["buffer"], split["learner"]["buffer"]
    assert all(torch.equal(buf_a["data"][k], buf_b["data"][k]) for k in buf_a["data"])


def test_killed_cli_run_resumes_to_the_same_weights(tmp_path):
    out = tmp_path / "killed"
    args = ["train", "--out", str(out), "--episodes", "8", "--checkpoint-every", "2",
            "--eval-every", "0", "--no-progress", "--no-tensorboard", *TINY_FLAGS]
    killed_at = kill_after_first_checkpoint(args, out)
    assert cli.main([*args, "--resume"]) == 0
    train(_run(episodes=8), MHDDPGConfig(), tmp_path / "straight")
    _assert_same_weights(tmp_path / "straight" / "checkpoint.pt", out / "checkpoint.pt")
    assert episode_rows(tmp_path / "straight") == episode_rows(out)
    assert killed_at >= 2


def test_existing_run_needs_resume_and_resume_needs_a_run(tmp_path):
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    with pytest.raises(ConfigError, match="--resume"):
        train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    with pytest.raises(FileNotFoundError, match="no checkpoint.pt"):
        train(_run(episodes=2), MHDDPGConfig(), tmp_path / "none", resume=True)


def test_resume_with_other_settings_is_refused(tmp_path):
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    with pytest.raises(CheckpointError, match="--noise-sigma was 0.1, now 0.3"):
        train(_run(episodes=4), MHDDPGConfig(noise_sigma=0.3), tmp_path / "a", resume=True)
    with pytest.raises(CheckpointError, match="trains 'mhddpg', not --algo ddpg"):
        train(_run(episodes=4, algo="ddpg"), DDPGConfig(), tmp_path / "a", resume=True)
    with pytest.raises(CheckpointError, match="--seed was 0, now 1"):
        train(_run(episodes=4, seed=1), MHDDPGConfig(), tmp_path / "a", resume=True)


@pytest.mark.parametrize("damage", ["truncate", "flip", "pickle", "shape"])
def test_damaged_checkpoint_is_refused_on_resume_and_load(tmp_path, monkeypatch, damage):
    monkeypatch.setenv("PE_TEST_TMP", str(tmp_path))
    run_dir = tmp_path / "a"
    train(_run(episodes=2), MHDDPGConfig(), run_dir)
    for name in ("checkpoint.pt", "final.pt"):
        path = run_dir / name
        raw = path.read_bytes()
        if damage == "truncate":
            path.write_bytes(raw[: len(raw) * 2 // 3])
        elif damage == "flip":
            content = load_checkpoint(path)
            weight = content["learner"]["actor"]["heads.weight"]
            at = raw.find(weight.numpy().tobytes())
            assert at > 0
            damaged = bytearray(raw)
            damaged[at + 5] ^= 0x10
            path.write_bytes(bytes(damaged))
        elif damage == "pickle":
            torch.save({"format": "pe-mujoco-checkpoint", "content": _Payload()}, path)
        else:
            content = load_checkpoint(path)
            content["learner"]["actor"]["heads.weight"] = torch.zeros(3, 64)
            save_checkpoint(path, "training" if name == "checkpoint.pt" else "policy", content)
    expected = {"truncate": "truncated or corrupted", "flip": "corrupted",
                "pickle": "refusing to load", "shape": "does not (match|hold a loadable)"}
    with pytest.raises(CheckpointError, match=expected[damage]):
        train(_run(episodes=4), MHDDPGConfig(), run_dir, resume=True)
    with pytest.raises(CheckpointError, match=expected[damage]):
        load_run_policy(run_dir, which="final")
    assert not (tmp_path / "pwned").exists()


class _Payload:
    def __reduce__(self):
        return (os.makedirs, (str(Path(os.environ["PE_TEST_TMP"]) / "pwned"),))


def test_nan_loss_stops_training_and_keeps_the_last_good_checkpoint(tmp_path, capsys):
    # A capture reward of 1e30 makes the first TD target overflow float32 (Eq. 22 -> inf).
    run = _run(episodes=20, checkpoint_every=1,
               scenario_overrides={**TINY, "capture_reward": 1e30})
    with pytest.raises(TrainingDivergedError, match="not finite.*last good checkpoint"):
        train(run, MHDDPGConfig(), tmp_path / "nan")
    saved = load_checkpoint(tmp_path / "nan" / "checkpoint.pt")
    assert 1 <= saved["counters"]["episodes"] < 20
    learner = MultiHeadDDPG(MHDDPGConfig(), env_spec(run), 0)
    learner.load_state_dict(saved["learner"])
    assert all(torch.isfinite(p).all() for p in learner.critic.parameters())
    rc = cli.main(["train", "--out", str(tmp_path / "nan2"), "--episodes", "20",
                   "--checkpoint-every", "1", "--eval-every", "0", "--no-progress",
                   "--no-tensorboard", *TINY_FLAGS, "--set", "capture_reward=1e30"])
    assert rc == 3 and "diverged" in capsys.readouterr().err


@pytest.mark.parametrize("argv,message", [
    (["--scenario", "nope"], "unknown scenario preset 'nope'"),
    (["--tau", "2"], r"--tau must be in \(0.0, 1.0\]"),
    (["--episodes", "0"], "--episodes must be >= 1, got 0"),
    (["--clip-coef", "0.1"], "--clip-coef is not a hyperparameter of --algo mhddpg"),
    (["--set", "n_pursuer=3"], "unknown scenario field"),
    (["--noise", "pink"], "--noise must be one of"),
    # the learning aids' flags
    (["--curriculum", "k=two", "--curriculum-episodes", "5"],
     "--curriculum k=two: k must be an int"),
    (["--curriculum", "kk=2"], "--curriculum kk: unknown scenario field"),
    (["--curriculum", "k"], "--curriculum expects FIELD=VALUE"),
    (["--shaping", "-1"], "--shaping must be >= 0.0"),
    (["--penalty-warmup", "-3"], "--penalty-warmup must be >= 0"),
])
def test_bad_cli_input_names_the_flag(tmp_path, capsys, argv, message):
    rc = cli.main(["train", "--out", str(tmp_path / "x"), "--no-progress", *argv])
    assert rc == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not (tmp_path / "x" / "checkpoint.pt").exists()


@pytest.mark.parametrize("argv,flag", [(["--algo", "sac"], "--algo"),
                                       (["--actor-lr", "fast"], "--actor-lr"),
                                       (["--hidden", "a,b"], "--hidden")])
def test_unparsable_flags_are_argparse_errors(tmp_path, capsys, argv, flag):
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "--out", str(tmp_path / "x"), *argv])
    assert exc.value.code == 2 and flag in capsys.readouterr().err


def test_config_file_then_flags(tmp_path):
    from pe_mujoco.commands.train import resolve_configs

    cfg_file = tmp_path / "c.toml"
    cfg_file.write_text('algo = "ddpg"\nepisodes = 7\n[hyperparameters]\nnoise_sigma = 0.2\n'
                        'tau = 0.01\n[scenario_overrides]\nn_pursuers = 4\n')
    parser = cli.build_parser(["train"])
    args = parser.parse_args(["train", "--out", str(tmp_path / "o"), "--config", str(cfg_file),
                              "--tau", "0.02"])
    run, algo = resolve_configs(args)
    assert (run.algo, run.episodes, run.scenario_overrides) == ("ddpg", 7, {"n_pursuers": 4})
    assert isinstance(algo, DDPGConfig) and (algo.noise_sigma, algo.tau) == (0.2, 0.02)
    cfg_file.write_text("episodez = 3\n")
    with pytest.raises(ConfigError, match="--episodez"):
        resolve_configs(parser.parse_args(["train", "--out", "o", "--config", str(cfg_file)]))


def test_train_presets_parse(tmp_path):
    from pe_mujoco.commands.train import resolve_configs

    parser = cli.build_parser(["train"])
    root = Path(__file__).resolve().parents[1] / "train"
    for name in ("paper.toml", "surround-k3.toml", "quick.toml"):
        run, algo = resolve_configs(parser.parse_args(["train", "--out", "o", "--config",
                                                       str(root / name)]))
        assert run.algo == "mhddpg" and algo == MHDDPGConfig()
    run, _ = resolve_configs(parser.parse_args(["train", "--out", "o", "--config",
                                                str(root / "surround-k3.toml")]))
    assert run.scenario_value().capture == "surround" and run.scenario_value().k == 3


def _success(policy, n=200) -> float:
    from pe_mujoco.config import make_scenario

    return evaluate(policy, make_scenario("paper", **TINY), episodes=n,
                    seeds="evaluation").success_rate


def test_mhddpg_learns_the_tiny_preset(tmp_path):
    run = _run(episodes=60, checkpoint_every=60, eval_every=30, eval_episodes=50)
    before = _success(MultiHeadDDPG(MHDDPGConfig(), env_spec(run), 0).policy())
    train(run, MHDDPGConfig(), tmp_path / "mh")
    policy = load_run_policy(tmp_path / "mh", which="final")
    after = _success(policy)
    assert after >= before + 0.20, (before, after)
    assert policy.name.startswith("mhddpg:") and policy.explain(np.zeros((2, 53))) is not None
    best = load_run_policy(tmp_path / "mh")  # best.pt by validation success
    assert best.name.endswith("best.pt")


def test_ddpg_learns_the_tiny_preset(tmp_path):
    from pe_mujoco.algos.ddpg import DDPG

    # The plain actor starts far from pursuit; a 10x larger actor
    # step than Table 2's 1e-4 makes the short budget of a test enough. 100 episodes, not
    # fewer: where a 60-episode run ends depends on float rounding (two exact versions of the
    # update end 0.2-0.5 apart in success), after 100 it has learned either way.
    small = {**TINY, "width": 8, "height": 8}
    run = _run(episodes=100, checkpoint_every=100, algo="ddpg", scenario_overrides=small)
    cfg = DDPGConfig(actor_lr=1e-3)
    from pe_mujoco.config import make_scenario

    sc = make_scenario("paper", **small)
    before = evaluate(DDPG(cfg, env_spec(run), 0).policy(), sc, episodes=200).success_rate
    train(run, cfg, tmp_path / "dd")
    after = evaluate(load_run_policy(tmp_path / "dd"), sc, episodes=200).success_rate
    assert after >= before + 0.20, (before, after)


def test_load_run_learner_rebuilds_the_trained_actor(tmp_path):
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    learner, content = load_run_learner(tmp_path / "a", which="final")
    saved = load_checkpoint(tmp_path / "a" / "checkpoint.pt")["learner"]["actor"]
    for k, v in learner.actor.state_dict().items():
        assert torch.equal(v, saved[k])
    assert len(learner.buffer) == 0 and content["path"].endswith("final.pt")
    with pytest.raises(FileNotFoundError, match="no trained policy"):
        load_run_policy(tmp_path)


def test_make_policy_takes_a_run_directory_or_one_of_its_policy_files(tmp_path):
    from pe_mujoco.algos import make_policy

    run_dir = tmp_path / "a"
    train(_run(episodes=4, eval_every=2, eval_episodes=5), MHDDPGConfig(), run_dir)
    obs = np.random.default_rng(0).uniform(-1, 1, (6, 53)).astype(np.float32)
    for spec, expect in ((run_dir, "best.pt"), (run_dir / "best.pt", "best.pt"),
                         (run_dir / "final.pt", "final.pt")):
        policy = make_policy(spec, "paper")
        assert policy.name.endswith(expect)
        reference = load_run_policy(run_dir, make_scenario("paper"),
                                    which=expect.removesuffix(".pt"))
        np.testing.assert_array_equal(policy.act(obs), reference.act(obs))
    with pytest.raises(CheckpointError, match="not a pe-mujoco checkpoint"):
        make_policy(run_dir / "episodes.csv", "paper")


def test_any_checkpoint_loads_by_its_recorded_kind(tmp_path):
    """A policy file under another name loads; the training checkpoint loads as its policy."""
    import shutil

    from pe_mujoco.algos import make_policy

    run_dir = tmp_path / "a"
    train(_run(episodes=4, eval_every=2, eval_episodes=5), MHDDPGConfig(), run_dir)
    obs = np.random.default_rng(1).uniform(-1, 1, (6, 53)).astype(np.float32)
    renamed = tmp_path / "mhddpg-seed0-episode4.pt"
    shutil.copy(run_dir / "final.pt", renamed)
    final = load_run_policy(run_dir, which="final")
    np.testing.assert_array_equal(make_policy(renamed, "paper").act(obs), final.act(obs))
    # The training checkpoint of a finished run holds the same weights as final.pt.
    from_training = make_policy(run_dir / "checkpoint.pt", "paper")
    assert from_training.name.endswith("checkpoint.pt")
    np.testing.assert_array_equal(from_training.act(obs), final.act(obs))


def test_cli_train_logs_and_trace(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(["train", "--out", str(out), "--episodes", "4", "--eval-every", "2",
                   "--eval-episodes", "10", "--checkpoint-every", "2", "--no-progress",
                   *TINY_FLAGS])
    assert rc == 0
    for name in ("checkpoint.pt", "best.pt", "final.pt", "config.json", "episodes.csv",
                 "eval.csv", "summary.json"):
        assert (out / name).is_file(), name
    assert any((out / "tb").iterdir())
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(rows) == 4
    for col in ("return", "success", "steps", "alpha", "alpha_in_range", "gamma_in_range",
                "critic_loss", "actor_loss", "sps"):
        assert col in rows[0], col
    evals = list(csv.DictReader((out / "eval.csv").open()))
    assert [e["episode"] for e in evals] == ["2", "4"] and evals[0]["seeds"] == "validation"
    rc = cli.main(["trace", str(out), "--steps", "40", "--out", str(tmp_path / "tr")])
    assert rc == 0
    data = np.load(tmp_path / "tr" / "trace.npz")
    assert data["alpha"].shape == (40, 3) and data["position"].shape == (40, 3, 2)
    w = np.stack([data["alpha"], data["beta"], data["gamma"]], -1)
    np.testing.assert_allclose(w.sum(-1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(data["f_total"], np.linalg.norm(data["control"], axis=-1))
    assert (tmp_path / "tr" / "trace.png").stat().st_size > 10_000
    lines = (tmp_path / "tr" / "trace.csv").read_text().splitlines()
    assert len(lines) == 1 + 40 * 3 and lines[0].startswith("step,episode,t,agent,alpha")


def test_trains_and_validates_on_the_mujoco_backend(tmp_path):
    result = train(_run(episodes=2, backend="mujoco", eval_every=2, eval_episodes=2),
                   MHDDPGConfig(), tmp_path / "mj")
    assert result.episodes == 2 and result.final_validation["episodes"] == 2
    assert load_checkpoint(tmp_path / "mj" / "checkpoint.pt")["run_config"]["backend"] == \
        "mujoco"
