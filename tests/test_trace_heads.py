"""``pe-mujoco trace`` of a policy with any heads: every head's weight and force, the paper's
α β γ kept, and each pursuer's situation (no evader within r_s, one visible, one adjacent)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from pe_mujoco.algos import load_run_policy
from pe_mujoco.commands import cli
from pe_mujoco.config import make_scenario
from pe_mujoco.evaluation.roles import SITUATIONS
from pe_mujoco.evaluation.trace import record_trace
from pe_mujoco.policies import make_heuristic
from tests.conftest import SIX_HEADS

# Ten pursuers among eight evaders that need all four sides: most pursuers see an evader and
# many stand beside one. The run's own game (paper, 20 steps) has most of them see none.
CROWDED = {"width": 10, "height": 10, "n_evaders": 8, "capture": "surround", "k": 4}


def expected_situation(pursuer, evaders, alive, r_s) -> str:
    """The situation of one pursuer, from the recorded cells, one evader at a time."""
    seen = "none"
    for (ex, ey), live in zip(evaders, alive, strict=True):
        if not live:
            continue
        dx, dy = int(pursuer[0]) - int(ex), int(pursuer[1]) - int(ey)
        if abs(dx) + abs(dy) == 1:
            return "adjacent"
        if dx * dx + dy * dy <= r_s * r_s:
            seen = "visible"
    return seen


@pytest.fixture(scope="module")
def traces(six_head_run):
    out = {}
    for name, overrides in (("own", {"max_steps": 20}), ("crowded", CROWDED)):
        sc = make_scenario("paper", **overrides)
        out[name] = (sc, record_trace(load_run_policy(six_head_run, sc), sc, 40, 10_000))
    return out


def test_every_head_has_its_weight_and_force(traces):
    for sc, trace in traces.values():
        assert tuple(trace["heads"]) == SIX_HEADS
        T, P = 40, sc.n_pursuers
        w = np.stack([trace[f"w_{h}"] for h in SIX_HEADS], axis=-1)
        assert w.shape == (T, P, 6)
        assert np.all(w > 0)  # a softmax
        np.testing.assert_allclose(w.sum(axis=-1), 1.0, rtol=1e-5)
        # The paper's names stay: α β γ are the weights on F_goal, F_coh, F_sep.
        for legacy, head in (("alpha", "goal"), ("beta", "coh"), ("gamma", "sep")):
            np.testing.assert_array_equal(trace[legacy], trace[f"w_{head}"])
        for head in SIX_HEADS:
            assert trace[f"f_{head}"].shape == (T, P)
        np.testing.assert_array_equal(trace["f_hold"], 0.0)
        # F_flank and F_search are unit vectors or zero (DESIGN §3.1).
        for head in ("flank", "search"):
            norms = trace[f"f_{head}"]
            assert np.all(np.isclose(norms, 0.0) | np.isclose(norms, 1.0, atol=1e-6)), head
        # Moving towards no evader at all, F_goal is zero exactly where the situation says so.
        none = trace["situation"] == SITUATIONS.index("none")
        np.testing.assert_array_equal(trace["f_goal"] == 0, none)
        np.testing.assert_allclose(trace["f_total"], np.linalg.norm(trace["control"], axis=-1))


def test_situations_match_the_recorded_cells(traces):
    seen = set()
    for sc, trace in traces.values():
        T, P = trace["situation"].shape
        for i in range(T):
            for a in range(P):
                want = expected_situation(trace["position"][i, a], trace["evaders"][i],
                                          trace["alive"][i], sc.r_s)
                assert SITUATIONS[trace["situation"][i, a]] == want, (i, a)
                seen.add(want)
    assert seen == set(SITUATIONS)  # the check met every situation


def test_recorded_cells_are_the_games(traces, six_head_run):
    """The evaders and pursuers the situations are read from are those of the game played:
    replaying the recorded moves from the same seed meets the same cells."""
    from pe_mujoco.envs.core import GameFront
    from pe_mujoco.policies import observed_scenario

    sc, trace = traces["crowded"]
    sc = observed_scenario(sc, load_run_policy(six_head_run, sc))
    front = GameFront(sc, "grid", 1, {})
    try:
        front.backend.reset(seeds=[10_000])
        for i in range(len(trace["action"])):
            assert trace["episode"][i] == 0
            np.testing.assert_array_equal(front.backend.pursuers[0], trace["position"][i])
            np.testing.assert_array_equal(front.backend.evaders[0], trace["evaders"][i])
            np.testing.assert_array_equal(front.backend.alive[0], trace["alive"][i])
            front.backend.step(trace["action"][i][None])
    finally:
        front.close()


def test_cli_writes_every_head(six_head_run, tmp_path, capsys):
    rc = cli.main(["trace", str(six_head_run), "--steps", "12", "--out", str(tmp_path)])
    assert rc == 0
    data = np.load(tmp_path / "trace.npz")
    assert list(data["heads"]) == list(SIX_HEADS)
    rows = list(csv.DictReader((tmp_path / "trace.csv").open()))
    assert len(rows) == 12 * 10
    for head in SIX_HEADS:
        assert f"w_{head}" in rows[0] and f"f_{head}" in rows[0], head
    assert {r["situation"] for r in rows} <= set(SITUATIONS)
    for r in rows:
        assert sum(float(r[f"w_{h}"]) for h in SIX_HEADS) == pytest.approx(1.0, abs=1e-4)
    assert (tmp_path / "trace.png").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "mean role weight per situation" in out
    assert all(h in out for h in SIX_HEADS)


def test_a_heuristic_trace_keeps_the_paper_heads():
    sc = make_scenario("paper", max_steps=20)
    trace = record_trace(make_heuristic("pursuit-only", sc), sc, 10, 10_000)
    assert tuple(trace["heads"]) == ("goal", "coh", "sep")
    np.testing.assert_array_equal(trace["alpha"], 1.0)
    np.testing.assert_array_equal(trace["w_goal"], trace["alpha"])
    # A policy without weights has NaN weights and its forces still recorded.
    plain = record_trace(make_heuristic("encircle", sc), sc, 5, 10_000)
    assert np.isnan(plain["alpha"]).all() and np.isnan(plain["w_sep"]).all()
    np.testing.assert_array_equal(plain["f_coh"][0], trace["f_coh"][0])  # the same start
