"""Robustness figures (matplotlib, Agg): success against level, one panel per perturbation,
one line per policy with its 95 % band, the physics profiles in a panel of their own.

``draw`` takes ready curves, so ``pe-mujoco robustness`` (a line per policy, Wilson bands)
and the report (``report_figure``: the mean over seeds with a band across seeds, the best
seed, the heuristics) share one layout. Saved without a timestamp: same results, same
bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..study.robustness import PROFILE, curves
from .figures import pyplot, save

COLUMNS = 4
PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:olive", "tab:cyan", "0.3")


@dataclass
class Curve:
    """One line: success ``y`` at ``x`` (levels, or profile names), band ``lo``..``hi``."""

    label: str
    colour: str
    x: list[Any]
    y: list[float]
    lo: list[float] | None = None
    hi: list[float] | None = None
    dashed: bool = False


def draw(panels: dict[str, tuple[str, list[Curve]]], title: str, path: Path) -> None:
    """``panels``: title -> (x label, curves). Named levels sit at 0, 1, 2, ... in the
    order they first appear."""
    plt = pyplot()
    n = len(panels)
    cols = min(COLUMNS, n)
    rows = math.ceil(n / cols)
    width = max(3.0 * cols, 7.5)  # room for the title and the legend under few panels
    fig, axes = plt.subplots(rows, cols, figsize=(width, 2.4 * rows + 1.1), squeeze=False,
                             sharey=True)
    handles: dict[str, Any] = {}
    for ax, (name, (xlabel, lines)) in zip(axes.flat, panels.items(), strict=False):
        names = list(dict.fromkeys(v for c in lines for v in c.x if isinstance(v, str)))
        for c in lines:
            x = [names.index(v) if isinstance(v, str) else v for v in c.x]
            (line,) = ax.plot(x, c.y, color=c.colour, lw=1.2, marker="o", ms=2.5,
                              ls="--" if c.dashed else "-", label=c.label)
            handles.setdefault(c.label, line)
            if c.lo is not None and c.hi is not None:
                ax.fill_between(x, c.lo, c.hi, color=c.colour, alpha=0.15, lw=0)
        if names:
            ax.set_xticks(range(len(names)), names)
        ax.set(title=name, xlabel=xlabel, ylim=(-0.02, 1.02))
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("success rate")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    ncol = max(1, min(len(handles), int(width // 2.5)))
    legend_height = 0.16 * math.ceil(len(handles) / ncol) + 0.1  # inches
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=ncol,
               fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, legend_height / fig.get_figheight(), 1, 1))
    save(fig, path)


def robustness_figure(data: dict[str, Any], body: str, path: Path) -> None:
    """The figure of ``pe-mujoco robustness``: every policy of ``data`` on ``body``, each
    point's Wilson 95 % interval as its band."""
    colour = {p: PALETTE[i % len(PALETTE)] for i, p in enumerate(data["policies"])}
    panels = {}
    for name, per_policy in curves(data, body).items():
        label = data["perturbations"][name]["label"]
        panels[name if name != PROFILE else "profiles"] = (label, [
            Curve(p, colour[p], c["level"], c["success"], c["lo"], c["hi"])
            for p, c in per_policy.items()])
    draw(panels, f"success on the MuJoCo arena (collisions decide), {data['scenario']}, "
                 f"{body}\n{data['episodes']} episodes per point, Wilson 95 % bands", path)


def report_figure(summary: dict[str, Any], body: str, policies: list[str], path: Path,
                  labels: dict[str, str], colour_of: dict[str, str]) -> bool:
    """The report's figure of ``body`` (``summary``: ``robustness_summary``'s) for the
    ``policies`` in that order: a learner's mean over seeds with its band and its best seed
    dashed, a heuristic's curve with its Wilson band. False (no figure) when none of them
    has a curve."""
    from .figures import NAMES

    drawn = {}
    for name, panel in summary["bodies"][body].items():
        lines = []
        for p in (p for p in policies if p in panel["policies"]):
            c = panel["policies"][p]
            colour = colour_of.get(p, "0.5")
            who = labels.get(p) or NAMES.get(p, p)
            if c["kind"] == "trained":
                lines += [Curve(f"{who}, mean of {c['n']} seeds", colour,
                                c["level"], c["mean"], c["lo"], c["hi"]),
                          Curve(f"{who}, seed {c['best_seed']} (best)",
                                colour, c["level"], c["best"], dashed=True)]
            else:
                lines.append(Curve(p, colour, c["level"], c["success"], c["lo"], c["hi"]))
        if lines:
            drawn["profiles" if name == PROFILE else name] = (panel["label"], lines)
    if not drawn:
        return False
    draw(drawn, f"success on the MuJoCo arena (collisions decide), {summary['scenario']}, "
                f"{body}\n{summary['episodes']} episodes per point; learners: mean over "
                f"seeds (band: t 95 % across seeds) and best seed (dashed)", path)
    return True
