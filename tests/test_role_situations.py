"""Role weights per situation (``role_situations``, ``pe-mujoco roles``): the situations of
hand-built states, counts and weighted means against an independent replay, heuristics, and
bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pe_mujoco.algos import load_run_policy
from pe_mujoco.commands.cli import main
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.core import GameFront
from pe_mujoco.evaluation.roles import SITUATIONS, situation_weights, situations
from pe_mujoco.policies import make_heuristic, observed_scenario
from tests.conftest import (
    POLICY_ARGV_ERRORS,
    SIX_HEADS,
    policy_command_error,
    scenario_for,
    state_options,
)

# r_s = 5. Evader A at (10, 10), evader B at (2, 2).
#   p0 (10, 11): beside A                      -> adjacent
#   p1 (11, 11): diagonal to A (d = 1.41)      -> visible
#   p2 (13, 14): d = 5 to A exactly            -> visible
#   p3 (14, 14): d = 5.66 to A, far from B     -> none
#   p4 (2, 3):   beside B                      -> adjacent
#   p5 (18, 2):  far from both                 -> none
#   p6 (6, 2):   d = 4 to B                    -> visible
PURSUERS = [[10, 11], [11, 11], [13, 14], [14, 14], [2, 3], [18, 2], [6, 2]]
EVADERS = [[10, 10], [2, 2]]
HAND = ["adjacent", "visible", "visible", "none", "adjacent", "none", "visible"]


def test_situations_of_a_hand_built_state():
    codes = situations(np.array(PURSUERS), np.array(EVADERS), np.array([True, True]), 5.0)
    assert [SITUATIONS[c] for c in codes] == HAND
    # A captured evader is out of the game: B's neighbours no longer see it.
    codes = situations(np.array(PURSUERS), np.array(EVADERS), np.array([True, False]), 5.0)
    assert [SITUATIONS[c] for c in codes] == ["adjacent", "visible", "visible", "none",
                                              "none", "none", "none"]
    # Batched over leading axes.
    batch = situations(np.array([PURSUERS] * 2), np.array([EVADERS] * 2),
                       np.array([[True, True], [False, False]]), 5.0)
    assert batch.shape == (2, 7) and (batch[1] == SITUATIONS.index("none")).all()


def _scenario(**fields):
    return scenario_for(PURSUERS, EVADERS, width=20, height=20, **fields)


def test_counts_on_the_start_state_match_the_hand_count(six_head_run):
    sc = _scenario(max_steps=1)  # every episode is the start state and one step
    policy = load_run_policy(six_head_run, sc)
    found = situation_weights(policy, sc, episodes=3, reset_options=state_options(PURSUERS,
                                                                                  EVADERS))
    assert found["heads"] == list(SIX_HEADS)
    for name in SITUATIONS:
        assert found["situations"][name]["pursuer_steps"] == 3 * HAND.count(name), name
    assert found["situations"]["all"]["pursuer_steps"] == found["pursuer_steps"] == 3 * 7


def _replay(policy, sc, start, episodes):
    """Every observation, weight vector and situation of the episodes, one game at a time,
    with the situation read cell by cell."""
    sc = observed_scenario(sc, policy)
    front = GameFront(sc, "grid", 1, {})
    weights, where = [], []
    try:
        for episode in range(episodes):
            front.backend.reset(seeds=[10_000 + episode], options=[start])
            while True:
                obs = front.observe()[0].copy()
                weights.append(policy.explain(obs)["weights"])
                game = front.backend
                for p in game.pursuers[0]:
                    best = "none"
                    for e, live in zip(game.evaders[0], game.alive[0], strict=True):
                        d = np.abs(p - e)
                        if live and d.sum() == 1:
                            best = "adjacent"
                        elif live and best == "none" and (d ** 2).sum() <= sc.r_s ** 2:
                            best = "visible"
                    where.append(best)
                out = game.step(np.asarray(policy.act(obs))[None])
                if out.terminated[0] or out.truncated[0]:
                    break
    finally:
        front.close()
    return np.concatenate(weights), np.array(where)


def test_means_are_weighted_by_pursuer_steps(six_head_run):
    sc = _scenario(max_steps=15)
    start = state_options(PURSUERS, EVADERS)
    policy = load_run_policy(six_head_run, sc)
    found = situation_weights(policy, sc, episodes=4, reset_options=start, num_envs=3)
    weights, where = _replay(policy, sc, start, 4)
    assert found["pursuer_steps"] == len(where)
    for name in (*SITUATIONS, "all"):
        mask = np.ones(len(where), bool) if name == "all" else where == name
        row = found["situations"][name]
        assert row["pursuer_steps"] == mask.sum(), name
        if not mask.any():
            assert row["dominant"] is None
            continue
        mean = weights[mask].mean(axis=0)
        np.testing.assert_allclose([row["mean_weights"][h] for h in SIX_HEADS], mean,
                                   rtol=1e-9, err_msg=name)
        assert row["dominant"] == SIX_HEADS[int(np.argmax(mean))]
        largest = np.bincount(np.argmax(weights[mask], axis=1), minlength=6) / mask.sum()
        np.testing.assert_allclose([row["largest_share"][h] for h in SIX_HEADS], largest)
    assert {"adjacent", "visible", "none"} <= set(where)


def test_pursuit_only_weighs_goal_fully_in_every_situation():
    found = situation_weights("pursuit-only", make_scenario("surround-k3"), episodes=20)
    assert found["heads"] == ["goal", "coh", "sep"] and found["policy"] == "pursuit-only"
    for name in (*SITUATIONS, "all"):
        row = found["situations"][name]
        assert row["pursuer_steps"] > 0, name
        assert row["mean_weights"] == {"goal": 1.0, "coh": 0.0, "sep": 0.0}
        assert row["dominant"] == "goal"
        assert row["largest_share"] == {"goal": 1.0, "coh": 0.0, "sep": 0.0}
    json.dumps(found, allow_nan=False)  # JSON as it is


@pytest.mark.parametrize("name", ["encircle", "random"])
def test_policies_without_role_weights_give_none(name):
    assert situation_weights(make_heuristic(name, "paper"), make_scenario("paper"),
                             episodes=2) is None


@pytest.mark.parametrize("kwargs,message", [
    ({"episodes": 0}, "episodes must be an int >= 1"),
    ({"episodes": 2.5}, "episodes must be an int >= 1"),
    ({"episodes": 2, "seeds": "training"}, "seeds must be one of"),
    ({"episodes": 2, "backend": "bullet"}, "bullet"),
])
def test_bad_arguments_are_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        situation_weights("pursuit-only", make_scenario("paper"), **kwargs)


# ------------------------------------------------------------------------ the command
def test_roles_command_prints_a_row_per_policy_and_situation(six_head_run, tmp_path,
                                                             capsys):
    out = tmp_path / "roles.json"
    rc = main(["roles", str(six_head_run), "pursuit-only", "encircle", "--scenario",
               "surround-k3", "--episodes", "3", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    header = lines[1].split()
    assert header[:3] == ["policy", "situation", "pursuer-steps"]
    assert all(h in header for h in SIX_HEADS)
    data = json.loads(out.read_text())
    assert data["scenario_preset"] == "surround-k3" and data["episodes"] == 3
    trained, heuristic, plain = data["results"]
    assert trained["heads"] == list(SIX_HEADS) and heuristic["heads"] == ["goal", "coh", "sep"]
    assert plain == {"policy": "encircle", "heads": None, "situations": None}
    for name in ("none", "visible", "adjacent", "all"):
        row = trained["situations"][name]
        line = next(ln for ln in lines if ln.startswith(trained["policy"])
                    and ln.split()[1] == name)
        assert f"{row['pursuer_steps']} (" in line
        if row["dominant"] is not None:
            k = SIX_HEADS.index(row["dominant"])
            assert f"{row['mean_weights'][row['dominant']]:.3f}*" in line
            assert line.count("*") == 1 and line.split()[4 + k].endswith("*")
    assert "encircle" in text and "(no role weights)" in text
    # The direct call gives the same numbers.
    sc = make_scenario("surround-k3")
    direct = situation_weights(load_run_policy(six_head_run, sc), sc, episodes=3)
    assert direct["situations"] == trained["situations"]


@pytest.mark.parametrize("argv,message", [
    *POLICY_ARGV_ERRORS,
    (["pursuit-only", "--scenario", "tiny"], "--scenario"),
    (["pursuit-only", "--backend-option", "n_pursuers=3"], "scenario fields go through --set"),
])
def test_roles_bad_input_names_the_flag(argv, message, capsys):
    assert message in policy_command_error("roles", argv, capsys)


def test_the_arena_in_reserve_mode_counts_as_the_grid():
    """The situations are read from the backend's cells, so the MuJoCo arena, whose cells
    equal the grid's step for step in reserve mode, gives the same tallies."""
    sc = make_scenario("surround-k3")
    grid = situation_weights("equal-weights", sc, episodes=2)
    arena = situation_weights("equal-weights", sc, episodes=2, backend="mujoco")
    assert arena["situations"] == grid["situations"]
