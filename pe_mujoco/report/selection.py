"""The selection protocol's tables: every ``[selection]`` group's candidates on the
validation seeds with the pick marked, and the pick confirmed on fresh training seeds and
reported on the evaluation seeds.

The pick is remade here from the validation results alone (``study.jobs.choose``, the
confirmation jobs' own function) and must be the candidate every confirmation run of the
group trained. A confirmation row is the mean over the confirmation seeds of the success on
the training scenario (grid, evaluation seeds 10000+i) with a bootstrap 95 % interval of
the mean (``stats.bootstrap_mean``). Each row is tested against every heuristic (Welch's
t-test against its per-episode outcomes) and against every other group's row (Welch over
seeds), Holm-corrected over the scenario's tests. ``chosen_tomls`` writes each group's pick
as a ``pe-mujoco train --config`` file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..study.jobs import choose, run_id
from ..study.spec import parse_selection, saved_entry
from ..validate import ConfigError
from .data import Study
from .learning import training_signals, training_signals_markdown
from .stats import Episodes, bootstrap_mean, holm, seed_summary, welch, welch_episodes

# RunConfig fields a train file leaves to its command line (the run's seed, its bar, its
# threads) or that the file gives apart (the algorithm, the scenario, the budget).
LEFT_TO_TRAIN = ("seed", "progress", "torch_threads", "algo", "scenario", "episodes")


def selection_spec(study: Study) -> Any:
    """The saved SPEC's ``[selection]`` (None without one), checked as the sweep checks
    it: a ``spec.json`` whose confirmation seeds overlap its selection seeds is refused."""
    table = study.spec.get("selection")
    if table is None:
        return None
    init_from = {v: t.get("init_from") for v, t in study.variants().items()}
    return parse_selection(table, study.algos(), study.spec["seeds"], init_from,
                           "spec.json [selection]")


def selection_summary(study: Study, scenario: str) -> dict[str, Any] | None:
    """Every number of the selection of ``scenario`` (None without ``[selection]``): per
    group its candidates' validation scores, the pick (None while validation results are
    missing) and its confirmation row; the Holm-corrected tests of the rows."""
    sel = selection_spec(study)
    if sel is None:
        return None
    seeds = list(study.spec["seeds"])
    groups: dict[str, Any] = {}
    for group, candidates in sel.groups.items():
        results = {c: [study.validation(run_id(c, scenario, s), scenario) for s in seeds]
                   for c in candidates}
        choice = choose(results, sel.metric)
        trained = sorted({t["confirm"]["entry"] for t in study.confirmations.values()
                          if t["confirm"]["group"] == group and t["scenario"] == scenario})
        if trained and (choice.chosen is None or trained != [choice.chosen]):
            raise ConfigError(
                f"[selection] group {group!r} on {scenario}: its confirmation runs trained "
                f"{trained}, but the validation results pick {choice.chosen!r}; the selection "
                f"seeds or their results changed after the confirmation: confirm again in a "
                f"new SWEEP_DIR")
        rows = sorted((e for e in study.evaluations if e["kind"] == "confirmed"
                       and e["group"] == group and e["train_scenario"] == scenario
                       and e["preset"] == scenario and e["backend"] == "grid"),
                      key=lambda e: e["seed"])
        success = [e["success_rate"] for e in rows]
        steps = [e["steps_to_capture_mean"] for e in rows
                 if e["steps_to_capture_mean"] is not None]
        groups[group] = {
            "candidates": choice.scores, "chosen": choice.chosen,
            "missing": list(choice.missing),
            "confirmation": {"seeds": [e["seed"] for e in rows], "values": success,
                             **{k: v for k, v in seed_summary(success).items() if k != "ci95"},
                             "ci95": bootstrap_mean(success),
                             "steps": seed_summary(steps)["mean"],
                             "episodes": rows[0]["episodes"] if rows else None}}
    candidates = [c for names in sel.groups.values() for c in names]
    return {"metric": sel.metric, "episodes": sel.episodes, "selection_seeds": seeds,
            "confirm_seeds": list(sel.confirm_seeds), "groups": groups,
            "tests": _tests(study, scenario, groups),
            "trainings": training_signals(study, scenario, candidates)}


def _tests(study: Study, scenario: str, groups: dict[str, Any]) -> list[dict[str, Any]]:
    """Each confirmation row against every heuristic's episodes and every later group's
    row, Holm over them all."""
    tests: list[dict[str, Any]] = []
    names = list(groups)
    for i, group in enumerate(names):
        values = groups[group]["confirmation"]["values"]
        for h in study.heuristics():
            e = study.heuristic(h, scenario, "grid")
            if e is not None:
                tests.append({"row": group, "against": h, "kind": "heuristic",
                              "p": welch_episodes(values, Episodes.of(e["success_rate"],
                                                                      e["episodes"]))})
        for other in names[i + 1:]:
            tests.append({"row": group, "against": other, "kind": "group",
                          "p": welch(values, groups[other]["confirmation"]["values"])})
    for t, adjusted in zip(tests, holm([t["p"] for t in tests]), strict=True):
        t["p_holm"] = adjusted
    return tests


# ------------------------------------------------------------------------------ format
def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def _num(x: float | None) -> str:
    return "–" if x is None else f"{x:.1f}"


def _p(x: float | None) -> str:
    return "–" if x is None else "< 0.001" if x < 0.001 else f"{x:.3f}"


def _score(s: dict[str, Any], metric: str) -> str:
    """A candidate's validation mean ± std (success in %)."""
    scale = _pct if metric == "success_rate" else (lambda x: "–" if x is None else f"{x:.3f}")
    if s["mean"] is None:
        return "–"
    return scale(s["mean"]) + ("" if s["std"] is None else f" ± {scale(s['std'])}")


def _confirmation_row(group: str, g: dict[str, Any], who: str) -> str:
    c = g["confirmation"]
    if not c["n"]:
        return f"| {group} | {who} | 0 | – | – | – |"
    ci = "–" if c["ci95"] is None else f"[{_pct(c['ci95'][0])}, {_pct(c['ci95'][1])}]"
    spread = f" ± {_pct(c['std'])}" if c["n"] > 1 else ""
    return (f"| {group} | {who} | {c['n']} | {_pct(c['mean'])}{spread} | {ci} | "
            f"{_num(c['steps'])} |")


def confirmation_table(summary: dict[str, Any], labels: dict[str, str],
                       names: dict[str, str]) -> list[str]:
    """The confirmation rows: per group its pick, seeds, success and interval."""
    lines = ["| group | pick | seeds | success % (mean ± std) | 95 % CI (bootstrap) | "
             "steps to capture |", "|---|---|---|---|---|---|"]
    for group, g in summary["groups"].items():
        chosen = g["chosen"]
        who = "pending" if chosen is None else labels.get(chosen) or names.get(chosen, chosen)
        lines.append(_confirmation_row(group, g, who))
    return lines


def selection_markdown(summary: dict[str, Any], scenario: str, labels: dict[str, str],
                       names: dict[str, str]) -> list[str]:
    """The report's section: the selection table, the confirmation rows and their tests."""
    metric = summary["metric"]
    what = "success %" if metric == "success_rate" else metric
    seeds = ", ".join(map(str, summary["selection_seeds"]))
    lines = ["### Selection on the validation seeds", "",
             f"| group | candidate | validation {what} (mean ± std over seeds) | "
             f"steps to capture | pick |", "|---|---|---|---|---|"]
    for group, g in summary["groups"].items():
        for c, s in g["candidates"].items():
            mark = "**picked**" if c == g["chosen"] else ""
            lines.append(f"| {group} | {labels.get(c) or names.get(c, c)} | "
                         f"{_score(s, metric)} | {_num(s['steps'])} | {mark} |")
    if has_figure(summary):
        caption = f"Validation scores of the candidates, {scenario}"
        lines += ["", f"![{caption}](figures/{figure_file(scenario)})"]
    pending = {g: v["missing"] for g, v in summary["groups"].items() if v["missing"]}
    lines += ["", f"Each candidate trained on the selection seeds {seeds}; its runs' "
                  f"`best.pt` played {summary['episodes']} grid episodes of the validation "
                  f"seeds 20000+i on the training scenario. The pick of each group: the "
                  f"highest mean {metric} over those runs (ties: fewer mean steps to "
                  f"capture, then the listed order). The evaluation seeds take no part in it.",
              ""]
    if pending:
        lines += ["Waiting for validation results of: " + "; ".join(
            f"{g}: {', '.join(m)}" for g, m in pending.items()) + ".", ""]
    if summary.get("trainings"):
        lines += ["### What the candidates' trainings saw", "",
                  *training_signals_markdown(summary["trainings"],
                                             {c: labels.get(c) or names.get(c, c)
                                              for c in summary["trainings"]})]
    lines += ["### The picks confirmed on fresh seeds", "",
              *confirmation_table(summary, labels, names), "",
              f"Each group's pick trained again on the confirmation seeds "
              f"{', '.join(map(str, summary['confirm_seeds']))}, which no choice used, and "
              f"evaluated on the evaluation seeds 10000+i (training scenario, grid). Success: "
              f"mean ± std over those seeds, the interval a bootstrap 95 % interval of the "
              f"mean over seeds; steps to capture: over the successful episodes.", ""]
    tested = [t for t in summary["tests"] if t["p"] is not None]
    if tested:
        lines += ["| row | against | p | Holm |", "|---|---|---|---|"]
        lines += [f"| {t['row']} | {t['against']}"
                  f"{' (heuristic)' if t['kind'] == 'heuristic' else ''} | {_p(t['p'])} | "
                  f"{_p(t['p_holm'])} |" for t in tested]
        lines += ["", "p: Welch's t-test of a confirmation row's seeds against a heuristic's "
                      "per-episode outcomes, or against another group's confirmation seeds; "
                      "Holm: corrected over every test of this table.", ""]
    return lines


def figure_file(scenario: str) -> str:
    """The selection figure of ``scenario`` in the report's ``figures/``."""
    return f"selection-{scenario}.png"


def has_figure(summary: dict[str, Any]) -> bool:
    """Whether any candidate has a validation result to draw."""
    return any(c["values"] for g in summary["groups"].values() for c in g["candidates"].values())


def selection_figure(summary: dict[str, Any], labels: dict[str, str], names: dict[str, str],
                     path: Path) -> None:
    """Each candidate's validation score (its mean a bar, its runs dots), group by group,
    the pick in a darker colour."""
    from .figures import pyplot, save

    plt = pyplot()
    rows = [(group, c, s, c == g["chosen"]) for group, g in summary["groups"].items()
            for c, s in g["candidates"].items()]
    fig, ax = plt.subplots(figsize=(max(4.0, 0.35 * len(rows) + 1.5), 3.0))
    scale = 100 if summary["metric"] == "success_rate" else 1
    for x, (_, _, s, picked) in enumerate(rows):
        colour = "#1f77b4" if picked else "#aec7e8"
        if s["mean"] is not None:
            ax.bar(x, scale * s["mean"], color=colour, width=0.7)
        ax.plot([x] * len(s["values"]), [scale * v for v in s["values"]], "o", ms=3,
                color="0.15", zorder=3)
    for x in [i for i in range(1, len(rows)) if rows[i][0] != rows[i - 1][0]]:
        ax.axvline(x - 0.5, color="0.6", lw=0.6)
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels([f"{group}: {labels.get(c) or names.get(c, c)}"
                        for group, c, _, _ in rows], rotation=60, ha="right")
    what = "success %" if summary["metric"] == "success_rate" else summary["metric"]
    ax.set_ylabel(f"validation {what}")
    if scale == 100:
        ax.set_ylim(0, 100)
    ax.set_title("Dark: each group's pick; dots: its runs", fontsize=8)
    fig.tight_layout()
    save(fig, path)


def selection_block(summary: dict[str, Any], labels: dict[str, str],
                    names: dict[str, str]) -> list[str]:
    """The confirmation rows for a README block."""
    return confirmation_table(summary, labels, names)


# --------------------------------------------------------------------------- train files
def chosen_tomls(study: Study, summary: dict[str, Any]) -> dict[str, str]:
    """Per group with a pick, its settings as a ``pe-mujoco train --config`` file:
    ``chosen-<group>.toml``, or ``chosen-<group>-<scenario>.toml`` when the SPEC trains on
    several scenarios (the pick may differ between them). The same is written for each
    ``[transfer]`` group's best row, chosen on the validation seeds under the group's
    ``select_profile`` (``train/mhddpg-arena.toml`` is such a file)."""
    scenarios = list(summary)
    out = {}
    for scenario, s in summary.items():
        for group, g in (s.get("selection") or {}).get("groups", {}).items():
            if g["chosen"] is None:
                continue
            validation = g["candidates"][g["chosen"]]
            why = [f"# The pick of the [selection] group {group!r} on {scenario}: the "
                   f"candidate {g['chosen']!r},",
                   f"# chosen on the validation seeds (mean "
                   f"{study.spec['selection'].get('metric', 'success_rate')} "
                   f"{validation['mean']:.4g} over the selection seeds "
                   f"{', '.join(map(str, study.spec['seeds']))})."]
            file = _chosen_file(group, scenario, len(scenarios))
            out[file] = _train_file(study, g["chosen"], group, scenario, why, file)
        for group, b in ((s.get("transfer") or {}).get("best_rows") or {}).items():
            if b["chosen"] is None:
                continue
            profile = (b.get("validation_options") or {}).get("physics_profile", "harsh")
            why = [f"# The best row of the [transfer] group {group!r} on {scenario}: the row "
                   f"{b['chosen']!r},",
                   f"# chosen on the validation seeds 20000+i (mean success "
                   f"{b['validation'][b['chosen']]:.4g} over {b.get('validation_episodes')} "
                   f"episodes per training seed",
                   f"# {', '.join(map(str, study.spec['seeds']))}, on the arena in physics "
                   f"mode under {profile!r})."]
            file = _chosen_file(group, scenario, len(scenarios))
            out[file] = _train_file(study, b["chosen"], group, scenario, why, file)
    return out


def _chosen_file(group: str, scenario: str, scenarios: int) -> str:
    return f"chosen-{group}.toml" if scenarios == 1 else f"chosen-{group}-{scenario}.toml"


def _train_file(study: Study, chosen: str, group: str, scenario: str, why: list[str],
                file: str) -> str:
    entry = saved_entry(study.spec, chosen)
    run = {k: v for k, v in entry.run.items() if k not in LEFT_TO_TRAIN}
    tables = {k: run.pop(k, None) for k in ("scenario_overrides", "backend_options",
                                             "curriculum")}
    lines = [*why,
             "# Written by pe-mujoco report; copy it over a preset in train/ to adopt the pick.",
             f"#   pe-mujoco train --config {file} --seed 0 --out runs/{group}-s0",
             f"algo = {_toml(entry.algo)}", f"scenario = {_toml(scenario)}",
             f"episodes = {_toml(entry.episodes or study.spec['episodes'])}"]
    if entry.init_from:  # a fine-tune starts from a run of its source entry
        lines += [f"# It fine-tunes a run of {entry.init_from!r}: train that one first "
                  f"(chosen-style file or SPEC entry), then point init_from at it.",
                  f"init_from = {_toml(f'runs/{entry.init_from}-s0')}"]
    lines += [f"{k} = {_toml(v)}" for k, v in run.items() if v is not None]
    for name, table in [*tables.items(), ("hyperparameters", entry.hyperparameters)]:
        if table:
            lines += ["", f"[{name}]", *(f"{k} = {_toml(v)}" for k, v in table.items()
                                        if v is not None)]
    return "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    """A TOML value: JSON's spelling of strings, numbers, booleans and arrays is TOML's;
    a table is written inline."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(value)
