"""``pe-mujoco bench``: the machine header, goal judgement, and PettingZoo's newest pursuit."""

from __future__ import annotations

import importlib.util
import json
import os
import re

import pytest

from pe_mujoco.bench.env import PURSUIT_MODULES, pursuit_module
from pe_mujoco.bench.goals import (
    goal,
    goal_table,
    machine_header,
    machine_now,
    verdict,
)
from pe_mujoco.commands.cli import main
from pe_mujoco.physics.parallel import available_cores

LOAD_LINE = re.compile(r"load average (\d+\.\d\d), (\d+\.\d\d), (\d+\.\d\d) \(1, 5, 15 min\) "
                       r"on (\d+) cores")


def _check_header(text: str, what: str) -> None:
    first = text.splitlines()[0]
    assert first.startswith(f"pe-mujoco bench {what} on this machine, now: "), first
    found = LOAD_LINE.search(first)
    assert found, first
    assert int(found.group(4)) == os.cpu_count()
    assert "absolute figures are this machine's, now" in text


def test_header_names_the_load_and_the_cores():
    machine = machine_now()
    assert machine["cores"] == os.cpu_count()
    assert len(machine["load_average"]) == 3
    header = machine_header("env", machine)
    _check_header(header, "env")
    load = machine["load_average"]
    assert f"{load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f}" in header


def test_header_says_when_other_processes_hold_the_cores():
    busy = machine_header("env", {"cores": 2, "load_average": [3.5, 2.0, 1.0]})
    idle = machine_header("env", {"cores": 2, "load_average": [0.4, 0.3, 0.2]})
    assert "load average 3.50, 2.00, 1.00 (1, 5, 15 min) on 2 cores" in busy
    assert "busy with other processes" in busy and "busy" not in idle
    unknown = machine_header("env", {"cores": 4, "load_average": None})
    assert "load average unknown on 4 cores" in unknown


def test_only_ratio_goals_are_judged_missed():
    slow_ratio = goal("ours vs theirs", 20.0, 50.0, "x", "ratio")
    slow_absolute = goal("steps/s", 900.0, 1500.0, "steps/s", "absolute")
    fast_time = goal("1,000 episodes", 4.0, 10.0, "s", "absolute", at_most=True)
    assert verdict(slow_ratio) == "missed"
    assert verdict(slow_absolute) == "not reached (this machine, now)"
    assert verdict(fast_time) == "reached (this machine, now)" and fast_time["met"]
    table = goal_table([slow_ratio, slow_absolute, fast_time])
    assert "MISSED" not in table and not re.search(r"\bno\b", table)
    assert ">= 50.0x" in table and "<= 10.00 s" in table and "ratio, same run" in table
    with pytest.raises(ValueError, match="goal kind must be one of"):
        goal("x", 1.0, 1.0, "x", "relative")


def test_bench_env_compares_with_the_newest_pursuit(tmp_path, capsys):
    newest = next(name for name in PURSUIT_MODULES
                  if importlib.util.find_spec(f"pettingzoo.sisl.{name}") is not None)
    assert pursuit_module()[0] == newest
    out = tmp_path / "bench.json"
    assert main(["bench", "env", "--quick", "--duration", "0.05", "--episodes", "5",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    _check_header(text, "env")
    report = json.loads(out.read_text())
    assert "pettingzoo_error" not in report
    assert report["pettingzoo"]["env"] == newest
    assert f"pettingzoo {newest}" in text
    kinds = {g["goal"]: g["kind"] for g in report["goals"]}
    assert kinds[f"single env vs {newest} joint steps/s"] == "ratio"
    assert kinds["1,000 evaluation episodes (pursuit-only)"] == "absolute"
    assert report["machine"]["cores"] == os.cpu_count()
    assert len(report["machine"]["load_average"]) == 3


def test_pursuit_v6_is_picked_where_pettingzoo_has_it():
    if importlib.util.find_spec("pettingzoo.sisl.pursuit_v6") is None:
        assert pursuit_module()[0] == "pursuit_v5"
    else:
        name, module = pursuit_module()
        assert name == "pursuit_v6" and module.__name__ == "pettingzoo.sisl.pursuit_v6"


def test_bench_physics_header_and_goal_kinds(tmp_path, capsys):
    out = tmp_path / "physics.json"
    assert main(["bench", "physics", "--scenarios", "paper", "--steps", "3", "--rounds", "1",
                 "--batch-steps", "2", "--no-render", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    _check_header(text, "physics")
    assert "(this machine, now)" in text
    report = json.loads(out.read_text())
    kinds = {g["goal"]: g["kind"] for g in report["goals"]}
    assert kinds["paper reserve: backend / bare mj_step time"] == "ratio"
    assert kinds["paper reserve grid steps/s"] == "absolute"
    for mode in ("reserve", "physics"):
        assert kinds[f"paper {mode}: batch of 16 / bare mj_step grid steps/s"] == "ratio"
    batched = {r["conflicts"]: r for r in report["batched"]}
    assert set(batched) == {"reserve", "physics"}
    for r in batched.values():
        assert (r["batch"], r["threads"]) == (16, min(16, available_cores()))
        assert r["ratio"] == pytest.approx(r["batched_steps_per_s"] / r["bare_steps_per_s"])
        assert r["thread_speedup"] == pytest.approx(
            r["batched_steps_per_s"] / r["serial_batched_steps_per_s"])
    assert report["machine"]["cores"] == os.cpu_count()


def test_bench_physics_json_to_stdout_is_only_json(capsys):
    assert main(["bench", "physics", "--scenarios", "paper", "--steps", "2", "--rounds", "1",
                 "--no-render", "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["stepping"][0]["scenario"] == "paper"
    _check_header(captured.err, "physics")


def test_bench_train_header_and_goal(capsys):
    assert main(["bench", "train", "--algo", "dqn", "--steps", "5"]) == 0
    text = capsys.readouterr().out
    _check_header(text, "train")
    goal_line = next(line for line in text.splitlines() if line.startswith("dqn: 1,000"))
    assert goal_line.endswith("(this machine, now)")


def test_bench_train_arena_alternates_and_judges_the_ratio(capsys):
    """``--arena`` trains on the arena with the options given and judges arena / grid as a
    ratio of this run (not an absolute figure of the machine)."""
    assert main(["bench", "train", "--algo", "dqn", "--steps", "5", "--arena", "--rounds", "1",
                 "--arena-option", "conflicts=physics",
                 "--arena-option", "physics_profile=realistic"]) == 0
    text = capsys.readouterr().out
    assert "arena (conflicts=physics physics_profile=realistic) against the grid" in text
    row = next(line.split() for line in text.splitlines() if line.startswith("dqn ")
               and line.rstrip().endswith("x") and "ratio" not in line)
    grid, arena, ratio = float(row[1]), float(row[2]), float(row[3].rstrip("x"))
    # steps/s are printed whole, so on a slow machine their quotient is only known to within
    # the rounding of each (the ratio itself to 0.005)
    assert (grid - 0.5) / (arena + 0.5) - 0.005 <= ratio <= (grid + 0.5) / (arena - 0.5) + 0.005
    goal_line = next(line for line in text.splitlines()
                     if line.startswith("dqn: arena / grid wall per training step"))
    assert "ratio, same run" in goal_line
    assert goal_line.split()[-1] in ("met", "missed")


def test_bench_train_arena_option_is_validated(capsys):
    assert main(["bench", "train", "--algo", "dqn", "--steps", "5", "--arena", "--rounds", "1",
                 "--arena-option", "no_such_option=1"]) == 2
    assert "no_such_option" in capsys.readouterr().err
