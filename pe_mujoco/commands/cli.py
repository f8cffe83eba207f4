"""``pe-mujoco`` command line: one sub-command per module, imported only when used.

Each command module exposes ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..config import ConfigError

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "evaluate": ("pe_mujoco.commands.evaluate",
                 "evaluate a heuristic or a trained run on the evaluation seeds"),
    "train": ("pe_mujoco.commands.train", "train mhddpg, ddpg, ppo or dqn"),
    "trace": ("pe_mujoco.commands.trace",
              "record a trained policy's weights, forces and actions per step"),
    "roles": ("pe_mujoco.commands.roles",
              "which head's weight dominates with no evader in range, one visible, one "
              "adjacent"),
    "evaders": ("pe_mujoco.commands.evaders",
                "where the evaders spend their steps: in the open, on a wall, in a corner"),
    "render": ("pe_mujoco.commands.render", "render an episode to MP4 or GIF"),
    "replay": ("pe_mujoco.commands.replay",
               "an episode as one interactive HTML page (or its trace as JSON)"),
    "export-xml": ("pe_mujoco.commands.export_xml", "write a scenario's arena as MJCF"),
    "export-policy": ("pe_mujoco.commands.export_policy",
                      "write a trained run's actor as ONNX or TorchScript, with a numpy "
                      "runtime"),
    "bench": ("pe_mujoco.commands.bench", "throughput benchmarks (env, physics, train)"),
    "sweep": ("pe_mujoco.commands.sweep",
              "train and evaluate a whole study from a SPEC (resumable; local or Ray)"),
    "report": ("pe_mujoco.commands.report",
               "tables, statistics and figures of a sweep, as markdown and PNG"),
    "robustness": ("pe_mujoco.commands.robustness",
                   "success against the strength of each imperfection of the MuJoCo arena"),
}


def _load(name: str):
    return importlib.import_module(COMMANDS[name][0])


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pe-mujoco",
        description="Multi-agent pursuit-evasion on an exact grid and on MuJoCo physics.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    wanted = next((a for a in argv if a in COMMANDS), None)
    for name, (_, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        # Only the chosen command's module is imported (torch and MuJoCo load slowly).
        if name == wanted:
            _load(name).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    module = _load(args.command)
    try:
        return int(module.run(args) or 0)
    except (ConfigError, ValueError, FileNotFoundError) as err:
        print(f"pe-mujoco {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
