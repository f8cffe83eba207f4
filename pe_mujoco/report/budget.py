"""Training-budget curves: success against training episodes, wherever a SPEC trains one
configuration at several budgets.

Entries of ``algos`` whose settings (algorithm, hyperparameters, run settings, scenario
fields, fine-tune source) are the same and whose training episodes differ form one curve,
ordered by episodes; each point is the entry's Table 3 success on the training scenario
(grid, evaluation seeds), mean ± std over its seeds. No choice is made from it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..study.spec import saved_entry
from .data import Study


def budget_curves(study: Study) -> list[list[tuple[str, int]]]:
    """Each group of two or more entries equal but for their episodes, as ``(entry,
    episodes)`` by episodes, in the order of ``algos``."""
    groups: dict[str, list[tuple[str, int]]] = {}
    for name in study.algos():
        e = saved_entry(study.spec, name)
        key = json.dumps([e.algo, e.hyperparameters, e.run, e.scenario, e.init_from],
                         sort_keys=True, default=str)
        groups.setdefault(key, []).append((name, int(e.episodes or study.spec["episodes"])))
    return [sorted(g, key=lambda p: p[1]) for g in groups.values()
            if len(g) > 1 and len({episodes for _, episodes in g}) == len(g)]


def budget_summary(study: Study, table3: dict[str, Any]) -> list[dict[str, Any]] | None:
    """The curves with each point's success (None: the SPEC has no curve)."""
    curves = budget_curves(study)
    if not curves:
        return None
    return [{"entries": [name for name, _ in curve],
             "points": [{"entry": name, "episodes": episodes,
                         **{k: v for k, v in table3[name]["success"].items() if k != "ci95"}}
                        for name, episodes in curve]} for curve in curves]


def figure_file(scenario: str) -> str:
    """The budget figure of ``scenario`` in the report's ``figures/``."""
    return f"budget-{scenario}.png"


def has_figure(curves: list[dict[str, Any]]) -> bool:
    """Whether any point of the curves has a success to draw."""
    return any(p["mean"] is not None for c in curves for p in c["points"])


def budget_figure(curves: list[dict[str, Any]], names: dict[str, str], path: Path) -> None:
    """Success against training episodes, one line per curve, ± std over seeds."""
    from .figures import pyplot, save

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.5, 3.0))
    for curve in curves:
        points = [p for p in curve["points"] if p["mean"] is not None]
        ax.errorbar([p["episodes"] for p in points], [100 * p["mean"] for p in points],
                    yerr=[100 * (p["std"] or 0.0) for p in points], marker="o", capsize=3,
                    label=names.get(curve["entries"][0], curve["entries"][0]))
    ax.set(xscale="log", xlabel="training episodes", ylabel="success % (evaluation seeds)",
           ylim=(0, 100))
    ax.set_xticks(sorted({p["episodes"] for c in curves for p in c["points"]}))
    ax.get_xaxis().set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x:,.0f}"))
    ax.get_xaxis().set_minor_formatter(plt.NullFormatter())
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)


def budget_markdown(curves: list[dict[str, Any]], names: dict[str, str],
                    scenario: str) -> list[str]:
    """The report's section: per curve, success at each budget, and its figure."""
    lines = ["### Training budget", "",
             "| configuration | training episodes | seeds | success % (mean ± std) |",
             "|---|---|---|---|"]
    for curve in curves:
        first = names.get(curve["entries"][0], curve["entries"][0])
        for p in curve["points"]:
            success = "–" if p["mean"] is None else f"{100 * p['mean']:.1f}" + (
                f" ± {100 * p['std']:.1f}" if p["n"] > 1 else "")
            lines.append(f"| {first} | {p['episodes']:,} | {p['n']} | {success} |")
    if has_figure(curves):
        lines += ["", f"![Success against training episodes, {scenario}]"
                      f"(figures/{figure_file(scenario)})"]
    lines += ["", "One configuration trained for several budgets (entries that differ only in "
                  "their episodes), each evaluated as in Table 3 (training scenario, grid, "
                  "evaluation seeds). No choice is made from it.", ""]
    return lines
