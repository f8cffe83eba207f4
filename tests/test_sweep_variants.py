"""Variants of a sweep: one algorithm in several configurations side by side.

The SPEC format and every refused variant, then one tiny real sweep (``tests/conftest.py``:
Multi-Head DDPG beside a variant with six heads, memory and its own ``stay_norm``) whose
runs, evaluations, traces and robustness curves are checked against what the variant asks.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import TINY_SWEEP_SPEC, VARIANT_SWEEP_SPEC, VARIANT_TABLE, sweep_refused
from conftest import write_tiny_spec as write_spec

from pe_mujoco.study.plan import plan
from pe_mujoco.study.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SIX_HEADS = ["goal", "coh", "sep", "flank", "search", "hold"]
PLUS_SCENARIO = {"memory": True, "stay_norm": 0.5}
TRAINING_GAME = {"width": 8, "height": 8, "n_pursuers": 4, "n_evaders": 1, "max_steps": 20}


def test_variant_spec_gives_each_entry_its_settings(tmp_path):
    spec = load_spec(write_spec(tmp_path, VARIANT_SWEEP_SPEC))
    assert spec.algos == ("mhddpg", "mhddpg-plus")
    plain, plus = spec.entries()
    assert (plain.algo, plain.variant, plain.scenario) == ("mhddpg", False, {})
    assert plain.hyperparameters == {"batch_size": 32} and plain.run == spec.run
    assert (plus.algo, plus.variant, plus.scenario) == ("mhddpg", True, PLUS_SCENARIO)
    # Over the SPEC's settings: the shared batch size stays, the variant's own win, and the
    # scenario fields join [run]'s training-game overrides.
    assert plus.hyperparameters == {"batch_size": 32, "heads": SIX_HEADS}
    assert plus.run["eval_every"] == 4 and plus.run["eval_episodes"] == 4
    assert plus.run["scenario_overrides"] == {**TRAINING_GAME, **PLUS_SCENARIO}
    jobs = {j.key: j.arguments() for j in plan(spec)}
    train = jobs["train/mhddpg-plus-paper-s1"]
    assert (train["algo"], train["variant"], train["overrides"]) == (
        "mhddpg", "mhddpg-plus", PLUS_SCENARIO)
    assert "variant" not in jobs["train/mhddpg-paper-s1"]
    for key in ("evaluate/mhddpg-plus-paper-s0/paper-grid",
                "evaluate/mhddpg-plus-paper-s0/fast-evaders-grid",
                "trace/mhddpg-plus-paper-s0", "robustness/mhddpg-plus-paper-s0"):
        assert jobs[key]["overrides"] == PLUS_SCENARIO, key
    assert jobs["evaluate/mhddpg-plus-paper-s0/paper-grid"]["meta"]["variant"] == "mhddpg-plus"
    assert "overrides" not in jobs["evaluate/mhddpg-paper-s0/paper-grid"]
    assert jobs["strip"]["candidates"] == ["mhddpg-paper-s0", "mhddpg-paper-s1"]
    data = spec.to_dict()
    assert data["variants"] == {"mhddpg-plus": {
        "algo": "mhddpg", "label": "MH-DDPG + flank/search/hold",
        "hyperparameters": {"heads": SIX_HEADS}, "run": {"eval_every": 4},
        "scenario": PLUS_SCENARIO}}


def test_a_spec_without_variants_saves_the_spec_json_it_always_did(tmp_path):
    saved = json.loads((ROOT / "docs/results/paper/data/spec.json").read_text())
    assert load_spec(ROOT / "train" / "protocol-paper.toml").to_dict() == saved
    assert "variants" not in load_spec(write_spec(tmp_path)).to_dict()


def test_the_reference_is_saved_only_when_set_and_may_change_on_a_saved_sweep(tmp_path):
    from pe_mujoco.study.plan import prepare

    spec = load_spec(write_spec(tmp_path, VARIANT_SWEEP_SPEC))
    assert spec.reference == "mhddpg" and "reference" not in spec.to_dict()
    sweep_dir = tmp_path / "sweep"
    prepare(spec, sweep_dir)
    other = load_spec(write_spec(tmp_path, 'reference = "mhddpg-plus"\n' + VARIANT_SWEEP_SPEC))
    assert other.reference == "mhddpg-plus" and plan(other) == plan(spec)  # no job changes
    prepare(other, sweep_dir)
    assert json.loads((sweep_dir / "spec.json").read_text())["reference"] == "mhddpg-plus"
    prepare(spec, sweep_dir)  # and back
    assert "reference" not in json.loads((sweep_dir / "spec.json").read_text())


def test_the_readme_variant_example_is_a_valid_spec(tmp_path):
    import tomllib

    from pe_mujoco.study.spec import parse_spec

    page = (ROOT / "docs" / "sweeps.md").read_text()
    block = re.search(r"```toml\n(.*?)```", page, re.S).group(1)
    example = tomllib.loads(block)
    data = {**tomllib.loads(TINY_SWEEP_SPEC), **example}
    spec = parse_spec(data)
    assert spec.algos == ("mhddpg", "mhddpg-plus", "dqn")
    assert spec.entry("mhddpg-plus").hyperparameters["heads"] == SIX_HEADS


def test_variants_of_other_algorithms_and_shared_hyperparameters(tmp_path):
    """A variant of DQN alone takes the [hyperparameters] its algorithm has and the
    algorithm's own table, is not traced, and keeps no scenario of its own."""
    text = TINY_SWEEP_SPEC.replace('algos = ["mhddpg"]', 'algos = ["mhddpg", "dqn-slow"]').replace(
        "[run]", "[hyperparameters.dqn]\nlearning_starts = 32\n[run]")
    text += ('[variants.dqn-slow]\nalgo = "dqn"\n'
             'hyperparameters = {epsilon_decay_steps = 5000}\n')
    spec = load_spec(write_spec(tmp_path, text))
    dqn = spec.entry("dqn-slow")
    assert dqn.hyperparameters == {"batch_size": 32, "learning_starts": 32,
                                   "epsilon_decay_steps": 5000}
    assert dqn.run == spec.run and dqn.scenario == {}
    keys = [j.key for j in plan(spec)]
    assert "train/dqn-slow-paper-s0" in keys and "trace/dqn-slow-paper-s0" not in keys
    assert spec.to_dict()["variants"]["dqn-slow"]["label"] is None


def _with(table: str, algos: str = '["mhddpg", "mhddpg-plus"]') -> str:
    return TINY_SWEEP_SPEC.replace('algos = ["mhddpg"]', f"algos = {algos}") + table


V = r"\[variants.mhddpg-plus\]"
# Edits of the variant's table, each with the error its SPEC is refused with.
TABLE_EDITS = [
    ('label = ', 'labl = ', rf"unknown {V} key\(s\) \['labl'\]"),
    ('algo = "mhddpg"\n', '', rf"{V} lacks the key 'algo'"),
    ('algo = "mhddpg"', 'algo = "sac"',
     rf"{V} algo must be one of \('ddpg', 'dqn', 'mhddpg', 'ppo'\)"),
    ('label = "MH-DDPG + flank/search/hold"', 'label = ""',
     rf"{V} label must be a non-empty string"),
    ("{heads = ", "{headz = ", rf"unknown {V} hyperparameters key\(s\) of mhddpg \['headz'\]"),
    ('"hold"]}', '"fly"]}', rf"{V}: --heads: unknown name\(s\) fly"),
    ('"hold"]}', '"hold"], epsilon_decay_steps = 9}',
     rf"unknown {V} hyperparameters key\(s\) of mhddpg \['epsilon_decay_steps'\]"),
    ("run = {eval_every = 4}", "run = {seed = 3}", rf"unknown {V} run key\(s\) \['seed'\]"),
    ("run = {eval_every = 4}", "run = {eval_every = -1}", rf"{V}: --eval-every must be >= 0"),
    ("run = {eval_every = 4}", "run = {scenario_overrides = 3}",
     rf"{V} run scenario_overrides must be a table"),
    ("{memory = true,", "{memroy = true,", rf"unknown {V} scenario field\(s\) \['memroy'\]"),
    ("stay_norm = 0.5", "stay_norm = -1", rf"{V}: .*stay_norm must be > 0"),
    ("run = {eval_every = 4}", "run = 4", rf"{V} run must be a table"),
]


def _renamed(header: str, name: str) -> str:
    """The SPEC with the variant's table named ``header`` and listed in algos as ``name``."""
    return _with(VARIANT_TABLE.replace("[variants.mhddpg-plus]", header), f'["mhddpg", "{name}"]')


@pytest.mark.parametrize(("text", "message"), [
    *((_with(VARIANT_TABLE.replace(old, new)), message) for old, new, message in TABLE_EDITS),
    (_renamed("[variants.dqn]", "dqn"),
     r"\[variants.dqn\]: a variant may not be named like an algorithm"),
    (_renamed("[variants.pursuit-only]", "pursuit-only"),
     r"\[variants.pursuit-only\]: a variant may not be named like a heuristic"),
    (_renamed('[variants."mh plus"]', "mh plus"),
     r"\[variants.mh plus\]: a variant name is letters, digits"),
    (_with(VARIANT_TABLE, '["mhddpg"]'), rf"{V} is not listed in algos \['mhddpg'\]"),
    (_with(VARIANT_TABLE, '["mhddpg", "mhddpg-pluss"]'), "algos entry must be one of"),
    ("variants = 3\n" + TINY_SWEEP_SPEC, r"\[variants\] must be a table"),
    ('reference = "mhddpg-pluss"\n' + _with(VARIANT_TABLE),
     r"reference must be one of \('mhddpg', 'mhddpg-plus'\), got 'mhddpg-pluss'"),
    (_with(VARIANT_TABLE + VARIANT_TABLE.replace("[variants.mhddpg-plus]", "[variants.twin]"),
           '["mhddpg", "mhddpg-plus", "twin"]'),
     rf"\[variants.twin\]: its label 'MH-DDPG \+ flank/search/hold' is {V}'s too"),
])
def test_bad_variant_is_refused_before_any_run(tmp_path, capsys, text, message):
    sweep_refused(tmp_path, capsys, text, message)


# --------------------------------------------------------------------- the real sweep
def _json(path: Path) -> dict:
    data = json.loads(path.read_text())
    data.pop("timing", None)
    return data


def test_variant_runs_train_with_its_heads_run_settings_and_scenario(variant_sweep):
    for seed in (0, 1):
        config = json.loads((variant_sweep / f"mhddpg-plus-paper-s{seed}/config.json")
                            .read_text())
        assert config["algo_config"]["heads"] == SIX_HEADS
        assert config["run"]["algo"] == "mhddpg" and config["run"]["eval_every"] == 4
        overrides = config["run"]["scenario_overrides"]
        assert {k: overrides[k] for k in (*TRAINING_GAME, *PLUS_SCENARIO)} == {
            **TRAINING_GAME, **PLUS_SCENARIO}
        header = (variant_sweep / f"mhddpg-plus-paper-s{seed}/episodes.csv").open().readline()
        assert "w_flank" in header and "w_hold_in_range" in header
        training = _json(variant_sweep / f"results/mhddpg-plus-paper-s{seed}/training.json")
        assert (training["algo"], training["variant"], training["scenario_overrides"]) == (
            "mhddpg", "mhddpg-plus", PLUS_SCENARIO)
        assert training["eval_episode"] == [4]
    plain = json.loads((variant_sweep / "mhddpg-paper-s0/config.json").read_text())
    assert plain["algo_config"]["heads"] == ["goal", "coh", "sep"]
    assert "memory" not in plain["run"]["scenario_overrides"]


def test_variant_policies_are_evaluated_under_its_scenario(variant_sweep):
    from pe_mujoco.algos import make_policy
    from pe_mujoco.config import make_scenario
    from pe_mujoco.evaluation.episodes import evaluate

    for preset in ("paper", "fast-evaders"):
        ev = _json(variant_sweep / f"results/mhddpg-plus-paper-s0/{preset}-grid.json")
        assert ev["variant"] == "mhddpg-plus" and ev["algo"] == "mhddpg"
        assert ev["scenario_overrides"] == PLUS_SCENARIO
        assert ev["scenario"]["stay_norm"] == 0.5 and ev["scenario"]["memory"] is True
        scenario = make_scenario(preset, **PLUS_SCENARIO)
        direct = evaluate(make_policy(str(variant_sweep / "mhddpg-plus-paper-s0"), scenario),
                          scenario, episodes=12).to_dict(per_episode=True)
        assert ev["episode_success"] == direct["episode_success"]
        assert ev["episode_steps"] == direct["episode_steps"]
        plain = _json(variant_sweep / f"results/mhddpg-paper-s0/{preset}-grid.json")
        assert "variant" not in plain and "scenario_overrides" not in plain
        assert plain["scenario"]["memory"] is False
    trace = _json(variant_sweep / "results/mhddpg-plus-paper-s1/trace.json")
    assert trace["variant"] == "mhddpg-plus" and len(trace["episode"]) == 60
    assert "variant" not in _json(variant_sweep / "results/mhddpg-paper-s1/trace.json")
    robust = _json(variant_sweep / "results/mhddpg-plus-paper-s0/robustness.json")
    assert robust["meta"]["variant"] == "mhddpg-plus"
    assert robust["scenario_fields"]["stay_norm"] == 0.5
    assert robust["scenario_fields"]["memory"] is True


def test_plain_runs_beside_a_variant_equal_those_of_a_sweep_without_it(variant_sweep,
                                                                       tiny_sweep):
    for seed in (0, 1):
        run = f"mhddpg-paper-s{seed}"
        for name in ("training.json", "paper-grid.json", "fast-evaders-grid.json",
                     "trace.json"):
            assert _json(variant_sweep / "results" / run / name) == _json(
                tiny_sweep / "results" / run / name), (run, name)
