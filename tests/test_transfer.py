"""The transfer study's sweep and report: evaluations under physics profiles, the
``[transfer]`` groups, the trained-on x tested-on table and the wheeled robots' best rows."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import pytest
from conftest import TINY_SWEEP_SPEC, VARIANT_SWEEP_SPEC

from pe_mujoco.report.data import load_study
from pe_mujoco.report.markdown import readme_block, report_markdown
from pe_mujoco.report.stats import holm, welch
from pe_mujoco.report.tables import summarise
from pe_mujoco.study.jobs import best_row, best_row_job, evaluate_job
from pe_mujoco.study.plan import plan, spec_changes
from pe_mujoco.study.spec import parse_spec
from pe_mujoco.validate import ConfigError

PROFILE_KEYS = ('profiles = ["ideal", "realistic", "harsh"]\n'
                'profile_presets = {harsh = ["fast-evaders"]}\n')
TRANSFER_TABLE = '[transfer]\ngroups = {mhddpg = ["mhddpg", "mhddpg-plus"]}\n'


def _spec(text: str):
    return parse_spec(tomllib.loads(text))


def _with_profiles(text: str) -> str:
    return text.replace("[evaluate]\n", "[evaluate]\n" + PROFILE_KEYS)


def test_the_default_evaluate_plans_todays_jobs_and_profiles_only_add():
    today = plan(_spec(TINY_SWEEP_SPEC))
    assert all("mujoco-" not in j.key and "profile" not in j.arguments() for j in today)
    grown = plan(_spec(_with_profiles(TINY_SWEEP_SPEC)))
    old = {j.key: j for j in today}
    # Every job of today is planned unchanged (same key, output, arguments and needs) ...
    assert all(old[j.key] == j for j in grown if j.key in old) and set(old) <= {
        j.key for j in grown}
    # ... and the ideal profile is today's <preset>-mujoco job, not a second one.
    added = sorted(j.key for j in grown if j.key not in old)
    assert added == sorted(f"evaluate/{p}/{c}" for p in
                           ("mhddpg-paper-s0", "mhddpg-paper-s1", "pursuit-only",
                            "equal-weights")
                           for c in ("paper-mujoco-realistic", "paper-mujoco-harsh",
                                     "fast-evaders-mujoco-harsh"))
    job = next(j for j in grown if j.key == "evaluate/mhddpg-paper-s0/paper-mujoco-harsh")
    assert job.output == "results/mhddpg-paper-s0/paper-mujoco-harsh.json"
    assert job.arguments()["episodes"] == 2 and job.arguments()["profile"] == "harsh"
    assert job.needs == ("train/mhddpg-paper-s0",)
    # The SPEC without the keys saves the spec.json of before; adding them grows the sweep.
    assert "profiles" not in _spec(TINY_SWEEP_SPEC).to_dict()["evaluate"]
    assert spec_changes(_spec(TINY_SWEEP_SPEC).to_dict(),
                        _spec(_with_profiles(TINY_SWEEP_SPEC)).to_dict()) == []
    assert spec_changes(_spec(_with_profiles(TINY_SWEEP_SPEC)).to_dict(),
                        _spec(TINY_SWEEP_SPEC).to_dict()) == ["evaluate"]


def test_the_ideal_profile_alone_plans_the_arena_evaluation_of_today():
    text = TINY_SWEEP_SPEC.replace('backends = ["grid", "mujoco"]', 'backends = ["grid"]')
    keys = {j.key for j in plan(_spec(text.replace(
        "[evaluate]\n", '[evaluate]\nprofiles = ["ideal"]\n')))}
    assert "evaluate/mhddpg-paper-s0/paper-mujoco" in keys
    assert "evaluate/mhddpg-paper-s0/fast-evaders-mujoco" not in keys


@pytest.mark.parametrize("edit, message", [
    ('profiles = ["wet"]', r"\[evaluate\] profiles entry"),
    ('profiles = "harsh"', r"\[evaluate\] profiles must be a non-empty list"),
    ('profile_presets = {wet = ["paper"]}', r"\[evaluate\] profile_presets key"),
    ('profile_presets = {harsh = ["moon"]}', r"\[evaluate\] profile_presets.harsh entry"),
    ('profile_presets = ["harsh"]', r"\[evaluate\] profile_presets must be a table"),
])
def test_bad_profile_keys_name_the_key(edit, message):
    with pytest.raises(ConfigError, match=message):
        _spec(TINY_SWEEP_SPEC.replace("[evaluate]\n", f"[evaluate]\n{edit}\n"))


@pytest.mark.parametrize("table, message", [
    ("groups = {}", r"\[transfer\] groups must be a non-empty table"),
    ('groups = {mhddpg = ["ppo"]}', r"\[transfer\] groups.mhddpg entry"),
    ('groups = {a = ["mhddpg"], b = ["mhddpg"]}', r"groups.b: 'mhddpg' is in groups.a"),
    ('groups = {mhddpg = ["mhddpg"]}\nwheels = 3', r"\[transfer\] key"),
    ('groups = {mhddpg = ["mhddpg"]}\ndiffdrive_profile = "wet"',
     r"\[transfer\] diffdrive_profile"),
    ('groups = {mhddpg = ["mhddpg"]}\ndiffdrive_episodes = -1',
     r"\[transfer\] diffdrive_episodes"),
    ('groups = {mhddpg-plus = ["mhddpg-plus"]}', r"groups.mhddpg-plus: a group may not"),
    ('groups = {mhddpg = ["mhddpg"]}\nselect_profile = "wet"', r"\[transfer\] select_profile"),
    ('groups = {mhddpg = ["mhddpg"]}\nselect_episodes = 0', r"\[transfer\] select_episodes"),
])
def test_a_bad_transfer_table_names_the_key(table, message):
    with pytest.raises(ConfigError, match=message):
        _spec(VARIANT_SWEEP_SPEC + f"[transfer]\n{table}\n")


def test_the_selection_keys_at_their_defaults_keep_the_saved_spec_of_before():
    base = VARIANT_SWEEP_SPEC + TRANSFER_TABLE
    saved = _spec(base).to_dict()
    assert "select_profile" not in saved["transfer"]  # the spec.json of before the keys
    assert spec_changes(saved, _spec(base + 'select_profile = "harsh"\n').to_dict()) == []
    assert spec_changes(saved, _spec(base + 'select_profile = "ideal"\n').to_dict()) == \
        ["transfer"]
    job = next(j for j in plan(_spec(base + "select_episodes = 50\n")) if j.kind == "best-row")
    assert job.arguments()["select_episodes"] == 50


def test_the_best_row_job_waits_for_every_training_of_its_group():
    jobs = plan(_spec(VARIANT_SWEEP_SPEC + TRANSFER_TABLE))
    job = next(j for j in jobs if j.kind == "best-row")
    assert job.key == "best-row/mhddpg/paper"
    assert job.output == "results/transfer-mhddpg/best-row-paper.json"
    assert set(job.needs) == {f"train/{e}-paper-s{s}" for e in ("mhddpg", "mhddpg-plus")
                              for s in (0, 1)}
    assert job.arguments()["episodes"] == 100 and job.arguments()["profile"] == "realistic"


def test_the_best_row_is_chosen_on_validation():
    assert best_row({"a": [0.5, 0.7], "b": [0.9, 0.2], "c": [0.6, 0.6]}) == "a"
    assert best_row({"a": [0.5, 0.5], "b": [0.5, 0.5]}) == "a"  # the first on a tie
    assert best_row({"a": [None, 0.9], "b": [0.1, 0.1]}) == "b"
    assert best_row({"a": []}) is None


@pytest.fixture(scope="module")
def grown_sweep(variant_sweep, tmp_path_factory) -> Path:
    """A copy of the variant sweep whose runs' validation success is rewritten so that the
    variant leads on validation while Multi-Head DDPG leads on the evaluation seeds."""
    out = tmp_path_factory.mktemp("transfer") / "sweep"
    shutil.copytree(variant_sweep, out, symlinks=True)
    for entry, value in (("mhddpg", 0.25), ("mhddpg-plus", 0.75)):
        for seed in (0, 1):
            path = out / "results" / f"{entry}-paper-s{seed}" / "training.json"
            data = json.loads(path.read_text())
            path.write_text(json.dumps({**data, "best_validation_success": value}))
    spec = _spec(VARIANT_SWEEP_SPEC + TRANSFER_TABLE)
    (out / "spec.json").write_text(json.dumps(spec.to_dict()))  # grown by [transfer]
    return out


def test_each_group_gets_a_kept_robustness_figure(grown_sweep, tmp_path):
    from pe_mujoco.report.catalogue import Catalogue

    catalogue = Catalogue(load_study(grown_sweep))
    figure = catalogue.find("robustness", "paper", "mhddpg", "holonomic")
    assert figure.kept and figure.group == "mhddpg"
    assert figure.file == "transfer-robustness-paper-holonomic-mhddpg.png"
    assert figure.command() == ("pe-mujoco report data --figure robustness --scenario paper "
                                "--policy mhddpg --body holonomic --out " + figure.file)
    assert catalogue.find("robustness", "paper").group is None  # the core figure stays
    assert catalogue.draw(figure, tmp_path / figure.file)
    assert (tmp_path / figure.file).stat().st_size > 0
    assert sum(f.kept for f in catalogue.figures) <= 20


def test_a_profile_evaluation_records_its_options(tmp_path):
    out = tmp_path / "harsh.json"
    meta = {"kind": "heuristic", "algo": "pursuit-only", "train_scenario": None, "seed": None,
            "checkpoint": None}
    small = {"width": 8, "height": 8, "n_pursuers": 4, "n_evaders": 1, "max_steps": 20}
    evaluate_job(tmp_path, out, "pursuit-only", "pursuit-only", "paper", "mujoco", 2, meta,
                 overrides=small, profile="harsh")
    data = json.loads(out.read_text())
    assert data["profile"] == "harsh" and data["episodes"] == 2
    assert data["backend_options"] == {"conflicts": "physics", "physics_profile": "harsh"}
    assert data["scenario"]["width"] == 8


@pytest.mark.slow
def test_the_best_row_job_plays_the_validation_winner_on_wheels(grown_sweep, tmp_path):
    """The fast siblings: the choice (test_the_best_row_is_chosen_on_validation) and the
    job's plan (test_the_best_row_job_waits_for_every_training_of_its_group)."""
    spec = _spec(VARIANT_SWEEP_SPEC + TRANSFER_TABLE)
    args = next(j for j in plan(spec) if j.kind == "best-row").arguments()
    out = tmp_path / "best.json"
    assert args["select_profile"] == "harsh" and args["select_episodes"] == 200
    best_row_job(grown_sweep, out, **{**args, "episodes": 1, "select_episodes": 3})
    data = json.loads(out.read_text())
    validation = data["validation"]
    assert set(validation) == {"mhddpg", "mhddpg-plus"}
    assert data["chosen"] == best_row(validation)
    assert data["validation_options"] == {"conflicts": "physics", "physics_profile": "harsh"}
    # the choice is made on validation episodes of the arena, not on the training's record
    from pe_mujoco.algos import make_policy
    from pe_mujoco.config import make_scenario
    from pe_mujoco.evaluation.episodes import evaluate
    scenario = make_scenario("paper", **spec.entry("mhddpg").scenario)
    again = evaluate(make_policy(str(grown_sweep / "mhddpg-paper-s1"), scenario),
                     scenario=scenario, backend="mujoco", episodes=3, seeds="validation",
                     conflicts="physics", physics_profile="harsh")
    assert validation["mhddpg"][1] == again.success_rate
    assert data["backend_options"]["body"] == "diffdrive"
    chosen = data["chosen"]
    assert [e["policy_id"] for e in data["evaluations"]] == [f"{chosen}-paper-s0",
                                                            f"{chosen}-paper-s1"]
    assert all(e["episodes"] == 1 and e["backend"] == "mujoco" for e in data["evaluations"])


# ------------------------------------------------------------------ the table, by hand
SEEDS = {  # (entry, condition) -> success per seed; the heuristic's rate over 100 episodes
    ("mhddpg", "grid"): [0.80, 0.82, 0.84], ("mhddpg", "mujoco"): [0.70, 0.72, 0.74],
    ("mhddpg", "mujoco-harsh"): [0.20, 0.22, 0.24],
    ("mhddpg-plus", "grid"): [0.81, 0.82, 0.83], ("mhddpg-plus", "mujoco"): [0.80, 0.81, 0.82],
    ("mhddpg-plus", "mujoco-harsh"): [0.60, 0.65, 0.70],
}
HERD = {"grid": 0.9, "mujoco": 0.8, "mujoco-harsh": 0.5}


def _evaluation(folder: Path, policy: str, condition: str, rate: float, meta: dict) -> None:
    backend, _, profile = condition.partition("-")
    name = f"paper-{condition}.json"
    data = {"policy_id": policy, "preset": "paper", **meta, "backend": backend,
            "episodes": 100, "success_rate": rate, "avg_reward_mean": 0.0,
            "steps_to_capture_mean": 10.0, **({"profile": profile} if profile else {})}
    (folder / policy).mkdir(parents=True, exist_ok=True)
    (folder / policy / name).write_text(json.dumps(data))


@pytest.fixture(scope="module")
def hand_data(tmp_path_factory) -> Path:
    """A report's data/ written by hand: two rows of one group, herd, three seeds."""
    root = tmp_path_factory.mktemp("hand") / "data"
    text = (VARIANT_SWEEP_SPEC.split("[robustness]")[0]
            .replace("[evaluate]\n", '[evaluate]\nprofiles = ["ideal", "harsh"]\n')
            .replace("seeds = [0, 1]", "seeds = [0, 1, 2]")
            .replace('backends = ["grid"]', 'backends = ["grid", "mujoco"]')) + TRANSFER_TABLE
    spec = _spec(text.replace('algos = ["mhddpg", "mhddpg-plus"]',
                              'algos = ["mhddpg", "mhddpg-plus"]\nheuristics = ["herd"]'))
    root.mkdir(parents=True)
    (root / "spec.json").write_text(json.dumps(spec.to_dict()))
    for (entry, condition), values in SEEDS.items():
        for seed, v in enumerate(values):
            meta = spec.entry(entry).meta("paper", seed)
            _evaluation(root, f"{entry}-paper-s{seed}", condition, v, meta)
    for condition, v in HERD.items():
        _evaluation(root, "herd", condition, v, {"kind": "heuristic", "algo": "herd",
                                                 "train_scenario": None, "seed": None,
                                                 "checkpoint": None})
    (root / "transfer-mhddpg").mkdir()
    (root / "transfer-mhddpg" / "best-row-paper.json").write_text(json.dumps({
        "best_of": "mhddpg", "scenario": "paper", "chosen": "mhddpg-plus",
        "validation": {"mhddpg": [0.1, 0.3, 0.2], "mhddpg-plus": [0.5, 0.6, 0.7]},
        "validation_options": {"conflicts": "physics", "physics_profile": "harsh"},
        "validation_episodes": 200,
        "backend_options": {"conflicts": "physics", "physics_profile": "realistic",
                            "body": "diffdrive"}, "episodes": 100,
        "evaluations": [{"policy_id": f"mhddpg-plus-paper-s{s}", "success_rate": r}
                        for s, r in enumerate((0.4, 0.5, 0.6))]}))
    return root


def test_the_transfer_table_gives_known_cells_gaps_and_holm_verdicts(hand_data):
    study = load_study(hand_data)
    summary = summarise(study)
    t = summary["paper"]["transfer"]
    assert [c["key"] for c in t["columns"]] == ["paper/grid", "paper/mujoco",
                                                "paper/mujoco-harsh"]
    rows = t["groups"]["mhddpg"]["rows"]
    assert t["groups"]["mhddpg"]["baseline"] == "mhddpg"
    plus = rows["mhddpg-plus"]
    assert plus["cells"]["paper/mujoco-harsh"]["mean"] == pytest.approx(0.65)
    assert plus["cells"]["paper/mujoco-harsh"]["std"] == pytest.approx(0.05)
    assert plus["gaps"]["paper/mujoco-harsh"] == pytest.approx(0.65 - 0.82)
    assert rows["mhddpg"]["gaps"]["paper/mujoco"] == pytest.approx(-0.10)
    raw = [welch(SEEDS[("mhddpg-plus", c)], SEEDS[("mhddpg", c)])
           for c in ("grid", "mujoco", "mujoco-harsh")]
    adjusted = holm(raw)
    for c, p, adj in zip(("grid", "mujoco", "mujoco-harsh"), raw, adjusted, strict=True):
        assert plus["tests"][f"paper/{c}"] == {"p": pytest.approx(p), "p_holm": adj}
    assert adjusted[0] > 0.05 and adjusted[2] < 0.05  # equal on the grid, above on harsh
    assert rows["mhddpg"]["tests"] == {}
    assert t["heuristics"]["herd"]["gaps"]["paper/mujoco-harsh"] == pytest.approx(-0.4)
    assert rows["mhddpg"]["trained_on"] == "grid"
    best = t["best_rows"]["mhddpg"]
    assert best["chosen"] == "mhddpg-plus" and best["validation"]["mhddpg-plus"] == \
        pytest.approx(0.6)
    assert best["success"]["mean"] == pytest.approx(0.5)
    text = report_markdown(study, summary, {})
    assert "| Multi-Head DDPG | MH-DDPG + flank/search/hold | grid | 82.0 ± 1.0 | " \
           "81.0 ± 1.0 ▲ | 65.0 ± 5.0 ▲ | -1.0 | -17.0 |" in text
    assert "| heuristic | herd | – | 90.0 | 80.0 | 50.0 | -10.0 | -40.0 |" in text
    assert "| Multi-Head DDPG | MH-DDPG + flank/search/hold (60.0) | 50.0 ± 10.0 |" in text
    assert "| Multi-Head DDPG | Multi-Head DDPG | 20.0 |  |" in text
    assert "| Multi-Head DDPG | MH-DDPG + flank/search/hold | 60.0 | ✓ |" in text
    assert "200 episodes per seed with `conflicts=physics`, `physics_profile=harsh`" in text
    block = readme_block(summary, "docs/results/transfer/README.md", "transfer")
    assert block.count("\n") < 30 and "65.0 ± 5.0 ▲" in block


def test_the_best_row_is_written_as_a_train_file_of_its_settings(hand_data, tmp_path):
    from pe_mujoco.commands.cli import build_parser
    from pe_mujoco.commands.train import resolve_configs
    from pe_mujoco.report.selection import chosen_tomls

    study = load_study(hand_data)
    files = chosen_tomls(study, summarise(study))
    assert list(files) == ["chosen-mhddpg.toml"]
    text = files["chosen-mhddpg.toml"]
    assert "the row 'mhddpg-plus'" in text and "mean success 0.6 over 200 episodes" in text
    assert "under 'harsh'" in text
    path = tmp_path / "chosen-mhddpg.toml"
    path.write_text(text)
    argv = ["train", "--config", str(path), "--seed", "0", "--out", str(tmp_path / "run")]
    run_cfg, algo_cfg = resolve_configs(build_parser(argv).parse_args(argv))
    entry = study.spec["variants"]["mhddpg-plus"]
    assert algo_cfg.heads == tuple(entry["hyperparameters"]["heads"])
    assert entry["scenario"].items() <= run_cfg.scenario_overrides.items()
    assert run_cfg.eval_every == 4


def test_trained_on_reads_the_backend_settings_of_the_spec(hand_data, tmp_path):
    from pe_mujoco.report.transfer import trained_on

    spec = json.loads((hand_data / "spec.json").read_text())
    spec["variants"]["mhddpg-plus"]["run"] = {"backend": "mujoco", "init_from": "mhddpg"}
    spec["variants"]["mhddpg-plus"]["backend"] = {"conflicts": "physics",
                                                  "physics_profile": "harsh"}
    study = load_study(hand_data)
    study.spec = spec
    assert trained_on(study, "mhddpg-plus") == ("mujoco (conflicts=physics, "
                                                "physics_profile=harsh), fine-tuned from "
                                                "mhddpg")
    assert trained_on(study, "mhddpg") == "grid"
    spec["backend"] = {"name": "mujoco", "conflicts": "physics"}
    assert trained_on(study, "mhddpg") == "mujoco (conflicts=physics)"


def _missing_training_keys() -> str | None:
    """What of the transfer protocol's training settings this tree lacks, if anything."""
    import importlib.util

    from pe_mujoco.study import spec as spec_module

    if "init_from" not in getattr(spec_module, "VARIANT_KEYS", ()):
        return "a variant's backend, episodes and init_from keys are not in this tree yet"
    if importlib.util.find_spec("pe_mujoco.sensing") is None:
        return "randomise and the grid's sensing options are not in this tree yet"
    return None


@pytest.mark.skipif(_missing_training_keys() is not None,
                    reason=str(_missing_training_keys()))
def test_the_transfer_protocol_plans_its_matrix():
    from pe_mujoco.study.spec import load_spec

    root = Path(__file__).resolve().parents[1]
    spec = load_spec(root / "train" / "protocol-transfer.toml")
    assert len(spec.seeds) == 5 and len(spec.algos) == 25
    assert spec.evaluate.episodes == 1000 and spec.evaluate.mujoco_episodes >= 500
    jobs = {j.key: j for j in plan(spec)}
    for group, rows in spec.transfer.groups.items():
        assert len(rows) == (7 if group == "mhddpg" else 6), group
        for row in rows:
            for c in ("paper-grid", "paper-mujoco", "paper-mujoco-realistic",
                      "paper-mujoco-harsh", "fast-evaders-mujoco-harsh"):
                assert f"evaluate/{row}-paper-s0/{c}" in jobs
        assert f"best-row/{group}/paper" in jobs
        finetune = jobs[f"train/{rows[3]}-paper-s0"]
        assert f"train/{rows[0]}-paper-s0" in finetune.needs  # (d) starts from (a)
        # (g) is (c) with the predictor; (h) of the other learners (a) with it, like (f).
        grid, arena = spec.entry(rows[0]), spec.entry(rows[2])
        predictor = spec.entry(rows[-1] if group == "mhddpg" else rows[-2])
        assert predictor.scenario == {**arena.scenario, "dead_reckoning": True}
        assert {k: v for k, v in predictor.run.items() if k != "scenario_overrides"} == \
            {k: v for k, v in arena.run.items() if k != "scenario_overrides"}
        if group != "mhddpg":
            on_grid = spec.entry(rows[-1])
            assert on_grid.scenario == {**grid.scenario, "dead_reckoning": True}
            assert on_grid.hyperparameters == grid.hyperparameters
            assert {k: v for k, v in on_grid.run.items() if k != "scenario_overrides"} == \
                {k: v for k, v in grid.run.items() if k != "scenario_overrides"}
    mh = spec.transfer.groups["mhddpg"]
    assert spec.entry(mh[4]).scenario == {"history": 3}  # (e)
    assert spec.entry(mh[5]).scenario == {"dead_reckoning": True}  # (f): (a) + the predictor
    assert "backend" not in spec.entry(mh[5]).run and "backend" not in spec.entry(mh[0]).run
    for h in ("herd", "encircle"):
        assert f"evaluate/{h}/fast-evaders-mujoco-harsh" in jobs
    assert spec.robustness is not None


@pytest.mark.slow
def test_a_grown_sweep_runs_its_profile_evaluations_and_reports_the_table(variant_sweep,
                                                                        tmp_path):
    """The fast siblings: test_a_profile_evaluation_records_its_options and the table on a
    hand-built data folder."""
    from pe_mujoco.report.markdown import build_report
    from pe_mujoco.study.plan import LocalExecutor, run_sweep

    sweep = tmp_path / "sweep"
    shutil.copytree(variant_sweep, sweep, symlinks=True)
    text = (VARIANT_SWEEP_SPEC.replace("[evaluate]\n", '[evaluate]\nprofiles = ["harsh"]\n'
                                       "mujoco_episodes = 2\n")
            + TRANSFER_TABLE + "diffdrive_episodes = 0\n")
    # The copy never played the arena: its saved SPEC takes the short arena evaluations.
    saved = json.loads((sweep / "spec.json").read_text())
    saved["evaluate"]["mujoco_episodes"] = 2
    (sweep / "spec.json").write_text(json.dumps(saved))
    counts = run_sweep(_spec(text), sweep, LocalExecutor(1), progress=False)
    assert counts["ran"] == 6  # four runs and two heuristics, on paper under harsh
    data = json.loads((sweep / "results" / "mhddpg-plus-paper-s1" /
                       "paper-mujoco-harsh.json").read_text())
    assert data["profile"] == "harsh" and data["episodes"] == 2
    assert data["backend_options"] == {"conflicts": "physics", "physics_profile": "harsh"}
    summary = build_report(sweep, tmp_path / "report")
    table = summary["paper"]["transfer"]
    assert [c["label"] for c in table["columns"]] == ["grid", "harsh"]
    assert table["groups"]["mhddpg"]["rows"]["mhddpg-plus"]["cells"]["paper/mujoco-harsh"][
        "n"] == 2
    assert "### Trained on × tested on" in (tmp_path / "report" / "README.md").read_text()


def test_rows_appended_to_a_transfer_group_grow_the_sweep_and_choose_again(tmp_path):
    base = VARIANT_SWEEP_SPEC + '[transfer]\ngroups = {mhddpg = ["mhddpg"]}\n'
    grown = VARIANT_SWEEP_SPEC + TRANSFER_TABLE  # mhddpg-plus appended to the group
    assert spec_changes(_spec(base).to_dict(), _spec(grown).to_dict()) == []
    assert spec_changes(_spec(grown).to_dict(), _spec(base).to_dict()) == ["transfer"]
    reordered = VARIANT_SWEEP_SPEC + ("[transfer]\ngroups = {mhddpg = [\"mhddpg-plus\", "
                                       "\"mhddpg\"]}\n")
    assert spec_changes(_spec(grown).to_dict(), _spec(reordered).to_dict()) == ["transfer"]
    old_job = next(j for j in plan(_spec(base)) if j.kind == "best-row")
    new_job = next(j for j in plan(_spec(grown)) if j.kind == "best-row")
    out = tmp_path / old_job.output
    out.parent.mkdir(parents=True)
    out.write_text(json.dumps({"validation": {"mhddpg": [0.5, 0.5]}, "chosen": "mhddpg"}))
    assert old_job.done(tmp_path) and not new_job.done(tmp_path)
