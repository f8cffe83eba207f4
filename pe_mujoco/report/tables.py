"""The report's numbers and words: a summary computed from a ``Study``, then markdown.

``summarise`` does every computation (seed statistics, tests, rliable aggregates, transfer
gaps, the selection's picks and confirmation rows, robustness curves, role weights by
situation); the markdown functions only format it, and ``findings`` turns it into
sentences, so a sentence can never disagree with a table. Each variant of the SPEC is a
policy of its own, printed with its label (the summary's ``labels``, present only when the
SPEC has variants); the tests compare the SPEC's ``reference`` (Multi-Head DDPG itself by
default; the summary's ``reference``, present only when it is another entry) with every
other policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .budget import budget_summary
from .data import Study
from .figures import profile_scores
from .robustness import robustness_summary
from .roles import roles_summary
from .selection import selection_summary
from .stats import Episodes, aggregate, clip_unit, compare, holm, seed_summary, wilson
from .transfer import transfer_summary

REFERENCE = "mhddpg"
NAMES = {"mhddpg": "Multi-Head DDPG", "ddpg": "DDPG", "ppo": "PPO", "dqn": "DQN"}
# The paper's own numbers (Tables 3-4, 10 runs), quoted beside ours, never mixed with them.
# Table 3: success ± sd, avg reward ± sd, steps to capture ± sd.
PAPER_TABLE3 = {"mhddpg": (85.2, 2.1, 14.5, 0.9, 28.9, 2.3),
                "ddpg": (72.6, 3.4, 11.8, 1.3, 39.7, 2.6),
                "ppo": (67.4, 2.2, 10.1, 1.1, 44.2, 2.9),
                "dqn": (61.2, 2.7, 9.3, 1.5, 48.5, 3.1)}
PAPER_TABLE4 = {"dense-15": {"dqn": 54.3, "ppo": 61.8, "ddpg": 67.1, "mhddpg": 81.7},
                "fast-evaders": {"dqn": 45.6, "ppo": 52.0, "ddpg": 60.4, "mhddpg": 75.3},
                "dynamic-obstacles": {"dqn": 40.1, "ppo": 49.2, "ddpg": 57.3, "mhddpg": 69.8}}
PAPER_TABLE4_NAMES = {"dense-15": "Dense Swarm (15 agents)", "fast-evaders": "Faster Evaders",
                      "dynamic-obstacles": "With Obstacles"}


def name(policy: str, labels: dict[str, str] | None = None) -> str:
    """What a table prints for ``policy``: a variant's label, an algorithm's full name."""
    return (labels or {}).get(policy) or NAMES.get(policy, policy)


def labels_of(summary: dict[str, Any], scenario: str) -> dict[str, str]:
    return summary[scenario].get("labels", {})


def reference_of(summary: dict[str, Any], scenario: str) -> str:
    """The policy the tests of ``scenario``'s tables set against every other."""
    return summary[scenario].get("reference", REFERENCE)


def _policies(study: Study) -> list[str]:
    return [*study.algos(), *study.heuristics()]


def _values(study: Study, policy: str, scenario: str, preset: str, backend: str,
            metric: str) -> list[float]:
    if policy in study.algos():
        return study.seeds_of(policy, scenario, preset, backend, metric)
    row = study.heuristic(policy, preset, backend)
    return [] if row is None or row[metric] is None else [row[metric]]


def _episodes(study: Study, heuristic: str, preset: str, backend: str) -> Episodes | None:
    row = study.heuristic(heuristic, preset, backend)
    return None if row is None else Episodes.of(row["success_rate"], row["episodes"])


def _against(study: Study, scenario: str, preset: str, policies: list[str]
             ) -> dict[str, list[float] | Episodes]:
    """What the reference's seeds on ``preset`` (grid) are tested against: each learner's
    seeds, each heuristic's episodes."""
    out: dict[str, list[float] | Episodes] = {}
    for p in policies:
        if p in study.algos():
            seeds = study.seeds_of(p, scenario, preset, "grid")
            if seeds:
                out[p] = seeds
        elif (e := _episodes(study, p, preset, "grid")) is not None:
            out[p] = e
    return out


def _grid_tests(study: Study, scenario: str, presets: list[str]) -> dict[str, Any]:
    """The reference against every other policy on every preset of the grid, Holm over the
    whole table (the family the README's marks and findings come from)."""
    ref = study.reference()
    keys, raw = [], []
    for preset in presets:
        ref_seeds = study.seeds_of(ref, scenario, preset, "grid") if ref in study.algos() \
            else []
        if not ref_seeds:
            continue
        others = _against(study, scenario, preset, [p for p in _policies(study) if p != ref])
        for p, test in compare(ref_seeds, others).items():
            keys.append((preset, p))
            raw.append(test["p"])
    out: dict[str, Any] = {}
    for (preset, p), r, adj in zip(keys, raw, holm(raw), strict=True):
        out.setdefault(preset, {})[p] = {"p": r, "p_holm": adj}
    return out


def summarise(study: Study) -> dict[str, Any]:
    """Every number of the report, per training scenario."""
    out: dict[str, Any] = {}
    ref = study.reference()
    for scenario in study.spec["scenarios"]:
        table3: dict[str, Any] = {}
        for p in _policies(study):
            table3[p] = {"kind": "trained" if p in study.algos() else "heuristic"}
            per_seed = {key: _values(study, p, scenario, scenario, "grid", metric)
                        for metric, key in (("success_rate", "success"),
                                            ("avg_reward_mean", "avg_reward"),
                                            ("steps_to_capture_mean", "steps"))}
            table3[p].update({key: seed_summary(v) for key, v in per_seed.items()})
            table3[p]["seeds"] = per_seed["success"]
            episodes = _episodes(study, p, scenario, "grid") if p not in study.algos() \
                else None
            if episodes is not None:
                table3[p]["episodes"] = episodes.episodes
                table3[p]["wilson95"] = wilson(episodes)
        if ref in table3 and table3[ref]["success"]["n"]:
            others = _against(study, scenario, scenario, [p for p in table3 if p != ref])
            for p, test in compare(table3[ref]["seeds"], others).items():
                table3[p].update(test)
        table4: dict[str, Any] = {}
        for preset in study.presets_for(scenario):
            table4[preset] = {b: {p: seed_summary(_values(study, p, scenario, preset, b,
                                                          "success_rate"))
                                  for p in _policies(study)} for b in study.backends()}
        gaps: dict[str, Any] = {}
        if "mujoco" in study.backends() and "grid" in study.backends():
            for p in _policies(study):
                per = {pr: table4[pr]["mujoco"][p]["mean"] - table4[pr]["grid"][p]["mean"]
                       for pr in table4 if table4[pr]["mujoco"][p]["mean"] is not None
                       and table4[pr]["grid"][p]["mean"] is not None}
                gaps[p] = {"per_preset": per,
                           "mean": float(np.mean(list(per.values()))) if per else None}
        scores = {p: m for p in _policies(study)
                  if (m := profile_scores(study, scenario, p)) is not None}
        presets = study.presets_for(scenario)
        out[scenario] = {"table3": table3, "table4": table4, "gaps": gaps,
                         "aggregate": aggregate(scores, ref) if scores else None,
                         "presets": presets, "tests": _grid_tests(study, scenario, presets)}
        if ref != REFERENCE:  # only SPECs with another reference: other reports unchanged
            out[scenario]["reference"] = ref
        robustness = robustness_summary(study, scenario)
        if robustness is not None:  # only SPECs with [robustness]: other reports unchanged
            out[scenario]["robustness"] = robustness
        roles = roles_summary(study, scenario)
        if roles is not None:  # likewise only sweeps with roles results
            out[scenario]["roles"] = roles
        if study.variants():  # likewise only SPECs with variants
            out[scenario]["labels"] = study.labels()
        transfer = transfer_summary(study, scenario)
        if transfer is not None:  # likewise only SPECs with [transfer]
            out[scenario]["transfer"] = transfer
        selection = selection_summary(study, scenario)
        if selection is not None:  # likewise only SPECs with [selection]
            out[scenario]["selection"] = selection
        budget = budget_summary(study, table3)
        if budget is not None:  # likewise only SPECs training one setting at several budgets
            out[scenario]["budget"] = budget
    return out


# ------------------------------------------------------------------------------ format
def pct(x: float | None, digits: int = 1) -> str:
    return "–" if x is None else f"{100 * x:.{digits}f}"


def _num(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _mean_std(s: dict[str, Any], scale: float = 1.0, digits: int = 1) -> str:
    if s["mean"] is None:
        return "–"
    if s["n"] == 1:
        return f"{scale * s['mean']:.{digits}f}"
    return f"{scale * s['mean']:.{digits}f} ± {scale * s['std']:.{digits}f}"


def _p(x: float | None) -> str:
    if x is None:
        return "–"
    return "< 0.001" if x < 0.001 else f"{x:.3f}"


def p_phrase(x: float) -> str:
    """``p < 0.001`` or ``p = 0.006``, for a sentence."""
    text = _p(x)
    return f"p {text}" if text.startswith("<") else f"p = {text}"


def table3_markdown(summary: dict[str, Any], scenario: str) -> str:
    t3 = summary[scenario]["table3"]
    labels = labels_of(summary, scenario)
    ref = name(reference_of(summary, scenario), labels)
    lines = ["| policy | seeds | success % (mean ± std) | 95 % interval | avg reward | "
             f"steps to capture (successful episodes) | p vs {ref} | Holm |",
             "|---|---|---|---|---|---|---|---|"]
    for p, v in t3.items():
        s = v["success"]
        ci = "–"
        if "wilson95" in v:
            lo, hi = v["wilson95"]
            ci = f"[{pct(lo)}, {pct(hi)}] (Wilson)"
        elif s["ci95"] is not None and s["n"] >= 2:
            lo, hi = clip_unit(s["ci95"])
            ci = f"[{pct(lo)}, {pct(hi)}]"
        who = (str(s["n"]) if v["kind"] == "trained" else
               f"heuristic, {v['episodes']} episodes" if "episodes" in v else "heuristic")
        lines.append(f"| {name(p, labels)} | {who} | "
                     f"{_mean_std(s, 100)} | {ci} | {_mean_std(v['avg_reward'], 1, 2)} | "
                     f"{_mean_std(v['steps'], 1, 1)} | {_p(v.get('p'))} | "
                     f"{_p(v.get('p_holm'))} |")
    return "\n".join(lines)


def paper_table3_markdown() -> str:
    lines = ["| algorithm (paper, Table 3) | success % | avg reward | steps to capture |",
             "|---|---|---|---|"]
    for algo, (s, sd, r, rsd, n, nsd) in PAPER_TABLE3.items():
        lines.append(f"| {name(algo)} | {s} ± {sd} | {r} ± {rsd} | {n} ± {nsd} |")
    return "\n".join(lines)


def aggregate_markdown(summary: dict[str, Any], scenario: str) -> str:
    agg = summary[scenario]["aggregate"]
    labels = labels_of(summary, scenario)
    if agg is None:
        return "_No complete score matrix for rliable yet._"
    ref = name(reference_of(summary, scenario), labels)
    lines = [f"| policy | IQM success % [95 % CI] | P({ref} > policy) [95 % CI] |",
             "|---|---|---|"]
    for p, iqm in agg["iqm"].items():
        lo, hi = agg["iqm_ci95"][p]
        poi = "–"
        if p in agg.get("poi", {}):
            plo, phi = agg["poi_ci95"][p]
            poi = f"{agg['poi'][p]:.2f} [{plo:.2f}, {phi:.2f}]"
        lines.append(f"| {name(p, labels)} | {pct(iqm)} [{pct(lo)}, {pct(hi)}] | {poi} |")
    return "\n".join(lines)


def table4_markdown(summary: dict[str, Any], scenario: str, backends: list[str]) -> str:
    t4 = summary[scenario]["table4"]
    policies = list(summary[scenario]["table3"])
    labels = labels_of(summary, scenario)
    head = " | ".join(f"{name(p, labels)}" for p in policies)
    lines = [f"| preset | backend | {head} |", "|---|---|" + "---|" * len(policies)]
    for preset, per_backend in t4.items():
        for b in backends:
            label = "grid" if b == "grid" else "MuJoCo (physics)"
            cells = " | ".join(_mean_std(per_backend[b][p], 100)
                               + (mark(summary, scenario, preset, p) if b == "grid" else "")
                               for p in policies)
            lines.append(f"| {preset} | {label} | {cells} |")
    return "\n".join(lines)


def mark(summary: dict[str, Any], scenario: str, preset: str, policy: str) -> str:
    """`` ▲`` / `` ▼`` where ``policy`` is above / below the reference on ``preset``
    (grid), significant at 5 % after Holm over the grid table."""
    s = summary[scenario]
    test = s.get("tests", {}).get(preset, {}).get(policy)
    if not test or test["p_holm"] is None or test["p_holm"] >= 0.05:
        return ""
    grid = s["table4"][preset]["grid"]
    return " ▼" if grid[reference_of(summary, scenario)]["mean"] > grid[policy]["mean"] \
        else " ▲"


def gap_markdown(summary: dict[str, Any], scenario: str) -> str:
    gaps = summary[scenario]["gaps"]
    if not gaps:
        return "_Needs both the grid and the MuJoCo backend in the SPEC._"
    presets = summary[scenario]["presets"]
    labels = labels_of(summary, scenario)
    lines = ["| policy | " + " | ".join(presets) + " | mean |",
             "|---|" + "---|" * (len(presets) + 1)]
    for p, g in gaps.items():
        cells = " | ".join(_signed(g["per_preset"].get(pr)) for pr in presets)
        lines.append(f"| {name(p, labels)} | {cells} | {_signed(g['mean'])} |")
    return "\n".join(lines)


def _signed(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:+.1f}"


def paper_table4_markdown() -> str:
    algos = ["dqn", "ppo", "ddpg", "mhddpg"]
    lines = ["| scenario (paper, Table 4) | our preset | " + " | ".join(map(name, algos)) + " |",
             "|---|---|" + "---|" * len(algos)]
    for preset, row in PAPER_TABLE4.items():
        lines.append(f"| {PAPER_TABLE4_NAMES[preset]} | {preset} | "
                     + " | ".join(f"{row[a]}" for a in algos) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- findings
def ranking(values: dict[str, float]) -> str:
    """``values`` (name -> rate, best first) as a ranking: names whose rates print the same
    are tied ("A = B 0.0 %"), and ">" separates only rates that differ."""
    groups: list[tuple[str, list[str]]] = []
    for who, v in values.items():
        if groups and groups[-1][0] == pct(v):
            groups[-1][1].append(who)
        else:
            groups.append((pct(v), [who]))
    return " > ".join(f"{' = '.join(names)} ({shown} %)" for shown, names in groups)


def findings(summary: dict[str, Any], scenario: str) -> list[str]:
    """Sentences generated from the numbers: where the paper is confirmed or contradicted."""
    t3 = summary[scenario]["table3"]
    labels = labels_of(summary, scenario)
    trained = {p: v["success"]["mean"] for p, v in t3.items()
               if v["kind"] == "trained" and v["success"]["mean"] is not None}
    out: list[str] = []
    if not trained:
        return ["No trained policy has been evaluated yet."]
    order = sorted(trained, key=lambda p: (-trained[p], p))
    out.append(f"On `{scenario}`, mean success over seeds ranks "
               f"{ranking({name(p, labels): trained[p] for p in order})}.")
    if scenario == "paper" and set(PAPER_TABLE3) <= set(trained):
        paper_order = sorted(PAPER_TABLE3, key=lambda p: -PAPER_TABLE3[p][0])
        ours = [p for p in order if p in PAPER_TABLE3]  # the paper's algorithms, no variant
        verdict = ("confirms" if ours == paper_order else "contradicts")
        out.append(f"This {verdict} the paper's order (Multi-Head DDPG > DDPG > PPO > DQN, "
                   f"Table 3); the paper's Multi-Head DDPG reaches 85.2 %, ours "
                   f"{pct(trained.get('mhddpg'))} %.")
    ref = reference_of(summary, scenario)
    if ref in trained:
        for p, v in t3.items():
            if p == ref or v.get("p_holm") is None:
                continue
            diff = trained[ref] - v["success"]["mean"]
            sig = v["p_holm"] < 0.05
            word = "above" if diff > 0 else "below"
            p_text = p_phrase(v["p_holm"])
            out.append(f"{name(ref, labels)} is {pct(abs(diff))} points {word} {name(p, labels)} "
                       f"({'significant' if sig else 'not significant'} at 5 % after Holm, "
                       f"{p_text}).")
    t4 = summary[scenario]["table4"]
    ood = [pr for pr in PAPER_TABLE4 if pr in t4 and "grid" in t4[pr]]
    if scenario == "paper" and ood and REFERENCE in trained:
        best = [pr for pr in ood if max(
            (t4[pr]["grid"][p]["mean"] or -1, p) for p in trained)[1] == REFERENCE]
        out.append(f"Out of distribution on the grid, Multi-Head DDPG has the highest success "
                   f"of the learners in {len(best)} of {len(ood)} settings of the paper's "
                   f"Table 4 ({', '.join(best) or 'none'}); the paper reports it best in all "
                   f"three, by over 10 points.")
    gaps = summary[scenario]["gaps"]
    if gaps:
        means = {p: g["mean"] for p, g in gaps.items() if g["mean"] is not None}
        if means:
            worst = min(means, key=lambda p: (means[p], p))
            out.append(f"On the MuJoCo arena (collisions decide), success changes by "
                       f"{_signed(float(np.mean(list(means.values()))))} points on average "
                       f"against the grid; the largest drop is {name(worst, labels)}'s "
                       f"({_signed(means[worst])} points).")
    return out
