"""``pe-mujoco robustness POLICY... --scenario PRESET``: success against the strength of
each imperfection of the arena, alone, and under each physics profile (DESIGN §5.1).

Writes ``OUT/robustness.json`` (every body, perturbation, level and policy: success, its
Wilson 95 % interval, mean steps) after every measured level, so the same command resumes a
killed run, and ``OUT/robustness.png`` (``OUT/robustness-BODY.png`` per body when several).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..config import ConfigError, make_scenario
from ..study.robustness import (
    DEFAULT_BODIES,
    DEFAULT_EPISODES,
    PERTURBATIONS,
    PROFILE,
    ROBUSTNESS_JSON,
    bodies_of,
    check_bodies,
    check_perturbations,
    measure,
    strongest,
)
from .arguments import (
    add_examples,
    add_scenario_arguments,
    int_at_least,
    parse_set_overrides,
    positive_int,
)


def _table() -> str:
    rows = [f"  {name:<19} {', '.join(map(str, p.levels))}"
            + (f"  (with {', '.join(f'{k}={v}' for k, v in p.fixed.items())})" if p.fixed
               else "") for name, p in PERTURBATIONS.items()]
    return "\n".join(["perturbations (each a PhysicsConfig field) and their levels:", *rows,
                      "  plus the physics profiles ideal, realistic, harsh"])


LEVEL_COUNT = int_at_least(2, "the ideal arena and the strongest level")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_examples(
        parser,
        "pe-mujoco robustness pursuit-only equal-weights --scenario paper --episodes 20 "
        "--levels 3 --perturbations obs_noise,push_impulse --bodies holonomic",
        "pe-mujoco robustness runs/mhddpg-s0 pursuit-only --scenario paper --out robustness/",
        "pe-mujoco robustness pursuit-only --bodies diffdrive --episodes 10 --levels 3")
    parser.epilog += "\n\n" + _table()
    parser.add_argument("policies", nargs="+", metavar="POLICY",
                        help="a heuristic (pursuit-only, equal-weights, random, encircle), a run "
                             "directory or a checkpoint file")
    add_scenario_arguments(parser)
    parser.add_argument("--perturbations", default=None, metavar="A,B",
                        help="a comma list of the perturbations below (default: all)")
    parser.add_argument("--levels", type=LEVEL_COUNT, default=None, metavar="K",
                        help="keep K levels of each perturbation, the ideal arena and the "
                             "strongest included (default: every level of the table)")
    parser.add_argument("--bodies", default=",".join(DEFAULT_BODIES), metavar="A,B",
                        help=f"a comma list of the arena's bodies (default: "
                             f"{','.join(DEFAULT_BODIES)})")
    parser.add_argument("--episodes", type=positive_int, default=DEFAULT_EPISODES,
                        help=f"episodes per level and policy, on the evaluation seeds "
                             f"10000+i (default: {DEFAULT_EPISODES})")
    parser.add_argument("--num-envs", type=positive_int, default=None, metavar="N",
                        help="arenas stepped together (default: 16)")
    parser.add_argument("--out", default="robustness", metavar="DIR",
                        help=f"output folder: {ROBUSTNESS_JSON} (resumed if present) and the "
                             f"figures (default: robustness/)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _flagged(flag: str, check, text: str):
    try:
        return check(text.split(","))
    except ConfigError as err:
        raise ConfigError(f"{flag} {text}: {err}") from None


def _cells(per_policy: dict, policies: list[str]) -> list[str]:
    return [f"{100 * per_policy[p]['success_rate']:.1f}%" if p in per_policy else "-"
            for p in policies]


def run(args: argparse.Namespace) -> int:
    from ..report.robustness_figures import robustness_figure
    from .output import format_table

    perturbations = (None if args.perturbations is None else
                     _flagged("--perturbations", check_perturbations, args.perturbations))
    bodies = _flagged("--bodies", check_bodies, args.bodies)
    overrides = parse_set_overrides(args.overrides)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a file; give a folder")
    start = time.perf_counter()
    scenario = make_scenario(args.scenario, **overrides)
    data = measure(args.policies, scenario, args.scenario, out / ROBUSTNESS_JSON,
                   perturbations=perturbations, levels=args.levels, bodies=bodies,
                   episodes=args.episodes, num_envs=args.num_envs,
                   progress=not args.no_progress)
    wall = time.perf_counter() - start
    figures = []
    every_body = bodies_of(data)
    for body in every_body:
        name = "robustness.png" if len(every_body) == 1 else f"robustness-{body}.png"
        robustness_figure(data, body, out / name)
        figures.append(str(out / name))
        ideal = {r["policy"]: r for r in data["results"] if r["body"] == body
                 and r["perturbation"] == PROFILE and r["level"] == "ideal"}
        rows = [["ideal arena", *_cells(ideal, data["policies"])]]
        for perturbation, per_policy in strongest(data, body).items():
            level = next(iter(per_policy.values()))["level"]
            label = "profile" if perturbation == PROFILE else perturbation
            rows.append([f"{label} = {level}", *_cells(per_policy, data["policies"])])
        print(f"{body}: success at the strongest level, {data['scenario']}, "
              f"{data['episodes']} episodes per point")
        print(format_table(["level", *data["policies"]], rows))
    print(f"wrote {out / ROBUSTNESS_JSON}, {', '.join(figures)} in {wall:.1f} s", file=sys.stderr)
    return 0
