"""Seed a SWEEP_DIR from a report's ``data/``, so a sweep whose directory is gone resumes.

A committed report keeps every finished job's result (``report_data.copy_data``), but no
checkpoint. ``restore`` writes each result that the SPEC's plan asks for and the SWEEP_DIR
lacks back under ``results/`` in the sweep's own layout: an evaluation's per-episode lists
are read back from its CSV, a gzipped result is unpacked (a trace is the report's reduced
one, which the report reads as it reads a whole trace). Those jobs
are then done, and ``pe-mujoco sweep`` runs only the others. Nothing in the SWEEP_DIR is
overwritten.

What a report cannot give back: the timings (so ``--dry-run`` counts the restored jobs at
0 worker seconds) and the run directories. A run whose later results the report lacks (it
was copied between the run's training and its evaluation, or the SPEC grew) would need its
``best.pt`` for them, so such a run is not restored: it trains again.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..algos.runs import has_policy
from ..files import atomic_write_json
from ..report.data import read_episodes, read_result, results_root, stored
from ..validate import ConfigError
from .jobs import Job
from .paths import RESULTS
from .plan import plan, spec_changes
from .spec import SweepSpec


@dataclass
class Restored:
    """What ``restore`` wrote (job counts by kind), and the runs it left to train again."""

    by_kind: dict[str, int] = field(default_factory=dict)
    retrain: list[str] = field(default_factory=list)
    """Runs the report has a ``training.json`` of but not every later result: without a
    checkpoint those results cannot be made, so the run trains again, whole."""

    @property
    def total(self) -> int:
        return sum(self.by_kind.values())


def restore(spec: SweepSpec, sweep_dir: str | Path, report: str | Path) -> Restored:
    """Write into ``sweep_dir`` every result of ``spec``'s plan that ``report`` (a report
    folder or its ``data/``) holds and ``sweep_dir`` lacks; start ``sweep_dir/spec.json``
    from the report's SPEC. ``spec`` must be that SPEC, or that SPEC grown (``prepare``).

    A training is restored only with every job that needs it (or beside a checkpoint that
    lets those jobs run): a run the report holds in part trains again."""
    report = Path(report)
    if (report / "data").is_dir():
        report = report / "data"
    root, spec_file = results_root(report)
    sweep_dir = Path(sweep_dir)
    saved = json.loads(spec_file.read_text())
    changed = spec_changes(saved, spec.to_dict())
    if changed:
        raise ConfigError(f"--from-report {str(report)!r} holds results of a different SPEC "
                          f"(keys {changed} differ; the SPEC may only grow the report's)")
    if not (sweep_dir / "spec.json").is_file():
        atomic_write_json(sweep_dir / "spec.json", saved)

    jobs = plan(spec)
    done = {j.key for j in jobs if j.done(sweep_dir)}
    missing = [j for j in jobs if j.key not in done]
    sources = {j.key: src for j in missing if (src := _source(j, root)) is not None}
    later: dict[str, list[str]] = {}  # a training's key -> the keys of the jobs it unlocks
    for job in jobs:
        for need in job.needs:
            later.setdefault(need, []).append(job.key)
    out = Restored()
    # A confirmation trains a run too: restored only with what needs its checkpoint.
    for train in (j for j in missing if j.kind in ("train", "confirm") and j.key in sources):
        run = Path(train.output).parent.name  # results/<run>/training.json
        complete = all(k in done or k in sources for k in later.get(train.key, ()))
        if not complete and not has_policy(sweep_dir / run):
            for key in (train.key, *later.get(train.key, ())):
                sources.pop(key, None)
            out.retrain.append(run)
    for job in missing:
        if job.key in sources:
            _restore_one(job, sources[job.key], sweep_dir)
            out.by_kind[job.kind] = out.by_kind.get(job.kind, 0) + 1
    return out


def _source(job: Job, root: Path) -> Path | None:
    """The report's copy of ``job``'s output, if it has one (an evaluation needs its CSV
    of per-episode numbers too)."""
    source = root / Path(job.output).relative_to(RESULTS)
    found = stored(source)  # plain, or gzipped in the report
    if found is None or (job.kind == "evaluate" and stored(source.with_suffix(".csv")) is None):
        return None
    return found


def _restore_one(job: Job, source: Path, sweep_dir: Path) -> None:
    """Write ``job``'s output, in the sweep's layout, from the report's copy ``source``."""
    target = sweep_dir / job.output
    data = read_result(source)
    if job.kind == "strip" and source.with_suffix(".png").is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source.with_suffix(".png"), target.with_suffix(".png"))
    if job.kind == "evaluate":
        data.update(read_episodes(source))
    atomic_write_json(target, data)
