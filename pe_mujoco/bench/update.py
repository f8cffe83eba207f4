"""``pe-mujoco bench update --against PATH``: the DDPG update of this checkout against another.

Two figures, each measured in subprocesses whose ``PYTHONPATH`` is this checkout or the
other one (``--against``, e.g. a worktree of an older commit), the two sides alternated
round by round (A B A B ...), the median of each side counting:

- **the update alone**: CPU ms per ``update()`` of a learner (default ``mhddpg``, the paper
  game's spec, Table 2 defaults, torch threads 1) on a buffer filled with seeded random
  samples, after a warm-up;
- **a whole training**: the CPU time (and the wall) of ``pe-mujoco train`` with
  ``--episodes`` (default 300) on ``--scenario`` (default ``paper``), every other setting at
  its default (validation evaluations included), from process start to exit.

Both are printed with the ratio this / other against the goal (<= 0.5), and the load average
beside each round, since only ratios of the same run mean anything on a shared machine. The
goals are judged on CPU time, which other processes inflate far less than the wall: a
process waiting for a core accrues none.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median
from typing import Any

GOAL = 0.5  # this / other, for both figures
HERE = Path(__file__).resolve().parents[2]

# Runs in the child with either checkout on PYTHONPATH: only interfaces both have.
_UPDATE_CHILD = """
import json, sys, time
import numpy as np, torch
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import env_spec, resolve_algorithm

algo, scenario, updates, warmup = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
torch.set_num_threads(1)
run = RunConfig(algo=algo, scenario=scenario, seed=0)
learner_cls, cfg_cls = resolve_algorithm(algo)
learner = learner_cls(cfg_cls(), env_spec(run), 0)
rng = np.random.default_rng(0)
n = 20_000
batch = {k: rng.standard_normal((n, *v.shape[1:])).astype(v.dtype)
         for k, v in learner.buffer.data.items()}
batch["terminated"] = (rng.random(n) < 0.05).astype(np.float32)
learner.buffer.add(**batch)
for _ in range(warmup):
    learner.update()
start = time.process_time()
for _ in range(updates):
    learner.update()
print(json.dumps({"ms_per_update": 1e3 * (time.process_time() - start) / updates}))
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..commands.arguments import positive_int

    parser.add_argument("--against", required=True, type=Path, metavar="PATH",
                        help="the other checkout (its root, holding pe_mujoco/)")
    parser.add_argument("--algo", choices=("mhddpg", "ddpg"), default="mhddpg",
                        help="learner to measure (default: mhddpg)")
    parser.add_argument("--scenario", default="paper", help="scenario preset (default: paper)")
    parser.add_argument("--updates", type=positive_int, default=2000,
                        help="measured updates per round of the update alone (default: 2000)")
    parser.add_argument("--episodes", type=int, default=300,
                        help="episodes of the whole training (default: 300; 0 = skip it)")
    parser.add_argument("--rounds", type=positive_int, default=2,
                        help="alternated rounds per side of each figure (default: 2)")


def _child_env(root: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(root)}


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def update_ms(root: Path, algo: str, scenario: str, updates: int) -> float:
    """ms per update of ``algo`` in a child process running the checkout ``root``."""
    out = subprocess.run(
        [sys.executable, "-c", _UPDATE_CHILD, algo, scenario, str(updates),
         str(max(50, updates // 10))],
        env=_child_env(root), capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"update measurement in {root} failed:\n{out.stderr[-2000:]}")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["ms_per_update"])


def training_s(root: Path, algo: str, scenario: str, episodes: int
               ) -> tuple[float, float, int]:
    """CPU and wall seconds of ``pe-mujoco train`` (``episodes``, defaults otherwise) in a
    child running the checkout ``root``, and the gradient updates it made."""
    with tempfile.TemporaryDirectory(prefix="bench-update-") as tmp:
        out_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "pe_mujoco.commands.cli", "train", "--out", str(out_dir),
               "--algo", algo, "--scenario", scenario, "--episodes", str(episodes),
               "--no-progress", "--no-tensorboard", "--torch-threads", "1"]
        cpu0, start = _children_cpu(), time.perf_counter()
        out = subprocess.run(cmd, env=_child_env(root), capture_output=True, text=True,
                             check=False)
        wall, cpu = time.perf_counter() - start, _children_cpu() - cpu0
        if out.returncode != 0:
            raise RuntimeError(f"training in {root} failed:\n{out.stderr[-2000:]}")
        with open(out_dir / "episodes.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    return round(cpu, 1), round(wall, 1), int(rows[-1]["updates"]) if rows else 0


def _children_cpu() -> float:
    """User + system CPU seconds of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _alternate(measure: Any, roots: dict[str, Path], rounds: int, label: str
               ) -> dict[str, list[tuple[Any, float]]]:
    """``measure(root)`` for each side, A B A B ..., with the 1-min load beside each."""
    results: dict[str, list[tuple[Any, float]]] = {side: [] for side in roots}
    for r in range(rounds):
        for side, root in roots.items():
            value = measure(root)
            results[side].append((value, _load()))
            print(f"  {label} round {r + 1} {side}: {value} (load {_load():.2f})", flush=True)
    return results


def run(args: argparse.Namespace) -> int:
    from ..commands.output import format_table
    from .goals import goal, goal_table, machine_header, machine_now

    other = args.against.resolve()
    if not (other / "pe_mujoco" / "__init__.py").is_file():
        raise SystemExit(f"--against {args.against}: no pe_mujoco/ package there")
    roots = {"this": HERE, "other": other}
    print(machine_header("update", machine_now()))
    print(f"{args.algo} on {args.scenario}, torch threads 1; this = {HERE}, other = {other}; "
          f"{args.rounds} alternated rounds per side, median\n", flush=True)
    rows, goals = [], []
    ms = _alternate(lambda root: round(update_ms(root, args.algo, args.scenario,
                                                  args.updates), 3),
                    roots, args.rounds, "update ms")
    this_ms, other_ms = (median(v for v, _ in ms[s]) for s in ("this", "other"))
    rows.append(["update alone (CPU ms/update)", f"{this_ms:.3f}", f"{other_ms:.3f}",
                 f"{this_ms / other_ms:.3f}", _loads(ms)])
    goals.append(goal(f"{args.algo}: update time, this / other", this_ms / other_ms, GOAL,
                      "x", "ratio", at_most=True))
    if args.episodes > 0:
        tr = _alternate(lambda root: training_s(root, args.algo, args.scenario, args.episodes),
                        roots, args.rounds, "training (s, updates)")
        (this_s, other_s), (this_w, other_w), (this_u, other_u) = (
            [median(v[i] for v, _ in tr[side]) for side in ("this", "other")]
            for i in range(3))
        rows.append([f"training, {args.episodes} episodes (CPU s)", f"{this_s:.1f}",
                     f"{other_s:.1f}", f"{this_s / other_s:.3f}", _loads(tr)])
        rows.append(["  its wall (s)", f"{this_w:.1f}", f"{other_w:.1f}",
                     f"{this_w / other_w:.3f}", ""])
        rows.append(["  its gradient updates", f"{this_u:.0f}", f"{other_u:.0f}",
                     f"{this_u / other_u:.3f}", ""])
        goals.append(goal(f"{args.algo}: {args.episodes}-episode training CPU, this / other",
                          this_s / other_s, GOAL, "x", "ratio", at_most=True))
    print()
    print(format_table(["figure", "this", "other", "this / other", "load (1 min)"], rows))
    print("\n" + goal_table(goals))
    return 0


def _loads(results: dict[str, list[tuple[Any, float]]]) -> str:
    loads = [load for side in results.values() for _, load in side]
    return f"{min(loads):.1f}-{max(loads):.1f}"
