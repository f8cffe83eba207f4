"""Replays of trained runs: every head of a ``--heads`` run in the trace, as ``pe-mujoco
trace`` records them, and ``pe-mujoco report --replays``: a page per learner and heuristic
of a study, on the episode of Fig. 10, linked from the report beside the figures."""

from __future__ import annotations

import json
import re

import numpy as np

from pe_mujoco.algos import make_policy
from pe_mujoco.config import make_scenario
from pe_mujoco.evaluation.trace import record_trace
from pe_mujoco.replay.trace import record_replay
from pe_mujoco.report.data import load_study
from pe_mujoco.report.markdown import report_markdown
from pe_mujoco.report.replays import replay_policies, write_replays
from pe_mujoco.report.tables import summarise
from tests.conftest import SIX_HEADS


def test_every_head_of_a_run_is_in_the_trace(six_head_run):
    scenario = make_scenario("paper", max_steps=20)
    policy = make_policy(str(six_head_run), scenario)
    trace = record_replay(policy, scenario, "paper", 10_000, 12, "grid")
    m = trace["meta"]
    assert tuple(m["heads"]) == SIX_HEADS and m["has_weights"]
    reference = record_trace(make_policy(str(six_head_run), scenario), scenario, m["steps"],
                             10_000)
    T, P, K = m["steps"], m["n_pursuers"], len(SIX_HEADS)
    w = np.asarray(trace["steps"]["weights"]).reshape(T, P, K) / 1000
    f = np.asarray(trace["steps"]["forces"]).reshape(T, P, K, 2) / 1000
    for k, head in enumerate(SIX_HEADS):
        np.testing.assert_allclose(w[..., k], reference[f"w_{head}"], atol=1e-3)
        np.testing.assert_allclose(np.linalg.norm(f[..., k, :], axis=-1),
                                   reference[f"f_{head}"], atol=2e-3)
    control = np.asarray(trace["steps"]["control"]).reshape(T, P, 2) / 1000
    np.testing.assert_allclose(control, reference["control"], atol=1e-3)
    np.testing.assert_array_equal(np.asarray(trace["steps"]["move"]).reshape(T, P),
                                  reference["action"])


def test_report_links_a_replay_per_learner_and_heuristic(tiny_sweep, tmp_path):
    study = load_study(tiny_sweep)
    assert study.strip and study.strip.get("run")
    chosen = replay_policies(study)
    assert [c[0] for c in chosen] == [*study.algos(), *study.heuristics()]
    # The reference plays the strip's own run, on the game its runs were evaluated on.
    assert chosen[0][1] == study.strip["run"]
    pages = write_replays(study, tiny_sweep, tmp_path, steps=6)
    assert [file for _, file in pages] == [f"replays/{c[0]}.html" for c in chosen]
    for (caption, file), (entry, _, fields) in zip(pages, chosen, strict=True):
        text = (tmp_path / file).read_text()
        data = json.loads(re.search(r'id="trace-data">(.*?)</script>', text).group(1))[0]
        meta = data["meta"]
        assert (meta["backend"], meta["seed"], meta["n_pursuers"]) == (
            "mujoco", study.strip["seed"], fields["n_pursuers"])
        assert entry in caption and meta["outcome"] in caption and meta["steps"] <= 6
    summary = summarise(study)
    plain = report_markdown(study, summary, {})
    linked = report_markdown(study, summary, {}, replays=pages)
    assert "### Replays" not in plain
    for _, file in pages:
        assert f"]({file})" in linked
