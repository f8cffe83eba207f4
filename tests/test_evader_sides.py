"""Where the evaders live (``evader_sides``, ``pe-mujoco evaders``): takeable sides of
hand-built states, the tally of a fixed start state, and the command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pe_mujoco.commands.cli import main
from pe_mujoco.config import make_scenario
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.evaluation.sides import evader_sides, takeable_sides
from tests.conftest import (
    POLICY_ARGV_ERRORS,
    policy_command_error,
    scenario_for,
    state_options,
)

# 20 x 20. A corner, a wall, a cell beside an obstacle, the open floor.
EVADERS = [[0, 0], [0, 7], [7, 7], [12, 12]]
OBSTACLES = [[8, 7]]
PURSUERS = [[19, 19], [19, 0], [10, 0]]
HAND_SIDES = [2, 3, 3, 4]


def test_takeable_sides_of_hand_built_cells():
    sides = takeable_sides(np.array(EVADERS), np.array(OBSTACLES), 20, 20)
    assert sides.tolist() == HAND_SIDES
    assert takeable_sides(np.array(EVADERS), np.zeros((0, 2)), 20, 20).tolist() == [2, 3, 4, 4]
    # A corner beside an obstacle keeps one side; the far corner of a 20 x 20 grid is (19, 19).
    assert takeable_sides(np.array([[0, 0], [19, 19]]), np.array([[1, 0]]), 20, 20).tolist() \
        == [1, 2]
    batch = takeable_sides(np.array([EVADERS] * 2), np.array([OBSTACLES] * 2), 20, 20)
    assert batch.shape == (2, 4) and (batch == HAND_SIDES).all()


def test_the_start_state_is_counted_once_per_episode():
    sc = scenario_for(PURSUERS, EVADERS, OBSTACLES, width=20, height=20, max_steps=1,
                      capture="surround", k=3)
    found = evader_sides("pursuit-only", sc, episodes=3,
                         reset_options=state_options(PURSUERS, EVADERS, OBSTACLES))
    assert found["evader_steps"] == 3 * len(EVADERS)
    assert found["share_by_sides"] == pytest.approx([0, 0, 0.25, 0.5, 0.25])
    assert found["catchable_share"] == pytest.approx(0.75)  # k = 3: all but the corner


def test_shares_success_and_catchable_on_a_preset():
    found = evader_sides("encircle", make_scenario("surround-k4"), episodes=20)
    assert sum(found["share_by_sides"]) == pytest.approx(1.0)
    assert found["catchable_share"] == pytest.approx(found["share_by_sides"][4])
    plain = evaluate("encircle", "surround-k4", episodes=20)
    assert found["success_rate"] == plain.success_rate
    # deterministic
    assert evader_sides("encircle", make_scenario("surround-k4"), episodes=20) == found
    assert evader_sides("pursuit-only", make_scenario("paper"),
                        episodes=2)["catchable_share"] is None


def test_the_arena_in_reserve_mode_counts_as_the_grid():
    sc = make_scenario("surround-k3")
    grid = evader_sides("pursuit-only", sc, episodes=2)
    arena = evader_sides("pursuit-only", sc, episodes=2, backend="mujoco")
    assert {k: v for k, v in arena.items() if k != "backend"} == \
        {k: v for k, v in grid.items() if k != "backend"}


def test_the_command_prints_a_row_per_policy_and_writes_json(tmp_path, capsys):
    out = tmp_path / "sides.json"
    rc = main(["evaders", "pursuit-only", "herd", "--scenario", "surround-k3",
               "--episodes", "3", "--json", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "catchable (>= 3 sides)" in text and "corner" in text
    data = json.loads(out.read_text())
    assert [r["policy"] for r in data["results"]] == ["pursuit-only", "herd"]
    for line, r in zip(text.splitlines()[3:], data["results"], strict=True):
        assert line.split()[0] == r["policy"]
        assert f"{100 * r['share_by_sides'][2]:.1f}%" in line


@pytest.mark.parametrize("argv,message", [
    *POLICY_ARGV_ERRORS,
    (["pursuit-only", "--backend-option", "k=3"], "scenario fields go through --set"),
])
def test_bad_input_names_the_flag(argv, message, capsys):
    assert message in policy_command_error("evaders", argv, capsys)
