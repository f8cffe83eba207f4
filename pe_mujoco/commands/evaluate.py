"""``pe-mujoco evaluate``: heuristics or trained runs on the evaluation seeds (DESIGN §2).

One row per ``--policy`` in a table of success rate (95 % Wilson interval), avg reward,
steps to capture and invalid-move rate; ``--json`` writes the same numbers.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from ..evaluation.episodes import EvalResult, evaluate
from .arguments import (
    add_episode_arguments,
    add_examples,
    add_scenario_arguments,
    load_policies,
    played_scenario,
    positive_int,
)
from .output import format_table, write_json

DEFAULT_POLICIES = ("pursuit-only", "equal-weights", "random")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_examples(
        parser,
        "pe-mujoco evaluate --policy pursuit-only --scenario paper --episodes 1000",
        "pe-mujoco evaluate --policy pursuit-only --policy equal-weights --json out.json",
        "pe-mujoco evaluate runs/mhddpg-seed0 --scenario dense-15",
        "pe-mujoco evaluate --policy random --set n_pursuers=15 --seeds validation")
    parser.add_argument("run_dir", nargs="?", metavar="RUN_DIR",
                        help="a trained run directory (same as --policy RUN_DIR)")
    parser.add_argument("--policy", action="append", metavar="SPEC",
                        help="a heuristic (pursuit-only, equal-weights, random, encircle) or a run "
                             "directory; repeat to compare (default: all three heuristics)")
    add_scenario_arguments(parser)
    parser.add_argument("--episodes", type=positive_int, default=1000,
                        help="evaluation episodes per policy (default: 1000)")
    add_episode_arguments(parser)
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the random policy's generator and of encircle's wander "
                             "headings (default: 0)")
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="also write the results as JSON to PATH ('-' = stdout, then the "
                             "table goes to stderr)")
    parser.add_argument("--per-episode", action="store_true",
                        help="include per-episode success, steps and reward in the JSON")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _fmt(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def results_table(results: list[EvalResult]) -> str:
    """One row per policy: the DESIGN §2 metrics and the wall time."""
    header = ["policy", "success", "95% CI", "avg reward", "steps to capture", "invalid",
              "episodes", "time s"]
    rows = []
    for r in results:
        lo, hi = r.success_ci95
        steps = ("-" if r.steps_to_capture_mean is None
                 else f"{r.steps_to_capture_mean:.1f} ± {r.steps_to_capture_std:.1f}")
        rows.append([r.policy, f"{100 * r.success_rate:.1f}%", f"[{100 * lo:.1f}, {100 * hi:.1f}]",
                     f"{r.avg_reward_mean:.3f} ± {r.avg_reward_std:.3f}", steps,
                     f"{100 * r.invalid_move_rate:.2f}%", str(r.episodes),
                     _fmt(r.wall_time_s, 2)])
    return format_table(header, rows)


def trained_on_lines(specs: list[str], backend: str, options: dict[str, Any]) -> list[str]:
    """What each trained run of ``specs`` was trained on, beside what it is evaluated on
    (heuristics have no line)."""
    from ..algos.runs import training_record
    from .train import backend_text

    lines = []
    for spec in specs:
        record = training_record(spec)
        if record is None:
            continue
        run = record.get("run", {})
        init = record.get("init_from")
        lines.append(f"{spec}: trained on backend "
                     f"{backend_text(run.get('backend', 'grid'), run.get('backend_options', {}))}"
                     f"{', fine-tuned from ' + init['path'] if init else ''}; evaluated on "
                     f"backend {backend_text(backend, options)}")
    return lines


def run(args: argparse.Namespace) -> int:
    specs = list(args.policy or [])
    if args.run_dir:
        specs.append(args.run_dir)
    if not specs:
        specs = list(DEFAULT_POLICIES)
    overrides, options, scenario = played_scenario(args)
    results = []
    start = time.perf_counter()
    for policy in load_policies(specs, scenario, "--policy", seed=args.seed):
        results.append(evaluate(policy, scenario, episodes=args.episodes, backend=args.backend,
                                seeds=args.seeds, num_envs=args.num_envs,
                                progress=not args.no_progress, **options))
    total = time.perf_counter() - start
    table_out = sys.stderr if args.json == "-" else sys.stdout
    title = (f"scenario {args.scenario}" + (f" {overrides}" if overrides else "")
             + f", backend {args.backend}, {args.seeds} seeds "
               f"{results[0].first_seed}..{results[0].first_seed + args.episodes - 1}")
    print(title, file=table_out)
    for line in trained_on_lines(specs, args.backend, options):
        print(line, file=table_out)
    print(results_table(results), file=table_out)
    print(f"total {total:.2f} s", file=table_out)
    if args.json:
        write_json(args.json, {
            "scenario_preset": args.scenario, "overrides": overrides, "backend": args.backend,
            "seeds": args.seeds, "episodes": args.episodes,
            "results": [r.to_dict(per_episode=args.per_episode) for r in results]})
    return 0
