"""``pe-mujoco sweep --from-report``: a lost SWEEP_DIR resumes from its committed report."""

import json
import shutil

import pytest
from conftest import VARIANT_SWEEP_SPEC, write_tiny_spec

from pe_mujoco.commands import cli
from pe_mujoco.report.markdown import build_report
from pe_mujoco.study.plan import plan
from pe_mujoco.study.restore import restore
from pe_mujoco.study.spec import load_spec
from pe_mujoco.validate import ConfigError


@pytest.fixture(scope="module")
def report(variant_sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("restore") / "report"
    build_report(variant_sweep, out)
    return out


@pytest.fixture
def spec_file(tmp_path):
    return write_tiny_spec(tmp_path, VARIANT_SWEEP_SPEC)


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_restored_sweep_has_every_job_done_and_rebuilds_the_same_report(
        report, spec_file, tmp_path):
    spec = load_spec(spec_file)
    restored = restore(spec, tmp_path / "sweep", report)
    jobs = plan(spec)
    assert [j.key for j in jobs if not j.done(tmp_path / "sweep")] == []
    assert restored.total == len(jobs) and restored.retrain == []
    assert {"train", "evaluate", "trace", "roles", "robustness"} <= set(restored.by_kind)
    evaluation = next((tmp_path / "sweep" / "results").glob("mhddpg-paper-s0/paper-grid.json"))
    data = json.loads(evaluation.read_text())
    assert len(data["episode_success"]) == data["episodes"] == len(data["episode_steps"])
    assert sum(data["episode_success"]) / data["episodes"] == pytest.approx(data["success_rate"])

    build_report(tmp_path / "sweep", tmp_path / "again")
    assert _files(tmp_path / "again") == _files(report)


def test_restore_overwrites_nothing_and_only_fills_what_is_missing(report, spec_file, tmp_path):
    spec = load_spec(spec_file)
    mine = tmp_path / "sweep" / "results" / "mhddpg-paper-s1" / "training.json"
    mine.parent.mkdir(parents=True)
    mine.write_text('{"run": "mhddpg-paper-s1", "mine": true}\n')
    restored = restore(spec, tmp_path / "sweep", report)
    assert json.loads(mine.read_text())["mine"] is True
    assert restored.total == len(plan(spec)) - 1
    assert restore(spec, tmp_path / "sweep", report).total == 0  # a second time: nothing


def test_a_run_the_report_holds_in_part_trains_again_whole(report, spec_file, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(report / "data", data)
    for path in data.glob("mhddpg-plus-paper-s1/fast-evaders-grid.*"):
        path.unlink()
    spec = load_spec(spec_file)
    restored = restore(spec, tmp_path / "sweep", data)
    assert restored.retrain == ["mhddpg-plus-paper-s1"]
    left = [j.key for j in plan(spec) if not j.done(tmp_path / "sweep")]
    assert "train/mhddpg-plus-paper-s1" in left
    assert "evaluate/mhddpg-plus-paper-s1/paper-grid" in left  # not kept beside a new run
    assert all("mhddpg-plus-paper-s1" in key for key in left)


def test_a_grown_spec_restores_and_leaves_the_new_runs_to_train(report, spec_file, tmp_path):
    spec_file.write_text(spec_file.read_text().replace("seeds = [0, 1]", "seeds = [0, 1, 2]"))
    spec = load_spec(spec_file)
    restored = restore(spec, tmp_path / "sweep", report)
    left = [j.key for j in plan(spec) if not j.done(tmp_path / "sweep")]
    assert left and all("-s2" in key for key in left)
    assert "train/mhddpg-paper-s2" in left and restored.retrain == []


def test_a_report_of_another_spec_is_refused(report, spec_file, tmp_path):
    spec_file.write_text(spec_file.read_text().replace("episodes = 12", "episodes = 10"))
    with pytest.raises(ConfigError, match="--from-report.*'evaluate'"):
        restore(load_spec(spec_file), tmp_path / "sweep", report)
    assert not (tmp_path / "sweep").exists()


def test_the_cli_restores_then_has_nothing_left_to_run(report, spec_file, tmp_path, capsys):
    rc = cli.main(["sweep", str(spec_file), "--out", str(tmp_path / "sweep"),
                   "--from-report", str(report), "--dry-run"])
    err = capsys.readouterr().err
    assert rc == 0
    assert f"restored {len(plan(load_spec(spec_file)))} job results" in err
    assert f"0 of {len(plan(load_spec(spec_file)))} jobs to run" in err
