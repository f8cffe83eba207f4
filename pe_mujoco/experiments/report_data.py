"""The report's input: a sweep's result files, read into one ``Study``.

The report reads nothing but these JSON files, from a SWEEP_DIR's ``results/`` or from a
report's own ``data/`` copy (so a committed report can be regenerated and checked without
the checkpoints). ``copy_data`` writes that copy: every evaluation's metrics as JSON, its
per-episode numbers as CSV, the learning curves, traces, robustness curves, role weights per
situation and the episode strip. A trace (1,000 steps of every pursuer's weights and force
norms) is copied as ``trace.json.gz``, compact JSON gzipped with no timestamp: 40-50 KB
instead of the sweep's 2 MB, and the same bytes for the same trace.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..files import atomic_write, atomic_write_json, atomic_write_text
from .result_paths import ROBUSTNESS, STRIP, STRIP_PNG, TRACE, TRAINING, is_roles_file

PER_EPISODE = ("episode_success", "episode_steps", "episode_avg_reward")
TIMING_KEYS = ("timing", "wall_time_s")
TRACED = "mhddpg"  # the algorithm of a trace without a "variant" key
TRACE_COPY = "trace.json.gz"  # a trace in a report's data/


def entry_of(data: dict[str, Any]) -> str:
    """The entry of the SPEC's ``algos`` a result belongs to: its variant, else its algo
    (the ``meta`` of an evaluation or robustness file, a ``training.json``)."""
    return data.get("variant") or data["algo"]


@dataclass
class Study:
    """Every result of one sweep. ``evaluations`` are metrics dicts (no per-episode arrays,
    no timings), sorted by policy, preset and backend."""

    spec: dict[str, Any]
    evaluations: list[dict[str, Any]]
    training: dict[str, dict[str, Any]] = field(default_factory=dict)
    traces: dict[str, dict[str, Any]] = field(default_factory=dict)
    strip: dict[str, Any] | None = None
    strip_png: Path | None = None
    robustness: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Robustness curves per policy id (``[robustness]`` SPECs), without timings."""
    roles: list[dict[str, Any]] = field(default_factory=list)
    """Role weights per situation (``roles.json``, ``roles-<preset>.json``), each with its
    ``meta``, without timings, in file order."""

    # --------------------------------------------------------------------------- queries
    def algos(self) -> list[str]:
        """The SPEC's ``algos``: algorithm names and variant names, in the SPEC's order."""
        return list(self.spec["algos"])

    def reference(self) -> str:
        """The entry of ``algos`` the report tests every other row against (SPEC
        ``reference``; Multi-Head DDPG itself by default)."""
        return self.spec.get("reference", TRACED)

    def variants(self) -> dict[str, dict[str, Any]]:
        return dict(self.spec.get("variants", {}))

    def labels(self) -> dict[str, str]:
        """What tables and legends print for each variant: its label, else its name."""
        return {v: d.get("label") or v for v, d in self.variants().items()}

    def traces_of(self, entry: str, scenario: str) -> list[dict[str, Any]]:
        """The traces of ``entry``'s runs on ``scenario``, in run order."""
        return [t for t in self.traces.values()
                if t.get("variant", TRACED) == entry and t["scenario"] == scenario]

    def heuristics(self) -> list[str]:
        return list(self.spec["heuristics"])

    def backends(self) -> list[str]:
        return list(self.spec["evaluate"]["backends"])

    def presets_for(self, scenario: str) -> list[str]:
        return list(dict.fromkeys([scenario, *self.spec["evaluate"]["presets"]]))

    def seeds_of(self, algo: str, scenario: str, preset: str, backend: str,
                 metric: str = "success_rate") -> list[float]:
        """Per-seed values of a trained entry of ``algos``, in seed order (missing seeds
        skipped)."""
        rows = [e for e in self.evaluations if e["kind"] == "trained" and entry_of(e) == algo
                and e["train_scenario"] == scenario and e["preset"] == preset
                and e["backend"] == backend]
        return [r[metric] for r in sorted(rows, key=lambda r: r["seed"])
                if r[metric] is not None]

    def heuristic(self, name: str, preset: str, backend: str) -> dict[str, Any] | None:
        for e in self.evaluations:
            if (e["kind"] == "heuristic" and e["algo"] == name and e["preset"] == preset
                    and e["backend"] == backend):
                return e
        return None


def _without_timing(data: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in data.items() if k not in TIMING_KEYS}


def _metrics(data: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in _without_timing(data).items() if k not in PER_EPISODE}


def results_root(results: str | Path) -> tuple[Path, Path]:
    """``(folder of the result files, its spec.json)`` of a SWEEP_DIR, its ``results/``
    folder, or a report's ``data/``."""
    root = Path(results)
    if (root / "results").is_dir():
        root = root / "results"
    spec_file = next((p for p in (root / "spec.json", root.parent / "spec.json")
                      if p.is_file()), None)
    if spec_file is None:
        raise FileNotFoundError(f"{str(results)!r} holds no sweep results (no spec.json in it "
                                f"or beside its results/ folder)")
    return root, spec_file


def load_study(results: str | Path) -> Study:
    """Read ``results`` (a SWEEP_DIR, its ``results/`` folder, or a report's ``data/``)."""
    root, spec_file = results_root(results)
    study = Study(spec=json.loads(spec_file.read_text()), evaluations=[])
    for path in _result_files(root):
        data = read_result(path)
        if path.name == TRAINING:
            study.training[data["run"]] = _without_timing(data)
        elif path.name in (TRACE, TRACE_COPY):
            study.traces[data["run"]] = _without_timing(data)
        elif path.name == ROBUSTNESS:
            study.robustness[data["meta"]["policy_id"]] = _without_timing(data)
        elif is_roles_file(path):
            study.roles.append(_without_timing(data))
        elif "policy_id" in data:
            study.evaluations.append(_metrics(data))
    study.evaluations.sort(key=lambda e: (e["policy_id"], e["preset"], e["backend"]))
    if (root / STRIP).is_file():
        study.strip = _without_timing(json.loads((root / STRIP).read_text()))
        if (root / STRIP_PNG).is_file():
            study.strip_png = root / STRIP_PNG
    if not study.evaluations:
        raise FileNotFoundError(f"{str(results)!r} holds no evaluation results yet")
    return study


def copy_data(results: str | Path, out: Path) -> None:
    """The report's ``data/``: metrics JSON and per-episode CSV for each evaluation, plus the
    learning curves, traces and strip, without timings."""
    root, spec_file = results_root(results)
    if root.resolve() == out.resolve():
        return
    atomic_write_json(out / "spec.json", json.loads(spec_file.read_text()))
    for path in _result_files(root):
        data = read_result(path)
        target = out / path.parent.name / path.name
        if path.name in (TRACE, TRACE_COPY):
            _write_trace_copy(out / path.parent.name, _without_timing(data))
        elif "policy_id" in data:
            atomic_write_json(target, _metrics(data))
            if all(k in data for k in PER_EPISODE):
                atomic_write_text(target.with_suffix(".csv"), _episodes_csv(data))
            elif path.with_suffix(".csv").is_file():  # rebuilding from a report's data/
                shutil.copyfile(path.with_suffix(".csv"), target.with_suffix(".csv"))
        else:
            atomic_write_json(target, _without_timing(data))
    if (root / STRIP).is_file():
        atomic_write_json(out / STRIP,
                          _without_timing(json.loads((root / STRIP).read_text())))
    if (root / STRIP_PNG).is_file():
        shutil.copyfile(root / STRIP_PNG, out / STRIP_PNG)


def _result_files(root: Path) -> list[Path]:
    """Every per-run result file under ``root``: the JSON files, then the gzipped traces."""
    return sorted(root.glob("*/*.json")) + sorted(root.glob(f"*/{TRACE_COPY}"))


def read_result(path: Path) -> Any:
    """A result file's data: JSON, or gzipped JSON (a report's ``trace.json.gz``)."""
    if path.name.endswith(".gz"):
        return json.loads(gzip.decompress(path.read_bytes()))
    return json.loads(path.read_text())


def _write_trace_copy(folder: Path, trace: dict[str, Any]) -> None:
    """``folder/trace.json.gz`` (level 9, mtime 0: deterministic bytes); a stale
    ``trace.json`` of an older report is removed, so the trace is read once."""
    text = json.dumps(trace, separators=(",", ":"), allow_nan=False).encode()
    blob = gzip.compress(text, compresslevel=9, mtime=0)
    atomic_write(folder / TRACE_COPY, lambda f: f.write(blob))
    (folder / TRACE).unlink(missing_ok=True)


def _episodes_csv(data: dict[str, Any]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["seed", "success", "steps", "avg_reward"])
    for i, (s, n, r) in enumerate(zip(*(data[k] for k in PER_EPISODE), strict=True)):
        w.writerow([data["first_seed"] + i, int(s), n, f"{r:.6g}"])
    return buf.getvalue()
