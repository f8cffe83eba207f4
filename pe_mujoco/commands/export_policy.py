"""``pe-mujoco export-policy``: a trained run's actor as ONNX or TorchScript for a robot.

RUN is resolved as ``pe-mujoco evaluate`` resolves it (a run directory's ``best.pt``, else
``final.pt``, else ``checkpoint.pt``; or one checkpoint file). Beside ``--out`` go its JSON
sidecar ``<out>.json`` and ``pe_policy_runtime.py``, the numpy-only module that builds the
observation from cells and maps the graph's output to moves (``pe_mujoco.export``).
"""

from __future__ import annotations

import argparse

from ..export.graph import FORMATS, export_policy
from .arguments import add_examples


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_examples(
        parser,
        "pe-mujoco export-policy runs/mhddpg-seed0 --format onnx --out robot/policy.onnx",
        "pe-mujoco export-policy runs/ppo-seed0/final.pt --format torchscript --out ppo.pt")
    parser.add_argument("run", metavar="RUN",
                        help="a trained run directory, its best.pt or any checkpoint file")
    parser.add_argument("--format", choices=FORMATS, default="onnx",
                        help="graph format (default: onnx)")
    parser.add_argument("--out", required=True, metavar="FILE", help="the graph file to write")


def run(args: argparse.Namespace) -> int:
    done = export_policy(args.run, args.format, args.out)
    meta = done.meta
    shapes = {"control": "(N, 2)", "weights": f"(N, {len(meta['heads'] or [])})",
              "scores": "(N, 5)"}
    print(f"{meta['algo']} policy of {meta['source']} -> {done.graph} ({args.format})")
    print(f"  input  obs (N, {meta['obs_dim']}) float32")
    for name in meta["outputs"]:
        print(f"  output {name} {shapes[name]}")
    print(f"  sidecar {done.sidecar}, runtime {done.runtime}")
    return 0
