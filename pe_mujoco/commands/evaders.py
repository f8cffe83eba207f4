"""``pe-mujoco evaders POLICY...``: where each policy lets the evaders live.

Plays each policy's noise-free evaluation episodes (``evader_sides.evader_sides``) and
prints one row per policy: its success and the share of live evader-steps by the evader's
takeable sides (4: the open, 3: on a wall, 2: in a corner, on an open floor), with, under a
``k``-of-4 surround, the share of evader-steps on which a capture is possible at all.
``--json`` writes the same numbers.
"""

from __future__ import annotations

import argparse
from typing import Any

from .arguments import add_examples, add_per_policy_arguments, load_policies, played_scenario
from .output import format_table, print_per_policy

SIDE_COLUMNS = ((4, "4 sides (open)"), (3, "3 (wall)"), (2, "2 (corner)"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_examples(
        parser,
        "pe-mujoco evaders pursuit-only encircle herd --scenario surround-k4 --episodes 300",
        "pe-mujoco evaders runs/mh-plus-s0 --scenario surround-k3 --set memory=true "
        "--set stay_norm=0.5 --json sides.json")
    add_per_policy_arguments(parser, "a trained run directory, a checkpoint or a heuristic")


def sides_table(results: list[dict[str, Any]]) -> str:
    """One row per policy: success, evader-steps and their shares by takeable sides."""
    catchable = [r for r in results if r["catchable_share"] is not None]
    k = catchable[0]["scenario"]["k"] if catchable else None
    header = ["policy", "success", "evader-steps", *(name for _, name in SIDE_COLUMNS),
              "0-1", *([f"catchable (>= {k} sides)"] if catchable else [])]
    rows = []
    for r in results:
        share = r["share_by_sides"]
        cells = [r["policy"], f"{100 * r['success_rate']:.1f}%", str(r["evader_steps"]),
                 *(f"{100 * share[n]:.1f}%" for n, _ in SIDE_COLUMNS),
                 f"{100 * (share[0] + share[1]):.1f}%"]
        if catchable:
            cells.append(f"{100 * r['catchable_share']:.1f}%")
        rows.append(cells)
    return format_table(header, rows)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.sides import evader_sides

    overrides, options, scenario = played_scenario(args)
    results = [evader_sides(policy, scenario, episodes=args.episodes, seeds=args.seeds,
                            backend=args.backend, num_envs=args.num_envs, **options)
               for policy in load_policies(args.policies, scenario)]
    print_per_policy(args, overrides, "share of live evader-steps by the evader's takeable "
                     "sides", sides_table(results), results)
    return 0
