"""The selection protocol: ``[selection]`` candidates chosen on the validation seeds, the
pick confirmed on fresh training seeds and reported on the evaluation seeds; the SPEC's and
the report's seed rules, the choosing function, and a real grown sweep through to its
report and train file."""

from __future__ import annotations

import dataclasses
import json
import shutil
import tomllib
from pathlib import Path

import pytest
from conftest import VARIANT_SWEEP_SPEC

from pe_mujoco.report.data import load_study
from pe_mujoco.report.markdown import BLOCK_LINES, readme_block
from pe_mujoco.report.stats import Episodes, bootstrap_mean, holm, welch_episodes
from pe_mujoco.report.tables import summarise
from pe_mujoco.study.jobs import choose, confirm_job
from pe_mujoco.study.plan import plan, spec_changes
from pe_mujoco.study.spec import parse_spec
from pe_mujoco.validate import ConfigError

SELECTION = """[selection]
episodes = 4
confirm_seeds = [5]
[selection.groups]
mh = ["mhddpg", "mhddpg-plus"]
"""


def _spec(text: str):
    return parse_spec(tomllib.loads(text))


@pytest.mark.parametrize("table, message", [
    (SELECTION.replace("[5]", "[1, 5, 0]"),
     r"confirm_seeds \[0, 1\] are selection seeds too \(seeds \[0, 1\]\)"),
    (SELECTION.replace('"mhddpg-plus"]', '"ppo"]'),
     r"\[selection\] groups.mh entry must be one of \('mhddpg', 'mhddpg-plus'\), got 'ppo'"),
    (SELECTION + 'other = ["mhddpg"]\n',
     r"groups.other: 'mhddpg' is in groups.mh too; an entry belongs to one group"),
    (SELECTION.replace("confirm_seeds = [5]\n", ""), r"lacks the key 'confirm_seeds'"),
    (SELECTION.replace("episodes = 4", 'metric = "reward"'),
     r"\[selection\] metric must be one of \('success_rate', 'avg_reward_mean'\)"),
    (SELECTION.replace("episodes = 4", "episodes = 0"), r"\[selection\] episodes must be"),
    (SELECTION + "[selection.extra]\n", r"unknown \[selection\] key\(s\) \['extra'\]"),
])
def test_a_bad_selection_is_refused_naming_the_key_and_the_seeds(table, message):
    with pytest.raises(ConfigError, match=message):
        _spec(VARIANT_SWEEP_SPEC + table)


def test_the_validation_and_evaluation_blocks_may_not_overlap():
    text = VARIANT_SWEEP_SPEC.replace("episodes = 12", "episodes = 10001") + SELECTION
    with pytest.raises(ConfigError, match=r"seeds 10000 to 20000, into the validation seeds"):
        _spec(text)
    assert _spec(VARIANT_SWEEP_SPEC.replace("episodes = 12", "episodes = 10000") + SELECTION)


def test_a_candidate_that_fine_tunes_is_refused():
    text = VARIANT_SWEEP_SPEC.replace('label = "MH-DDPG', 'init_from = "mhddpg"\nlabel = "MH-DDPG')
    _spec(text)  # a fine-tune is fine outside [selection]
    with pytest.raises(ConfigError, match=r"'mhddpg-plus' fine-tunes 'mhddpg''s runs"):
        _spec(text + SELECTION)


def test_the_plan_validates_every_candidate_run_and_confirms_after_all_of_them():
    spec = _spec(VARIANT_SWEEP_SPEC + SELECTION.replace("[5]", "[5, 6]"))
    jobs = {j.key: j for j in plan(spec)}
    validation = jobs["validate/mhddpg-plus-paper-s1"]
    assert validation.output == "results/mhddpg-plus-paper-s1/validation-paper-grid.json"
    args = validation.arguments()
    assert (args["seeds"], args["episodes"], args["preset"], args["backend"]) == (
        "validation", 4, "paper", "grid")
    assert args["overrides"] == {"memory": True, "stay_norm": 0.5}
    assert validation.needs == ("train/mhddpg-plus-paper-s1",)
    for seed in (5, 6):
        confirm = jobs[f"confirm/confirm-mh-paper-s{seed}"]
        assert confirm.output == f"results/confirm-mh-paper-s{seed}/training.json"
        assert set(confirm.needs) == {f"validate/{e}-paper-s{s}"
                                      for e in ("mhddpg", "mhddpg-plus") for s in (0, 1)}
        assert confirm.arguments()["seed"] == seed
        evaluation = jobs[f"evaluate/confirm-mh-paper-s{seed}/paper-grid"]
        assert evaluation.needs == (confirm.key,)
        assert evaluation.arguments()["episodes"] == 12
    assert sum(j.kind == "confirm" for j in jobs.values()) == 2
    # Without [selection] nothing of it is planned.
    assert not any(j.kind in ("confirm", "evaluate-confirmed") or j.key.startswith("validate/")
                   for j in plan(_spec(VARIANT_SWEEP_SPEC)))


def test_a_saved_sweep_may_grow_a_selection_but_not_change_it():
    old = _spec(VARIANT_SWEEP_SPEC).to_dict()
    grown = _spec(VARIANT_SWEEP_SPEC + SELECTION).to_dict()
    assert "selection" not in old
    assert spec_changes(old, grown) == []
    other = _spec(VARIANT_SWEEP_SPEC + SELECTION.replace("[5]", "[6]")).to_dict()
    assert spec_changes(grown, other) == ["selection"]


def _result(success: float, steps: float | None) -> dict:
    return {"success_rate": success, "steps_to_capture_mean": steps, "avg_reward_mean": 0.0}


def test_the_pick_is_the_best_validation_mean_then_fewer_steps_then_the_order():
    a = [_result(0.5, 30.0), _result(0.7, 20.0)]
    b = [_result(0.9, 10.0), _result(0.2, 10.0)]  # a lower mean: fast captures do not count
    c = [_result(0.6, 25.0), _result(0.6, 26.0)]  # a's mean, two steps slower than a's 25
    choice = choose({"a": a, "b": b, "c": c}, "success_rate")
    assert choice.chosen == "a" and choice.missing == ()
    assert choice.scores["a"]["mean"] == pytest.approx(0.6)
    assert choice.scores["c"]["steps"] == 25.5
    assert choose({"c": c, "a": a}, "success_rate").chosen == "a"  # steps, not the order
    assert choose({"c": c, "c2": list(c)}, "success_rate").chosen == "c"  # then the order
    assert choose({"c2": list(c), "c": c}, "success_rate").chosen == "c2"
    never = [_result(0.6, None), _result(0.6, None)]  # no capture ranks after any capture
    assert choose({"never": never, "c": c}, "success_rate").chosen == "c"
    # The same numbers give the same pick, whichever job reads them.
    assert choose({"a": a, "b": b, "c": c}, "success_rate") == choice


def test_missing_validation_results_give_no_pick_and_a_confirm_job_refuses(tmp_path):
    choice = choose({"a": [_result(0.9, 5.0), None], "b": [_result(0.1, 5.0)] * 2},
                    "success_rate")
    assert choice.chosen is None and choice.missing == ("a",)
    with pytest.raises(RuntimeError, match=r"no validation result yet of \['a'\]"):
        confirm_job(tmp_path, tmp_path / "out.json", "g", "paper", 5,
                    {"a": ["results/a/validation-paper-grid.json"]},
                    {"a": {}}, "success_rate")
    assert not (tmp_path / "out.json").exists()


GROWN = VARIANT_SWEEP_SPEC + SELECTION.replace("[5]", "[5, 6]")


@pytest.fixture(scope="module")
def selected_sweep(variant_sweep, tmp_path_factory) -> Path:
    """A copy of the variant sweep grown by a [selection] section and run on: each of its
    four runs plays the validation seeds, then the pick trains on seeds 5 and 6 and is
    evaluated."""
    from pe_mujoco.study.plan import InProcessExecutor, run_sweep

    sweep = tmp_path_factory.mktemp("selection") / "sweep"
    shutil.copytree(variant_sweep, sweep, symlinks=True)
    counts = run_sweep(_spec(GROWN), sweep, InProcessExecutor(), progress=False)
    assert counts["ran"] == 8  # four validations, two confirmation trainings and evaluations
    return sweep


def test_a_grown_sweep_confirms_its_pick_and_reports_it(selected_sweep, tmp_path):
    """The tiny real sweep of the protocol: the pick is the one the validation files give,
    the confirmation run records it, a resumed sweep keeps it, and the report shows the
    selection table, the confirmation row and the pick as a train file."""
    from pe_mujoco.commands.cli import build_parser
    from pe_mujoco.commands.train import resolve_configs
    from pe_mujoco.report.data import copy_data
    from pe_mujoco.report.markdown import report_texts
    from pe_mujoco.study.plan import InProcessExecutor, run_sweep

    sweep = selected_sweep
    results = {e: [json.loads((sweep / "results" / f"{e}-paper-s{s}" /
                               "validation-paper-grid.json").read_text()) for s in (0, 1)]
               for e in ("mhddpg", "mhddpg-plus")}
    assert all(r["seeds"] == "validation" and r["first_seed"] == 20_000 and r["episodes"] == 4
               for runs in results.values() for r in runs)
    pick = choose(results, "success_rate").chosen
    evaluations = []
    for seed in (5, 6):
        folder = sweep / "results" / f"confirm-mh-paper-s{seed}"
        training = json.loads((folder / "training.json").read_text())
        assert training["confirm"]["entry"] == pick and training["seed"] == seed
        assert (sweep / f"confirm-mh-paper-s{seed}" / "best.pt").is_file()
        evaluations.append(json.loads((folder / "paper-grid.json").read_text()))
        assert (evaluations[-1]["kind"], evaluations[-1]["entry"], evaluations[-1]["seeds"],
                evaluations[-1]["first_seed"]) == ("confirmed", pick, "evaluation", 10_000)
    assert run_sweep(_spec(GROWN), sweep, InProcessExecutor(), progress=False)["ran"] == 0

    # The report's texts as `pe-mujoco report` writes them, without drawing a figure (the
    # slow sibling below draws them).
    out = tmp_path / "report"
    copy_data(sweep, out / "data")
    for name, text in report_texts(out / "data").items():
        (out / name).write_text(text)
    summary = json.loads((out / "summary.json").read_text())
    sel = summary["paper"]["selection"]["groups"]["mh"]
    assert sel["chosen"] == pick
    assert sel["candidates"]["mhddpg"]["values"] == [r["success_rate"]
                                                     for r in results["mhddpg"]]
    confirmed = [e["success_rate"] for e in evaluations]
    assert sel["confirmation"]["values"] == confirmed
    assert tuple(sel["confirmation"]["ci95"]) == bootstrap_mean(confirmed)
    # Tested against each heuristic's episodes, Holm over those tests.
    tests = summary["paper"]["selection"]["tests"]
    raw = [welch_episodes(confirmed, Episodes.of(h["success_rate"], h["episodes"]))
           for h in (json.loads((sweep / "results" / name / "paper-grid.json").read_text())
                     for name in ("pursuit-only", "equal-weights"))]
    assert [(t["row"], t["against"]) for t in tests] == [("mh", "pursuit-only"),
                                                         ("mh", "equal-weights")]
    assert [t["p"] for t in tests] == raw and [t["p_holm"] for t in tests] == holm(raw)
    # The validation results stay out of every evaluation-seed table.
    study = load_study(out / "data")
    assert len(study.validations) == 4
    assert all(e["seeds"] == "evaluation" for e in study.evaluations)
    assert summary["paper"]["table3"]["mhddpg"]["success"]["n"] == 2
    readme = (out / "README.md").read_text()
    assert "### Selection on the validation seeds" in readme
    assert "### The picks confirmed on fresh seeds" in readme
    assert "| mh | " in readme and "**picked**" in readme
    assert "(figures/selection-paper.png)" in readme
    # What each candidate's trainings saw, read from their logs.
    seen = summary["paper"]["selection"]["trainings"]
    assert set(seen) == set(results) and all(v["seeds"] == 2 for v in seen.values())
    assert "### What the candidates' trainings saw" in readme
    block = readme_block(summary, "docs/results/selection/README.md", "selection")
    assert block.startswith("<!-- results:selection:start -->")
    assert "| group | pick | seeds | success % (mean ± std) | 95 % CI (bootstrap) |" in block
    assert len(block.splitlines()) <= BLOCK_LINES

    # chosen-mh.toml trains what the confirmation trained, with `train --config`.
    argv = ["train", "--config", str(out / "chosen-mh.toml"), "--seed", "5", "--out",
            str(tmp_path / "run")]
    run_cfg, algo_cfg = resolve_configs(build_parser(argv).parse_args(argv))
    saved = json.loads((sweep / "confirm-mh-paper-s5" / "config.json").read_text())
    mine = json.loads(json.dumps(dataclasses.asdict(run_cfg)))
    for key in ("progress", "torch_threads"):  # the sweep's own, not the configuration's
        mine.pop(key), saved["run"].pop(key)
    assert mine == saved["run"]
    assert json.loads(json.dumps(dataclasses.asdict(algo_cfg))) == saved["algo_config"]


@pytest.mark.slow
def test_the_selection_report_draws_its_figure(selected_sweep, tmp_path):
    """The whole report of the grown sweep, figures drawn: the selection figure is there
    and the section links it (the fast sibling: the texts of the same report above)."""
    from pe_mujoco.report.markdown import build_report

    out = tmp_path / "report"
    build_report(selected_sweep, out)
    assert (out / "figures" / "selection-paper.png").is_file()
    assert "(figures/selection-paper.png)" in (out / "README.md").read_text()
    assert (out / "chosen-mh.toml").is_file()


def test_the_report_refuses_a_saved_spec_whose_confirm_seeds_overlap(selected_sweep,
                                                                     tmp_path):
    data = tmp_path / "sweep"
    shutil.copytree(selected_sweep / "results", data / "results")
    spec = json.loads((selected_sweep / "spec.json").read_text())
    spec["selection"]["confirm_seeds"] = [1, 5, 6]
    (data / "spec.json").write_text(json.dumps(spec))
    with pytest.raises(ConfigError, match=r"spec.json \[selection\] confirm_seeds \[1\] are "
                                          r"selection seeds too"):
        summarise(load_study(data))
