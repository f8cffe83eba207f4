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

import argparse
import json
from pathlib import Path
from typing import Any

from ..files import atomic_directory, atomic_write_json, atomic_write_text
from ..validate import ConfigError

START, END = "<!-- results:start -->", "<!-- results:end -->"


def markers(name: str = "") -> tuple[str, str]:
    """The README markers of the block of report ``name`` (several reports, several
    blocks)."""
    if not name:
        return START, END
    return f"<!-- results:{name}:start -->", f"<!-- results:{name}:end -->"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep_dir", metavar="SWEEP_DIR",
                        help="a sweep directory, or a report's data/ folder")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="report directory (default: docs/results); with --figure, "
                             "the PNG file to write")
    parser.add_argument("--readme", default=None, metavar="FILE",
                        help="also rewrite the results block of this markdown file")
    parser.add_argument("--link", default=None, metavar="PATH",
                        help="where the README's block links to (default: OUT/README.md)")
    parser.add_argument("--block", default=None, metavar="NAME",
                        help="name of the README block, between <!-- results:NAME:start --> "
                             "and <!-- results:NAME:end --> (default: the name of OUT)")
    drawn = parser.add_argument_group(
        "one figure on demand", "draw any figure of the results, kept in the report or "
        "not, into --out FILE.png (nothing else is written); --figure list prints every "
        "figure with the command that draws it")
    drawn.add_argument("--figure", default=None, metavar="KIND",
                       help="list, or one of: " + ", ".join(_kinds()))
    drawn.add_argument("--scenario", default=None, metavar="NAME",
                       help="the training scenario (default: the SPEC's first)")
    drawn.add_argument("--policy", default=None, metavar="ENTRY",
                       help="learning-curves, profile, role-situations, robustness: the "
                            "variant to draw beside the reference (default: the reference "
                            "and the algorithms); role-weights, weight-heatmap, "
                            "weights-vs-forces: the traced entry (default: the reference)")
    drawn.add_argument("--body", default=None, metavar="BODY",
                       help="robustness: the body (default: the SPEC's first)")


def _kinds() -> tuple[str, ...]:
    from .report_catalogue import KINDS

    return KINDS


def run(args: argparse.Namespace) -> int:
    if args.figure is not None:
        return draw_figure(args)
    for flag in ("scenario", "policy", "body"):
        if getattr(args, flag) is not None:
            raise ConfigError(f"--{flag} only goes with --figure KIND")
    out = Path(args.out or "docs/results")
    summary = build_report(args.sweep_dir, out)
    print(f"wrote {out / 'README.md'}, {len(list((out / 'figures').glob('*.png')))} figures, "
          f"data/ ({sum(1 for p in (out / 'data').rglob('*') if p.is_file())} files)")
    if args.readme:
        name = args.block if args.block is not None else out.name
        link = args.link or (out / "README.md").as_posix()
        update_readme(Path(args.readme), readme_block(summary, link, name), name)
        print(f"updated the results block {name!r} of {args.readme}")
    return 0


def draw_figure(args: argparse.Namespace) -> int:
    """``--figure``: one figure of the results into ``--out``, or ``list``."""
    from .report_catalogue import Catalogue
    from .report_data import load_study

    catalogue = Catalogue(load_study(args.sweep_dir))
    if args.figure == "list":
        for f in catalogue.figures:
            print(f"{'kept ' if f.kept else '     '}{f.command(args.sweep_dir)}")
        return 0
    figure = catalogue.find(args.figure, args.scenario, args.policy, args.body)
    if args.out is None or not args.out.endswith(".png"):
        raise ConfigError(f"--out {args.out!r}: --figure writes one PNG file; give "
                          f"--out FILE.png (e.g. --out {figure.file})")
    if not catalogue.draw(figure, Path(args.out)):
        raise ConfigError(f"--figure {args.figure}: nothing to draw for {figure.file}")
    print(f"wrote {args.out} ({figure.caption})")
    return 0


def build_report(sweep_dir: str | Path, out: Path) -> dict[str, Any]:
    """Write the whole report; returns its summary (what ``summary.json`` holds)."""
    from .report_data import copy_data, load_study
    from .report_tables import summarise

    data = out / "data"
    copy_data(sweep_dir, data)
    study = load_study(data)  # the report is built from its own copy: rebuildable from it
    summary = summarise(study)
    with atomic_directory(out / "figures") as figures:  # a killed report keeps the old ones
        shown, robustness, roles = _draw_figures(study, summary, figures)
    atomic_write_json(out / "summary.json", _plain(summary))
    atomic_write_text(out / "README.md",
                      report_markdown(study, summary, shown, robustness, roles))
    return summary


def _draw_figures(study: Any, summary: dict[str, Any], figures: Path
                  ) -> tuple[dict[str, list[tuple[str, str]]], dict[str, dict[str, str]],
                             dict[str, str]]:
    """The figures the report keeps (``report_catalogue``) into ``figures``; returns what
    the README shows: the (caption, file) items per scenario, the robustness figures per
    body and the role-situation figure of each scenario."""
    from .report_catalogue import Catalogue

    catalogue = Catalogue(study)
    shown: dict[str, list[tuple[str, str]]] = {s: [] for s in summary}
    robustness: dict[str, dict[str, str]] = {}
    roles: dict[str, str] = {}
    for f in (f for f in catalogue.figures if f.kept):
        if not catalogue.draw(f, figures / f.file):
            continue
        if f.kind == "robustness":
            robustness.setdefault(f.scenario, {})[f.body] = f.file
        elif f.kind == "role-situations":
            roles[f.scenario] = f.file
        else:
            shown.setdefault(f.scenario, []).append((f.caption, f.file))
    return shown, robustness, roles


def _plain(x: Any) -> Any:
    return json.loads(json.dumps(x))


def report_markdown(study: Any, summary: dict[str, Any],
                    shown: dict[str, list[tuple[str, str]]],
                    robustness: dict[str, dict[str, str]] | None = None,
                    roles: dict[str, str] | None = None) -> str:
    """The report's README; ``robustness``: per scenario, body -> robustness figure;
    ``roles``: per scenario, the figure of its role weights by situation."""
    from .report_robustness import robustness_markdown
    from .report_roles import roles_markdown
    from .report_tables import (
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
    for scenario in summary:
        lines += [f"## `{scenario}`", "", "### What the numbers say", ""]
        lines += [f"- {s}" for s in findings(summary, scenario)]
        ref = name(reference_of(summary, scenario), labels_of(summary, scenario))
        lines += ["", "### Table 3 analog (grid, training preset)", "",
                  table3_markdown(summary, scenario), "",
                  f"p: Welch's t-test (scipy) of {ref}'s seeds against each learner's; "
                  "against a heuristic (deterministic, one value), a one-sample t-test. Holm: "
                  "the same p-values after Holm's step-down correction over the table.", ""]
        if scenario == "paper":
            lines += ["The paper's own Table 3, as printed (not measured here):", "",
                      paper_table3_markdown(), ""]
        lines += ["### Aggregates (rliable, grid, training preset and OOD presets)", "",
                  aggregate_markdown(summary, scenario), "",
                  "IQM: interquartile mean over runs × presets with stratified-bootstrap 95 % "
                  "intervals; P(·): probability of improvement.", "",
                  "### Table 4 analog: out of distribution, grid and MuJoCo arena", "",
                  table4_markdown(summary, scenario, study.backends()), "",
                  "### Transfer gap: MuJoCo arena minus grid, success points", "",
                  gap_markdown(summary, scenario), ""]
        if scenario == "paper":
            lines += ["The paper's own Table 4, as printed (grid only; not measured here):", "",
                      paper_table4_markdown(), ""]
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
    lines += _on_demand_markdown()
    return "\n".join(lines).rstrip() + "\n"


def _on_demand_markdown() -> list[str]:
    """How to draw the figures the report does not keep."""
    from .report_catalogue import KINDS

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
        lines.append(f"- **{study.labels()[v]}** (`{v}`): `{d['algo']}`"
                     + (f" with {'; '.join(parts)}" if parts else "") + ".")
    return [*lines, ""]


def _settings(table: dict[str, Any]) -> str:
    return ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in table.items())


def readme_block(summary: dict[str, Any], link: str, name: str = "") -> str:
    """The README's results section: success on each training preset, grid and physics."""
    from .report_tables import findings
    from .report_tables import name as policy_name

    start, end = markers(name)
    lines = [start, "", f"Generated by `pe-mujoco report` (full tables, statistics and "
                        f"figures: [{link}]({link})). Success rate, mean ± std over seeds, "
                        f"`best.pt`, evaluation seeds:", ""]
    for scenario, s in summary.items():
        t4 = s["table4"][scenario]
        backends = list(t4)
        head = " | ".join("grid" if b == "grid" else "MuJoCo (physics)" for b in backends)
        lines += [f"| `{scenario}` | {head} |", "|---|" + "---|" * len(backends)]
        trained = [p for p, v in s["table3"].items() if v["kind"] == "trained"]
        most = {b: max((t4[b][q]["n"] for q in trained), default=0) for b in backends}
        for p in s["table3"]:
            cells = []
            for b in backends:
                v = t4[b][p]
                cells.append("–" if v["mean"] is None else (
                    f"{100 * v['mean']:.1f} %" if v["n"] == 1 else
                    f"{100 * v['mean']:.1f} ± {100 * v['std']:.1f} %"))
                if p in trained and v["mean"] is not None and v["n"] < most[b]:
                    cells[-1] += f" ({v['n']} of {most[b]} seeds so far)"
            lines.append(f"| {policy_name(p, s.get('labels'))} | " + " | ".join(cells) + " |")
        lines += [""] + [f"- {f}" for f in findings(summary, scenario)] + [""]
    lines.append(end)
    return "\n".join(lines)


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

