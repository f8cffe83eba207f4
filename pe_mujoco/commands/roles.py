"""``pe-mujoco roles POLICY...``: which head dominates in which situation.

Plays each policy's noise-free evaluation episodes (``role_situations.situation_weights``)
and prints one row per policy and situation (no evader within r_s, one visible, one
adjacent, and all pursuer-steps): the share of pursuer-steps, the mean weight of every
head (the dominant head starred) and the head that is most often the largest weight with
how often. ``--json`` writes the same numbers with every head's share of largest weights.
"""

from __future__ import annotations

import argparse
from typing import Any

from .arguments import add_examples, add_per_policy_arguments, load_policies, played_scenario
from .output import format_table, print_per_policy

ROWS = ("none", "visible", "adjacent", "all")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_examples(
        parser,
        "pe-mujoco roles runs/mh-s0 pursuit-only --scenario paper --episodes 200",
        "pe-mujoco roles runs/mh-plus-s0 runs/mh-s0 --scenario surround-k3 --json roles.json")
    add_per_policy_arguments(parser, "a trained run directory, a checkpoint or a heuristic "
                                     "(pursuit-only, equal-weights; policies without role "
                                     "weights get no rows)")


def roles_table(results: list[dict[str, Any]]) -> str:
    """One row per policy and situation; a column per head of any policy ("-" where a
    policy has no such head), the largest mean starred."""
    heads: list[str] = []
    for r in results:
        heads += [h for h in r.get("heads") or () if h not in heads]
    header = ["policy", "situation", "pursuer-steps", *heads, "most often largest"]
    rows = []
    for r in results:
        if r.get("situations") is None:
            rows.append([r["policy"], "(no role weights)", "-", *("-" for _ in heads), "-"])
            continue
        total = r["pursuer_steps"]
        for name in ROWS:
            row = r["situations"][name]
            n = row["pursuer_steps"]
            cells = [r["policy"], name, f"{n} ({100 * n / max(total, 1):.1f}%)"]
            for h in heads:
                mean = row["mean_weights"].get(h)
                cells.append("-" if mean is None else
                             f"{mean:.3f}" + ("*" if h == row["dominant"] else " "))
            if n:
                share = row["largest_share"]
                top = max(share, key=share.get)
                cells.append(f"{top} ({100 * share[top]:.0f}%)")
            else:
                cells.append("-")
            rows.append(cells)
    return format_table(header, rows)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.roles import situation_weights

    overrides, options, scenario = played_scenario(args)
    results = []
    for policy in load_policies(args.policies, scenario):
        found = situation_weights(policy, scenario, episodes=args.episodes, seeds=args.seeds,
                                  backend=args.backend, num_envs=args.num_envs, **options)
        results.append(found if found is not None else
                       {"policy": policy.name, "heads": None, "situations": None})
    print_per_policy(args, overrides, "mean weight per head (* the dominant head)",
                     roles_table(results), results)
    return 0
