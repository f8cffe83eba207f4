"""A sweep's training backend: the SPEC's [backend] table, a variant's backend key, and a
variant fine-tuning another entry's runs (init_from)."""

from __future__ import annotations

import json

import pytest
from conftest import TINY_SWEEP_SPEC, sweep_refused
from conftest import write_tiny_spec as write_spec

from pe_mujoco.algos.checkpoint import load_checkpoint
from pe_mujoco.report.data import Study
from pe_mujoco.report.markdown import trained_on_markdown
from pe_mujoco.study.jobs import run_job
from pe_mujoco.study.plan import plan
from pe_mujoco.study.spec import load_spec

ARENA = '[backend]\nname = "mujoco"\nconflicts = "physics"\n'
TABLES = """[variants.harsh]
algo = "mhddpg"
backend = {physics_profile = "harsh"}
[variants.on-grid]
algo = "mhddpg"
run = {backend = "grid"}
[variants.tuned]
algo = "mhddpg"
init_from = "mhddpg"
backend = {physics_profile = "harsh"}
run = {eval_every = 0}
"""


def _spec_text(tables: str = TABLES, algos: str = '["mhddpg", "harsh", "on-grid", "tuned"]',
               backend: str = ARENA) -> str:
    text = TINY_SWEEP_SPEC.replace('algos = ["mhddpg"]', f"algos = {algos}")
    return text + backend + tables


def test_backend_tables_reach_every_entry_and_the_fine_tune_waits_for_its_source(tmp_path):
    spec = load_spec(write_spec(tmp_path, _spec_text()))
    plain, harsh, grid, tuned = spec.entries()
    physics = {"conflicts": "physics"}
    assert (plain.run["backend"], plain.run["backend_options"]) == ("mujoco", physics)
    assert harsh.run["backend_options"] == {**physics, "physics_profile": "harsh"}
    # Another backend does not inherit the SPEC's options of the arena.
    assert grid.run["backend"] == "grid" and "backend_options" not in grid.run
    assert tuned.init_from == "mhddpg" and tuned.run["backend"] == "mujoco"
    jobs = {j.key: j for j in plan(spec)}
    job = jobs["train/tuned-paper-s1"]
    assert job.needs == ("train/mhddpg-paper-s1",)
    assert job.arguments()["init_entry"] == "mhddpg"
    assert jobs["train/harsh-paper-s1"].needs == ()
    data = spec.to_dict()
    assert data["backend"] == {"name": "mujoco", "conflicts": "physics"}
    assert data["variants"]["tuned"]["init_from"] == "mhddpg"
    assert "backend" not in data["variants"]["on-grid"]
    assert "init_from" not in data["variants"]["harsh"]


def test_the_runs_config_json_hold_the_spec_backend_and_the_lineage(tmp_path):
    text = _spec_text(
        TABLES.split("[variants.on-grid]")[0] + TABLES[TABLES.index("[variants.tuned]"):],
        '["mhddpg", "harsh", "tuned"]').replace("episodes = 4\n", "episodes = 2\n", 1)
    spec = load_spec(write_spec(tmp_path, text))
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    jobs = {j.key: j for j in plan(spec)}
    for key in ("train/mhddpg-paper-s0", "train/tuned-paper-s0"):
        run_job(str(sweep), jobs[key])
    source = json.loads((sweep / "mhddpg-paper-s0" / "config.json").read_text())
    assert source["run"]["backend"] == "mujoco"
    assert source["run"]["backend_options"] == {"conflicts": "physics"}
    tuned = json.loads((sweep / "tuned-paper-s0" / "config.json").read_text())
    assert tuned["run"]["backend_options"] == {"conflicts": "physics",
                                               "physics_profile": "harsh"}
    assert tuned["run"]["init_from"] == str(sweep / "mhddpg-paper-s0")
    assert tuned["init_from"]["backend_options"] == {"conflicts": "physics"}
    best = load_checkpoint(sweep / "mhddpg-paper-s0" / "best.pt")
    assert tuned["init_from"]["episode"] == best["episode"]
    assert tuned["init_from"]["file"] == str(sweep / "mhddpg-paper-s0" / "best.pt")


@pytest.mark.parametrize(("text", "message"), [
    (_spec_text(backend='[backend]\nname = "bullet"\n'),
     r"\[backend\] name must be one of \('grid', 'mujoco'\), got 'bullet'"),
    (_spec_text(backend='[backend]\nconflicts = "physics"\n'),
     r"--backend-option conflicts is not an option of backend 'grid'"),
    (_spec_text(backend=ARENA.replace('"physics"', '"often"')),
     r"--backend-option conflicts='often'"),
    (_spec_text(TABLES.replace('physics_profile = "harsh"}\n[variants.on-grid]',
                               'physics_profile = "rough"}\n[variants.on-grid]')),
     r"\[variants.harsh\]: --backend-option physics_profile='rough'"),
    (_spec_text(TABLES.replace('init_from = "mhddpg"', 'init_from = "tuned"')),
     r"\[variants.tuned\] init_from must be one of \('mhddpg', 'harsh', 'on-grid'\)"),
    (_spec_text(TABLES.replace('init_from = "mhddpg"', 'init_from = "ddpg"'),
                '["mhddpg", "harsh", "on-grid", "tuned", "ddpg"]'),
     r"\[variants.tuned\] init_from: 'ddpg' trains ddpg, not mhddpg"),
    (_spec_text(TABLES.replace('algo = "mhddpg"\nbackend', 'algo = "mhddpg"\n'
                               'init_from = "tuned"\nbackend', 1)
                .replace('init_from = "mhddpg"', 'init_from = "harsh"')),
     r"the sources go round in a circle \(harsh -> tuned -> harsh\)"),
])
def test_bad_backend_or_source_is_refused_before_any_run(tmp_path, capsys, text, message):
    sweep_refused(tmp_path, capsys, text, message)


def test_the_report_says_where_rows_trained_and_what_they_fine_tuned(tmp_path):
    spec = load_spec(write_spec(tmp_path, _spec_text())).to_dict()
    lines = trained_on_markdown(Study(spec=spec, evaluations=[]))
    assert lines[2:6] == [
        '- **mhddpg**: `mujoco` with `conflicts = "physics"`.',
        '- **harsh**: `mujoco` with `conflicts = "physics"`, `physics_profile = "harsh"`.',
        "- **on-grid**: `grid`.",
        '- **tuned**: `mujoco` with `conflicts = "physics"`, `physics_profile = "harsh"`, '
        "fine-tuned from the same seed's run of **mhddpg**."]
    same = load_spec(write_spec(tmp_path, _spec_text("", '["mhddpg"]'))).to_dict()
    assert trained_on_markdown(Study(spec=same, evaluations=[])) == [
        'Every learner trained on `mujoco` with `conflicts = "physics"`.', ""]
    grid = load_spec(write_spec(tmp_path, TINY_SWEEP_SPEC)).to_dict()
    assert trained_on_markdown(Study(spec=grid, evaluations=[])) == []
