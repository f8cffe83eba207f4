"""The transfer study's tables: trained-on x tested-on, and the wheeled robots.

Rows are the SPEC's ``[transfer]`` groups (one per learner, its first row the grid-trained
baseline) and the heuristics as references; columns are the grid, the ideal arena (physics
mode) and the arena under each ``[evaluate]`` profile and profile preset. A cell is the mean
± std over seeds of the success rate (a heuristic: its rate over its episodes); a row's gap
is each arena column minus its own grid column. Every robust row is tested against its
group's baseline in every column (Welch's t-test over seeds), the p-values Holm-corrected
over the whole table.
"""

from __future__ import annotations

import json
from typing import Any

from .data import Study
from .data import trained_on as spec_trained_on
from .stats import holm, seed_summary, welch

GRID = "grid"
IDEAL = "mujoco"
TRANSFER_HEURISTICS = ("herd", "encircle", "pursuit-only")
"""The heuristics the table shows as references, when the SPEC evaluates them."""


def columns(study: Study, scenario: str) -> list[dict[str, str]]:
    """Every column of the table of policies trained on ``scenario``: ``preset``,
    ``condition`` (a ``condition_of``) and ``label``."""
    ev = study.spec["evaluate"]
    out = [{"preset": scenario, "condition": GRID, "label": "grid"}]
    profiles = list(ev.get("profiles", []))
    if IDEAL in ev["backends"] or "ideal" in profiles:
        out.append({"preset": scenario, "condition": IDEAL, "label": "ideal arena (physics)"})
    out += [{"preset": scenario, "condition": f"{IDEAL}-{p}", "label": p}
            for p in profiles if p != "ideal"]
    for profile, presets in ev.get("profile_presets", {}).items():
        condition = IDEAL if profile == "ideal" else f"{IDEAL}-{profile}"
        out += [{"preset": preset, "condition": condition, "label": f"{preset} on {profile}"}
                for preset in presets
                if not any(c["preset"] == preset and c["condition"] == condition for c in out)]
    return out


def trained_on(study: Study, entry: str) -> str:
    """What ``entry`` was trained on: its backend and backend options (a training result's
    own record first, else the SPEC's, as ``data.trained_on`` reads them), ``"grid"`` when
    none is given, and the run it was fine-tuned from."""
    backend, options, init = spec_trained_on(study.spec)[entry]
    recorded = [t for t in study.training.values() if (t.get("variant") or t["algo"]) == entry]
    if recorded and "backend" in recorded[0]:
        backend = recorded[0]["backend"]
        options = dict(recorded[0].get("backend_options", options))
    text = backend + (f" ({', '.join(f'{k}={_value(v)}' for k, v in options.items())})"
                      if options else "")
    return text + (f", fine-tuned from {init}" if init else "")


def _value(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def _cell(values: list[float]) -> dict[str, Any]:
    s = seed_summary(values)
    return {"n": s["n"], "mean": s["mean"], "std": s["std"], "seeds": list(values)}


def transfer_summary(study: Study, scenario: str) -> dict[str, Any] | None:
    """Every number of the trained-on x tested-on table of ``scenario`` (None without
    ``[transfer]``): per group its rows' cells, gaps and Holm-corrected tests against the
    baseline; the heuristics' cells and gaps."""
    groups = study.transfer_groups()
    if not groups:
        return None
    cols = columns(study, scenario)
    keys = [f"{c['preset']}/{c['condition']}" for c in cols]
    out_groups: dict[str, Any] = {}
    tests: list[tuple[str, str, str]] = []
    raw: list[float | None] = []
    for group, rows in groups.items():
        table: dict[str, Any] = {}
        for row in rows:
            cells = {k: _cell(study.seeds_of(row, scenario, c["preset"], c["condition"]))
                     for k, c in zip(keys, cols, strict=True)}
            table[row] = {"trained_on": trained_on(study, row), "cells": cells,
                          "gaps": _gaps(cells, keys), "tests": {}}
        base = table[rows[0]]["cells"]
        for row in rows[1:]:
            for k in keys:
                tests.append((group, row, k))
                raw.append(welch(table[row]["cells"][k]["seeds"], base[k]["seeds"]))
        out_groups[group] = {"baseline": rows[0], "rows": table}
    for (group, row, k), p, adj in zip(tests, raw, holm(raw), strict=True):
        out_groups[group]["rows"][row]["tests"][k] = {"p": p, "p_holm": adj}
    heuristics = {}
    for h in (h for h in TRANSFER_HEURISTICS if h in study.heuristics()):
        cells = {}
        for k, c in zip(keys, cols, strict=True):
            e = study.heuristic(h, c["preset"], c["condition"])
            cells[k] = {"n": 0 if e is None else e["episodes"],
                        "mean": None if e is None else e["success_rate"], "std": None}
        heuristics[h] = {"cells": cells, "gaps": _gaps(cells, keys)}
    return {"columns": [{**c, "key": k} for c, k in zip(cols, keys, strict=True)],
            "groups": out_groups, "heuristics": heuristics,
            "best_rows": best_rows_summary(study, scenario)}


def _gaps(cells: dict[str, dict[str, Any]], keys: list[str]) -> dict[str, float | None]:
    """Each arena column minus the grid column of the same row (success, 0-1)."""
    grid = cells[keys[0]]["mean"]
    return {k: None if grid is None or cells[k]["mean"] is None else cells[k]["mean"] - grid
            for k in keys[1:]}


def best_rows_summary(study: Study, scenario: str) -> dict[str, Any]:
    """Per group, the row chosen on the validation seeds (each row's mean validation
    success, and what those episodes were played under) and its wheeled robots' success
    over the evaluation seeds."""
    out = {}
    for data in (d for d in study.best_rows if d["scenario"] == scenario):
        rates = [e["success_rate"] for e in data["evaluations"]]
        out[data["best_of"]] = {
            "chosen": data["chosen"], "episodes": data["episodes"],
            "backend_options": data["backend_options"],
            "validation_options": data.get("validation_options"),
            "validation_episodes": data.get("validation_episodes"),
            "validation": {r: seed_summary([v for v in vals if v is not None])["mean"]
                           for r, vals in data["validation"].items()},
            "success": {k: v for k, v in seed_summary(rates).items() if k != "ci95"}}
    return out


# ------------------------------------------------------------------------------ format
def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def _mean_std(c: dict[str, Any]) -> str:
    if c["mean"] is None:
        return "–"
    return _pct(c["mean"]) + (f" ± {_pct(c['std'])}" if c.get("std") is not None
                              and c["n"] > 1 else "")


def _signed(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:+.1f}"


def _mark(row: dict[str, Any], key: str, base: dict[str, Any]) -> str:
    """▲ / ▼: above / below the baseline, significant at 5 % after Holm."""
    t = row["tests"].get(key)
    if t is None or t["p_holm"] is None or t["p_holm"] >= 0.05:
        return ""
    return " ▲" if row["cells"][key]["mean"] > base["cells"][key]["mean"] else " ▼"


def _rows(summary: dict[str, Any], labels: dict[str, str], names: dict[str, str],
          gaps: bool) -> list[str]:
    cols = summary["columns"]
    lines = []
    for group, g in summary["groups"].items():
        base = g["rows"][g["baseline"]]
        for row, r in g["rows"].items():
            cells = [_mean_std(r["cells"][c["key"]]) + _mark(r, c["key"], base) for c in cols]
            if gaps:
                cells += [_signed(r["gaps"][c["key"]]) for c in cols[1:]]
            who = labels.get(row) or names.get(row, row)
            lines.append(f"| {names.get(group, group)} | {who} | {r['trained_on']} | "
                         + " | ".join(cells) + " |")
    for h, r in summary["heuristics"].items():
        cells = [_mean_std(r["cells"][c["key"]]) for c in cols]
        if gaps:
            cells += [_signed(r["gaps"][c["key"]]) for c in cols[1:]]
        lines.append(f"| heuristic | {h} | – | " + " | ".join(cells) + " |")
    return lines


def _header(summary: dict[str, Any], gaps: bool) -> list[str]:
    cols = summary["columns"]
    heads = [c["label"] for c in cols]
    if gaps:
        heads += [f"Δ {c['label']}" for c in cols[1:]]
    return ["| learner | row | trained on | " + " | ".join(heads) + " |",
            "|---|---|---|" + "---|" * len(heads)]


def transfer_markdown(summary: dict[str, Any], labels: dict[str, str],
                      names: dict[str, str]) -> list[str]:
    """The report's section: the trained-on x tested-on table with its gaps, the Holm
    p-values, and the wheeled robots' table."""
    lines = ["### Trained on × tested on", "",
             *_header(summary, True), *_rows(summary, labels, names, True), "",
             "Success %, mean ± std over seeds (a heuristic: over its episodes). Δ: the "
             "column minus the same row's grid column, in points. ▲ / ▼: above / below the "
             "group's first row (trained on the grid), significant at 5 % after Holm's "
             "correction over every test of this table (Welch's t-test over seeds, per "
             "column).", ""]
    tested = [(g, row, c, r["tests"][c["key"]]) for g, gs in summary["groups"].items()
              for row, r in gs["rows"].items() for c in summary["columns"]
              if c["key"] in r["tests"] and r["tests"][c["key"]]["p_holm"] is not None]
    if tested:
        lines += ["| row | against | column | p | Holm |", "|---|---|---|---|---|"]
        for g, row, c, t in tested:
            base = summary["groups"][g]["baseline"]
            lines.append(f"| {labels.get(row) or names.get(row, row)} | "
                         f"{labels.get(base) or names.get(base, base)} | {c['label']} | "
                         f"{t['p']:.3g} | {t['p_holm']:.3g} |")
        lines.append("")
    best = summary["best_rows"]
    if best:
        lines += _selection_lines(best, labels, names)
        lines += ["### The wheeled robots", "",
                  "| learner | best row (validation success %) | wheeled robots success % |",
                  "|---|---|---|"]
        for g, b in best.items():
            chosen = b["chosen"]
            who = "–" if chosen is None else labels.get(chosen) or names.get(chosen, chosen)
            lines.append(f"| {names.get(g, g)} | {who} ({_pct(b['validation'].get(chosen))}) "
                         f"| {_mean_std(b['success'])} |")
        options = next(iter(best.values()))["backend_options"]
        episodes = next(iter(best.values()))["episodes"]
        lines += ["", f"Each group's best row on the validation seeds (above), evaluated on "
                      f"{episodes} evaluation episodes per seed with "
                      f"{', '.join(f'`{k}={_value(v)}`' for k, v in options.items())}; "
                      f"mean ± std over seeds.", ""]
    return lines


def _selection_lines(best: dict[str, Any], labels: dict[str, str],
                     names: dict[str, str]) -> list[str]:
    """Every row's mean validation success per group, the pick marked: the recipe the
    study keeps, chosen on the validation seeds only."""
    first = next(iter(best.values()))
    options, episodes = first.get("validation_options"), first.get("validation_episodes")
    lines = ["### The recipe chosen on the validation seeds", "",
             "| learner | row | validation success % | chosen |", "|---|---|---|---|"]
    for g, b in best.items():
        for row, mean in b["validation"].items():
            lines.append(f"| {names.get(g, g)} | {labels.get(row) or names.get(row, row)} | "
                         f"{_pct(mean)} | {'✓' if row == b['chosen'] else ''} |")
    played = ("the success its trainings recorded" if options is None else
              f"{episodes} episodes per seed with "
              + ", ".join(f"`{k}={_value(v)}`" for k, v in options.items()))
    return lines + ["", f"Mean over seeds of each seed's `best.pt` on the validation seeds "
                        f"(20000+i, never the evaluation seeds): {played}. The row with the "
                        f"highest mean is the group's pick (the first listed on a tie).", ""]


def transfer_block(summary: dict[str, Any], labels: dict[str, str],
                   names: dict[str, str]) -> list[str]:
    """The table's rows and columns for a README block (no gaps, no p-values)."""
    return [*_header(summary, False), *_rows(summary, labels, names, False)]
