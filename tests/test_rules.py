"""DESIGN §2 on hand-built states: pursuer moves and their order, walls, obstacles, occupancy,
capture (adjacent, surround k = 1..4, walls_count), contributors, rewards (Eq. 6), and
termination vs truncation. Evader and dynamic-obstacle motion: ``test_rules_motion.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DOWN, LEFT, RIGHT, UP, assert_consistent, build_game, cells, stay, step

from pe_mujoco.config import Scenario
from pe_mujoco.grid.game import GameStateError, GridGame
from pe_mujoco.grid.rules import (
    CAPTURED_AFTER_EVADERS,
    CAPTURED_AFTER_PURSUERS,
    FREE,
    NOT_CAPTURED,
    STAY,
)

SEEDS = tuple(range(64))
FAR_EVADER = [(11, 11)]  # beyond every pursuer's reach in one step, never adjacent


# -------------------------------------------------------------------------- reset
def test_reset_draws_distinct_cells_uniformly():
    sc = Scenario(width=3, height=3, n_pursuers=2, n_evaders=1, n_static_obstacles=1)
    game = GridGame(sc, 900)
    game.reset(seeds=range(900))
    assert_consistent(game)
    for arr in (game.static_obstacles, game.pursuers, game.evaders):
        flat = (arr[..., 0] * 3 + arr[..., 1]).reshape(-1)
        counts = np.bincount(flat, minlength=9)
        expected = len(flat) / 9
        assert (np.abs(counts - expected) < 5 * np.sqrt(expected)).all(), counts


def test_reset_draws_around_the_fixed_bodies():
    sc = Scenario(width=3, height=3, n_pursuers=2, n_evaders=2, n_static_obstacles=2)
    game = GridGame(sc, 200)
    fixed = [[0, 0], [2, 2]]
    game.reset(seeds=range(200), options=[{"pursuers": fixed}] * 200)
    assert (game.pursuers == fixed).all()
    assert_consistent(game)  # evaders and obstacles never land on the fixed pursuers
    assert len({tuple(c) for c in game.evaders.reshape(-1, 2).tolist()}) == 7


# ---------------------------------------------------------------- moves, walls, obstacles
@pytest.mark.parametrize(("action", "target"), [(UP, (3, 4)), (DOWN, (3, 2)), (LEFT, (2, 3)),
                                                (RIGHT, (4, 3)), (STAY, (3, 3))])
def test_each_move_goes_to_its_table1_cell(action, target):
    game = build_game([(3, 3)], FAR_EVADER, width=12, height=12)
    out = step(game, [action])
    assert cells(game.pursuers[0]) == [target]
    assert not out.invalid[0, 0] and out.rewards[0, 0] == 0.0
    assert_consistent(game)


@pytest.mark.parametrize(("start", "action"), [((0, 0), LEFT), ((0, 0), DOWN),
                                               ((11, 11), UP), ((11, 11), RIGHT)])
def test_move_through_a_wall_is_invalid_and_penalised(start, action):
    game = build_game([start], [(6, 6)], width=12, height=12, invalid_move_penalty=0.25)
    out = step(game, [action])
    assert cells(game.pursuers[0]) == [start]
    assert out.invalid[0, 0]
    assert out.rewards[0, 0] == pytest.approx(-0.25)


def test_move_into_static_obstacle_is_invalid():
    game = build_game([(3, 3)], FAR_EVADER, obstacles=[(3, 4)], width=12, height=12)
    out = step(game, [UP])
    assert cells(game.pursuers[0]) == [(3, 3)] and out.invalid[0, 0]
    assert out.rewards[0, 0] == pytest.approx(-0.1)
    assert game.occ[0, 3, 4] != FREE


def test_move_into_dynamic_obstacle_is_invalid():
    # The obstacle moves only after the pursuers (step 4), so the pursuer finds it there.
    game = build_game([(3, 3)], FAR_EVADER, dynamic=[(3, 4)], headings=[UP], width=12,
                      height=12)
    out = step(game, [UP])
    assert cells(game.pursuers[0]) == [(3, 3)] and out.invalid[0, 0]
    assert cells(game.dynamic_obstacles[0]) == [(3, 5)]


def test_stay_is_never_invalid_even_when_boxed_in():
    game = build_game([(0, 0)], FAR_EVADER, obstacles=[(1, 0), (0, 1)], width=12, height=12)
    out = step(game, [STAY])
    assert not out.invalid[0, 0] and out.rewards[0, 0] == 0.0


def test_pursuer_cannot_enter_a_staying_pursuer():
    game = build_game([(3, 3), (4, 3)], FAR_EVADER, width=12, height=12)
    out = step(game, [RIGHT, STAY])
    assert cells(game.pursuers[0]) == [(3, 3), (4, 3)]
    assert out.invalid[0].tolist() == [True, False]


def test_pursuer_cannot_enter_a_live_evader_and_still_captures_it():
    game = build_game([(3, 3)], [(4, 3)], width=12, height=12)
    out = step(game, [RIGHT])
    assert cells(game.pursuers[0]) == [(3, 3)] and out.invalid[0, 0]
    assert out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS
    assert out.rewards[0, 0] == pytest.approx(10.0 - 0.1)


def test_captured_evader_frees_its_cell():
    game = build_game([(2, 2)], [(3, 2), (11, 11)], width=12, height=12)
    out = step(game, [STAY])
    assert out.captured_phase[0].tolist() == [CAPTURED_AFTER_PURSUERS, NOT_CAPTURED]
    assert game.occ[0, 3, 2] == FREE
    assert_consistent(game)
    out = step(game, [RIGHT])
    assert cells(game.pursuers[0]) == [(3, 2)] and not out.invalid[0, 0]
    assert out.rewards[0, 0] == 0.0  # a captured evader is never captured again


# ------------------------------------------------------------------ permutation order
def test_two_pursuers_wanting_one_cell_one_wins_at_random():
    game = build_game([(2, 3), (4, 3)], FAR_EVADER, seeds=SEEDS, width=12, height=12)
    out = step(game, [RIGHT, LEFT])
    moved = (game.pursuers[:, :, 0] == 3)
    assert (moved.sum(axis=1) == 1).all(), "exactly one pursuer enters the contested cell"
    np.testing.assert_array_equal(out.invalid, ~moved)
    np.testing.assert_allclose(out.rewards, np.where(moved, 0.0, -0.1), rtol=1e-6)
    assert moved[:, 0].any() and moved[:, 1].any(), "both pursuers win under some seed"
    assert_consistent(game)


def test_chain_move_depends_on_permutation_order():
    # P0 moves into P1's cell while P1 moves on: valid only when P1 goes first.
    game = build_game([(2, 3), (3, 3)], FAR_EVADER, seeds=SEEDS, width=12, height=12)
    out = step(game, [RIGHT, RIGHT])
    assert (game.pursuers[:, 1] == [4, 3]).all() and not out.invalid[:, 1].any()
    p0 = [tuple(c) for c in game.pursuers[:, 0].tolist()]
    assert set(p0) == {(2, 3), (3, 3)}, "both orders occur over seeds"
    np.testing.assert_array_equal(out.invalid[:, 0], [c == (2, 3) for c in p0])


def test_swap_is_impossible():
    game = build_game([(2, 3), (3, 3)], FAR_EVADER, seeds=SEEDS, width=12, height=12)
    out = step(game, [RIGHT, LEFT])
    assert out.invalid.all()
    assert (game.pursuers == [[2, 3], [3, 3]]).all()


def test_permutation_is_fresh_every_step():
    # One episode: contest the cell, send the winner home, contest again.
    game = build_game([(2, 3), (4, 3)], [(11, 11)], obstacles=[(10, 11), (11, 10)],
                      seeds=(7,), width=12, height=12)
    winners = []
    for _ in range(30):
        step(game, [RIGHT, LEFT])
        winner = int(np.flatnonzero(game.pursuers[0, :, 0] == 3)[0])
        winners.append(winner)
        step(game, [LEFT, STAY] if winner == 0 else [STAY, RIGHT])
        assert cells(game.pursuers[0]) == [(2, 3), (4, 3)]
    assert set(winners) == {0, 1}


# ------------------------------------------------------------------------- capture
def test_adjacent_captures_at_manhattan_one_not_diagonal():
    game = build_game([(4, 4), (2, 2)], [(3, 4), (9, 9)], width=12, height=12)
    out = step(game, stay(game))
    assert out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS
    diag = build_game([(4, 4)], [(3, 3)], width=12, height=12)
    out = step(diag, [STAY])
    assert out.captured_phase[0, 0] != CAPTURED_AFTER_PURSUERS


NEIGHBOURS = [(5, 6), (5, 4), (4, 5), (6, 5)]


@pytest.mark.parametrize("k", [1, 2, 3, 4])
@pytest.mark.parametrize("n_sides", [1, 2, 3, 4])
def test_surround_needs_k_pursuer_sides(k, n_sides):
    game = build_game(NEIGHBOURS[:n_sides], [(5, 5)], width=11, height=11, capture="surround", k=k)
    out = step(game, stay(game))
    captured = out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS
    assert captured == (n_sides >= k)
    if captured:
        np.testing.assert_allclose(out.rewards[0], 10.0)  # every side-holder contributes
    else:
        assert game.alive[0, 0] and (out.rewards[0] == 0).all()


# (evader cell, pursuers, obstacles, pursuer sides, wall/obstacle sides)
WALL_CASES = [
    ((0, 0), [(1, 0)], [], 1, 2),                 # corner
    ((0, 5), [(1, 5)], [(0, 6)], 1, 2),           # edge + static obstacle
    ((5, 5), [(5, 6), (4, 5)], [(6, 5)], 2, 1),   # open grid + obstacle
    ((0, 0), [(1, 0), (0, 1)], [], 2, 2),         # corner, fully surrounded
]


@pytest.mark.parametrize("walls_count", [False, True])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
@pytest.mark.parametrize(("evader", "pursuers", "obstacles", "n_p", "n_w"), WALL_CASES)
def test_surround_walls_count(evader, pursuers, obstacles, n_p, n_w, k, walls_count):
    game = build_game(pursuers, [evader], obstacles, width=11, height=11,
                      capture="surround", k=k, walls_count=walls_count)
    out = step(game, stay(game))
    sides = n_p + (n_w if walls_count else 0)
    assert (out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS) == (sides >= k)


def test_dynamic_obstacle_counts_as_wall_side():
    game = build_game([(1, 0)], [(0, 0)], dynamic=[(0, 1)], headings=[UP], width=11,
                      height=11, capture="surround", k=4, walls_count=True)
    out = step(game, [STAY])
    assert out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS


def test_surround_walls_alone_capture_without_contributors():
    # As DESIGN §2 is written, walls and obstacles count as sides even with no pursuer.
    game = build_game([(9, 9)], [(0, 0)], obstacles=[(1, 0), (0, 1)], width=11, height=11,
                      capture="surround", k=2, walls_count=True)
    out = step(game, [STAY])
    assert out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS
    assert (out.rewards[0] == 0).all(), "no pursuer at distance 1: nobody is paid"


def test_phase_two_capture_after_the_evader_moves():
    # r_s below the diagonal distance: the evader does not sense the pursuer and moves at
    # random, sometimes next to it; that capture happens in the second check.
    game = build_game([(4, 4)], [(3, 3)], seeds=range(200), width=11, height=11, r_s=1.2,
                      r_rep=1.0)
    out = step(game, [STAY])
    moved_to = [tuple(c) for c in out.evader_trace[:, -1, 0].tolist()]
    adjacent = np.array([c in {(3, 4), (4, 3)} for c in moved_to])
    np.testing.assert_array_equal(out.captured_phase[:, 0] == CAPTURED_AFTER_EVADERS, adjacent)
    assert adjacent.any() and not adjacent.all()
    np.testing.assert_allclose(out.rewards[:, 0], np.where(adjacent, 10.0, 0.0))
    assert not (out.captured_phase == CAPTURED_AFTER_PURSUERS).any()


# ------------------------------------------------------------ contributors and rewards
def test_each_contributor_gets_capture_reward():
    game = build_game([(4, 5), (6, 5), (6, 6)], [(5, 5), (0, 10)], width=11, height=11,
                      capture_reward=7.0)
    out = step(game, stay(game))
    np.testing.assert_allclose(out.rewards[0], [7.0, 7.0, 0.0])  # diagonal one is no contributor


def test_pursuer_between_two_evaders_earns_twice():
    game = build_game([(3, 3), (8, 8)], [(2, 3), (4, 3)], width=11, height=11)
    out = step(game, [STAY, LEFT])
    np.testing.assert_allclose(out.rewards[0], [20.0, 0.0])
    assert out.terminated[0] and not out.truncated[0]


def test_capture_reward_and_penalty_add_up():
    game = build_game([(0, 3)], [(1, 3)], width=11, height=11, capture_reward=5.0,
                      invalid_move_penalty=0.5)
    out = step(game, [LEFT])  # into the wall, invalid, yet adjacent to the evader
    assert out.rewards[0, 0] == pytest.approx(4.5)


# ----------------------------------------------------------- termination, truncation
def test_capture_on_the_last_step_is_terminated_not_truncated():
    game = build_game([(3, 3)], [(5, 3)], width=11, height=11, max_steps=1)
    out = step(game, [RIGHT])
    assert out.terminated[0] and not out.truncated[0]
    with pytest.raises(GameStateError, match="after the episode ended"):
        step(game, [STAY])


def test_truncated_exactly_at_max_steps():
    game = build_game([(0, 0)], [(10, 10)], width=11, height=11, max_steps=3)
    for t in range(1, 4):
        out = step(game, [STAY])
        assert game.t[0] == t
        assert not out.terminated[0]
        assert out.truncated[0] == (t == 3)
    assert game.ended[0]


def test_terminated_only_when_every_evader_is_captured():
    game = build_game([(3, 3)], [(4, 3), (10, 10)], width=11, height=11)
    out = step(game, [STAY])
    assert not out.terminated[0] and not game.ended[0]
    assert game.alive[0].tolist() == [False, True]
