"""``pe-mujoco bench update --against PATH``: the DDPG update of this checkout against another.

Two figures, each measured in subprocesses whose ``PYTHONPATH`` is this checkout or the
other one (``--against``, e.g. a worktree of an older commit), the two sides alternated
(A B A B ...):

- **the update alone**: CPU ms per ``update()`` of a learner (default ``mhddpg``, the paper
  game's spec, Table 2 defaults, torch threads 1) on a buffer filled with seeded random
  samples, after a warm-up. Both sides' processes stay up and take turns, ``--chunks``
  chunks of ``--updates`` updates each, so that both see the same load moment by moment; the
  median of the ratios of the chunk pairs counts. Beside it, each side's **matrix products
  alone**: the ``mm``/``addmm``/``bmm`` calls of one update, recorded once (sizes and
  strides) and replayed after every chunk on random tensors; this side's, over the other
  side's whole update, is the floor of the ratio for any update doing the same products;
- **a whole training**: the CPU time (and the wall) of ``pe-mujoco train`` with
  ``--episodes`` (default 300) on ``--scenario`` (default ``paper``), every other setting at
  its default (validation evaluations included), from process start to exit, ``--rounds``
  per side, the medians counting.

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

algo, scenario, warmup = sys.argv[1], sys.argv[2], int(sys.argv[3])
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
# The matrix products of one update (forward and backward, autograd's included), to replay
# alone on tensors of the same sizes and strides.
from torch.utils._python_dispatch import TorchDispatchMode
aten = torch.ops.aten
PRODUCTS = {aten.mm.default, aten.mm.out, aten.addmm.default, aten.addmm.out,
            aten.bmm.default, aten.bmm.out, aten.baddbmm.default, aten.baddbmm.out}
products = []

class Record(TorchDispatchMode):
    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func in PRODUCTS:
            products.append((func, [(tuple(a.shape), a.stride()) if isinstance(a, torch.Tensor)
                                    else a for a in args],
                             {k: (tuple(v.shape), v.stride()) if isinstance(v, torch.Tensor)
                              else v for k, v in kwargs.items()}))
        return func(*args, **kwargs)

with Record():
    learner.update()

def tensor(arg):
    if isinstance(arg, tuple) and len(arg) == 2 and isinstance(arg[0], tuple):
        return torch.empty_strided(arg[0], arg[1]).normal_()
    return arg

calls = [(func, [tensor(a) for a in args], {k: tensor(v) for k, v in kw.items()})
         for func, args, kw in products]
import pe_mujoco.algos.ddpg as ddpg_module
print("ready", ddpg_module.__file__, flush=True)
for line in sys.stdin:  # one chunk per line read: updates, then the products alone
    n = int(line)
    start = time.process_time()
    for _ in range(n):
        learner.update()
    mid = time.process_time()
    for _ in range(n):
        for func, args, kw in calls:
            func(*args, **kw)
    end = time.process_time()
    print(json.dumps({"ms_per_update": 1e3 * (mid - start) / n,
                      "products_ms": 1e3 * (end - mid) / n, "products": len(calls)}),
          flush=True)
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..commands.arguments import positive_int

    parser.add_argument("--against", required=True, type=Path, metavar="PATH",
                        help="the other checkout (its root, holding pe_mujoco/)")
    parser.add_argument("--algo", choices=("mhddpg", "ddpg"), default="mhddpg",
                        help="learner to measure (default: mhddpg)")
    parser.add_argument("--scenario", default="paper", help="scenario preset (default: paper)")
    parser.add_argument("--updates", type=positive_int, default=100,
                        help="updates per chunk of the update alone (default: 100)")
    parser.add_argument("--chunks", type=positive_int, default=40,
                        help="alternated chunks per side of the update alone; the median "
                             "counts (default: 40)")
    parser.add_argument("--episodes", type=int, default=300,
                        help="episodes of the whole training (default: 300; 0 = skip it)")
    parser.add_argument("--rounds", type=positive_int, default=2,
                        help="alternated rounds per side of the whole training (default: 2)")


def _child_env(root: Path) -> dict[str, str]:
    """The environment of a child running ``root``; the child also runs in ``root``, since
    ``python -c`` and ``-m`` put the working directory ahead of ``PYTHONPATH``."""
    return {**os.environ, "PYTHONPATH": str(root)}


def _cli_module(root: Path) -> str:
    """The module of the ``pe-mujoco`` script that the checkout ``root`` declares (its
    pyproject's ``[project.scripts]``): older checkouts keep their CLI elsewhere."""
    import tomllib

    with open(root / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["project"]["scripts"]["pe-mujoco"].partition(":")[0]


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def update_ms(roots: dict[str, Path], algo: str, scenario: str, updates: int, chunks: int
              ) -> dict[str, list[dict[str, float]]]:
    """Per chunk, CPU ms per update of ``algo`` (``ms_per_update``) and of the same update's
    matrix products replayed alone (``products_ms``, ``products`` of them), in one child
    process per checkout of ``roots``, the children taking turns chunk by chunk. Each child
    first prints the file its ``ddpg`` module came from, checked against its checkout."""
    children = {side: subprocess.Popen(
        [sys.executable, "-c", _UPDATE_CHILD, algo, scenario, str(max(50, updates))],
        env=_child_env(root), cwd=root, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True) for side, root in roots.items()}
    results: dict[str, list[dict[str, float]]] = {side: [] for side in roots}
    try:
        for side, child in children.items():
            ready = child.stdout.readline().split(maxsplit=1)
            if not ready or ready[0] != "ready":
                raise RuntimeError(f"update measurement in {roots[side]} failed:\n"
                                   f"{child.communicate()[1][-2000:]}")
            if not Path(ready[1].strip()).resolve().is_relative_to(roots[side]):
                raise RuntimeError(f"the child meant to run {roots[side]} imported "
                                   f"{ready[1].strip()}")
        for _ in range(chunks):
            for side, child in children.items():
                child.stdin.write(f"{updates}\n")
                child.stdin.flush()
                results[side].append(json.loads(child.stdout.readline()))
    finally:
        for child in children.values():
            child.stdin.close()
            child.wait()
    return results


def training_s(root: Path, algo: str, scenario: str, episodes: int
               ) -> tuple[float, float, int]:
    """CPU and wall seconds of ``pe-mujoco train`` (``episodes``, defaults otherwise) in a
    child running the checkout ``root``, and the gradient updates it made."""
    with tempfile.TemporaryDirectory(prefix="bench-update-") as tmp:
        out_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", _cli_module(root), "train", "--out", str(out_dir),
               "--algo", algo, "--scenario", scenario, "--episodes", str(episodes),
               "--no-progress", "--no-tensorboard", "--torch-threads", "1"]
        cpu0, start = _children_cpu(), time.perf_counter()
        out = subprocess.run(cmd, env=_child_env(root), cwd=root, capture_output=True,
                             text=True, check=False)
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
    if not (other / "pe_mujoco" / "__init__.py").is_file() \
            or not (other / "pyproject.toml").is_file():
        raise SystemExit(f"--against {args.against}: no pe_mujoco/ package there (a checkout's "
                         f"root holds pe_mujoco/ and pyproject.toml)")
    roots = {"this": HERE, "other": other}
    print(machine_header("update", machine_now()))
    print(f"{args.algo} on {args.scenario}, torch threads 1; this = {HERE}, other = {other}; "
          f"medians of alternated runs\n", flush=True)
    rows, goals = [], []
    load0 = _load()
    chunks = update_ms(roots, args.algo, args.scenario, args.updates, args.chunks)
    ms = {side: [c["ms_per_update"] for c in chunks[side]] for side in roots}
    this_ms, other_ms = (median(ms[side]) for side in ("this", "other"))
    # Each chunk's ratio to the other side's chunk right after it: the load of that moment
    # cancels; their median is the judged figure.
    pairs = sorted(a / b for a, b in zip(ms["this"], ms["other"], strict=True))
    ratio = median(pairs)
    # The floor: this side's products alone against the other's whole update, per chunk pair.
    floor_pairs = sorted(c["products_ms"] / b for c, b in zip(chunks["this"], ms["other"],
                                                               strict=True))
    products = {side: (median(c["products_ms"] for c in chunks[side]),
                       chunks[side][0]["products"]) for side in roots}
    print(f"  update alone: {args.chunks} chunks of {args.updates} updates per side, "
          f"this / other per chunk pair {pairs[0]:.2f}-{pairs[-1]:.2f}, median {ratio:.3f}",
          flush=True)
    rows.append(["update alone (CPU ms/update)", f"{this_ms:.3f}", f"{other_ms:.3f}",
                 f"{ratio:.3f}", f"{min(load0, _load()):.1f}-{max(load0, _load()):.1f}"])
    rows.append([f"  its matrix products alone ({products['this'][1]} / "
                 f"{products['other'][1]} per update)", f"{products['this'][0]:.3f}",
                 f"{products['other'][0]:.3f}", f"{median(floor_pairs):.3f}", ""])
    print(f"  matrix products alone: this side's, replayed on tensors of the same sizes, "
          f"{median(floor_pairs):.3f} of the other's whole update: no update doing the same "
          f"products with this BLAS gets below that ratio", flush=True)
    goals.append(goal(f"{args.algo}: update time, this / other", ratio, GOAL,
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
