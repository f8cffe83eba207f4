"""The report's reading of training logs: first success, success share, returns."""

from __future__ import annotations

import pytest

from pe_mujoco.report.data import Study
from pe_mujoco.report.learning import run_signals, training_signals, training_signals_markdown


def _training(entry: str, seed: int, success: list[bool], returns: list[float]) -> dict:
    return {"algo": "ppo", "variant": entry, "scenario": "surround-k3", "seed": seed,
            "success": success, "return": returns}


def test_one_run_gives_its_first_success_share_and_end_returns():
    signals = run_signals(_training("a", 0, [False, False, True, True] + [False] * 196,
                                    [0.0] * 100 + [2.0] * 100))
    assert signals == {"first_success": 3, "success_share": pytest.approx(0.01),
                       "return_first": 0.0, "return_last": 2.0}
    never = run_signals(_training("a", 0, [False] * 5, [-1.0, -0.5, 0.0, 0.0, 0.5]))
    assert never["first_success"] is None and never["success_share"] == 0.0
    assert never["return_first"] == never["return_last"] == pytest.approx(-0.2)


def test_candidates_are_told_apart_by_whether_they_ever_succeeded():
    runs = {"a-s0": _training("a", 0, [False] * 10, [0.0] * 10),
            "a-s1": _training("a", 1, [False] * 10, [0.0] * 10),
            "b-s0": _training("b", 0, [False] * 4 + [True] * 6, [1.0] * 10),
            "b-s1": _training("b", 1, [False] * 8 + [True] * 2, [1.0] * 10),
            "b-other": {**_training("b", 2, [True] * 10, [9.0] * 10), "scenario": "paper"}}
    study = Study(spec={}, evaluations=[], training=runs)
    out = training_signals(study, "surround-k3", ["a", "b"])
    assert out["a"] == {"seeds": 2, "seeds_with_success": 0, "first_success_median": None,
                        "success_share": 0.0, "return_first": 0.0, "return_last": 0.0}
    assert out["b"]["seeds"] == 2 and out["b"]["seeds_with_success"] == 2
    assert out["b"]["first_success_median"] == 7.0  # episodes 5 and 9
    assert out["b"]["success_share"] == pytest.approx(0.4)
    table = training_signals_markdown(out, {"a": "PPO"})
    assert "| PPO | 2 | 0 | – | 0.0 | 0.00 / 0.00 |" in table
    assert "| b | 2 | 2 | 7 | 40.0 | 1.00 / 1.00 |" in table
