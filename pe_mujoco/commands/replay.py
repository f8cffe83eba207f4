"""``pe-mujoco replay``: one episode as an interactive page in the browser (docs/replay.md).

Writes one self-contained HTML file (the trace, the script and the style inline: it opens
from disk, with no server and no network request): the arena from above at
``--frames-per-step`` frames per grid step, a scrubber, play/pause, step and speed, each
pursuer's weighted forces and their sum, the weights panel with a cursor, and on a click a
pursuer's observation, weights, forces and move. ``--compare B`` plays a second policy, or
the same policy on another backend (``grid``, ``mujoco``, ``mujoco:PROFILE``), on the same
seed under the same scrubber. ``--json`` writes the trace alone.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..config import PRESETS, make_scenario
from ..envs.backends import BACKENDS
from .arguments import parse_backend_options, parse_set_overrides, positive_int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("policy", nargs="?", metavar="POLICY|RUN",
                        help="pursuit-only, equal-weights, random, encircle, or a trained "
                             "run directory")
    parser.add_argument("--scenario", default="paper",
                        help=f"scenario preset, one of {', '.join(sorted(PRESETS))} "
                             "(default paper)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE",
                        help="override a scenario field (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument("--steps", type=positive_int, default=None,
                        help="at most this many grid steps (default: the scenario's max_steps)")
    parser.add_argument("--backend", choices=list(BACKENDS), default="mujoco")
    parser.add_argument("--backend-option", action="append", metavar="KEY=VALUE",
                        help="MuJoCo backend option, e.g. conflicts=physics (repeatable)")
    parser.add_argument("--frames-per-step", type=positive_int, default=5, metavar="N",
                        help="positions per grid step (default 5), taken inside the step "
                             "on the arena, as the videos sample it")
    parser.add_argument("--compare", metavar="B",
                        help="a second policy, or the same policy on another backend "
                             "(grid, mujoco or mujoco:PROFILE), on the same seed")
    parser.add_argument("--json", action="store_true",
                        help="write the trace alone as JSON (a list of two with --compare)")
    parser.add_argument("--out", required=True, help="episode.html (or trace.json with --json)")


def check_out(out: str) -> Path:
    path = Path(out)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"--out {out!r}: directory {str(path.parent)!r} does not exist")
    return path


def plan(args: argparse.Namespace) -> list[tuple[str, str, dict[str, Any], str]]:
    """(policy, backend, options, label) of each side of the page."""
    from .render import parse_side

    if not args.policy:
        raise ValueError("POLICY|RUN is missing: give pursuit-only, equal-weights, random, "
                         "encircle or a trained run directory")
    options = parse_backend_options(args.backend_option)
    first_options = options if args.backend == "mujoco" else {}
    label = args.backend if args.backend == "grid" else parse_side("mujoco", options)[2]
    sides = [(args.policy, args.backend, first_options, label)]
    if args.compare is not None:
        name = args.compare.partition(":")[0]
        if name in BACKENDS:
            try:
                backend, side_options, side_label = parse_side(args.compare, options)
            except ValueError as err:
                raise ValueError(str(err).replace("--compare-backends", "--compare")) from None
            sides.append((args.policy, backend, side_options, side_label))
        else:
            sides.append((args.compare, args.backend, first_options, label))
    return sides


def run(args: argparse.Namespace) -> int:
    from ..algos import make_policy
    from ..files import atomic_write_text
    from ..physics.config import PhysicsConfig
    from ..replay.page import replay_html
    from ..replay.trace import record_replay

    if args.scenario not in PRESETS:
        raise ValueError(f"--scenario: unknown preset {args.scenario!r}; allowed: "
                         f"{', '.join(sorted(PRESETS))}")
    path = check_out(args.out)
    sides = plan(args)
    scenario = make_scenario(args.scenario, **parse_set_overrides(args.set))
    traces = []
    for spec, backend, options, label in sides:
        if backend == "mujoco":
            substeps = PhysicsConfig.from_options(**options).substeps
            if args.frames_per_step > substeps:
                raise ValueError(f"--frames-per-step must be at most the arena's substeps "
                                 f"per grid step ({substeps}), got {args.frames_per_step}")
        try:
            policy = make_policy(spec, scenario, seed=args.seed)
        except ValueError as err:
            flag = "--compare" if spec is args.compare else "POLICY|RUN"
            raise ValueError(f"{flag}: {err}") from None
        traces.append(record_replay(policy, scenario, args.scenario, args.seed, args.steps,
                                    backend, options, args.frames_per_step, label))
    if args.json:
        data = traces[0] if len(traces) == 1 else traces
        atomic_write_text(path, json.dumps(data, separators=(",", ":")) + "\n")
    else:
        atomic_write_text(path, replay_html(traces))
    for t in traces:
        m = t["meta"]
        print(f"{m['policy']} on {m['label']}: {m['outcome']}, {m['captured']}/"
              f"{m['n_evaders']} captured in {m['steps']} steps", file=sys.stderr)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.3f} MB)")
    return 0
