"""The report's role weights by situation (sweeps with roles results): which head dominates
where, per row of Multi-Head DDPG and each of its variants.

A row is an entry of the SPEC's ``algos`` whose runs have a ``roles.json`` on the training
preset (``role_situations.situation_weights`` of each seed's ``best.pt``), in the SPEC's
order. Per situation of a pursuer (no evader within r_s, one visible but none adjacent, one
adjacent) it holds the mean over seeds of every head's mean weight and of the situation's
share of pursuer-steps; the dominant head is the largest of those means (ties: the first
head). The heuristics with role weights follow as references (their weights are fixed, so
every tied head is dominant). A sentence per row says which head dominates in which
situation; it is made from the same numbers as the table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .data import Study, entry_of
from .figures import HEAD_COLOURS, NAMES, pyplot, save

SHOWN = ("none", "visible", "adjacent")
"""The situations of the table, in the order of ``role_situations.SITUATIONS``."""
WHEN = {"none": "when no evader is visible",
        "visible": "when one is visible but not adjacent", "adjacent": "when one is adjacent"}
WITH = {"none": "with no evader visible", "visible": "with one visible but not adjacent",
        "adjacent": "with one adjacent"}
NEVER = {"none": "was without an evader visible",
         "visible": "had one visible but not adjacent", "adjacent": "had one adjacent"}


def _row(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over ``runs`` (one roles result per seed, or a heuristic's one) per situation."""
    heads = list(runs[0]["heads"])
    situations = {}
    for sit in SHOWN:
        played = [r for r in runs if r["pursuer_steps"]]
        seen = [r["situations"][sit] for r in played if r["situations"][sit]["pursuer_steps"]]
        share = (float(np.mean([r["situations"][sit]["pursuer_steps"] / r["pursuer_steps"]
                                for r in played])) if played else None)
        if not seen:
            situations[sit] = {"share": share, "seeds": 0, "mean_weights": None,
                               "dominant": None, "dominant_seeds": None}
            continue
        mean = {h: float(np.mean([s["mean_weights"][h] for s in seen])) for h in heads}
        dominant = max(heads, key=lambda h: mean[h])
        situations[sit] = {"share": share, "seeds": len(seen), "mean_weights": mean,
                           "dominant": dominant,
                           "dominant_seeds": sum(s["dominant"] == dominant for s in seen)}
    return {"heads": heads, "episodes": runs[0]["episodes"], "situations": situations}


def roles_summary(study: Study, scenario: str) -> dict[str, Any] | None:
    """``{"rows": {entry: row}, "heuristics": {name: row}}`` of the policies trained on
    ``scenario`` and the heuristics on it, or None when no run trained on it has roles
    results (the report then has no such section). A row: ``heads``, ``episodes``,
    ``seeds`` (trained rows) and per situation ``share``, ``seeds``, ``mean_weights``,
    ``dominant`` and ``dominant_seeds`` (the seeds whose own largest mean weight is that
    head's; all but ``share`` None where no pursuer-step was in that situation)."""
    rows = {}
    for entry in study.algos():
        runs = sorted((d for d in study.roles if d["meta"]["kind"] == "trained"
                       and entry_of(d["meta"]) == entry
                       and d["meta"]["train_scenario"] == scenario
                       and d.get("situations") is not None),
                      key=lambda d: d["meta"]["seed"])
        heads = {tuple(r["heads"]) for r in runs}
        if len(heads) > 1:
            raise ValueError(f"the roles results of {entry} on {scenario} name different "
                             f"heads: {sorted(heads)}")
        if runs:
            rows[entry] = {"seeds": [r["meta"]["seed"] for r in runs], **_row(runs)}
    if not rows:
        return None
    heuristics = {}
    for name in study.heuristics():
        found = [d for d in study.roles if d["meta"]["kind"] == "heuristic"
                 and d["meta"]["algo"] == name and d["meta"]["preset"] == scenario
                 and d.get("situations") is not None]
        if found:
            heuristics[name] = _row(found)
    return {"rows": rows, "heuristics": heuristics}


def _label(policy: str, labels: dict[str, str]) -> str:
    return labels.get(policy) or NAMES.get(policy, policy)


def row_finding(label: str, row: dict[str, Any]) -> str:
    """One sentence: the dominant head of each situation with its mean weight and in how
    many seeds it is the largest."""
    sits = row["situations"]
    seen = [s for s in SHOWN if sits[s]["dominant"] is not None]
    if not seen:
        return f"{label}: no pursuer-step was recorded."
    weight = {s: f"{sits[s]['mean_weights'][sits[s]['dominant']]:.2f}, "
                 f"{sits[s]['dominant_seeds']} of {sits[s]['seeds']} seeds" for s in seen}
    heads = {sits[s]["dominant"] for s in seen}
    if len(heads) == 1 and len(seen) > 1:
        head = heads.pop()
        text = (f"{label}: {head} dominates in every situation: "
                + ", ".join(f"{WITH[s]} ({weight[s]})" for s in seen))
    else:
        parts = [f"{sits[s]['dominant']} dominates {WHEN[s]} ({weight[s]})" if i == 0 else
                 f"{sits[s]['dominant']} {WHEN[s]} ({weight[s]})" for i, s in enumerate(seen)]
        text = f"{label}: " + ", ".join(parts)
    missing = [s for s in SHOWN if s not in seen]
    if missing:
        text += "; no pursuer-step " + " or ".join(NEVER[s] for s in missing)
    return text + "."


def roles_findings(roles: dict[str, Any], labels: dict[str, str]) -> list[str]:
    """One sentence per trained row, in the SPEC's order."""
    return [row_finding(_label(p, labels), row) for p, row in roles["rows"].items()]


def _cells(row: dict[str, Any], sit: str, heads: list[str], fixed: bool) -> list[str]:
    s = row["situations"][sit]
    share = "–" if s["share"] is None else f"{100 * s['share']:.1f}"
    mean = s["mean_weights"]
    cells = [share]
    for h in heads:
        if h not in row["heads"] or mean is None:
            cells.append("–")
            continue
        text = f"{mean[h]:.2f}"
        top = max(mean.values())
        bold = mean[h] == top if fixed else h == s["dominant"]
        cells.append(f"**{text}**" if bold else text)
    return cells


def roles_markdown(roles: dict[str, Any], scenario: str, labels: dict[str, str] | None = None,
                   figure: str | None = None) -> list[str]:
    """The section's lines: what was measured, the table, a sentence per row, the figure."""
    labels = labels or {}
    every = [*roles["rows"].values(), *roles["heuristics"].values()]
    heads = list(dict.fromkeys(h for row in every for h in row["heads"]))
    episodes = sorted({row["episodes"] for row in every})
    lines = ["### Role weights by situation", "",
             f"Every pursuer-step of {' or '.join(map(str, episodes))} noise-free grid "
             f"episodes (evaluation seeds 10000+i) of each run's `best.pt` on `{scenario}` (a "
             f"variant under its scenario fields), split by what the pursuer senses: **none**, "
             f"no live evader within r_s; **visible**, one within r_s but none adjacent; "
             f"**adjacent**, one on a von Neumann neighbour cell. Per situation: its share of "
             f"the pursuer-steps (%) and each head's mean weight, both averaged over seeds; "
             f"in bold the dominant head (the largest mean weight). The heuristics' weights "
             f"are fixed; they show how often their pursuers meet each situation.", "",
             "| policy | seeds | situation | pursuer-steps % | " + " | ".join(heads) + " |",
             "|---|---|---|---|" + "---|" * len(heads)]
    for group, fixed in ((roles["rows"], False), (roles["heuristics"], True)):
        for p, row in group.items():
            seeds = "heuristic" if fixed else str(len(row["seeds"]))
            for i, sit in enumerate(SHOWN):
                who = [_label(p, labels), seeds] if i == 0 else ["", ""]
                lines.append("| " + " | ".join([*who, sit, *_cells(row, sit, heads, fixed)])
                             + " |")
    lines += [""] + [f"- {s}" for s in roles_findings(roles, labels)] + [""]
    if figure is not None:
        caption = f"Mean role weight per situation, {scenario}"
        lines += [f"![{caption}](figures/{figure})", ""]
    return lines


def roles_figure(roles: dict[str, Any], scenario: str, path: Path,
                 labels: dict[str, str] | None = None) -> None:
    """Stacked bars: per trained row, one bar per situation of its heads' mean weights
    (the share of pursuer-steps under each bar)."""
    plt = pyplot()
    labels = labels or {}
    rows = roles["rows"]
    fig, axes = plt.subplots(1, len(rows), figsize=(max(4.0, 2.6 * len(rows)) + 1.2, 3.0),
                             sharey=True, squeeze=False)
    handles: dict[str, Any] = {}
    for ax, (p, row) in zip(axes[0], rows.items(), strict=True):
        bottom = np.zeros(len(SHOWN))
        for h in row["heads"]:
            height = np.array([(row["situations"][s]["mean_weights"] or {}).get(h, 0.0)
                               for s in SHOWN])
            bars = ax.bar(range(len(SHOWN)), height, bottom=bottom, width=0.7,
                          color=HEAD_COLOURS.get(h, "0.5"), label=h)
            handles.setdefault(h, bars)
            bottom += height
        ticks = [s if row["situations"][s]["share"] is None else
                 f"{s}\n{100 * row['situations'][s]['share']:.0f} %" for s in SHOWN]
        ax.set_xticks(range(len(SHOWN)), ticks)
        ax.set(ylim=(0, 1.02), title=f"{_label(p, labels)} ({len(row['seeds'])} seeds)")
        ax.title.set_fontsize(7)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].set_ylabel("mean weight (mean over seeds)")
    fig.legend(list(handles.values()), list(handles), loc="center right", fontsize=7,
               frameon=False)
    fig.suptitle(f"role weights by situation, {scenario} (under each bar: its share of "
                 f"pursuer-steps)")
    fig.tight_layout(rect=(0, 0, 1 - 1.0 / fig.get_figwidth(), 1))
    save(fig, path)
