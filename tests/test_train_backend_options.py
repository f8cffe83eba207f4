"""Backend options in training: validation, records, resume, the arena's threads."""

from __future__ import annotations

import json

import pytest
import torch
from conftest import episode_rows, kill_after_first_checkpoint

from pe_mujoco.algos.checkpoint import CheckpointError, load_checkpoint
from pe_mujoco.algos.curriculum import CurriculumEnvs
from pe_mujoco.algos.mhddpg import MHDDPGConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.commands import cli
from pe_mujoco.commands.train import resolve_configs
from pe_mujoco.config import ConfigError
from pe_mujoco.envs.backends import GridBackend, check_backend_options
from pe_mujoco.physics.parallel import available_cores
from pe_mujoco.physics.profiles import PROFILES

torch.set_num_threads(1)
TINY = {"width": 8, "height": 8, "n_pursuers": 4, "n_evaders": 1, "max_steps": 20}
TINY_FLAGS = [f"--set={k}={v}" for k, v in TINY.items()]
HARSH = {"conflicts": "physics", "physics_profile": "harsh"}
HARSH_FLAGS = ["--backend", "mujoco", "--backend-option", "conflicts=physics",
               "--backend-option", "physics_profile=harsh"]


def _run(episodes: int = 4, **kw) -> RunConfig:
    base = {"scenario_overrides": TINY, "episodes": episodes, "eval_every": 0,
            "checkpoint_every": 2, "progress": False, "tensorboard": False,
            "backend": "mujoco", "backend_options": HARSH}
    return RunConfig(**{**base, **kw})


def _weights(path) -> dict[str, torch.Tensor]:
    learner = load_checkpoint(path)["learner"]
    return {f"{net}.{k}": v for net in ("actor", "critic", "actor_target", "critic_target")
            for k, v in learner[net].items()}


def _assert_same_run(a, b) -> None:
    wa, wb = _weights(a / "checkpoint.pt"), _weights(b / "checkpoint.pt")
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    assert episode_rows(a) == episode_rows(b)


@pytest.mark.parametrize("backend,options,message", [
    ("mujoco", {"frobnicate": 1}, r"--backend-option frobnicate is not an option of backend "
                                  r"'mujoco'.*allowed: timestep, substeps"),
    ("mujoco", {"conflicts": "sometimes"},
     r"--backend-option conflicts='sometimes': conflicts must be one of \('reserve', "
     r"'physics'\)"),
    ("mujoco", {"physics_profile": "rough"},
     r"--backend-option physics_profile='rough'.*'ideal', 'realistic', 'harsh'"),
    ("mujoco", {"obs_delay": 99}, r"--backend-option obs_delay=99: obs_delay"),
    ("mujoco", {"n_pursuers": 3}, r"--backend-option n_pursuers .*scenario field.*--set"),
    ("grid", {"conflicts": "physics"},
     r"--backend-option conflicts is not an option of backend 'grid' \(an option of backend "
     r"'mujoco'\); allowed: physics_profile, obs_noise, obs_delay, obs_dropout, randomise "
     r"\(--backend grid\)"),
    ("grid", {"obs_delay": 30}, r"--backend-option obs_delay=30: obs_delay"),
])
def test_bad_backend_options_name_the_flag_and_the_allowed_values(backend, options, message):
    with pytest.raises(ConfigError, match=message):
        RunConfig(backend=backend, backend_options=options)


def test_options_are_normalised_through_one_function():
    # A realism field given as None records the profile's value the arena uses.
    given = {"physics_profile": "harsh", "obs_delay": None, "threads": 1}
    delay = PROFILES["harsh"]["obs_delay"]
    assert delay > 0
    assert check_backend_options("mujoco", given) == {"physics_profile": "harsh",
                                                      "obs_delay": delay, "threads": 1}
    assert RunConfig(backend="mujoco", backend_options=given).backend_options == \
        {"physics_profile": "harsh", "obs_delay": delay, "threads": 1}
    assert check_backend_options("grid", {}) == GridBackend.check_options({}) == {}
    # Each option passes on its own; together they break the chain-move bound.
    with pytest.raises(ConfigError, match="collider_radius, contact_margin: contact_margin"):
        check_backend_options("mujoco", {"collider_radius": 0.303, "contact_margin": 0.105})


def test_cli_flags_and_the_backend_table_of_a_file(tmp_path):
    parser = cli.build_parser(["train"])
    file = tmp_path / "arena.toml"
    file.write_text('episodes = 3\n[backend]\nname = "mujoco"\nconflicts = "physics"\n'
                    'physics_profile = "realistic"\n')
    args = parser.parse_args(["train", "--out", str(tmp_path / "r"), "--config", str(file),
                              "--backend-option", "physics_profile=harsh",
                              "--backend-option", "obs_delay=2",
                              "--backend-option", "wall_colliders=true",
                              "--backend-option", "obs_noise=none"])
    run, _ = resolve_configs(args)
    assert run.backend == "mujoco" and run.episodes == 3
    # Values read as --set reads them; obs_noise none takes the profile's value.
    assert run.backend_options == {"conflicts": "physics", "physics_profile": "harsh",
                                   "obs_delay": 2, "wall_colliders": True,
                                   "obs_noise": PROFILES["harsh"]["obs_noise"]}
    args = parser.parse_args(["train", "--out", str(tmp_path / "r"), "--config", str(file),
                              "--backend", "grid"])
    with pytest.raises(ConfigError, match="--backend-option conflicts is not an option of "
                                          "backend 'grid'"):
        resolve_configs(args)


def test_options_reach_the_training_envs_config_and_checkpoints(tmp_path):
    run = _run(episodes=2, eval_every=2, eval_episodes=2,
               backend_options={**HARSH, "threads": 2})
    envs = CurriculumEnvs(run.replace(num_envs=4))
    try:
        backend = envs.for_segment(0).backend
        assert backend.config.conflicts == "physics"
        assert backend.config.obs_delay == PROFILES["harsh"]["obs_delay"] > 0
        assert backend.threads == 2
    finally:
        envs.close()
    # Without the option, B arenas step on one thread per core (at most one per arena).
    envs = CurriculumEnvs(run.replace(num_envs=4, backend_options=HARSH))
    try:
        assert envs.for_segment(0).backend.threads == min(available_cores(), 4)
    finally:
        envs.close()
    result = train(run, MHDDPGConfig(), tmp_path / "a")
    assert result.final_validation["episodes"] == 2
    saved = json.loads((tmp_path / "a" / "config.json").read_text())
    assert saved["run"]["backend"] == "mujoco"
    assert saved["run"]["backend_options"] == {**HARSH, "threads": 2}
    for name in ("checkpoint.pt", "best.pt", "final.pt"):
        content = load_checkpoint(tmp_path / "a" / name)
        assert content["run_config"]["backend_options"] == {**HARSH, "threads": 2}, name


def test_resume_with_other_options_is_refused_naming_the_option(tmp_path):
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    with pytest.raises(CheckpointError, match="--backend-option physics_profile was 'harsh', "
                                              "now 'realistic'"):
        train(_run(episodes=4, backend_options={**HARSH, "physics_profile": "realistic"}),
              MHDDPGConfig(), tmp_path / "a", resume=True)
    with pytest.raises(CheckpointError, match="--backend-option obs_noise was not given, now "
                                              "0.5"):
        train(_run(episodes=4, backend_options={**HARSH, "obs_noise": 0.5}), MHDDPGConfig(),
              tmp_path / "a", resume=True)
    # The threads stepping the arenas change no number, so they may change.
    train(_run(episodes=4, backend_options={**HARSH, "threads": 1}), MHDDPGConfig(),
          tmp_path / "a", resume=True)


def test_resume_on_the_harsh_arena_equals_the_straight_run(tmp_path):
    train(_run(episodes=4), MHDDPGConfig(), tmp_path / "straight")
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "split")
    train(_run(episodes=4), MHDDPGConfig(), tmp_path / "split", resume=True)
    _assert_same_run(tmp_path / "straight", tmp_path / "split")


@pytest.mark.slow
def test_killed_arena_run_resumes_to_the_same_weights(tmp_path):
    out = tmp_path / "killed"
    args = ["train", "--out", str(out), "--episodes", "8", "--checkpoint-every", "2",
            "--eval-every", "0", "--no-progress", "--no-tensorboard", *TINY_FLAGS,
            *HARSH_FLAGS]
    killed_at = kill_after_first_checkpoint(args, out, timeout=180)
    assert cli.main([*args, "--resume"]) == 0
    train(_run(episodes=8), MHDDPGConfig(), tmp_path / "straight")
    _assert_same_run(tmp_path / "straight", out)
    assert 2 <= killed_at < 8


def test_four_arenas_train_alike_on_one_and_two_threads(tmp_path):
    for threads in (1, 2):
        train(_run(episodes=6, num_envs=4, backend_options={**HARSH, "threads": threads}),
              MHDDPGConfig(), tmp_path / f"t{threads}")
    _assert_same_run(tmp_path / "t1", tmp_path / "t2")


def test_evaluate_shows_what_the_run_was_trained_on(tmp_path, capsys):
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    assert cli.main(["evaluate", str(tmp_path / "a"), "--episodes", "2", "--no-progress",
                     *TINY_FLAGS]) == 0
    out = capsys.readouterr().out
    assert (f"{tmp_path / 'a'}: trained on backend mujoco (conflicts=physics, "
            f"physics_profile=harsh); evaluated on backend grid") in out


def _usage_commands() -> list[list[str]]:
    """The ``pe-mujoco`` commands of docs/usage.md's section on training on the arena."""
    import re
    import shlex
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "usage.md").read_text()
    section = page[page.index("## Training on the arena"):]
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    lines = "\n".join(blocks).replace("\\\n", " ").splitlines()
    return [shlex.split(line)[1:] for line in lines if line.strip()]


def _smaller(argv: list[str], size: str) -> list[str]:
    """``argv`` as written, or with one episode and no validation ("small")."""
    argv = list(argv)
    for flag, value in (("--episodes", "1"), ("--eval-every", "0"), ("--eval-episodes", "1")):
        if size == "small" and flag in argv:
            argv[argv.index(flag) + 1] = value
    return [*argv, "--no-progress"]


@pytest.mark.parametrize("size", ["small", pytest.param("as written", marks=pytest.mark.slow)])
def test_the_usage_examples_train_on_the_arena_and_fine_tune(size, tmp_path, monkeypatch,
                                                              capsys):
    monkeypatch.chdir(tmp_path)
    commands = _usage_commands()
    assert [c[0] for c in commands] == ["train", "evaluate", "train", "train"]
    for argv in commands:
        assert cli.main(_smaller(argv, size)) == 0
    out = capsys.readouterr().out
    assert "runs/harsh-demo: trained on backend mujoco (conflicts=physics, " \
           "physics_profile=harsh); evaluated on backend mujoco (conflicts=physics)" in out
    tuned = json.loads((tmp_path / "runs/grid-demo-harsh/config.json").read_text())
    assert tuned["run"]["backend_options"] == HARSH
    assert (tuned["init_from"]["path"], tuned["init_from"]["backend"]) == ("runs/grid-demo",
                                                                           "grid")
