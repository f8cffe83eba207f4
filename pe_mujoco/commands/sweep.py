"""``pe-mujoco sweep SPEC.toml --out SWEEP_DIR``: train and evaluate a whole study.

Every run of the SPEC trains into ``SWEEP_DIR/<algo>-<scenario>-s<seed>/`` (a variant's
into ``<variant>-<scenario>-s<seed>/``) and every policy (the runs' ``best.pt`` and the
heuristics) is evaluated over the SPEC's matrix of presets and backends, one JSON per
evaluation under ``SWEEP_DIR/results/``. Run the same command again
to resume: finished jobs are skipped and interrupted trainings continue from their
checkpoints. ``pe-mujoco report SWEEP_DIR`` turns the results into tables and figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .arguments import add_examples, int_at_least

if TYPE_CHECKING:
    from ..study.spec import SweepSpec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..study.plan import EXECUTORS

    add_examples(parser,
                 "pe-mujoco sweep train/protocol-paper.toml --out runs/protocol-paper",
                 "pe-mujoco sweep train/protocol-k3.toml --out runs/protocol-k3 --executor ray",
                 "pe-mujoco report runs/protocol-paper --out docs/results/paper "
                 "--readme README.md",
                 "pe-mujoco sweep train/ablation.toml --out runs/ablation "
                 "--from-report docs/results/ablation")
    parser.add_argument("spec", metavar="SPEC.toml", help="the sweep specification")
    parser.add_argument("--out", required=True, metavar="SWEEP_DIR",
                        help="sweep directory (created, or resumed if it holds this SPEC)")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="local: a process pool (default); ray: Ray tasks "
                             "(pip install 'pe-mujoco[ray]')")
    parser.add_argument("--workers", type=int_at_least(0), default=None,
                        help="parallel jobs (default: one per core; with Ray, the CPUs of "
                             "a local cluster; 0: every job in this process, one at a time)")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="connect to a running Ray cluster (its nodes must share SWEEP_DIR)")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the jobs still to run, the worker time of the finished "
                             "ones, and exit")
    parser.add_argument("--from-report", metavar="REPORT_DIR", default=None,
                        help="first write into SWEEP_DIR every result that this report's "
                             "data/ holds and SWEEP_DIR lacks (a lost SWEEP_DIR resumes "
                             "from its committed report; checkpoints are not restored)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..study.plan import make_executor, plan, prepare, run_sweep, timing_breakdown
    from ..study.spec import load_spec

    spec = load_spec(args.spec)
    out = Path(args.out)
    if args.from_report is not None:
        restore_report(spec, out, args.from_report)
    if args.dry_run:
        jobs = plan(spec)
        todo = [j for j in jobs if not j.done(out)]
        for job in todo:
            print(job.key)
        print(f"{len(todo)} of {len(jobs)} jobs to run", file=sys.stderr)
        if out.is_dir():
            print_breakdown(timing_breakdown(spec, out), None, 1)
        return 0
    prepare(spec, out)  # a different SPEC in SWEEP_DIR stops here, before any worker starts
    executor = make_executor(args.executor, args.workers, args.ray_address)
    workers = executor.workers
    start = time.perf_counter()
    counts = run_sweep(spec, out, executor, progress=not args.no_progress)
    wall = time.perf_counter() - start
    print(f"sweep {out}: {counts['ran']} jobs run, {counts['skipped']} already done, "
          f"{counts['planned']} planned, {wall:.0f} s wall with {workers} workers")
    print_breakdown(timing_breakdown(spec, out), wall if counts["ran"] else None, workers)
    print(f"next: pe-mujoco report {out} --out {report_dir_hint(args.spec, spec)}")
    return 0


def report_dir_hint(spec_path: str | Path, spec: SweepSpec) -> str:
    """Where the report of this SPEC belongs: ``docs/results/<scenario>`` for a one-scenario
    study, else ``docs/results/<SPEC file stem>``, so that a study over several presets does
    not suggest overwriting the report of its first one."""
    name = spec.scenarios[0] if len(spec.scenarios) == 1 else Path(spec_path).stem
    return f"docs/results/{name}"


def restore_report(spec: SweepSpec, out: Path, report: str) -> None:
    """``--from-report``: seed SWEEP_DIR from a report and say what it wrote."""
    from ..study.restore import restore

    restored = restore(spec, out, report)
    kinds = ", ".join(f"{n} {kind}" for kind, n in sorted(restored.by_kind.items()))
    print(f"restored {restored.total} job results from {report} into {out}"
          + (f" ({kinds})" if kinds else ""), file=sys.stderr)
    if restored.retrain:
        print(f"{len(restored.retrain)} runs train again (the report holds their training "
              f"but not all their results, and no checkpoint): {', '.join(restored.retrain)}",
              file=sys.stderr)


def print_breakdown(rows: dict[str, dict[str, float]], wall: float | None,
                    workers: int) -> None:
    """Worker time per kind of job (all finished jobs, this run and earlier ones) and, for
    this run, the share of the workers' time that jobs used."""
    from .output import format_table

    total = sum(r["worker_s"] for r in rows.values())
    table = [[kind, f"{int(r['jobs'])}", f"{r['worker_s'] / 60:.1f}",
              f"{100 * r['worker_s'] / max(total, 1e-9):.0f} %"] for kind, r in rows.items()]
    print(format_table(["jobs", "count", "worker minutes", "share"], table))
    if wall:
        print(f"utilisation of this run: {100 * total / (wall * workers):.0f} % of {workers} "
              f"workers x {wall / 60:.1f} min (counts every finished job; exact for a sweep "
              f"run in one go)")
