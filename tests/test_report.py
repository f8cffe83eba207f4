"""``pe-mujoco report``: every table and figure from a real tiny sweep, byte-identical
reruns, the README check, and the statistics against scipy's, statsmodels' and rliable's."""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import built_report, tree
from scipy import stats

from pe_mujoco.commands import cli
from pe_mujoco.report import stats as report_stats
from pe_mujoco.report.markdown import (
    BLOCK_LINES,
    END,
    START,
    _draw_figures,
    build_report,
    readme_block,
    readme_is_current,
    report_texts,
    update_readme,
)
from pe_mujoco.report.stats import (
    BOOTSTRAP_SEED,
    PROFILE_TAUS,
    Episodes,
    aggregate,
    compare,
    holm,
    seed_summary,
    select,
    welch_episodes,
    wilson,
)
from pe_mujoco.report.tables import ranking

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"


@pytest.fixture(scope="module")
def sweep(tiny_sweep) -> Path:
    return tiny_sweep


@pytest.fixture(scope="module")
def report(sweep, tmp_path_factory) -> Path:
    return built_report(sweep, tmp_path_factory, "out")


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


def _committed_reports() -> list[Path]:
    reports = sorted(p.parent for p in RESULTS.glob("*/summary.json"))
    assert reports, "docs/results holds no report"
    return reports


def test_committed_results_match_their_data():
    """Every committed report's tables, statistics and words, and the README's results
    blocks, are what the report makes of the committed data: no number in them is typed by
    hand. Nothing is drawn (the figures: the slow sibling below)."""
    readme = (ROOT / "README.md").read_text()
    for report in _committed_reports():
        texts = report_texts(report / "data")
        for name, text in texts.items():
            assert text.encode() == (report / name).read_bytes(), \
                f"docs/results/{report.name}/{name} differs from its data"
        summary = json.loads(texts["summary.json"])
        block = readme_block(summary, f"docs/results/{report.name}/README.md", report.name)
        assert block in readme, f"README.md's block {report.name!r} differs from the report"
        assert len(block.splitlines()) <= BLOCK_LINES, report.name


@pytest.mark.slow
def test_committed_reports_rebuild_whole_figures_included(tmp_path):
    """Every committed file of every report, each PNG included, is what a rebuild from its
    data writes, byte for byte."""
    for report in _committed_reports():
        rebuilt = tmp_path / report.name
        build_report(report / "data", rebuilt)
        assert tree(rebuilt) == tree(report), f"docs/results/{report.name} differs"


@pytest.mark.slow
def test_committed_robustness_figure_is_its_json(tmp_path):
    """docs/results/robustness-diffdrive/robustness.png is what its JSON draws."""
    from pe_mujoco.report.robustness_figures import robustness_figure

    folder = RESULTS / "robustness-diffdrive"
    robustness_figure(json.loads((folder / "robustness.json").read_text()), "diffdrive",
                      tmp_path / "robustness.png")
    assert (tmp_path / "robustness.png").read_bytes() == (folder / "robustness.png").read_bytes()


def test_committed_robustness_json_is_whole_and_its_intervals_are_wilson():
    """The wheeled robots' curves hold every point they claim (each policy at each level of
    each perturbation), and each point's interval is Wilson's over its episodes."""
    data = json.loads((RESULTS / "robustness-diffdrive" / "robustness.json").read_text())
    points = {(r["perturbation"], r["level"], r["policy"]) for r in data["results"]}
    assert len(points) == len(data["results"])
    for name in data["perturbations"]:
        levels = {lv for (pe, lv, _) in points if pe == name}
        assert levels and {(name, lv, p) for lv in levels for p in data["policies"]} <= points
    for r in data["results"]:
        assert r["episodes"] == data["episodes"]
        assert r["success_ci95"] == pytest.approx(
            list(wilson(Episodes.of(r["success_rate"], r["episodes"]))), abs=1e-12)


def test_committed_bench_bodies_goals_follow_from_their_values():
    """docs/results/bench-bodies.json: each goal's verdict is its value against its target,
    and each reach share is its moves' count (DESIGN's tables: tests/test_diffdrive.py)."""
    report = json.loads((RESULTS / "bench-bodies.json").read_text())
    assert report["goals"]
    for g in report["goals"]:
        met = g["value"] <= g["target"] if g["at_most"] else g["value"] >= g["target"]
        assert g["met"] == met, g["goal"]
    for row in report["budget"]:
        assert row["reach"] == pytest.approx(row["reached"] / row["moves"]), row["label"]


def test_figures_shown_without_drawing_are_those_drawn(sweep, tmp_path):
    """The fast check names the figures without drawing them: the same names and captions
    as the drawing gives."""
    from pe_mujoco.report.data import load_study
    from pe_mujoco.report.tables import summarise

    study = load_study(sweep)
    summary = summarise(study)
    assert _draw_figures(study, summary, None) == _draw_figures(study, summary, tmp_path)
    out = tmp_path / "report"
    build_report(sweep, out)
    assert report_texts(out / "data") == {n: (out / n).read_text()
                                          for n in ("summary.json", "README.md")}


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
              "c": Episodes(95, 100)}
    out = compare(list(ref), others)
    raw = [stats.ttest_ind(ref, others["a"], equal_var=False).pvalue,
           stats.ttest_ind(ref, others["b"], equal_var=False).pvalue,
           stats.ttest_ind(ref, [1.0] * 95 + [0.0] * 5, equal_var=False).pvalue]
    assert [out[k]["p"] for k in "abc"] == pytest.approx(raw)
    assert [out[k]["p_holm"] for k in "abc"] == pytest.approx(
        list(multipletests(raw, method="holm")[1]))
    assert holm([0.04, None, 0.01]) == pytest.approx([0.04, None, 0.02])


def _rliable_aggregate(scores: dict[str, np.ndarray], reference: str) -> dict:
    """The reference: rliable's own bootstrap (arch's ``conf_int`` per name, one draw from
    numpy's global RNG per replicate), as the report computed it before."""
    from rliable import library as rly
    from rliable import metrics

    def rng():
        return np.random.RandomState(BOOTSTRAP_SEED)

    saved = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        iqm, iqm_ci = rly.get_interval_estimates(
            scores, lambda x: np.array([metrics.aggregate_iqm(x)]),
            reps=report_stats.BOOTSTRAP_REPS, random_state=rng())
        profile, profile_ci = rly.get_interval_estimates(
            scores, lambda x: rly.score_distributions(x, PROFILE_TAUS),
            reps=report_stats.PROFILE_REPS, random_state=rng())
        pairs = {k: (scores[reference], v) for k, v in scores.items() if k != reference}
        poi, poi_ci = rly.get_interval_estimates(
            pairs, metrics.probability_of_improvement, reps=report_stats.POI_REPS,
            random_state=rng())
    finally:
        np.random.set_state(saved)
    return {"iqm": {k: float(v[0]) for k, v in iqm.items()},
            "iqm_ci95": {k: (float(v[0, 0]), float(v[1, 0])) for k, v in iqm_ci.items()},
            "taus": PROFILE_TAUS.tolist(),
            "profile": {k: np.asarray(v, np.float64).tolist() for k, v in profile.items()},
            "profile_ci95": {k: np.asarray(v, np.float64).tolist()
                             for k, v in profile_ci.items()},
            "poi": {k: float(v) for k, v in poi.items()},
            "poi_ci95": {k: tuple(float(x) for x in np.ravel(v)) for k, v in poi_ci.items()}}


@pytest.mark.filterwarnings("ignore::FutureWarning", "ignore::RuntimeWarning")
def test_vectorised_bootstrap_equals_rliable_float_for_float(monkeypatch):
    """The report's bootstrap gives rliable's numbers exactly (==, not approx): the same
    draws from the global RNG, IQM by the same partition and sum, U statistics exact in
    halves, arch's percentiles. Shapes as in the reports: learners of 5 and 10 seeds,
    a heuristic's single row, ties within and across rows, a task where two rows agree.
    The equality holds draw by draw, so both sides run a tenth of the report's replicates."""
    for name in ("BOOTSTRAP_REPS", "PROFILE_REPS", "POI_REPS"):
        monkeypatch.setattr(report_stats, name, getattr(report_stats, name) // 10)
    rng = np.random.default_rng(1)
    scores = {"ref": np.round(rng.random((5, 4)), 2), "b": rng.random((5, 4)),
              "c": np.round(rng.random((10, 4)) * 4) / 4, "h": rng.random((1, 4)),
              "d": np.zeros((5, 4))}
    scores["b"][:, 2] = scores["ref"][:, 2]
    state = np.random.get_state()
    assert aggregate(scores, "ref") == _rliable_aggregate(scores, "ref")
    assert all(np.array_equal(a, b) for a, b in zip(np.random.get_state(), state, strict=True))
    assert aggregate(scores, "ref") == aggregate(scores, "ref")  # a fixed seed: reproducible


def test_one_draw_of_every_replicate_consumes_the_rng_as_one_per_replicate():
    np.random.seed(3)
    at_once = np.random.choice(5, (200, 5, 4))
    after = np.random.random()
    np.random.seed(3)
    each = np.stack([np.random.choice(5, (5, 4)) for _ in range(200)])
    assert np.array_equal(at_once, each) and np.random.random() == after


def test_wilson_interval_equals_statsmodels():
    from statsmodels.stats.proportion import proportion_confint

    for k, n in ((978, 1000), (0, 10), (10, 10), (3, 7), (584, 1000)):
        assert wilson(Episodes(k, n)) == pytest.approx(
            proportion_confint(k, n, alpha=0.05, method="wilson"), abs=1e-12)
    assert Episodes.of(0.978, 1000) == Episodes(978, 1000)


def test_two_sample_test_against_a_heuristic_sees_its_episodes():
    """Welch's t-test of a learner's seeds against a heuristic's 0/1 episodes (scipy on the
    explicit outcomes); a one-sample test against 0.95 as if exact would call the same
    seeds significantly different (p < 0.05) where, with 100 episodes, they are not."""
    seeds = [0.90, 0.93, 0.91, 0.94, 0.92]
    episodes = Episodes(95, 100)
    p = welch_episodes(seeds, episodes)
    assert p == pytest.approx(stats.ttest_ind(seeds, [1.0] * 95 + [0.0] * 5,
                                              equal_var=False).pvalue, rel=1e-12)
    assert stats.ttest_1samp(seeds, 0.95).pvalue < 0.05 < p
    assert welch_episodes([1.0, 1.0], Episodes(10, 10)) == 1.0
    assert welch_episodes([0.5], episodes) is None


def test_ties_read_as_ties():
    assert ranking({"A": 0.814, "B": 0.756, "C": 0.0, "D": 0.0, "E": 0.00001}) == \
        "A (81.4 %) > B (75.6 %) > C = D = E (0.0 %)"
    assert ranking({"A": 0.5}) == "A (50.0 %)"


def test_selection_on_validation_reports_on_evaluation():
    """The choice is made on the validation seeds alone: "b" wins there, so its evaluation
    numbers are reported, though "a" looks better on the evaluation seeds."""
    validation = {"a": [0.60, 0.62, 0.58], "b": [0.70, 0.66, 0.68], "c": [0.70, 0.64, 0.66]}
    evaluation = {"a": [0.90, 0.92, 0.88], "b": [0.71, 0.69, 0.70], "c": [0.99, 0.99, 0.99]}
    chosen = select(validation, evaluation)
    assert chosen["chosen"] == "b"
    assert chosen["validation"]["mean"] == pytest.approx(0.68)
    assert chosen["evaluation"] == seed_summary(evaluation["b"])
    assert select({"x": [0.5], "y": [0.5]}, {"x": [0.1], "y": [0.9]})["chosen"] == "x"


def test_report_of_a_folder_without_results_is_an_error(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "holds no sweep results" in capsys.readouterr().err


def test_readme_without_markers_is_an_error(report, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# nothing to rewrite\n")
    with pytest.raises(ValueError, match="results:"):
        update_readme(readme, "x")
    shutil.rmtree(tmp_path / "unused", ignore_errors=True)


def test_perturbations_that_never_change_the_outcome_are_named():
    """A perturbation whose points all equal the ideal arena's (or all but one in ten) is
    named as one without effect, in its row and in a sentence; one that moves is not."""
    from pe_mujoco.report.robustness import no_effect, robustness_markdown, unchanged

    def learner(mean):
        return {"kind": "trained", "level": list(range(len(mean))), "n": 2, "mean": mean,
                "std": [0.0] * len(mean), "best_seed": 0, "best": mean}

    def heuristic(success):
        return {"kind": "heuristic", "level": list(range(len(success))), "success": success}

    idle = {"mhddpg": learner([0.8, 0.8, 0.8, 0.8]), "herd": heuristic([0.5] * 4)}
    nearly = {"mhddpg": learner([0.8] * 6 + [0.79]), "herd": heuristic([0.5] * 7)}
    moves = {"mhddpg": learner([0.8, 0.8, 0.6, 0.4]), "herd": heuristic([0.5, 0.5, 0.5, 0.2])}
    assert unchanged(idle) == [6, 6] and unchanged(moves) == [3, 6]
    panels = {name: {"label": name, "policies": c, "unchanged": unchanged(c)}
              for name, c in (("floor_friction", idle), ("mass_spread", nearly),
                              ("obs_noise", moves))}
    assert no_effect(panels) == {"floor_friction": [6, 6], "mass_spread": [11, 12]}
    text = "\n".join(robustness_markdown({"scenario": "paper", "episodes": 10,
                                          "bodies": {"holonomic": panels}},
                                         ["mhddpg", "herd"], {}))
    assert "| `floor_friction` = 3 (no effect) |" in text
    assert "| `obs_noise` = 3 |" in text
    assert "No effect: `floor_friction` (6 of 6), `mass_spread` (11 of 12)" in text
