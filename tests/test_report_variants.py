"""``pe-mujoco report`` of a sweep with a variant: its own row and curve everywhere, under its
label, in the SPEC's order; byte-identical reruns; role weights per head."""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import pytest
from conftest import built_report, rebuilt_without, tree

from pe_mujoco.commands import cli
from pe_mujoco.report.data import reduce_trace
from pe_mujoco.report.figures import roles
from pe_mujoco.report.markdown import build_report, readme_block

LABEL = "MH-DDPG + flank/search/hold"
POLICIES = ["mhddpg", "mhddpg-plus", "pursuit-only", "equal-weights"]


@pytest.fixture(scope="module")
def report(variant_sweep, tmp_path_factory) -> Path:
    return built_report(variant_sweep, tmp_path_factory, "variant-report")


def _gz_json(path: Path) -> dict:
    return json.loads(gzip.decompress(path.read_bytes()))


def _table(text: str, heading: str) -> list[str]:
    """The rows of the first markdown table after ``heading``."""
    rest = text.split(heading, 1)[1].lstrip("\n").split("\n\n", 1)[0]
    return rest.splitlines()


def test_the_variant_is_a_row_of_every_table_under_its_label(report):
    text = (report / "README.md").read_text()
    summary = json.loads((report / "summary.json").read_text())["paper"]
    assert list(summary["table3"]) == POLICIES
    assert summary["labels"] == {"mhddpg-plus": LABEL}
    plus = summary["table3"]["mhddpg-plus"]
    assert plus["kind"] == "trained" and plus["success"]["n"] == 2
    assert plus["p"] is not None and plus["p_holm"] is not None  # tested against MH-DDPG
    rows = _table(text, "### Table 3 analog (grid, training preset)")
    assert [r.split(" | ")[0] for r in rows[2:]] == [
        "| Multi-Head DDPG", f"| {LABEL}", "| pursuit-only", "| equal-weights"]
    assert rows[3].startswith(f"| {LABEL} | 2 | ")
    table4 = _table(text, "### Table 4 analog: out of distribution, grid\n")  # no MuJoCo
    assert table4[0] == f"| preset | backend | Multi-Head DDPG | {LABEL} | pursuit-only | " \
                        f"equal-weights |"
    assert [len(r.split(" | ")) for r in table4[2:]] == [6, 6]  # paper, fast-evaders
    aggregates = _table(text, "### Aggregates (rliable, grid, training preset and OOD presets)")
    assert aggregates[3].startswith(f"| {LABEL} | ")
    robustness = _table(text, "#### Body `holonomic`: success % at the strongest level")
    assert robustness[0] == f"| perturbation | Multi-Head DDPG | {LABEL} | pursuit-only | " \
                            f"equal-weights |"
    assert "(seed " in robustness[2].split(" | ")[2]  # a learner's cell: mean and best seed
    assert f"{LABEL} (" in text.split("### What the numbers say", 1)[1].split("###")[0]
    assert f"- **{LABEL}** (`mhddpg-plus`): `mhddpg` with hyperparameters `heads = " in text
    assert "scenario `memory = true`, `stay_norm = 0.5` (training and every evaluation)" in text
    # The README block of the project prints the label too.
    block = readme_block(json.loads((report / "summary.json").read_text()), "x.md")
    assert f"| {LABEL} | " in block


def test_another_reference_is_the_row_every_test_is_against(report, tmp_path):
    """With ``reference = "mhddpg-plus"`` the variant's seeds are tested against every other
    row (Welch against each learner's seeds and against each heuristic's episodes), and the
    headings and sentences name it; without the key the report is as it always was."""
    from pe_mujoco.report.stats import Episodes, welch, welch_episodes

    data = tmp_path / "data"
    shutil.copytree(report / "data", data)
    spec = json.loads((data / "spec.json").read_text())
    (data / "spec.json").write_text(json.dumps({**spec, "reference": "mhddpg-plus"}))
    out = tmp_path / "report"
    build_report(data, out)
    summary = json.loads((out / "summary.json").read_text())["paper"]
    t3 = summary["table3"]
    assert summary["reference"] == "mhddpg-plus" and "p" not in t3["mhddpg-plus"]
    plus = t3["mhddpg-plus"]["seeds"]
    assert t3["mhddpg"]["p"] == welch(plus, t3["mhddpg"]["seeds"])
    heuristic = t3["pursuit-only"]
    assert heuristic["p"] == welch_episodes(
        plus, Episodes.of(heuristic["seeds"][0], heuristic["episodes"]))
    assert set(summary["aggregate"]["poi"]) == {"mhddpg", "pursuit-only", "equal-weights"}
    text = (out / "README.md").read_text()
    assert f"p vs {LABEL} | Holm |" in text and f"P({LABEL} > policy)" in text
    assert f"p: Welch's t-test (scipy) of {LABEL}'s seeds" in text
    assert f"- {LABEL} is " in text and "- Multi-Head DDPG is " not in text
    default = json.loads((report / "summary.json").read_text())["paper"]
    assert "reference" not in default and "p" not in default["table3"]["mhddpg"]
    assert "p vs Multi-Head DDPG | Holm |" in (report / "README.md").read_text()


def test_the_readme_block_marks_a_row_with_fewer_seeds_than_the_others(report, tmp_path):
    """A sweep stopped midway: a row with fewer evaluated seeds than the fullest says so in
    the README block (a complete report's block has no such note)."""
    out = rebuilt_without(report, tmp_path, "mhddpg-plus-paper-s1/*-grid.*")
    block = readme_block(json.loads((out / "summary.json").read_text()), "x.md")
    row = next(line for line in block.splitlines() if line.startswith(f"| {LABEL} |"))
    assert row.split(" | ")[1].endswith(" (1/2)"), row  # the training preset's column
    full = readme_block(json.loads((report / "summary.json").read_text()), "x.md")
    assert "(1/2)" not in full and "(2/2)" not in full


def test_the_variant_has_its_own_figures(report, tmp_path, capsys):
    """The report keeps the reference's figures; the variant's are drawn on demand."""
    text = (report / "README.md").read_text()
    for figure in ("role-weights", "weight-heatmap", "weights-vs-forces"):
        kept = f"{figure}-paper.png"
        assert (report / "figures" / kept).read_bytes()[:4] == b"\x89PNG", kept
        assert f"figures/{kept}" in text, kept
        assert not (report / "figures" / f"{figure}-paper-mhddpg-plus.png").exists()
        out = tmp_path / f"{figure}-paper-mhddpg-plus.png"
        assert cli.main(["report", str(report / "data"), "--figure", figure,
                         "--policy", "mhddpg-plus", "--out", str(out)]) == 0
        assert out.read_bytes()[:4] == b"\x89PNG", figure
    printed = capsys.readouterr().out
    assert f"Role weights over time per pursuer (Fig. 7), {LABEL}: mhddpg-plus-paper-s" in printed
    assert "Weights against force magnitudes (Fig. 9), all traced runs" in text


def test_rerun_and_rebuild_from_data_are_byte_identical(variant_sweep, report, tmp_path):
    build_report(variant_sweep, tmp_path / "again")
    assert tree(tmp_path / "again") == tree(report)
    build_report(report / "data", tmp_path / "rebuilt")
    assert tree(tmp_path / "rebuilt") == tree(report)


def test_the_data_copy_keeps_each_trace_compact_and_whole(variant_sweep, report, tmp_path):
    """A report's data/ holds each trace gzipped and reduced to what the figures draw (the
    sweep's trace, timing aside), and an older report's plain trace.json is replaced rather
    than read twice."""
    sweep_traces = sorted(variant_sweep.glob("results/*/trace.json"))
    assert sweep_traces
    for path in sweep_traces:
        copy = report / "data" / path.parent.name / "trace.json.gz"
        assert not copy.with_suffix("").exists()
        original = json.loads(path.read_text())
        original.pop("timing")
        assert _gz_json(copy) == reduce_trace(original)
        assert copy.stat().st_size * 10 < path.stat().st_size
    stale = tmp_path / "data"
    shutil.copytree(report / "data", stale)
    old = stale / sweep_traces[0].parent.name / "trace.json"
    old.write_text(json.dumps({**_gz_json(old.with_suffix(".json.gz")), "run": "stale"}))
    build_report(stale, tmp_path / "rebuilt")
    assert not (tmp_path / "rebuilt/data" / old.parent.name / "trace.json").exists()
    assert tree(tmp_path / "rebuilt") == tree(report)


def test_traces_with_a_weight_per_head_draw_one_line_per_head(variant_sweep, report, tmp_path):
    """A trace that names each head's weight (``w_<head>``, its force ``f_<head>`` where
    there is one) is drawn head by head; the paper's α β γ traces stay as they were."""
    data = tmp_path / "data"
    shutil.copytree(report / "data", data)
    paper = _gz_json(data / "mhddpg-paper-s0/trace.json.gz")
    assert [r[0] for r in roles(paper)] == ["alpha", "beta", "gamma"]
    heads = ["goal", "coh", "sep", "flank", "search", "hold"]
    for path in sorted(data.glob("mhddpg-plus-paper-s*/trace.json.gz")):
        trace = json.loads((variant_sweep / "results" / path.parent.name / "trace.json")
                           .read_text())
        weights = {"goal": trace["alpha"], "coh": trace["beta"], "sep": trace["gamma"]}
        # The extra heads' columns: the paper heads' weights in another order (any numbers
        # in [0, 1] draw; the figure only has to place each under its own head).
        weights.update(flank=trace["gamma"], search=trace["beta"], hold=trace["alpha"])
        # Without a force for search and hold (the sweep's traces hold every head's): those
        # heads are drawn without one.
        per_head = {k: v for k, v in trace.items()
                    if k not in ("alpha", "beta", "gamma", "f_search", "f_hold")}
        per_head.update({f"w_{h}": weights[h] for h in heads})
        per_head["f_flank"] = trace["f_coh"]
        path.write_bytes(gzip.compress(json.dumps(per_head).encode()))  # a whole trace
    trace = _gz_json(path)
    drawn = roles(trace)
    assert [r[0] for r in drawn] == [f"w_{h}" for h in heads]
    assert [r[1] for r in drawn] == heads  # the legend names the head
    assert [r[3] for r in drawn] == ["f_goal", "f_coh", "f_sep", "f_flank", None, None]
    assert len({r[2] for r in drawn}) == len(heads)  # a colour per head
    assert [r[0] for r in roles(reduce_trace(trace))] == [f"w_{h}" for h in heads]
    out = tmp_path / "out"
    build_report(data, out)
    assert tree(out / "figures") == tree(report / "figures")  # the reference's, unchanged
    for figure in ("role-weights", "weight-heatmap", "weights-vs-forces"):
        drawn_from = {}
        for name, source in (("before", report / "data"), ("after", out / "data")):
            png = tmp_path / f"{figure}-{name}.png"
            assert cli.main(["report", str(source), "--figure", figure,
                             "--policy", "mhddpg-plus", "--out", str(png)]) == 0
            drawn_from[name] = png.read_bytes()
        assert drawn_from["after"] != drawn_from["before"], figure
