"""The report's input: a sweep's result files, read into one ``Study``.

The report reads nothing but these files, from a SWEEP_DIR's ``results/`` or from a
report's own ``data/`` copy (so a committed report can be regenerated and checked without
the checkpoints). ``copy_data`` writes that copy: every evaluation's metrics as plain JSON,
and gzipped beside it (level 9, no timestamp: the same bytes for the same content) its
per-episode numbers as CSV, the learning curves, the robustness curves and the role
weights per situation; then the episode strip.

A trace (1,000 steps of every pursuer's weights and force norms) is kept as what the figures
are drawn from (``reduce_trace``): the first ``SHOWN_STEPS`` steps of each weight, each
pursuer's mean weights, and a weight-against-force histogram per head. ``load_study``
reduces a sweep's whole trace the same way, so a report from a sweep and one rebuilt from
its ``data/`` draw the same figures.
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

import numpy as np

from ..files import atomic_write, atomic_write_json
from ..study.paths import RESULTS, ROBUSTNESS, STRIP, STRIP_PNG, TRACE, TRAINING, is_roles_file

PER_EPISODE = ("episode_success", "episode_steps", "episode_avg_reward")
TIMING_KEYS = ("timing", "wall_time_s")
TRACED = "mhddpg"  # the algorithm of a trace without a "variant" key
TRACE_COPY = "trace.json.gz"  # a trace in a report's data/
GZIP_LEVEL = 9
SHOWN_STEPS = 300  # the steps of a trace that Fig. 7 draws
WEIGHT_BINS = 20  # weight bins of the weight-against-force histograms, over [0, 1]
FORCE_BINS = 24  # force bins, over [0, FORCE_MAX]; a larger force counts in the last bin
FORCE_MAX = 2.4  # above the largest force norm of the committed traces (sqrt 5)
DECIMALS = 3  # of the shown weights: finer than a figure's pixel


def entry_of(data: dict[str, Any]) -> str:
    """The entry of the SPEC's ``algos`` a result belongs to: its variant, else its algo
    (the ``meta`` of an evaluation or robustness file, a ``training.json``)."""
    return data.get("variant") or data["algo"]


def condition_of(data: dict[str, Any]) -> str:
    """Where an evaluation was played: its backend, and on the arena under a physics
    profile other than the ideal one ``mujoco-<profile>`` (its result file's suffix)."""
    profile = data.get("profile")
    return f"{data['backend']}-{profile}" if profile else data["backend"]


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
    best_rows: list[dict[str, Any]] = field(default_factory=list)
    """The wheeled robots' evaluations of each ``[transfer]`` group's best row, without
    timings, in file order."""
    validations: list[dict[str, Any]] = field(default_factory=list)
    """The ``[selection]`` candidates' runs on the validation seeds (metrics, as
    ``evaluations``), apart so that no table of the evaluation seeds holds them."""
    confirmations: dict[str, dict[str, Any]] = field(default_factory=dict)
    """The ``training.json`` of each ``[selection]`` confirmation run (with its
    ``confirm`` record: the pick and what it was made on), by run."""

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

    def transfer_groups(self) -> dict[str, list[str]]:
        """The SPEC's ``[transfer]`` groups (none without the table)."""
        return {g: list(rows) for g, rows in
                (self.spec.get("transfer") or {}).get("groups", {}).items()}

    def backends(self) -> list[str]:
        return list(self.spec["evaluate"]["backends"])

    def presets_for(self, scenario: str) -> list[str]:
        return list(dict.fromkeys([scenario, *self.spec["evaluate"]["presets"]]))

    def seeds_of(self, algo: str, scenario: str, preset: str, backend: str,
                 metric: str = "success_rate") -> list[float]:
        """Per-seed values of a trained entry of ``algos``, in seed order (missing seeds
        skipped); ``backend`` is a ``condition_of`` (``mujoco-harsh``, ...)."""
        rows = [e for e in self.evaluations if e["kind"] == "trained" and entry_of(e) == algo
                and e["train_scenario"] == scenario and e["preset"] == preset
                and condition_of(e) == backend]
        return [r[metric] for r in sorted(rows, key=lambda r: r["seed"])
                if r[metric] is not None]

    def validation(self, run: str, preset: str) -> dict[str, Any] | None:
        """The validation result of ``run`` on ``preset`` (grid), or None."""
        return next((v for v in self.validations
                     if v["policy_id"] == run and v["preset"] == preset), None)

    def heuristic(self, name: str, preset: str, backend: str) -> dict[str, Any] | None:
        for e in self.evaluations:
            if (e["kind"] == "heuristic" and e["algo"] == name and e["preset"] == preset
                    and condition_of(e) == backend):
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
    if (root / RESULTS).is_dir():
        root = root / RESULTS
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
        name = plain_name(path)
        if name == TRAINING:
            kept = study.confirmations if "confirm" in data else study.training
            kept[data["run"]] = _without_timing(data)
        elif name == TRACE:
            study.traces[data["run"]] = reduce_trace(_without_timing(data))
        elif name == ROBUSTNESS:
            study.robustness[data["meta"]["policy_id"]] = _without_timing(data)
        elif is_roles_file(Path(name)):
            study.roles.append(_without_timing(data))
        elif "best_of" in data:
            study.best_rows.append(_without_timing(data))
        elif "policy_id" in data:
            kept = study.validations if data.get("seeds") == "validation" else \
                study.evaluations
            kept.append(_metrics(data))
    study.evaluations.sort(key=lambda e: (e["policy_id"], e["preset"], condition_of(e)))
    if (root / STRIP).is_file():
        study.strip = _without_timing(json.loads((root / STRIP).read_text()))
        if (root / STRIP_PNG).is_file():
            study.strip_png = root / STRIP_PNG
    if not study.evaluations:
        raise FileNotFoundError(f"{str(results)!r} holds no evaluation results yet")
    return study


def copy_data(results: str | Path, out: Path) -> None:
    """The report's ``data/``: metrics JSON for each evaluation, and gzipped its
    per-episode CSV, the learning curves, reduced traces, robustness curves and role weights,
    without timings. ``out`` may be ``results`` itself (a report's ``data/`` of an older
    layout): its files are converted in place."""
    root, spec_file = results_root(results)
    atomic_write_json(out / "spec.json", json.loads(spec_file.read_text()))
    for path in _result_files(root):
        data = read_result(path)
        name = plain_name(path)
        folder = out / path.parent.name
        if name == TRACE:
            _write_gz_json(folder / TRACE_COPY, reduce_trace(_without_timing(data)))
        elif "policy_id" in data:
            atomic_write_json(folder / name, _metrics(data))
            episodes = folder / Path(name).with_suffix(".csv.gz").name
            if all(k in data for k in PER_EPISODE):
                _write_gz(episodes, _episodes_csv(data).encode())
            elif (csv_file := stored(path.with_suffix(".csv"))) is not None:
                _write_gz(episodes, read_bytes(csv_file))  # rebuilding from a report's data/
        else:
            _write_gz_json(folder / f"{name}.gz", _without_timing(data))
        _drop_plain(folder, name)
    if (root / STRIP).is_file():
        atomic_write_json(out / STRIP,
                          _without_timing(json.loads((root / STRIP).read_text())))
    if (root / STRIP_PNG).is_file() and root.resolve() != out.resolve():
        shutil.copyfile(root / STRIP_PNG, out / STRIP_PNG)


def _drop_plain(folder: Path, name: str) -> None:
    """Remove what an older ``data/`` kept plain beside its gzipped copy (a training or
    roles JSON, a trace, an evaluation's CSV), so each result is read once."""
    for plain in (folder / name, folder / Path(name).with_suffix(".csv")):
        if plain.with_name(f"{plain.name}.gz").is_file():
            plain.unlink(missing_ok=True)


def plain_name(path: Path) -> str:
    """A result file's name without the report's ``.gz``."""
    return path.name.removesuffix(".gz")


def stored(path: Path) -> Path | None:
    """``path``, or its gzipped copy in a report's ``data/``, whichever exists."""
    for candidate in (path, path.with_name(f"{path.name}.gz")):
        if candidate.is_file():
            return candidate
    return None


def read_bytes(path: Path) -> bytes:
    """A file's bytes, unpacked when it is gzipped."""
    blob = path.read_bytes()
    return gzip.decompress(blob) if path.name.endswith(".gz") else blob


def read_episodes(path: Path) -> dict[str, list]:
    """An evaluation's per-episode lists (``Evaluation.to_dict(per_episode=True)``) from its
    CSV (``<preset>-<backend>.csv`` or ``.csv.gz``)."""
    found = stored(path.with_suffix(".csv"))
    if found is None:
        raise FileNotFoundError(f"no per-episode CSV beside {str(path)!r}")
    rows = list(csv.DictReader(io.StringIO(read_bytes(found).decode())))
    return {"episode_success": [r["success"] == "1" for r in rows],
            "episode_steps": [int(r["steps"]) for r in rows],
            "episode_avg_reward": [float(r["avg_reward"]) for r in rows]}


def _result_files(root: Path) -> list[Path]:
    """Every per-run result file under ``root``, plain or gzipped, in the order of their
    folders and plain names (a result held both ways comes plain first)."""
    files = [*root.glob("*/*.json"), *root.glob("*/*.json.gz")]
    return sorted(files, key=lambda p: (p.parent.name, plain_name(p), p.name))


def read_result(path: Path) -> Any:
    """A result file's data: JSON, or gzipped JSON (a report's ``*.json.gz``)."""
    return json.loads(read_bytes(path))


def _write_gz(path: Path, blob: bytes) -> None:
    """``path`` gzipped at a fixed level with no timestamp or name: deterministic bytes."""
    packed = gzip.compress(blob, compresslevel=GZIP_LEVEL, mtime=0)
    atomic_write(path, lambda f: f.write(packed))


def _write_gz_json(path: Path, data: Any) -> None:
    _write_gz(path, json.dumps(data, separators=(",", ":"), allow_nan=False).encode())


# ------------------------------------------------------------------------------- traces
def weight_series(trace: dict[str, Any]) -> list[tuple[str, str | None]]:
    """``(weight key, its force key or None)`` of every head of a trace: one per head
    (``w_<head>``, force ``f_<head>``), or the paper's ``alpha`` ``beta`` ``gamma`` (forces
    ``f_goal`` ``f_coh`` ``f_sep``) when its heads are the paper's three or it names none."""
    if "series" in trace:  # reduced
        return [(k, f) for k, f in trace["series"]]
    heads = [k[2:] for k in trace if k.startswith("w_")]
    if not heads or heads == ["goal", "coh", "sep"]:
        pairs = [("alpha", "f_goal"), ("beta", "f_coh"), ("gamma", "f_sep")]
    else:
        pairs = [(f"w_{h}", f"f_{h}") for h in heads]
    return [(k, f if f in trace else None) for k, f in pairs]


def reduce_trace(trace: dict[str, Any]) -> dict[str, Any]:
    """What the role-weight figures read of a whole trace: its meta fields, the first
    ``SHOWN_STEPS`` steps of each weight and of ``episode``; each pursuer's mean weight over
    all steps and over the steps with an evader within r_s (``f_goal`` > 0; where the trace
    has ``f_goal``); and per head with a force the counts of (force, weight) pairs on fixed
    bins, all steps and in range. A reduced trace is returned as it is."""
    if "series" in trace:
        return trace
    series = weight_series(trace)
    arrays = {k for k, v in trace.items() if isinstance(v, list)}
    out: dict[str, Any] = {k: v for k, v in trace.items() if k not in arrays}
    out["series"] = [list(pair) for pair in series]
    out["episode"] = list(trace["episode"][:SHOWN_STEPS])
    in_range = np.asarray(trace["f_goal"]) > 0 if "f_goal" in trace else None
    out["in_range_steps"] = None if in_range is None else in_range.sum(axis=0).tolist()
    shown, means, hists = {}, {}, {}
    w_edges = np.linspace(0.0, 1.0, WEIGHT_BINS + 1)
    f_edges = np.linspace(0.0, FORCE_MAX, FORCE_BINS + 1)
    for key, force_key in series:
        w = np.asarray(trace[key], np.float64)
        shown[key] = np.round(w[:SHOWN_STEPS], DECIMALS).tolist()
        means[key] = {"all": _rounded(w.mean(axis=0)),
                      "in_range": None if in_range is None else _rounded(
                          [float(w[in_range[:, a], a].mean()) if in_range[:, a].any()
                           else None for a in range(w.shape[1])])}
        if force_key is not None:
            f = np.minimum(np.asarray(trace[force_key], np.float64), FORCE_MAX)
            masks = {"all": np.ones(w.shape, bool)}
            if in_range is not None:
                masks["in_range"] = in_range
            hists[key] = {"force": force_key, **{
                m: np.histogram2d(f[mask], np.clip(w[mask], 0.0, 1.0),
                                  bins=(f_edges, w_edges))[0].astype(int).tolist()
                for m, mask in masks.items()}}
    out.update(weights=shown, means=means, vs_force=hists, force_max=FORCE_MAX)
    return out


def _rounded(values: Any) -> list[float | None]:
    """Means to 6 decimals (a pursuer without such steps: None), so the JSON is short."""
    return [None if v is None else round(float(v), 6) for v in values]


def _episodes_csv(data: dict[str, Any]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["seed", "success", "steps", "avg_reward"])
    for i, (s, n, r) in enumerate(zip(*(data[k] for k in PER_EPISODE), strict=True)):
        w.writerow([data["first_seed"] + i, int(s), n, f"{r:.6g}"])
    return buf.getvalue()


def trained_on(spec: dict[str, Any]) -> dict[str, tuple[str, dict[str, Any], str | None]]:
    """Per entry of a ``spec.json``'s ``algos``: the backend its runs trained on, its
    options, and where they started from (an entry's name, a path, or None)."""
    from ..study.spec import over_run, with_backend

    base = with_backend(spec.get("run", {}), spec.get("backend", {}))
    out = {}
    for name in spec["algos"]:
        variant = spec.get("variants", {}).get(name)
        run = base if variant is None else with_backend(over_run(base, variant["run"]),
                                                        variant.get("backend", {}))
        source = (variant or {}).get("init_from") or run.get("init_from") or None
        out[name] = (run.get("backend", "grid"), dict(run.get("backend_options", {})), source)
    return out
