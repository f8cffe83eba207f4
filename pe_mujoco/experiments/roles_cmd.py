"""``pe-mujoco roles POLICY...``: which head dominates in which situation.

Plays each policy's noise-free evaluation episodes (``role_situations.situation_weights``)
and prints one row per policy and situation (no evader within r_s, one visible, one
adjacent, and all pursuer-steps): the share of pursuer-steps, the mean weight of every
head (the dominant head starred) and the head that is most often the largest weight with
how often. ``--json`` writes the same numbers with every head's share of largest weights.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..config import SCENARIO_FIELDS, ConfigError, make_scenario
from .arguments import (
    add_episode_arguments,
    add_examples,
    add_scenario_arguments,
    parse_backend_options,
    parse_set_overrides,
    positive_int,
)
from .output import format_table, write_json

ROWS = ("none", "visible", "adjacent", "all")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_examples(
        parser,
        "pe-mujoco roles runs/mh-s0 pursuit-only --scenario paper --episodes 200",
        "pe-mujoco roles runs/mh-plus-s0 runs/mh-s0 --scenario surround-k3 --json roles.json")
    parser.add_argument("policies", nargs="+", metavar="POLICY",
                        help="a trained run directory, a checkpoint or a heuristic "
                             "(pursuit-only, equal-weights; policies without role weights "
                             "get no rows)")
    add_scenario_arguments(parser)
    parser.add_argument("--episodes", type=positive_int, default=100,
                        help="evaluation episodes per policy (default: 100)")
    add_episode_arguments(parser)
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="also write the results as JSON to PATH ('-' = stdout, then the "
                             "table goes to stderr)")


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
    from ..algos import make_policy
    from ..role_situations import situation_weights

    overrides = parse_set_overrides(args.overrides)
    options = parse_backend_options(args.backend_options)
    clash = sorted(set(options) & set(SCENARIO_FIELDS))
    if clash:
        raise ConfigError(f"--backend-option {clash}: scenario fields go through --set")
    scenario = make_scenario(args.scenario, **overrides)
    policies = []
    for spec in args.policies:
        try:
            policies.append(make_policy(spec, scenario))
        except (ValueError, FileNotFoundError) as err:
            raise ValueError(f"POLICY {spec}: {err}") from err
    results = []
    for policy in policies:
        found = situation_weights(policy, scenario, episodes=args.episodes, seeds=args.seeds,
                                  backend=args.backend, num_envs=args.num_envs, **options)
        results.append(found if found is not None else
                       {"policy": policy.name, "heads": None, "situations": None})
    out = sys.stderr if args.json == "-" else sys.stdout
    print(f"scenario {args.scenario}" + (f" {overrides}" if overrides else "")
          + f", backend {args.backend}, {args.episodes} {args.seeds} episodes per policy; "
            "mean weight per head (* the dominant head)", file=out)
    print(roles_table(results), file=out)
    if args.json:
        write_json(args.json, {"scenario_preset": args.scenario, "overrides": overrides,
                               "backend": args.backend, "seeds": args.seeds,
                               "episodes": args.episodes, "results": results})
    return 0
