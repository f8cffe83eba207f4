"""``pe-mujoco report SWEEP_DIR --out docs/results``: the study's tables and figures.

Reads only the sweep's result JSONs (or a report's own ``data/`` copy) and writes
``OUT/README.md`` (Table 3 and Table 4 analogs, statistics, the paper's numbers beside ours,
findings in sentences, the robustness curves of a SPEC with ``[robustness]``, the role
weights by situation of a sweep with roles results),
``OUT/figures/*.png`` (the few a reader needs, ``report_catalogue``) and ``OUT/data/`` (the
results it was built from, so it can be rebuilt and checked without the checkpoints). The
same results give the same bytes. ``--readme README.md`` also rewrites the block between
the markers ``<!-- results:start -->`` and ``<!-- results:end -->`` of that file.
``--figure KIND --out FILE.png`` draws one figure, kept or not, instead of the report
(``--figure list`` names every figure the results can give).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..files import atomic_directory, atomic_write_json, atomic_write_text, json_text
from ..validate import ConfigError
from .budget import budget_markdown
from .selection import chosen_tomls

START, END = "<!-- results:start -->", "<!-- results:end -->"


def markers(name: str = "") -> tuple[str, str]:
    """The README markers of the block of report ``name`` (several reports, several
    blocks)."""
    if not name:
        return START, END
    return f"<!-- results:{name}:start -->", f"<!-- results:{name}:end -->"


def build_report(sweep_dir: str | Path, out: Path, replays: bool = False) -> dict[str, Any]:
    """Write the whole report; returns its summary (what ``summary.json`` holds). With
    ``replays``, also a replay page per learner and heuristic (``report.replays``),
    linked from the README beside the figures."""
    from .data import copy_data, load_study
    from .tables import summarise

    data = out / "data"
    copy_data(sweep_dir, data)
    study = load_study(data)  # the report is built from its own copy: rebuildable from it
    summary = summarise(study)
    with atomic_directory(out / "figures") as figures:  # a killed report keeps the old ones
        shown, robustness, roles = _draw_figures(study, summary, figures)
    pages = None
    if replays:
        from .replays import write_replays

        pages = write_replays(study, Path(sweep_dir), out)
        if not pages:
            raise ConfigError(f"--replays: nothing to replay from {str(sweep_dir)!r} (it needs "
                              f"the episode strip and the runs' checkpoints: a SWEEP_DIR)")
    atomic_write_json(out / "summary.json", _plain(summary))
    atomic_write_text(out / "README.md",
                      report_markdown(study, summary, shown, robustness, roles, pages))
    for file, text in chosen_tomls(study, summary).items():
        atomic_write_text(out / file, text)
    return summary


def report_texts(data: Path) -> dict[str, str]:
    """``summary.json`` and ``README.md`` as ``build_report`` writes them from a report's
    ``data/``, without drawing a figure (the README names the figures the drawing gives);
    ``tests/test_report.py`` checks the committed reports with it."""
    from .data import load_study
    from .tables import summarise

    study = load_study(data)
    summary = summarise(study)
    shown, robustness, roles = _draw_figures(study, summary, None)
    return {"summary.json": json_text(_plain(summary)),
            "README.md": report_markdown(study, summary, shown, robustness, roles),
            **chosen_tomls(study, summary)}


def _draw_figures(study: Any, summary: dict[str, Any], figures: Path | None
                  ) -> tuple[dict[str, list[tuple[str, str]]], dict[str, dict[str, str]],
                             dict[str, str]]:
    """The figures the report keeps (``report_catalogue``) into ``figures``; returns what
    the README shows: the (caption, file) items per scenario, the robustness figures per
    body and the role-situation figure of each scenario. ``figures`` None: nothing is
    drawn, and every kept figure is listed (a kept figure always has rows to draw)."""
    from .catalogue import Catalogue

    catalogue = Catalogue(study)
    shown: dict[str, list[tuple[str, str]]] = {s: [] for s in summary}
    robustness: dict[str, dict[str, str]] = {}
    roles: dict[str, str] = {}
    for f in (f for f in catalogue.figures if f.kept):
        if figures is not None and not catalogue.draw(f, figures / f.file):
            continue
        if f.kind == "robustness" and f.group is None:
            robustness.setdefault(f.scenario, {})[f.body] = f.file
        elif f.kind == "role-situations":
            roles[f.scenario] = f.file
        else:
            shown.setdefault(f.scenario, []).append((f.caption, f.file))
    if figures is not None:
        _draw_selection(study, summary, figures)
        _draw_budget(summary, figures)
    return shown, robustness, roles


def _budget_names(summary: dict[str, Any], scenario: str) -> dict[str, str]:
    from .tables import labels_of, name

    return {e: name(e, labels_of(summary, scenario))
            for curve in summary[scenario]["budget"] for e in curve["entries"]}


def _draw_budget(summary: dict[str, Any], figures: Path) -> None:
    """The budget figure of each scenario with a curve to draw (its section links it)."""
    from .budget import budget_figure, figure_file, has_figure

    for scenario, s in summary.items():
        if "budget" in s and has_figure(s["budget"]):
            budget_figure(s["budget"], _budget_names(summary, scenario),
                          figures / figure_file(scenario))


def _draw_selection(study: Any, summary: dict[str, Any], figures: Path) -> None:
    """The selection figure of each scenario whose candidates have validation results
    (the selection section links it)."""
    from .selection import figure_file, has_figure, selection_figure
    from .tables import NAMES

    for scenario, s in summary.items():
        if "selection" in s and has_figure(s["selection"]):
            selection_figure(s["selection"], study.labels(), NAMES,
                             figures / figure_file(scenario))


def _plain(x: Any) -> Any:
    return json.loads(json.dumps(x))


def report_markdown(study: Any, summary: dict[str, Any],
                    shown: dict[str, list[tuple[str, str]]],
                    robustness: dict[str, dict[str, str]] | None = None,
                    roles: dict[str, str] | None = None,
                    replays: list[tuple[str, str]] | None = None) -> str:
    """The report's README; ``robustness``: per scenario, body -> robustness figure;
    ``roles``: per scenario, the figure of its role weights by situation; ``replays``:
    (caption, file) of the replay pages, on the strip's scenario."""
    from .robustness import robustness_markdown
    from .roles import roles_markdown
    from .selection import selection_markdown
    from .tables import (
        NAMES,
        aggregate_markdown,
        findings,
        gap_markdown,
        labels_of,
        name,
        paper_table3_markdown,
        paper_table4_markdown,
        reference_of,
        table3_markdown,
        table4_markdown,
    )
    from .transfer import transfer_markdown

    spec = study.spec
    ev = spec["evaluate"]
    n_files = len(study.evaluations)
    lines = [
        "# Results", "",
        f"Generated by `pe-mujoco report` from {n_files} evaluation files of one sweep "
        f"(`data/spec.json`): {', '.join(spec['algos'])} on {', '.join(spec['scenarios'])}, "
        f"seeds {', '.join(map(str, spec['seeds']))}, {spec['episodes']} training episodes "
        f"each; heuristics {', '.join(spec['heuristics'])}. Do not edit by hand: rerun "
        f"`pe-mujoco report` instead.", "",
        f"Every trained policy is its run's `best.pt` (best validation success on the seeds "
        f"20000+i during training), evaluated without exploration noise on the evaluation "
        f"seeds 10000+i: {ev['episodes']} episodes per grid evaluation, "
        f"{ev['mujoco_episodes']} per MuJoCo evaluation. On the MuJoCo arena the evaluations "
        f"use `conflicts=\"physics\"` (every move sent at once, collisions decide); reserve "
        f"mode is not run again because it equals the grid step for step (the parity tests "
        f"prove it). Success is a percentage; ± is the standard deviation over seeds and the "
        f"interval a Student-t 95 % interval of the mean over seeds.", ""]
    lines += _variants_markdown(study)
    lines += trained_on_markdown(study)
    lines += _selection_markdown(study)
    for scenario in summary:
        lines += [f"## `{scenario}`", "", "### What the numbers say", ""]
        lines += [f"- {s}" for s in findings(summary, scenario)]
        ref = name(reference_of(summary, scenario), labels_of(summary, scenario))
        lines += ["", "### Table 3 analog (grid, training preset)", "",
                  table3_markdown(summary, scenario), "",
                  f"p: Welch's t-test (scipy) of {ref}'s seeds against each learner's seeds, "
                  "and against each heuristic's per-episode outcomes (0 or 1 each), so a "
                  "heuristic's rate keeps its binomial uncertainty; its interval is Wilson's "
                  "over its episodes. Holm: the same p-values after Holm's step-down "
                  "correction over the table. Steps to capture: the mean over the successful "
                  "episodes only. Avg reward: the mean over pursuers of the undiscounted return of "
                  "our Eq. 6 rewards (DESIGN §2); the paper does not say how it normalised "
                  "its own, so the two are on different scales and not comparable.", ""]
        if scenario == "paper":
            lines += ["The paper's own Table 3, as printed (not measured here; its average "
                      "reward is on the paper's own scale, not comparable with ours):", "",
                      paper_table3_markdown(), ""]
        ood = len(summary[scenario]["presets"]) > 1
        lines += [f"### Aggregates (rliable, grid, training preset"
                  f"{' and OOD presets' if ood else ''})", "",
                  aggregate_markdown(summary, scenario), "",
                  f"IQM: interquartile mean over runs{' × presets' if ood else ''} with "
                  f"stratified-bootstrap 95 % intervals; P(·): probability of improvement.", "",
                  f"### Table 4 analog: {'out of distribution, ' if ood else ''}grid"
                  f"{' and MuJoCo arena' if 'mujoco' in study.backends() else ''}", "",
                  table4_markdown(summary, scenario, study.backends()), "",
                  f"▲ / ▼ (grid): above / below {ref}, significant at 5 % after Holm over "
                  f"every grid cell of this table (Welch's t-test against its seeds, or "
                  f"against a heuristic's episodes).", "",
                  "### Transfer gap: MuJoCo arena minus grid, success points", "",
                  gap_markdown(summary, scenario), ""]
        if scenario == "paper":
            lines += ["The paper's own Table 4, as printed (grid only; not measured here):", "",
                      paper_table4_markdown(), ""]
        if "budget" in summary[scenario]:
            lines += budget_markdown(summary[scenario]["budget"],
                                     _budget_names(summary, scenario), scenario)
        if "transfer" in summary[scenario]:
            lines += transfer_markdown(summary[scenario]["transfer"],
                                       labels_of(summary, scenario), NAMES)
        if "selection" in summary[scenario]:
            lines += selection_markdown(summary[scenario]["selection"], scenario,
                                        study.labels(), NAMES)
        if "robustness" in summary[scenario]:
            lines += robustness_markdown(summary[scenario]["robustness"],
                                         [*study.algos(), *study.heuristics()],
                                         (robustness or {}).get(scenario, {}),
                                         study.labels())
        if "roles" in summary[scenario]:
            lines += roles_markdown(summary[scenario]["roles"], scenario, study.labels(),
                                    (roles or {}).get(scenario))
        if shown.get(scenario):
            lines += ["### Figures", ""]
            for caption, file in shown[scenario]:
                lines += [f"**{caption}**", "", f"![{caption}](figures/{file})", ""]
        if replays and study.strip and study.strip["scenario"] == scenario:
            from .replays import replays_markdown

            lines += replays_markdown(replays, scenario, study.strip["seed"])
    lines += _on_demand_markdown()
    return "\n".join(lines).rstrip() + "\n"


def _on_demand_markdown() -> list[str]:
    """How to draw the figures the report does not keep."""
    from .catalogue import KINDS

    return ["## More figures", "",
            "The report keeps the figures of the reference and the algorithms; every other "
            "one (each variant beside the reference, each traced row's role weights on each "
            "scenario) is drawn on demand from `data/`, from this folder:", "", "```bash",
            "pe-mujoco report data --figure list  # every figure, with its command",
            "pe-mujoco report data --figure KIND --scenario NAME --policy ENTRY "
            "--out FILE.png", "```", "",
            f"KIND: {', '.join(f'`{k}`' for k in KINDS)}.", ""]


def _variants_markdown(study: Any) -> list[str]:
    """What each variant of the SPEC changes from its algorithm (nothing without variants)."""
    variants = study.variants()
    if not variants:
        return []
    lines = ["Variants (a row and a curve each, under their label):", ""]
    for v, d in variants.items():
        parts = [f"{k} {_settings(d[k])}" for k in ("hyperparameters", "run") if d[k]]
        if d["scenario"]:
            parts.append(f"scenario {_settings(d['scenario'])} (training and every evaluation)")
        if d.get("episodes"):
            parts.append(f"{d['episodes']} training episodes")
        lines.append(f"- **{study.labels()[v]}** (`{v}`): `{d['algo']}`"
                     + (f" with {'; '.join(parts)}" if parts else "") + ".")
    return [*lines, ""]


def trained_on_markdown(study: Any) -> list[str]:
    """Where each row's policies learned, when that is not the grid for all of them, and
    which runs they were fine-tuned from (nothing when every row trained on the grid)."""
    from .data import trained_on

    rows = trained_on(study.spec)
    if all(r == ("grid", {}, None) for r in rows.values()):
        return []
    labels = study.labels()

    def text(backend: str, options: dict[str, Any], source: str | None) -> str:
        where = f"`{backend}`" + (f" with {_settings(options)}" if options else "")
        if source in rows:
            where += f", fine-tuned from the same seed's run of **{labels.get(source, source)}**"
        elif source:
            where += f", fine-tuned from `{source}`"
        return where

    if len(set(map(repr, rows.values()))) == 1:
        return [f"Every learner trained on {text(*next(iter(rows.values())))}.", ""]
    lines = ["Trained on (the backend each row's policies learned on; the tables say what "
             "they are evaluated on):", ""]
    lines += [f"- **{labels.get(n, n)}**: {text(*r)}." for n, r in rows.items()]
    return [*lines, ""]


def _selection_markdown(study: Any) -> list[str]:
    """Where a choice among the SPEC's variants stands: every row here is measured on the
    evaluation seeds, so a choice made from these tables was made on them (a ``[selection]``
    section makes it on the validation seeds, and its own section replaces this note)."""
    if not study.variants() or "selection" in study.spec:
        return []
    return ["Selection: every row here is measured on the evaluation seeds 10000+i only. A "
            "choice made from these tables (a preset, a variant, an aid kept or dropped, such "
            "as `train/mhddpg-plus.toml`'s) was made on the evaluation seeds, not on held-out "
            "validation seeds (20000+i), and its margin is not confirmed: the same choice "
            "remade on validation seeds, with the evaluation seeds only reporting it, is "
            "still to be done.", ""]


def _settings(table: dict[str, Any]) -> str:
    return ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in table.items())


BLOCK_LINES = 30
"""The most lines a README block holds, its markers included."""
BLOCK_FINDINGS = 8


def readme_block(summary: dict[str, Any], link: str, name: str = "") -> str:
    """The README's results block: one table (rows: policies and variants; columns: the
    presets, grid, and each training preset on the MuJoCo arena), marked where the
    reference differs after Holm, then only the differences significant after Holm."""
    from .tables import name as policy_name
    from .tables import reference_of

    start, end = markers(name)
    first = next(iter(summary))
    if "transfer" in summary[first]:
        return _transfer_block(summary, link, name)
    if "selection" in summary[first]:
        return _selection_block(summary, link, name)
    labels = summary[first].get("labels")
    ref = policy_name(reference_of(summary, first), labels)
    columns = [(s, pr, "grid") for s, v in summary.items() for pr in v["presets"]]
    columns += [(s, s, "mujoco") for s, v in summary.items() if "mujoco" in v["table4"][s]]
    rows = list(dict.fromkeys(p for v in summary.values() for p in v["table3"]))
    lines = [start, f"Generated by `pe-mujoco report` ([full report]({link})): success % on "
                    f"the evaluation seeds, mean over seeds (heuristics: over their episodes). "
                    f"▲ / ▼: above / below {ref}, significant at 5 % after Holm (Welch's "
                    f"t-test, grid); (n/N): seeds evaluated so far.", "",
             "| policy | " + " | ".join(_column(c, len(summary)) for c in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for p in rows:
        cells = [_block_cell(summary, c, p) for c in columns]
        lines.append(f"| {policy_name(p, labels)} | " + " | ".join(cells) + " |")
    found = _significant(summary)
    room = min(BLOCK_FINDINGS, BLOCK_LINES - len(lines) - 3)
    if len(found) > room:
        found = [*found[:room - 1], f"… and {len(found) - room + 1} more significant "
                                    f"differences in the full report."]
    lines += [""] + [f"- {f}" for f in found] + ([""] if found else []) + [end]
    return "\n".join(lines)


def _transfer_block(summary: dict[str, Any], link: str, name: str) -> str:
    """The README block of a SPEC with ``[transfer]``: the trained-on x tested-on table of
    each training scenario."""
    from .transfer import transfer_block

    return _section_block(summary, link, name, "transfer", transfer_block, (
        "success % on the evaluation seeds, mean ± std over seeds (heuristics: over their "
        "episodes), by what each row was trained on and where it is tested. ▲ / ▼: above / "
        "below the learner's grid-trained row, significant at 5 % after Holm."))


def _selection_block(summary: dict[str, Any], link: str, name: str) -> str:
    """The README block of a SPEC with ``[selection]``: each group's pick (made on the
    validation seeds) confirmed on fresh training seeds, per training scenario."""
    from .selection import selection_block

    return _section_block(summary, link, name, "selection", selection_block, (
        "each group's pick, chosen on the validation seeds and trained again on fresh "
        "seeds, with its success % on the evaluation seeds (mean ± std over those seeds, "
        "bootstrap 95 % interval)."))


def _section_block(summary: dict[str, Any], link: str, name: str, key: str,
                   table: Any, intro: str) -> str:
    """A README block of one section's table per training scenario (``table`` gives its
    lines), cut to ``BLOCK_LINES`` lines, markers included."""
    from .tables import NAMES

    start, end = markers(name)
    lines = [start, f"Generated by `pe-mujoco report` ([full report]({link})): {intro}", ""]
    for scenario, s in summary.items():
        lines += [f"`{scenario}`:", "", *table(s[key], s.get("labels", {}), NAMES), ""]
    if len(lines) + 1 > BLOCK_LINES:
        lines = [*lines[:BLOCK_LINES - 2], "… (the rest in the full report)"]
    return "\n".join([*lines, end])


def _column(c: tuple[str, str, str], scenarios: int) -> str:
    scenario, preset, backend = c
    where = f"`{preset}`" + (" MuJoCo" if backend == "mujoco" else "")
    return where if scenarios == 1 or preset == scenario else f"{where} (from `{scenario}`)"


def _block_cell(summary: dict[str, Any], c: tuple[str, str, str], p: str) -> str:
    from .tables import mark, pct

    scenario, preset, backend = c
    s = summary[scenario]
    v = s["table4"][preset][backend].get(p)
    if v is None or v["mean"] is None:
        return "–"
    cell = pct(v["mean"])
    if backend == "grid":
        cell += mark(summary, scenario, preset, p)
    if s["table3"].get(p, {}).get("kind") == "trained":
        most = max(w["n"] for q, w in s["table4"][preset][backend].items()
                   if s["table3"].get(q, {}).get("kind") == "trained")
        if v["n"] < most:
            cell += f" ({v['n']}/{most})"
    return cell


def _significant(summary: dict[str, Any]) -> list[str]:
    """The reference's differences significant after Holm, on the training presets first,
    the largest first."""
    from .tables import name as policy_name
    from .tables import p_phrase, pct, reference_of

    found = []
    for scenario, s in summary.items():
        labels, ref = s.get("labels"), reference_of(summary, scenario)
        for preset, tests in s.get("tests", {}).items():
            grid = s["table4"][preset]["grid"]
            for p, t in tests.items():
                if t["p_holm"] is None or t["p_holm"] >= 0.05:
                    continue
                diff = grid[ref]["mean"] - grid[p]["mean"]
                where = f"`{preset}`" if preset == scenario or len(summary) == 1 else \
                    f"`{preset}` (trained on `{scenario}`)"
                found.append(((preset != scenario, -abs(diff)), (
                    f"{policy_name(ref, labels)} is {pct(abs(diff))} points "
                    f"{'above' if diff > 0 else 'below'} {policy_name(p, labels)} on {where} "
                    f"(Holm {p_phrase(t['p_holm'])}).")))
    return [text for _, text in sorted(found, key=lambda f: f[0])]


def update_readme(path: Path, block: str, name: str = "") -> None:
    start, end = markers(name)
    text = path.read_text()
    if start not in text or end not in text:
        raise ConfigError(f"--readme {str(path)!r} has no {start} ... {end} block to rewrite")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    atomic_write_text(path, head + block + tail)


def readme_is_current(readme: Path, data: Path, link: str = "docs/results/README.md",
                      name: str = "") -> bool:
    """True when ``readme``'s block ``name`` is what the report's ``summary.json`` (beside
    ``data``) gives."""
    start, end = markers(name)
    text = readme.read_text()
    if start not in text or end not in text:
        return False
    current = start + text.split(start, 1)[1].split(end, 1)[0] + end
    summary = json.loads((Path(data).parent / "summary.json").read_text())
    return current == readme_block(summary, link, name)
