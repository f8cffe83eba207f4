"""``pe-mujoco bench bodies``: the holonomic bodies against the wheeled robots.

Speed: grid steps/s of one arena of each body on ``paper`` (random moves, resets included),
in both conflict modes, in chunks that alternate between the bodies so both see the same
machine load; the best chunk of each is kept, and their ratio is judged against nothing (a
wheeled robot needs more substeps per grid step, DESIGN §5).

Reach: the share of commanded moves after which the agent's cell (what the discretisation
layer reads) is the commanded one, per body, conflict mode and physics profile. A commanded
move is, in reserve mode, every move the referee accepted (pursuers and each evader's final
cell); in physics mode, every move into a cell that was free at the start of the step and
that no other agent asked for (moves into walls, obstacles, held or contested cells are
decided by collisions, not by the body's ability to move). ``--budget`` repeats it for the
robots at other numbers of substeps: the grid-step time budget.

Crowd: the robots under the ``harsh`` profile on ``dense-15`` with 20 static obstacles
(``bench_realism.bench_crowd``). Goals (counts, judged): every commanded move of the robots
reaches its cell in reserve mode under the ideal profile; in the crowd no MuJoCo warning, no
shared cell, penetration < 0.1 cell.

``--doc FILE`` writes the budget, reach and crowd tables into the blocks of a Markdown file
marked ``<!-- bench-bodies:NAME:start -->`` ... ``<!-- bench-bodies:NAME:end -->``
(``docs/DESIGN.md`` §5.2 holds them); ``doc_blocks`` makes them from a report's JSON.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..commands.output import format_table, write_json
from ..config import ConfigError, make_scenario
from ..files import atomic_write_text
from ..grid.rules import FREE
from ..physics.backend import MujocoBackend
from ..physics.config import BODIES, CONFLICT_MODES, DEFAULT_SUBSTEPS, PhysicsConfig
from ..physics.profiles import PHYSICS_PROFILES
from .goals import goal, goal_table, scenario_names, start_bench
from .physics import time_grid_steps
from .realism import bench_crowd, crowd_goals, shared_cells

DOC_BLOCKS = ("budget", "reach", "crowd")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=40, help="grid steps per timing chunk")
    parser.add_argument("--rounds", type=int, default=3, help="alternating chunks per body")
    parser.add_argument("--reach-steps", type=int, default=300,
                        help="grid steps per reach measurement (0: skip it)")
    parser.add_argument("--profiles", default=",".join(PHYSICS_PROFILES),
                        help="comma-separated physics profiles of the reach table "
                             f"(default: {','.join(PHYSICS_PROFILES)})")
    parser.add_argument("--budget", default="",
                        help="comma-separated substeps at which to measure the robots' reach "
                             "(ideal profile), e.g. 150,200,250,300")
    parser.add_argument("--scenarios", default="paper,dense-15",
                        help="presets of the reach and budget tables (default: paper,dense-15)")
    parser.add_argument("--crowd-steps", type=int, default=2000,
                        help="steps of the robots' harsh crowd check per mode (0: skip it)")
    parser.add_argument("--doc", default=None,
                        help="also write the tables into this Markdown file's bench-bodies "
                             "blocks (e.g. docs/DESIGN.md)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="also write the report as JSON ('-': stdout)")


def bench_speed(conflicts: str, steps: int, rounds: int, seed: int) -> dict[str, Any]:
    """Best-chunk grid steps/s of each body on ``paper`` and the holonomic / diffdrive ratio."""
    sc = make_scenario("paper")
    backends = {body: MujocoBackend(sc, 1, conflicts=conflicts, body=body) for body in BODIES}
    rng = np.random.default_rng(seed)
    for backend in backends.values():
        backend.reset(seeds=[seed])
        time_grid_steps(backend, rng.integers(0, 5, size=(3, 1, sc.n_pursuers)))  # warm-up, JIT
    best = {body: float("inf") for body in BODIES}
    for r in range(rounds):
        acts = rng.integers(0, 5, size=(steps, 1, sc.n_pursuers))
        # Alternate which body goes first, so a burst of load does not favour one.
        for body in (BODIES if r % 2 == 0 else BODIES[::-1]):
            best[body] = min(best[body], time_grid_steps(backends[body], acts) / steps)
    for backend in backends.values():
        backend.close()
    row: dict[str, Any] = {"scenario": "paper", "conflicts": conflicts}
    for body in BODIES:
        row[body] = {"substeps": backends[body].config.substeps,
                     "steps_per_s": 1.0 / best[body]}
    row["ratio"] = best["diffdrive"] / best["holonomic"]
    return row


def commanded_moves(backend: MujocoBackend, cells_before: np.ndarray, occ_before: np.ndarray,
                    alive_before: np.ndarray, b: int = 0) -> tuple[int, int]:
    """(commanded moves, reached) of env ``b``'s last step (see the module docstring)."""
    P = backend.scenario.n_pursuers
    targets = np.rint(backend.arenas[b].targets).astype(np.int64)
    cells = backend.cells[b]
    live = np.concatenate([np.ones(P, np.bool_), alive_before[b] & backend.alive[b]])
    moved = live & (targets != cells_before[b]).any(axis=1)
    if backend.config.conflicts == "physics":
        W, H = backend.scenario.width, backend.scenario.height
        inside = ((targets >= 0) & (targets < (W, H))).all(axis=1)
        free = np.zeros(len(targets), np.bool_)
        free[inside] = occ_before[b][targets[inside, 0], targets[inside, 1]] == FREE
        _, which, counts = np.unique(targets, axis=0, return_inverse=True, return_counts=True)
        moved &= free & (counts[which.ravel()] == 1)
    reached = moved & (cells == targets).all(axis=1)
    return int(moved.sum()), int(reached.sum())


def bench_reach(scenario: str, body: str, conflicts: str, steps: int, seed: int,
                **options: Any) -> dict[str, Any]:
    """Reach share of random moves over ``steps`` grid steps (resets included), with the
    MuJoCo warnings, shared cells and deepest penetration seen on the way."""
    sc = make_scenario(scenario)
    backend = MujocoBackend(sc, 1, conflicts=conflicts, body=body, **options)
    backend.reset(seeds=[seed])
    rng = np.random.default_rng(seed)
    moves = reached = shared = warnings = 0
    deepest = 0.0
    for _ in range(steps):
        before = backend.cells.copy(), backend.occ.copy(), backend.alive.copy()
        out = backend.step(rng.integers(0, 5, size=(1, sc.n_pursuers)))
        n, k = commanded_moves(backend, *before)
        moves, reached = moves + n, reached + k
        diag = backend.diagnostics()
        deepest = max(deepest, float(diag["max_penetration"][0]))
        shared += shared_cells(backend) > 0
        if out.terminated[0] or out.truncated[0]:
            warnings += int(diag["mujoco_warnings"][0])
            backend.reset()
    warnings += int(backend.diagnostics()["mujoco_warnings"][0])
    substeps = backend.config.substeps
    backend.close()
    return {"scenario": scenario, "body": body, "conflicts": conflicts, "substeps": substeps,
            **options, "steps": steps, "moves": moves, "reached": reached,
            "reach": reached / moves if moves else None,
            "mujoco_warnings": warnings, "shared_cell_steps": shared,
            "max_penetration": deepest}


def _names(text: str, allowed: tuple[str, ...], flag: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    for name in names:
        if name not in allowed:
            raise ValueError(f"{flag}: {name!r} is not one of {allowed}")
    return names


def _budget(text: str) -> list[int]:
    try:
        values = [int(s) for s in text.split(",") if s.strip()]
    except ValueError as err:
        raise ValueError(f"--budget must be comma-separated integers, got {text!r}") from err
    if any(v < 1 for v in values):
        raise ValueError(f"--budget values must be >= 1, got {text!r}")
    return values


def _share(reach: float | None) -> str:
    return "-" if reach is None else f"{100 * reach:.1f} %"


def _reach_rows(rows: list[dict[str, Any]], key: str) -> list[list[str]]:
    return [[r["scenario"], r[key], r["conflicts"], str(r["substeps"])]
            + (["refused", "", "", "", ""] if "refused" in r else
               [str(r["moves"]), _share(r["reach"]), str(r["mujoco_warnings"]),
                str(r["shared_cell_steps"]), f"{r['max_penetration']:.3f}"]) for r in rows]


def goals(report: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for r in report["reach"]:
        if (r["body"], r["conflicts"], r["physics_profile"]) == ("diffdrive", "reserve",
                                                                  "ideal"):
            rows.append(goal(f"{r['scenario']} robots, reserve, ideal: moves short of their "
                             f"cell", r["moves"] - r["reached"], 0, "", "count", at_most=True))
    return rows + crowd_goals(report["crowd"], "robots' harsh crowd")


def _cells(rows: list[dict[str, Any]], key: Any) -> dict[Any, str]:
    return {key(r): ("refused" if "refused" in r else _share(r["reach"])) for r in rows}


def doc_blocks(report: dict[str, Any]) -> dict[str, str]:
    """Markdown tables of a report: reach against substeps (robots, ideal), reach per body
    and profile at the default substeps, the robots' harsh crowd."""
    blocks = {}
    columns = list(dict.fromkeys((r["scenario"], r["conflicts"]) for r in report["budget"]))
    if columns:
        cells = _cells(report["budget"], lambda r: (r["substeps"], r["scenario"],
                                                     r["conflicts"]))
        timestep = PhysicsConfig().timestep
        lines = ["| substeps (T) | " + " | ".join(f"{s} {m}" for s, m in columns) + " |",
                 "|---" * (len(columns) + 1) + "|"]
        for substeps in sorted({r["substeps"] for r in report["budget"]}):
            lines.append(f"| {substeps} ({substeps * timestep:g} s) | " + " | ".join(
                cells[(substeps, s, m)] for s, m in columns) + " |")
        blocks["budget"] = "\n".join(lines)
    if report["reach"]:
        columns = list(dict.fromkeys((r["scenario"], r["conflicts"]) for r in report["reach"]))
        cells = _cells(report["reach"], lambda r: (r["body"], r["physics_profile"],
                                                    r["scenario"], r["conflicts"]))
        lines = ["| body, profile | " + " | ".join(f"{s} {m}" for s, m in columns) + " |",
                 "|---" * (len(columns) + 1) + "|"]
        for body, profile in dict.fromkeys((r["body"], r["physics_profile"])
                                           for r in report["reach"]):
            lines.append(f"| {body} {profile} | " + " | ".join(
                cells[(body, profile, s, m)] for s, m in columns) + " |")
        blocks["reach"] = "\n".join(lines)
    if report["crowd"]:
        lines = ["| robots' harsh crowd | steps | MuJoCo warnings | shared-cell steps | "
                 "max penetration (cell) |", "|---|---|---|---|---|"]
        lines += [f"| {r['conflicts']} | {r['steps']:,} | {r['mujoco_warnings']} | "
                  f"{r['shared_cell_steps']} | {r['max_penetration']:.3f} |"
                  for r in report["crowd"]]
        blocks["crowd"] = "\n".join(lines)
    return blocks


def block_pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- bench-bodies:{name}:start -->\n)(.*?)(<!-- "
                      rf"bench-bodies:{name}:end -->)", re.S)


def write_doc(path: str | Path, blocks: dict[str, str]) -> None:
    """Replace each block of ``path`` that ``blocks`` holds (an error if its markers are
    missing)."""
    target = Path(path)
    text = target.read_text(encoding="utf-8")
    for name, body in blocks.items():
        pattern = block_pattern(name)
        if not pattern.search(text):
            raise ValueError(f"--doc {str(path)!r} has no bench-bodies:{name} block")
        text = pattern.sub(lambda m, body=body: m.group(1) + body + "\n" + m.group(3), text)
    atomic_write_text(target, text)


def run(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.rounds < 1 or args.reach_steps < 0 or args.crowd_steps < 0:
        raise ValueError("--steps and --rounds must be >= 1, --reach-steps and "
                         "--crowd-steps >= 0")
    profiles = _names(args.profiles, PHYSICS_PROFILES, "--profiles")
    budget = _budget(args.budget)
    scenarios = scenario_names(args.scenarios)
    machine, out = start_bench("bodies", args.json)
    report: dict[str, Any] = {"machine": machine, "default_substeps": DEFAULT_SUBSTEPS,
                              "speed": [], "reach": [], "budget": [], "crowd": []}
    for mode in CONFLICT_MODES:
        report["speed"].append(bench_speed(mode, args.steps, args.rounds, args.seed))
    print(format_table(
        ["paper", "holonomic substeps", "holonomic steps/s", "diffdrive substeps",
         "diffdrive steps/s", "diffdrive / holonomic time"],
        [[r["conflicts"], str(r["holonomic"]["substeps"]),
          f"{r['holonomic']['steps_per_s']:.0f}", str(r["diffdrive"]["substeps"]),
          f"{r['diffdrive']['steps_per_s']:.1f}", f"{r['ratio']:.1f}x"]
         for r in report["speed"]]), file=out, flush=True)
    header = ["scenario", "", "conflicts", "substeps", "moves", "reached", "warnings",
              "shared-cell steps", "max penetration"]
    if args.reach_steps:
        for name in scenarios:
            for profile in profiles:
                for body in BODIES:
                    for mode in CONFLICT_MODES:
                        row = bench_reach(name, body, mode, args.reach_steps, args.seed,
                                          physics_profile=profile)
                        row["label"] = f"{body} {profile}"
                        report["reach"].append(row)
        print("\n" + format_table(["scenario", "body, profile", *header[2:]],
                                  _reach_rows(report["reach"], "label")), file=out, flush=True)
    if budget and args.reach_steps:
        for name in scenarios:
            for mode in CONFLICT_MODES:
                for substeps in budget:
                    try:
                        row = bench_reach(name, "diffdrive", mode, args.reach_steps,
                                          args.seed, substeps=substeps)
                    except ConfigError as err:  # too few substeps for a robot's move
                        row = {"scenario": name, "conflicts": mode, "substeps": substeps,
                               "refused": str(err)}
                    row["label"] = "diffdrive ideal"
                    report["budget"].append(row)
                    print(f"  budget {name} {mode} substeps={substeps}: "
                          f"{_share(row.get('reach'))}", file=out, flush=True)
        print("\n" + format_table(["scenario", "body, profile", *header[2:]],
                                  _reach_rows(report["budget"], "label")), file=out)
    if args.crowd_steps:
        for mode in CONFLICT_MODES:
            report["crowd"].append(bench_crowd(mode, args.crowd_steps, args.seed,
                                               body="diffdrive"))
        print("\n" + format_table(
            ["robots' harsh crowd", "steps", "episodes", "warnings", "shared-cell steps",
             "max penetration"],
            [[r["conflicts"], str(r["steps"]), str(r["episodes"]), str(r["mujoco_warnings"]),
              str(r["shared_cell_steps"]), f"{r['max_penetration']:.3f}"]
             for r in report["crowd"]]), file=out)
    report["goals"] = goals(report)
    if report["goals"]:
        print("\n" + goal_table(report["goals"]), file=out)
    if args.json:
        write_json(args.json, report)
    if args.doc:
        write_doc(args.doc, doc_blocks(report))
    return 0
