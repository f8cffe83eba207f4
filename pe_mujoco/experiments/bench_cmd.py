"""``pe-mujoco bench env|physics|train``: throughput benchmarks, one module each.

Each benchmark module (``bench_env``, ``bench_physics``, ``bench_train``) exposes
``add_arguments(parser)`` and ``run(args)``; only the chosen one is imported, because the
physics and training benchmarks load MuJoCo and torch.
"""

from __future__ import annotations

import argparse
import importlib

# name -> (module, one-line help)
BENCHMARKS: dict[str, tuple[str, str]] = {
    "env": ("pe_mujoco.experiments.bench_env",
            "grid env steps/s (single, batched), 1,000 evaluation episodes, vs pursuit_v5"),
    "physics": ("pe_mujoco.experiments.bench_physics", "MuJoCo backend steps/s and parity"),
    "train": ("pe_mujoco.experiments.bench_train", "training updates and env steps per second"),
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


def benchmark_parser(what: str) -> tuple[argparse.ArgumentParser, object]:
    """The parser of one benchmark and its module (import errors name the benchmark)."""
    module_name, text = BENCHMARKS[what]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name != module_name:
            raise
        raise ValueError(f"benchmark {what!r} is not available yet (no {module_name})") from err
    parser = argparse.ArgumentParser(prog=f"pe-mujoco bench {what}", description=text)
    module.add_arguments(parser)
    return parser, module


def run(args: argparse.Namespace) -> int:
    parser, module = benchmark_parser(args.what)
    return int(module.run(parser.parse_args(args.options)) or 0)
