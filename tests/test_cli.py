"""The ``pe-mujoco`` command line: evaluate, bench env, and --help of every command."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

from pe_mujoco.commands.bench import BENCHMARKS
from pe_mujoco.commands.cli import COMMANDS, main
from pe_mujoco.evaluation.episodes import evaluate


def test_evaluate_table_and_json_file(tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = main(["evaluate", "--policy", "pursuit-only", "--policy", "random", "--episodes", "6",
               "--json", str(out), "--no-progress"])
    assert rc == 0
    table = capsys.readouterr().out
    rows = [line for line in table.splitlines() if line.startswith(("pursuit-only", "random"))]
    assert len(rows) == 2 and "success" in table and "steps to capture" in table
    data = json.loads(out.read_text())
    assert [r["policy"] for r in data["results"]] == ["pursuit-only", "random"]
    direct = evaluate("pursuit-only", "paper", episodes=6)
    first = data["results"][0]
    assert first["seeds"] == "evaluation" and first["first_seed"] == 10_000
    assert first["success_rate"] == direct.success_rate
    assert first["avg_reward_mean"] == pytest.approx(direct.avg_reward_mean)
    assert first["steps_to_capture_mean"] == direct.steps_to_capture_mean
    assert f"{100 * direct.success_rate:.1f}%" in rows[0]
    assert not list(tmp_path.glob(".*tmp"))  # the atomic write left no temp file


def test_evaluate_json_to_stdout_with_overrides(capsys):
    rc = main(["evaluate", "--policy", "equal-weights", "--episodes", "3", "--set",
               "n_pursuers=4", "--set", "walls_count=true", "--seeds", "validation",
               "--num-envs", "2", "--json", "-", "--per-episode", "--no-progress"])
    assert rc == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)  # nothing but JSON on stdout
    result = data["results"][0]
    assert result["scenario"]["n_pursuers"] == 4 and result["scenario"]["walls_count"] is True
    assert result["first_seed"] == 20_000 and len(result["episode_steps"]) == 3
    assert "equal-weights" in captured.err


@pytest.mark.parametrize("argv,message", [
    (["--policy", "greedy"], "--policy greedy"),
    (["runs/none-such"], "a run directory or a checkpoint file"),
    (["--set", "speed=2"], "--set speed"),
    (["--set", "n_pursuers=many"], "n_pursuers must be an int"),
    (["--set", "n_pursuers"], "FIELD=VALUE"),
    (["--set", "n_pursuers=0"], "n_pursuers must be"),
    (["--backend-option", "n_pursuers=3"], "go through --set"),
])
def test_evaluate_errors_name_the_flag(argv, message, capsys):
    assert main(["evaluate", "--episodes", "2", "--no-progress", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("argv,message", [
    (["--backend", "unity"], "choose from 'grid', 'mujoco'"),
    (["--seeds", "training"], "choose from 'evaluation', 'validation'"),
    (["--episodes", "0"], "--episodes: must be an int >= 1"),
    (["--scenario", "huge"], "argument --scenario"),
])
def test_evaluate_argument_errors_list_allowed_values(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", *argv])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_bench_env_quick(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "env", "--quick", "--duration", "0.05", "--episodes", "20",
               "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "single gymnasium env" in text and "vector env" in text
    report = json.loads(out.read_text())
    assert report["single"]["steps_per_s"] > 0
    assert [v["num_envs"] for v in report["vector"]] == [1, 64]
    for v in report["vector"]:
        assert v["pursuer_steps_per_s"] == pytest.approx(10 * v["env_steps_per_s"])
    assert report["evaluation"]["episodes"] == 20
    goals = {g["goal"]: g for g in report["goals"]}
    assert "1,000 evaluation episodes (pursuit-only)" in goals
    pursuit = report["pettingzoo"]
    assert pursuit["n_pursuers"] == 10 and pursuit["x_size"] == 20
    ratio = goals[f"single env vs {pursuit['env']} joint steps/s"]["value"]
    assert ratio == pytest.approx(report["single"]["steps_per_s"] / pursuit["steps_per_s"])


def test_bench_rejects_unknown_benchmark_and_bad_sizes(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "speed"])
    assert ("choose from 'bodies', 'env', 'physics', 'realism', 'replay', 'train'"
            in capsys.readouterr().err)
    with pytest.raises(SystemExit):
        main(["bench", "env", "--sizes", "0,64"])
    assert "--sizes" in capsys.readouterr().err


def test_help_of_every_command(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    top = capsys.readouterr().out
    assert all(name in top for name in COMMANDS)
    # Every command ships: a module that does not import is a broken install, not a skip
    # (the parser alone would still print a bare --help for it).
    for name, (module, _) in COMMANDS.items():
        importlib.import_module(module)
        with pytest.raises(SystemExit) as exit_info:
            main([name, "--help"])
        assert exit_info.value.code == 0, name
        assert f"pe-mujoco {name}" in capsys.readouterr().out
    for what in BENCHMARKS:
        with pytest.raises(SystemExit) as exit_info:
            main(["bench", what, "--help"])
        assert exit_info.value.code == 0, what
        assert f"pe-mujoco bench {what}" in capsys.readouterr().out


def test_evaluate_help_lists_its_flags(capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = capsys.readouterr().out
    for flag in ("--policy", "--scenario", "--episodes", "--backend", "--seeds", "--num-envs",
                 "--json", "--set", "RUN_DIR"):
        assert flag in text


def test_console_entry_point_runs():
    proc = subprocess.run([sys.executable, "-m", "pe_mujoco.commands.cli", "evaluate",
                           "--policy", "pursuit-only", "--episodes", "2", "--no-progress"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "pursuit-only" in proc.stdout


def test_written_files_take_the_umask_not_0600(tmp_path):
    """--json results, checkpoints and exports go through one atomic writer that gives the
    permissions the umask allows (a bare mkstemp leaves 0600)."""
    import os
    import stat

    from pe_mujoco.files import atomic_write_json

    old = os.umask(0o022)
    try:
        out = tmp_path / "eval.json"
        assert main(["evaluate", "--policy", "pursuit-only", "--episodes", "2",
                     "--json", str(out), "--no-progress"]) == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o644
        os.umask(0o002)
        atomic_write_json(tmp_path / "shared.json", {"a": 1})
        assert stat.S_IMODE((tmp_path / "shared.json").stat().st_mode) == 0o664
    finally:
        os.umask(old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.json", "shared.json"]
