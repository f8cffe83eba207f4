"""``pe-mujoco bench bodies|env|physics|realism|replay|train|update``: throughput benchmarks,
one module each.

Each benchmark module exposes ``add_arguments(parser)`` and ``run(args)``. What every
benchmark prints the same way (the machine header, the goal table) lives in ``bench_goals``,
below the benchmarks, so that no benchmark imports this command.
"""

from __future__ import annotations

import argparse
from types import ModuleType

from ..bench import bodies as bench_bodies
from ..bench import env as bench_env
from ..bench import physics as bench_physics
from ..bench import realism as bench_realism
from ..bench import replay as bench_replay
from ..bench import train as bench_train
from ..bench import update as bench_update

# name -> (module, one-line help)
BENCHMARKS: dict[str, tuple[ModuleType, str]] = {
    "bodies": (bench_bodies, "holonomic bodies vs wheeled robots"),
    "env": (bench_env,
            "grid env steps/s (single, batched), 1,000 evaluation episodes, vs PettingZoo "
            "pursuit"),
    "physics": (bench_physics, "MuJoCo backend steps/s and parity"),
    "realism": (bench_realism, "cost of each physics imperfection, and the harsh arena crowded"),
    "replay": (bench_replay, "the replay page in headless Chromium: size, open and draw time"),
    "train": (bench_train, "training updates and env steps per second"),
    "update": (bench_update, "DDPG update and a 300-episode training against another checkout"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "benchmarks:\n" + "\n".join(
        f"  {name:<8} {text}" for name, (_, text) in BENCHMARKS.items()) + (
        "\n\n'pe-mujoco bench WHAT --help' lists the options of one benchmark.")
    parser.add_argument("what", choices=list(BENCHMARKS), metavar="WHAT",
                        help=f"which benchmark: {', '.join(BENCHMARKS)}")
    parser.add_argument("options", nargs=argparse.REMAINDER,
                        help="options of that benchmark")


def benchmark_parser(what: str) -> tuple[argparse.ArgumentParser, ModuleType]:
    """The parser of one benchmark and its module."""
    module, text = BENCHMARKS[what]
    parser = argparse.ArgumentParser(prog=f"pe-mujoco bench {what}", description=text)
    module.add_arguments(parser)
    return parser, module


def run(args: argparse.Namespace) -> int:
    parser, module = benchmark_parser(args.what)
    return int(module.run(parser.parse_args(args.options)) or 0)
