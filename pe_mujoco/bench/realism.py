"""``pe-mujoco bench realism``: the cost of each imperfection of DESIGN §5.1, and the crowd check.

Cost: grid steps/s of one arena (``backend.step`` plus the observation, as a policy sees it)
with each realism field alone at its ``harsh`` value, with every field on (the ``harsh``
profile, with each floor-friction model), against the ideal arena, in chunks that alternate
between the two configurations so both see the same machine load; the best chunk of each
is kept. Goal: every feature on <= 1.3x the ideal arena (a ratio, judged).

Crowd: the ``harsh`` profile on ``dense-15`` with 20 static obstacles for 2,000 steps of
random moves per body and conflict mode: MuJoCo warnings, steps where two agents share a
cell or an agent stands on an obstacle, and the deepest penetration (goals 0, 0, < 0.1 cell).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..commands.output import format_table, write_json
from ..config import make_scenario
from ..envs.core import GameFront
from ..grid.rules import is_obstacle
from ..physics.config import CONFLICT_MODES
from ..physics.profiles import PROFILES, REALISM_FIELDS
from .goals import goal, goal_table, start_bench
from .physics import time_grid_steps

GOAL_ALL_ON = 1.3
GOAL_PENETRATION = 0.1
HARSH = PROFILES["harsh"]
PAIRED = {"push_rate": "push_impulse", "weak_actuator_prob": "weak_actuator_gain"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper", help="preset of the cost timing")
    parser.add_argument("--modes", default=",".join(CONFLICT_MODES),
                        help="comma-separated conflict modes (default: reserve,physics)")
    parser.add_argument("--steps", type=int, default=100, help="grid steps per chunk")
    parser.add_argument("--rounds", type=int, default=5, help="alternating chunks per side")
    parser.add_argument("--crowd-steps", type=int, default=2000,
                        help="steps of the crowd check (0: skip it)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="also write the report as JSON ('-': stdout)")


def single_fields() -> dict[str, dict[str, Any]]:
    """Each imperfection alone at its ``harsh`` value (a rate with its impulse, a
    probability with its gain)."""
    out = {}
    for name in REALISM_FIELDS:
        if name in PAIRED.values() or HARSH[name] == PROFILES["ideal"][name]:
            continue
        options = {name: HARSH[name]}
        if name in PAIRED:
            options[PAIRED[name]] = HARSH[PAIRED[name]]
        out[name] = options
    return out


def bench_cost(scenario: str, mode: str, options: dict[str, Any], steps: int, rounds: int,
               seed: int) -> float:
    """Best-chunk time of ``options`` over the ideal arena's, alternating chunks."""
    sc = make_scenario(scenario)
    fronts = [GameFront(sc, "mujoco", 1, {"conflicts": mode, **o}) for o in ({}, options)]
    rng = np.random.default_rng(seed)
    for front in fronts:
        front.backend.reset(seeds=[seed])
        time_grid_steps(front.backend, rng.integers(0, 5, size=(10, 1, sc.n_pursuers)),
                        front.observe)  # warm-up, JIT
    best = [float("inf"), float("inf")]
    for r in range(rounds):
        acts = rng.integers(0, 5, size=(steps, 1, sc.n_pursuers))
        for side in ((0, 1) if r % 2 == 0 else (1, 0)):
            elapsed = time_grid_steps(fronts[side].backend, acts, fronts[side].observe)
            best[side] = min(best[side], elapsed / steps)
    for front in fronts:
        front.close()
    return best[1] / best[0]


def shared_cells(backend, b: int = 0) -> int:
    """Cells held by two live agents, plus agents on an obstacle, in env ``b``."""
    cells = [tuple(c) for c in backend.pursuers[b]]
    cells += [tuple(c) for c, live in zip(backend.evaders[b], backend.alive[b], strict=True)
              if live]
    on_obstacle = sum(is_obstacle(int(backend.occ[b, x, y])) for x, y in cells)
    return len(cells) - len(set(cells)) + on_obstacle


def bench_crowd(mode: str, steps: int, seed: int, **options: Any) -> dict[str, Any]:
    """The ``harsh`` arena crowded: warnings, shared cells, deepest penetration."""
    sc = make_scenario("dense-15", n_static_obstacles=20)
    front = GameFront(sc, "mujoco", 1, {"conflicts": mode, "physics_profile": "harsh",
                                        **options})
    backend = front.backend
    backend.reset(seeds=[seed])
    rng = np.random.default_rng(seed)
    warnings = shared = episodes = 0
    deepest = 0.0
    for _ in range(steps):
        out = backend.step(rng.integers(0, 5, size=(1, sc.n_pursuers)))
        diag = backend.diagnostics()
        deepest = max(deepest, float(diag["max_penetration"][0]))
        shared += shared_cells(backend) > 0
        if out.terminated[0] or out.truncated[0]:
            warnings += int(diag["mujoco_warnings"][0])
            episodes += 1
            backend.reset()
    warnings += int(backend.diagnostics()["mujoco_warnings"][0])
    front.close()
    return {"conflicts": mode, **options, "steps": steps, "episodes": episodes,
            "mujoco_warnings": warnings, "shared_cell_steps": shared,
            "max_penetration": deepest}


def goals(report: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for r in report["cost"]:
        if r["fields"] == "all (harsh)":
            rows.append(goal(f"{r['conflicts']}: every feature on ({r['floor']} floor) / "
                             f"ideal", r["ratio"], GOAL_ALL_ON, "x", "ratio", at_most=True))
    return rows + crowd_goals(report["crowd"], "crowd")


def crowd_goals(crowds: list[dict[str, Any]], what: str) -> list[dict[str, Any]]:
    """The goals of ``bench_crowd`` results: no warning, no shared cell, shallow contacts."""
    rows = []
    for r in crowds:
        where = f"{what} {r['conflicts']}"
        rows.append(goal(f"{where}: MuJoCo warnings", r["mujoco_warnings"], 0, "", "count",
                         at_most=True))
        rows.append(goal(f"{where}: steps with a shared cell", r["shared_cell_steps"], 0, "",
                         "count", at_most=True))
        rows.append(goal(f"{where}: max penetration", r["max_penetration"], GOAL_PENETRATION,
                         "cell", "count", at_most=True))
    return rows


def run(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.rounds < 1 or args.crowd_steps < 0:
        raise ValueError("--steps and --rounds must be >= 1, --crowd-steps >= 0")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    for mode in modes:
        if mode not in CONFLICT_MODES:
            raise ValueError(f"--modes: unknown conflict mode {mode!r}; allowed: "
                             f"{list(CONFLICT_MODES)}")
    make_scenario(args.scenario)
    machine, out = start_bench("realism", args.json)
    report: dict[str, Any] = {"machine": machine, "scenario": args.scenario, "cost": [],
                              "crowd": []}
    cases = []
    for name, options in single_fields().items():
        cases.append((name, "coulomb", options))
        if name == "floor_friction":  # the cheap model beside the exact one
            cases.append((name, "viscous", {**options, "floor_friction_model": "viscous"}))
    cases += [("all (harsh)", model, {"physics_profile": "harsh",
                                      "floor_friction_model": model})
              for model in ("coulomb", "viscous")]
    for mode in modes:
        for name, floor, options in cases:
            ratio = bench_cost(args.scenario, mode, options, args.steps, args.rounds,
                               args.seed)
            report["cost"].append({"conflicts": mode, "fields": name, "floor": floor,
                                   "ratio": ratio})
            print(f"  {mode:8s} {name:22s} {floor:8s} {ratio:5.2f}x", file=out, flush=True)
    if args.crowd_steps:
        for mode in modes:
            report["crowd"].append(bench_crowd(mode, args.crowd_steps, args.seed))
    report["goals"] = goals(report)
    print("\n" + format_table(["conflicts", "fields", "floor", "time / ideal"],
                              [[r["conflicts"], r["fields"], r["floor"], f"{r['ratio']:.2f}x"]
                               for r in report["cost"]]), file=out)
    if report["crowd"]:
        print("\n" + format_table(
            ["crowd", "steps", "episodes", "warnings", "shared-cell steps", "max penetration"],
            [[r["conflicts"], r["steps"], r["episodes"], r["mujoco_warnings"],
              r["shared_cell_steps"], f"{r['max_penetration']:.3f}"]
             for r in report["crowd"]]), file=out)
    print("\n" + goal_table(report["goals"]), file=out)
    if args.json:
        write_json(args.json, report)
    return 0
