"""The sweep's roles jobs: role weights per situation of every Multi-Head DDPG run (a
variant's under its scenario fields) and of each heuristic with role weights, equal to a
direct ``situation_weights`` call; ``[evaluate] roles_episodes`` (its default, 0, bad
values); sweeps saved before the key existed."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import TINY_SWEEP_SPEC, sweep_refused
from conftest import write_tiny_spec as write_spec

from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.study.plan import InProcessExecutor, plan, prepare, run_sweep
from pe_mujoco.study.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PLUS_SCENARIO = {"memory": True, "stay_norm": 0.5}
SIX_HEADS = ["goal", "coh", "sep", "flank", "search", "hold"]


def _json(path: Path) -> dict:
    data = json.loads(path.read_text())
    data.pop("timing", None)
    return data


def _roles_jobs(spec) -> dict[str, dict]:
    return {j.key: {"output": j.output, "needs": j.needs, **j.arguments()}
            for j in plan(spec) if j.kind == "roles"}


def test_roles_jobs_of_every_multi_head_run_and_weighted_heuristic(tmp_path):
    text = TINY_SWEEP_SPEC.replace('algos = ["mhddpg"]', 'algos = ["mhddpg", "dqn", "mh6"]')
    text = text.replace("seeds = [0, 1]\n", 'seeds = [0, 1]\nheuristics = ["pursuit-only", '
                        '"equal-weights", "random", "encircle"]\n')
    text = text.replace("trace_steps = 60", "trace_steps = 60\nroles_episodes = 7")
    text += ('[variants.mh6]\nalgo = "mhddpg"\nhyperparameters = {heads = ["goal", "coh", '
             '"sep", "flank", "search", "hold"]}\nscenario = {memory = true, stay_norm = 0.5}\n')
    spec = load_spec(write_spec(tmp_path, text))
    jobs = _roles_jobs(spec)
    assert sorted(jobs) == sorted(
        [f"roles/{e}-paper-s{s}" for e in ("mhddpg", "mh6") for s in (0, 1)]
        + ["roles/pursuit-only/paper", "roles/equal-weights/paper"])  # no DQN, random, encircle
    plain, plus = jobs["roles/mhddpg-paper-s1"], jobs["roles/mh6-paper-s0"]
    assert plain["output"] == "results/mhddpg-paper-s1/roles.json"
    assert plain["needs"] == ("train/mhddpg-paper-s1",) and plain["episodes"] == 7
    assert plain["preset"] == "paper" and "overrides" not in plain
    assert plain["meta"] == {"kind": "trained", "algo": "mhddpg", "train_scenario": "paper",
                             "seed": 1, "checkpoint": "best.pt"}
    assert plus["overrides"] == PLUS_SCENARIO and plus["meta"]["variant"] == "mh6"
    heuristic = jobs["roles/pursuit-only/paper"]
    assert heuristic["output"] == "results/pursuit-only/roles-paper.json"
    assert heuristic["needs"] == () and heuristic["meta"]["kind"] == "heuristic"
    assert spec.to_dict()["evaluate"]["roles_episodes"] == 7
    # Off: no roles job at all.
    off = load_spec(write_spec(tmp_path, text.replace("roles_episodes = 7", "roles_episodes = 0")))
    assert not _roles_jobs(off)


def test_the_default_keeps_the_spec_json_and_plans_200_episodes(tmp_path):
    spec = load_spec(write_spec(tmp_path))
    assert spec.evaluate.roles_episodes == 200
    assert "roles_episodes" not in spec.to_dict()["evaluate"]
    assert {j["episodes"] for j in _roles_jobs(spec).values()} == {200}
    # The committed reports' spec.json files, saved before the key (the k3 one before
    # trace_steps too), are their SPECs: accepted as they are, and left untouched.
    for report, toml in (("paper", "protocol-paper.toml"), ("surround-k3", "protocol-k3.toml")):
        sweep_dir = tmp_path / report
        sweep_dir.mkdir()
        saved = (ROOT / "docs/results" / report / "data/spec.json").read_bytes()
        (sweep_dir / "spec.json").write_bytes(saved)
        prepare(load_spec(ROOT / "train" / toml), sweep_dir)
        assert (sweep_dir / "spec.json").read_bytes() == saved, toml
    saved = json.loads((ROOT / "docs/results/paper/data/spec.json").read_text())
    assert load_spec(ROOT / "train/protocol-paper.toml").to_dict() == saved


def test_a_sweep_dir_saved_before_the_key_is_accepted_and_gets_the_roles_jobs(tiny_sweep,
                                                                            tmp_path):
    """A SWEEP_DIR whose spec.json has no roles_episodes (as every spec.json written
    before the key) is the same SPEC: a restart keeps its spec.json and its finished jobs,
    and runs the roles jobs only, which give the results of a sweep that had them from the
    start."""
    copy = tmp_path / "sweep"
    shutil.copytree(tiny_sweep, copy)
    spec_json = copy / "spec.json"
    assert "roles_episodes" not in json.loads(spec_json.read_text())["evaluate"]
    before = spec_json.read_bytes()
    roles = sorted(copy.glob("results/*/roles*.json"))
    assert [str(p.relative_to(copy / "results")) for p in roles] == [
        "equal-weights/roles-paper.json", "mhddpg-paper-s0/roles.json",
        "mhddpg-paper-s1/roles.json", "pursuit-only/roles-paper.json"]
    for path in roles:
        path.unlink()
    ran: list[str] = []
    counts = run_sweep(load_spec(write_spec(tmp_path)), copy, InProcessExecutor(), progress=False,
                       on_done=lambda job, _: ran.append(job.key))
    assert spec_json.read_bytes() == before
    assert sorted(ran) == ["roles/equal-weights/paper", "roles/mhddpg-paper-s0",
                           "roles/mhddpg-paper-s1", "roles/pursuit-only/paper"]
    assert counts["ran"] == 4
    for path in roles:
        assert _json(path) == _json(tiny_sweep / path.relative_to(copy)), path


def test_roles_may_be_turned_on_in_a_saved_sweep_but_not_changed(tmp_path):
    sweep_dir = tmp_path / "sweep"
    sweep_dir.mkdir()
    off = TINY_SWEEP_SPEC.replace("trace_steps = 60", "trace_steps = 60\nroles_episodes = 0")
    prepare(load_spec(write_spec(tmp_path, off)), sweep_dir)
    assert json.loads((sweep_dir / "spec.json").read_text())["evaluate"]["roles_episodes"] == 0
    on = load_spec(write_spec(tmp_path))
    prepare(on, sweep_dir)  # 0 -> the default: jobs added only
    assert json.loads((sweep_dir / "spec.json").read_text()) == on.to_dict()
    other = TINY_SWEEP_SPEC.replace("trace_steps = 60", "trace_steps = 60\nroles_episodes = 50")
    with pytest.raises(ConfigError, match=r"holds a different SPEC \(keys \['evaluate'\]"):
        prepare(load_spec(write_spec(tmp_path, other)), sweep_dir)
    with pytest.raises(ConfigError, match="holds a different SPEC"):
        prepare(load_spec(write_spec(tmp_path, off)), sweep_dir)  # turning them off again


@pytest.mark.parametrize(("value", "message"), [
    ("-1", r"\[evaluate\] roles_episodes must be >= 0, got -1"),
    ('"many"', r"\[evaluate\] roles_episodes must be an int, got 'many'"),
    ("true", r"\[evaluate\] roles_episodes must be an int, got True"),
    ("2.5", r"\[evaluate\] roles_episodes must be an int, got 2.5"),
])
def test_bad_roles_episodes_is_refused_before_any_run(tmp_path, capsys, value, message):
    text = TINY_SWEEP_SPEC.replace("trace_steps = 60", f"trace_steps = 60\nroles_episodes = "
                                                       f"{value}")
    sweep_refused(tmp_path, capsys, text, message)


# --------------------------------------------------------------------- the real sweep
@pytest.mark.parametrize(("run", "overrides", "heads"), [
    ("mhddpg-paper-s0", {}, ["goal", "coh", "sep"]),
    ("mhddpg-plus-paper-s1", PLUS_SCENARIO, SIX_HEADS),
])
def test_roles_json_equals_a_direct_situation_weights_call(variant_sweep, run, overrides,
                                                           heads):
    from pe_mujoco.algos import make_policy
    from pe_mujoco.config import make_scenario
    from pe_mujoco.evaluation.roles import situation_weights

    found = _json(variant_sweep / "results" / run / "roles.json")
    meta = found.pop("meta")
    assert meta["policy_id"] == run and meta["preset"] == "paper"
    assert meta["seed"] == int(run[-1]) and meta["checkpoint"] == "best.pt"
    assert meta.get("variant") == ("mhddpg-plus" if overrides else None)
    scenario = make_scenario("paper", **overrides)
    direct = situation_weights(make_policy(str(variant_sweep / run), scenario), scenario,
                               episodes=200)
    assert found == json.loads(json.dumps(direct))
    assert found["heads"] == heads and found["episodes"] == 200
    assert found["scenario"]["memory"] is bool(overrides)
    # The variant's policy really plays under its own stay_norm.
    assert found["scenario"]["stay_norm"] == overrides.get("stay_norm", 1e-8)


def test_heuristic_roles_equal_a_direct_call(variant_sweep):
    from pe_mujoco.evaluation.roles import situation_weights

    for name in ("pursuit-only", "equal-weights"):
        found = _json(variant_sweep / "results" / name / "roles-paper.json")
        assert found.pop("meta") == {"policy_id": name, "preset": "paper", "kind": "heuristic",
                                     "algo": name, "train_scenario": None, "seed": None,
                                     "checkpoint": None}
        assert found == json.loads(json.dumps(situation_weights(name, make_scenario("paper"),
                                                                 episodes=200)))
