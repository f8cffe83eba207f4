"""``pe-mujoco report``: every table and figure from a real tiny sweep, byte-identical
reruns, the README check, and the statistics against scipy's, statsmodels' and rliable's."""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from pe_mujoco.experiments import cli
from pe_mujoco.experiments.report_cmd import (
    END,
    START,
    build_report,
    readme_block,
    readme_is_current,
    update_readme,
)
from pe_mujoco.experiments.report_stats import aggregate, compare, holm, seed_summary

ROOT = Path(__file__).resolve().parents[1]
@pytest.fixture(scope="module")
def sweep(tiny_sweep) -> Path:
    return tiny_sweep


@pytest.fixture(scope="module")
def report(sweep, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("out") / "results"
    assert cli.main(["report", str(sweep), "--out", str(out)]) == 0
    return out


def tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_report_has_every_table_and_figure(report):
    text = (report / "README.md").read_text()
    for heading in ("### What the numbers say", "### Table 3 analog",
                    "The paper's own Table 3", "### Aggregates (rliable",
                    "### Table 4 analog", "### Transfer gap", "The paper's own Table 4"):
        assert heading in text, heading
    for figure in ("learning-curves-paper", "profile-paper", "role-weights-paper",
                   "weight-heatmap-paper", "weights-vs-forces-paper", "episode-strip"):
        png = report / "figures" / f"{figure}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", figure
        assert f"figures/{figure}.png" in text
    assert "| Multi-Head DDPG | 85.2 ± 2.1 |" in text  # the paper's number, labelled
    assert "| fast-evaders | MuJoCo (physics) |" in text
    summary = json.loads((report / "summary.json").read_text())
    t3 = summary["paper"]["table3"]
    assert set(t3) == {"mhddpg", "pursuit-only", "equal-weights"}
    assert t3["pursuit-only"]["p_holm"] is not None and t3["mhddpg"]["success"]["n"] == 2
    # Per-episode CSVs, gzipped, beside the small metrics JSONs.
    csv_lines = gzip.decompress((report / "data/mhddpg-paper-s0/paper-grid.csv.gz")
                                .read_bytes()).decode().splitlines()
    assert csv_lines[0] == "seed,success,steps,avg_reward" and len(csv_lines) == 13
    assert "episode_success" not in json.loads(
        (report / "data/mhddpg-paper-s0/paper-grid.json").read_text())


def test_rerun_and_rebuild_from_data_are_byte_identical(sweep, report, tmp_path):
    again = tmp_path / "again"
    build_report(sweep, again)
    (again / "figures" / "from-an-older-study.png").write_bytes(b"stale")
    build_report(sweep, again)  # over its own output: stale figures go, no temp dir stays
    assert tree(again) == tree(report)
    assert sorted(p.name for p in again.iterdir()) == ["README.md", "data", "figures",
                                                       "summary.json"]
    rebuilt = tmp_path / "rebuilt"
    build_report(report / "data", rebuilt)
    assert tree(rebuilt) == tree(report)


def test_readme_check_catches_an_edited_number(report, tmp_path):
    summary = json.loads((report / "summary.json").read_text())
    readme = tmp_path / "README.md"
    readme.write_text(f"# project\n\n{START}\nold\n{END}\n\nmore text\n")
    update_readme(readme, readme_block(summary, "docs/results/README.md"))
    assert readme_is_current(readme, report / "data")
    assert readme.read_text().endswith("\n\nmore text\n")
    text = readme.read_text()
    mh = next(line for line in text.splitlines() if line.startswith("| Multi-Head DDPG |"))
    number = mh.split("|")[2].split()[0]
    edited = str(round(float(number) + 1.0, 1))
    readme.write_text(text.replace(mh, mh.replace(number, edited, 1)))
    assert not readme_is_current(readme, report / "data")


def test_committed_results_match_their_data(tmp_path):
    """Every committed report and the README's results blocks are what the report makes of
    the committed data: no number in them is typed by hand."""
    reports = sorted(p.parent for p in (ROOT / "docs" / "results").glob("*/summary.json"))
    assert reports, "docs/results holds no report"
    readme = (ROOT / "README.md").read_text()
    for report in reports:
        rebuilt = tmp_path / report.name
        build_report(report / "data", rebuilt)
        for name in ("README.md", "summary.json"):
            assert (rebuilt / name).read_bytes() == (report / name).read_bytes(), \
                f"docs/results/{report.name}/{name} differs from its data"
        summary = json.loads((report / "summary.json").read_text())
        block = readme_block(summary, f"docs/results/{report.name}/README.md", report.name)
        assert block in readme, f"README.md's block {report.name!r} differs from the report"


def test_seed_statistics_equal_scipy():
    x = [0.91, 0.95, 0.97, 0.93, 0.99]
    s = seed_summary(x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert s["mean"] == pytest.approx(np.mean(x)) and s["std"] == pytest.approx(np.std(x, ddof=1))
    assert s["ci95"] == pytest.approx((lo, hi))


def test_welch_and_holm_equal_scipy_and_statsmodels():
    from statsmodels.stats.multitest import multipletests

    rng = np.random.default_rng(0)
    ref = rng.normal(0.9, 0.02, 10)
    others = {"a": list(rng.normal(0.88, 0.03, 10)), "b": list(rng.normal(0.7, 0.05, 10)),
              "c": 0.95}
    out = compare(list(ref), others)
    raw = [stats.ttest_ind(ref, others["a"], equal_var=False).pvalue,
           stats.ttest_ind(ref, others["b"], equal_var=False).pvalue,
           stats.ttest_1samp(ref, 0.95).pvalue]
    assert [out[k]["p"] for k in "abc"] == pytest.approx(raw)
    assert [out[k]["p_holm"] for k in "abc"] == pytest.approx(
        list(multipletests(raw, method="holm")[1]))
    assert holm([0.04, None, 0.01]) == pytest.approx([0.04, None, 0.02])


def test_iqm_and_improvement_equal_rliable():
    from rliable import metrics

    rng = np.random.default_rng(1)
    scores = {"mhddpg": rng.random((6, 3)), "ppo": rng.random((6, 3))}
    out = aggregate(scores, "mhddpg")
    for k, v in scores.items():
        assert out["iqm"][k] == pytest.approx(metrics.aggregate_iqm(v))
        lo, hi = out["iqm_ci95"][k]
        assert lo <= out["iqm"][k] <= hi
    assert out["poi"]["ppo"] == pytest.approx(
        metrics.probability_of_improvement(scores["mhddpg"], scores["ppo"]))
    assert aggregate(scores, "mhddpg") == out  # a fixed bootstrap seed: reproducible


def test_report_of_a_folder_without_results_is_an_error(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "holds no sweep results" in capsys.readouterr().err


def test_readme_without_markers_is_an_error(report, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# nothing to rewrite\n")
    with pytest.raises(ValueError, match="results:"):
        update_readme(readme, "x")
    shutil.rmtree(tmp_path / "unused", ignore_errors=True)
