"""``pe-mujoco robustness``: every level and the plot, the ideal level equal to ``evaluate``,
resume after a kill, bad input, and the robustness section of a sweep and its report.

One real run (two heuristics on ``paper``, 6 episodes per point, two perturbations thinned
to three levels, the profiles) is shared by the tests of the command.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import TINY_SWEEP_SPEC

from pe_mujoco.commands import cli
from pe_mujoco.config import ConfigError
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.physics.config import PhysicsConfig
from pe_mujoco.physics.profiles import PHYSICS_PROFILES
from pe_mujoco.study.robustness import PERTURBATIONS, PROFILE

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ["pursuit-only", "equal-weights"]
EPISODES = 6
ARGS = ["--scenario", "paper", "--episodes", str(EPISODES), "--levels", "3",
        "--perturbations", "obs_delay,push_impulse", "--num-envs", "6", "--no-progress",
        "--bodies", "holonomic"]


def command(out: Path, *extra: str, policies: list[str] = POLICIES) -> list[str]:
    return ["robustness", *policies, *ARGS, "--out", str(out), *extra]


def records(out: Path) -> list[dict]:
    return json.loads((out / "robustness.json").read_text())["results"]


def point(rows: list[dict], policy: str, perturbation: str, level) -> dict:
    return next(r for r in rows if r["policy"] == policy and r["perturbation"] == perturbation
                and r["level"] == level)


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("robustness") / "out"
    assert cli.main(command(out)) == 0
    return out


def test_table_levels_run_from_the_ideal_arena_and_are_valid_fields():
    for name, p in PERTURBATIONS.items():
        assert p.levels[0] == 0 and list(p.levels) == sorted(set(p.levels)), name
        assert 5 <= len(p.levels) <= 7, name
        for level in p.levels:
            PhysicsConfig.from_options(**p.options(level))  # within the field's range
        for k in range(2, len(p.levels) + 2):
            kept = p.thinned(k)
            assert kept[0] == 0 and kept[-1] == p.levels[-1], (name, k)
            assert len(kept) == min(k, len(p.levels)) and set(kept) <= set(p.levels)


def test_every_level_and_the_plot_are_written(straight):
    rows = records(straight)
    data = json.loads((straight / "robustness.json").read_text())
    assert data["policies"] == POLICIES and data["episodes"] == EPISODES
    assert data["conflicts"] == "physics" and data["first_seed"] == 10_000
    levels = {"obs_delay": [0, 2, 16], "push_impulse": [0, 2, 20],
              PROFILE: list(PHYSICS_PROFILES)}
    for policy in POLICIES:
        for perturbation, expected in levels.items():
            got = [r["level"] for r in rows
                   if r["policy"] == policy and r["perturbation"] == perturbation]
            assert got == expected, (policy, perturbation)
    assert len(rows) == 2 * 9
    for r in rows:
        lo, hi = r["success_ci95"]
        assert 0.0 <= lo <= r["success_rate"] <= hi <= 1.0, r
        assert r["episodes"] == EPISODES and 1 <= r["steps_mean"] <= 100
        assert r["body"] == "holonomic"
    assert point(rows, "pursuit-only", "push_impulse", 20)["options"] == {
        "push_rate": 2.0, "push_impulse": 20}
    png = (straight / "robustness.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_each_level_equals_evaluate_on_the_same_seeds(straight):
    rows = records(straight)
    metrics = ("success_rate", "success_ci95", "steps_mean", "steps_to_capture_mean",
               "invalid_move_rate")
    for policy in POLICIES:
        ideal = evaluate(policy, "paper", episodes=EPISODES, backend="mujoco",
                         conflicts="physics", num_envs=6)
        expect = {"success_rate": ideal.success_rate,
                  "success_ci95": list(ideal.success_ci95),
                  "steps_mean": float(ideal.episode_steps.mean()),
                  "steps_to_capture_mean": ideal.steps_to_capture_mean,
                  "invalid_move_rate": ideal.invalid_move_rate}
        # The ideal arena is every perturbation's level 0 and the ideal profile.
        for perturbation, level in (("obs_delay", 0), ("push_impulse", 0), (PROFILE, "ideal")):
            r = point(rows, policy, perturbation, level)
            assert {k: r[k] for k in metrics} == expect, (policy, perturbation)
    # A perturbed level is the arena with that field set (and its fixed companions).
    for options, key in (({"obs_delay": 16}, ("obs_delay", 16)),
                         ({"physics_profile": "harsh"}, (PROFILE, "harsh"))):
        result = evaluate("pursuit-only", "paper", episodes=EPISODES, backend="mujoco",
                          conflicts="physics", num_envs=3, **options)
        r = point(rows, "pursuit-only", *key)
        assert r["success_rate"] == result.success_rate
        assert r["steps_mean"] == float(result.episode_steps.mean())
    delayed = point(rows, "pursuit-only", "obs_delay", 16)
    assert delayed["steps_mean"] != point(rows, "pursuit-only", "obs_delay", 0)["steps_mean"]


def test_a_rerun_measures_only_the_missing_levels(straight, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    data = json.loads((straight / "robustness.json").read_text())
    full = [dict(r) for r in data["results"]]
    # As if killed before these points: they go; a kept point gets a marker value.
    gone = [("equal-weights", PROFILE, "harsh"), ("pursuit-only", "obs_delay", 16)]
    data["results"] = [r for r in full if (r["policy"], r["perturbation"], r["level"])
                       not in gone]
    kept = point(data["results"], "pursuit-only", "push_impulse", 2)
    kept["steps_mean"] = 77.5
    (out / "robustness.json").write_text(json.dumps(data))
    assert cli.main(command(out)) == 0
    rows = records(out)
    assert point(rows, "pursuit-only", "push_impulse", 2)["steps_mean"] == 77.5  # skipped
    for key in gone:
        assert point(rows, *key) == point(full, *key)  # measured again, the same
    assert len(rows) == len(full)
    seconds = json.loads((out / "robustness.json").read_text())["timing"]["wall_time_s"]
    assert cli.main(command(out)) == 0  # nothing missing: nothing measured
    assert json.loads((out / "robustness.json").read_text())["timing"]["wall_time_s"] == seconds


def test_a_killed_run_resumes_to_the_uninterrupted_results(straight, tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL",
                                                                            "egl")}
    proc = subprocess.Popen([sys.executable, "-m", "pe_mujoco.commands.cli",
                             *command(out, policies=["equal-weights"])], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not (out / "robustness.json").is_file() and proc.poll() is None:
            assert time.monotonic() < deadline, "no level was written"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert len(records(out)) < 9  # killed part-way
    assert cli.main(command(out, policies=["equal-weights"])) == 0
    expect = [r for r in records(straight) if r["policy"] == "equal-weights"]
    assert records(out) == expect


@pytest.mark.parametrize("args, flag", [
    (["--perturbations", "obs_noise,warp"], "--perturbations"),
    (["--bodies", "tracked"], "--bodies"),
    (["--set", "n_pursuers=0"], "n_pursuers"),
])
def test_bad_input_is_an_error_naming_the_flag(args, flag, tmp_path, capsys):
    assert cli.main(["robustness", "pursuit-only", "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err
    assert flag in err and "error" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, flag", [
    (["--levels", "1"], "--levels"),
    (["--scenario", "nowhere"], "--scenario"),
    (["--episodes", "0"], "--episodes"),
])
def test_bad_flag_values_are_refused_by_the_parser(args, flag, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["robustness", "pursuit-only", "--out", str(tmp_path / "o"), *args])
    assert exit_info.value.code == 2 and flag in capsys.readouterr().err


def test_a_policy_that_is_neither_heuristic_nor_run_is_an_error(tmp_path, capsys):
    assert cli.main(["robustness", "pursuit-only", "no-such-policy",
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "POLICY 'no-such-policy'" in err and "pursuit-only" in err


def test_other_settings_in_the_output_folder_are_an_error(straight, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(straight, out)
    assert cli.main(command(out, "--episodes", "7")) == 2
    assert "episodes differ" in capsys.readouterr().err


# ------------------------------------------------------------------------- the study
ROBUSTNESS_SECTION = """
[robustness]
scenario = "paper"
bodies = ["holonomic"]
perturbations = ["obs_delay"]
levels = 2
episodes = 2
"""


def test_spec_robustness_section_is_checked(tmp_path):
    from pe_mujoco.study.spec import load_spec

    path = tmp_path / "spec.toml"
    for section, words in (('perturbations = ["warp"]', "warp"),
                           ("levels = 1", "levels"), ('bodies = ["tracked"]', "tracked"),
                           ("speed = 2", "speed"), ('scenario = "nowhere"', "scenario")):
        path.write_text(TINY_SWEEP_SPEC + "\n[robustness]\n" + section + "\n")
        with pytest.raises(ConfigError, match=r"\[robustness\]") as err:
            load_spec(path)
        assert words in str(err.value)
    path.write_text(TINY_SWEEP_SPEC + ROBUSTNESS_SECTION)
    rb = load_spec(path).robustness
    assert rb.perturbations == ("obs_delay",) and rb.bodies == ("holonomic",)
    path.write_text(TINY_SWEEP_SPEC + "\n[robustness]\n")
    assert load_spec(path).robustness.perturbations == tuple(PERTURBATIONS)


def test_sweep_with_robustness_and_its_report(tiny_sweep, tmp_path):
    """A [robustness] section added to a finished sweep runs only its new jobs; the report
    shows every algorithm's mean over seeds and best seed beside the heuristics."""
    from pe_mujoco.report.markdown import build_report
    from pe_mujoco.study.plan import InProcessExecutor, plan, prepare, run_sweep
    from pe_mujoco.study.spec import load_spec

    sweep = tmp_path / "sweep"
    shutil.copytree(tiny_sweep, sweep)
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(TINY_SWEEP_SPEC + ROBUSTNESS_SECTION)
    spec = load_spec(spec_file)
    keys = [j.key for j in plan(spec)]
    assert {"robustness/mhddpg-paper-s0", "robustness/mhddpg-paper-s1",
            "robustness/pursuit-only", "robustness/equal-weights"} <= set(keys)
    counts = run_sweep(spec, sweep, InProcessExecutor(), progress=False)
    assert counts["ran"] == 4 and counts["skipped"] == counts["planned"] - 4
    spec_file.write_text(TINY_SWEEP_SPEC + ROBUSTNESS_SECTION.replace("episodes = 2",
                                                                      "episodes = 3"))
    with pytest.raises(ConfigError, match="robustness"):  # a changed section is refused
        prepare(load_spec(spec_file), sweep)

    per_seed = {}
    for seed in (0, 1):
        data = json.loads((sweep / f"results/mhddpg-paper-s{seed}/robustness.json").read_text())
        assert data["meta"]["seed"] == seed and data["episodes"] == 2
        per_seed[seed] = {(r["perturbation"], r["level"]): r["success_rate"]
                          for r in data["results"]}
        assert set(per_seed[seed]) == {("obs_delay", 0), ("obs_delay", 16),
                                       *((PROFILE, p) for p in PHYSICS_PROFILES)}
    report = tmp_path / "report"
    summary = build_report(sweep, report)
    panels = summary["paper"]["robustness"]["bodies"]["holonomic"]
    assert list(panels) == ["obs_delay", PROFILE]
    mh = panels["obs_delay"]["policies"]["mhddpg"]
    assert mh["n"] == 2 and mh["level"] == [0, 16]
    assert mh["mean"] == pytest.approx([(per_seed[0][("obs_delay", v)]
                                         + per_seed[1][("obs_delay", v)]) / 2
                                        for v in (0, 16)])
    best = mh["best_seed"]
    assert per_seed[best][("obs_delay", 0)] == max(per_seed[s][("obs_delay", 0)]
                                                   for s in (0, 1))
    assert mh["best"] == [per_seed[best][("obs_delay", v)] for v in (0, 16)]
    assert set(panels[PROFILE]["policies"]) == {"mhddpg", "pursuit-only", "equal-weights"}
    text = (report / "README.md").read_text()
    assert "### Robustness on the MuJoCo arena" in text
    assert "| `obs_delay` = 16 |" in text and "| profile `harsh` |" in text
    png = report / "figures" / "robustness-paper-holonomic.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "figures/robustness-paper-holonomic.png" in text
    rebuilt = tmp_path / "rebuilt"
    build_report(report / "data", rebuilt)
    for name in ("README.md", "summary.json", "figures/robustness-paper-holonomic.png"):
        assert (rebuilt / name).read_bytes() == (report / name).read_bytes(), name
