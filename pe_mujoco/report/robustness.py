"""The report's robustness section (SPECs with ``[robustness]``): curves, table, figure.

For each learner (an algorithm or a variant of the SPEC) the curves are the mean over seeds,
with a Student-t 95 % band across seeds, and its best seed: the one with the highest success
on the ideal arena (the first point of every curve), the lowest seed on a tie. Heuristics
are one policy each, shown with the Wilson 95 % interval of their episodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..study.robustness import PROFILE, curves
from .data import Study, entry_of
from .figures import NAMES
from .stats import clip_unit, seed_summary


def _single(data: dict[str, Any], body: str) -> dict[str, dict[str, list]]:
    """``{perturbation: curve}`` of a robustness file that holds one policy."""
    return {name: next(iter(per_policy.values()))
            for name, per_policy in curves(data, body).items()}


def _ideal(curve_set: dict[str, dict[str, list]]) -> float:
    profiles = curve_set.get(PROFILE)
    if profiles and "ideal" in profiles["level"]:
        return profiles["success"][profiles["level"].index("ideal")]
    return next(iter(curve_set.values()))["success"][0]


def _trained(runs: list[dict[str, Any]], body: str) -> dict[str, dict[str, Any]]:
    """Per perturbation: the mean over seeds, its band, and the best seed's curve."""
    per_seed = {d["meta"]["seed"]: _single(d, body) for d in runs}
    per_seed = {s: c for s, c in per_seed.items() if c}
    if not per_seed:
        return {}
    best = min(per_seed, key=lambda s: (-_ideal(per_seed[s]), s))
    out = {}
    for name, best_curve in per_seed[best].items():
        seeds = [s for s in sorted(per_seed) if name in per_seed[s]]
        levels = [v for v in best_curve["level"]
                  if all(v in per_seed[s][name]["level"] for s in seeds)]
        stack = np.array([[per_seed[s][name]["success"][per_seed[s][name]["level"].index(v)]
                           for v in levels] for s in seeds], np.float64)
        stats = [seed_summary(stack[:, i]) for i in range(len(levels))]
        bands = [clip_unit(st["ci95"]) for st in stats]
        out[name] = {"kind": "trained", "level": levels, "n": len(seeds),
                     "mean": [st["mean"] for st in stats], "std": [st["std"] for st in stats],
                     "lo": [b[0] for b in bands], "hi": [b[1] for b in bands],
                     "best_seed": best,
                     "best": [best_curve["success"][best_curve["level"].index(v)]
                              for v in levels]}
    return out


def robustness_summary(study: Study, scenario: str) -> dict[str, Any] | None:
    """The robustness numbers of the policies trained on ``scenario`` and the heuristics,
    or None when the SPEC has no ``[robustness]`` section."""
    spec = study.spec.get("robustness")
    if spec is None:
        return None
    bodies: dict[str, Any] = {}
    for body in spec["bodies"]:
        panels: dict[str, dict[str, Any]] = {}
        for algo in study.algos():
            runs = [d for d in study.robustness.values() if d["meta"]["kind"] == "trained"
                    and entry_of(d["meta"]) == algo
                    and d["meta"]["train_scenario"] == scenario]
            for name, c in _trained(runs, body).items():
                panels.setdefault(name, {})[algo] = c
        for heuristic in study.heuristics():
            data = study.robustness.get(heuristic)
            if data is None:
                continue
            for name, c in _single(data, body).items():
                panels.setdefault(name, {})[heuristic] = {"kind": "heuristic", **c}
        labels = {}
        for data in study.robustness.values():
            labels.update({k: v["label"] for k, v in data["perturbations"].items()})
        order = [*spec["perturbations"], PROFILE]
        bodies[body] = {name: {"label": labels[name], "policies": panels[name],
                               "unchanged": unchanged(panels[name])}
                        for name in order if name in panels}
    return {"scenario": spec["scenario"], "episodes": spec["episodes"], "bodies": bodies}


NO_EFFECT = 0.9
"""The share of a perturbation's points equal to the ideal arena from which the report
calls it one that does not change the outcome."""


def unchanged(policies: dict[str, dict[str, Any]]) -> list[int]:
    """``[identical, points]``: of every policy's points past the first level (the ideal
    arena), how many give exactly the ideal arena's success (a learner's mean over seeds,
    a heuristic's rate)."""
    same = total = 0
    for c in policies.values():
        values = c["mean"] if c["kind"] == "trained" else c["success"]
        same += sum(v == values[0] for v in values[1:])
        total += len(values) - 1
    return [same, total]


def no_effect(panels: dict[str, Any]) -> dict[str, list[int]]:
    """The perturbations (profiles aside) whose points nearly all equal the ideal arena's."""
    return {name: p["unchanged"] for name, p in panels.items()
            if name != PROFILE and p["unchanged"][1]
            and p["unchanged"][0] >= NO_EFFECT * p["unchanged"][1]}


def _cell(c: dict[str, Any] | None, i: int) -> str:
    if c is None:
        return "–"
    if c["kind"] == "heuristic":
        return f"{100 * c['success'][i]:.1f}"
    return (f"{100 * c['mean'][i]:.1f} ± {100 * c['std'][i]:.1f} "
            f"(seed {c['best_seed']}: {100 * c['best'][i]:.1f})")


def robustness_markdown(summary: dict[str, Any], policies: list[str],
                        figures: dict[str, str], labels: dict[str, str] | None = None
                        ) -> list[str]:
    """The section's lines: what was run, then per body a table of success at the
    strongest level of each perturbation and the figure (``figures``: body -> file;
    ``labels``: the variants')."""
    rb = summary
    labels = labels or {}
    lines = ["### Robustness on the MuJoCo arena (collisions decide)", "",
             f"`pe-mujoco robustness` on `{rb['scenario']}`: each perturbation of the arena "
             f"alone, from the ideal arena (level 0) to its strongest level, and the physics "
             f"profiles; {rb['episodes']} episodes per point on the evaluation seeds 10000+i. "
             f"Learners: mean ± std over seeds, and in parentheses the best seed (the highest "
             f"success on the ideal arena). In the figures the mean has a Student-t 95 % band "
             f"across seeds, the best seed is dashed, and each heuristic has the Wilson 95 % "
             f"interval of its episodes.", ""]
    for body, panels in rb["bodies"].items():
        shown = [p for p in policies if any(p in v["policies"] for v in panels.values())]
        lines += [f"#### Body `{body}`: success % at the strongest level", "",
                  "| perturbation | " + " | ".join(labels.get(p) or NAMES.get(p, p)
                                                   for p in shown) + " |",
                  "|---|" + "---|" * len(shown)]
        first = next(iter(panels.values()), None)
        if first is not None:
            lines.append("| ideal arena | " + " | ".join(
                _cell(first["policies"].get(p), 0) for p in shown) + " |")
        idle = no_effect(panels)
        for name, panel in panels.items():
            any_curve = next(iter(panel["policies"].values()))
            level = any_curve["level"][-1]
            label = f"profile `{level}`" if name == PROFILE else f"`{name}` = {level}"
            label += " (no effect)" if name in idle else ""
            lines.append(f"| {label} | " + " | ".join(
                _cell(panel["policies"].get(p), -1) for p in shown) + " |")
        if idle:
            listed = ", ".join(f"`{n}` ({a} of {b})" for n, (a, b) in idle.items())
            lines += ["", f"No effect: {listed} of the points past the ideal arena (every "
                          f"policy, every level) give exactly the ideal arena's success. "
                          f"These perturbations do not reach the outcome in this arena, so "
                          f"their rows say nothing about robustness; the other rows do."]
        if body in figures:
            caption = f"Robustness curves, {body}"
            lines += ["", f"![{caption}](figures/{figures[body]})"]
        lines.append("")
    return lines
