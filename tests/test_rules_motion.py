"""DESIGN §2 steps 3-4 on hand-built states: evader flee choice, random ties, no-threat random
moves, evader_speed 2, and dynamic-obstacle motion.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from conftest import DOWN, LEFT, RIGHT, UP, assert_consistent, build_game, cells, step

from pe_mujoco.grid.rules import CAPTURED_AFTER_PURSUERS, STAY

MANY = tuple(range(400))


def evader_moves(game, out, start=(7, 7), e: int = 0) -> Counter:
    """Where evader ``e`` ended, as offsets from ``start``, counted over the batch."""
    return Counter(tuple(c) for c in (out.evader_trace[:, -1, e] - start).tolist())


OFF = {UP: (0, 1), DOWN: (0, -1), LEFT: (-1, 0), RIGHT: (1, 0), STAY: (0, 0)}


# ----------------------------------------------------------------------- flee choice
def test_flee_picks_the_cell_farthest_from_the_nearest_pursuer():
    # Pursuer 2 below: up gives distance 3, stay 2, left/right sqrt 5, down 1.
    game = build_game([(7, 5)], [(7, 7)], seeds=MANY[:64], width=15, height=15)
    out = step(game, [STAY])
    assert evader_moves(game, out) == Counter({OFF[UP]: 64})


def test_flee_ignores_pursuers_beyond_r_s():
    # Pursuer B (distance 3 > r_s) would make up the worst move if it were counted.
    game = build_game([(7, 5), (7, 10)], [(7, 7)], seeds=MANY[:64], width=15, height=15,
                      r_s=2.5, r_rep=1.0)
    out = step(game, [STAY, STAY])
    assert evader_moves(game, out) == Counter({OFF[UP]: 64})


def test_flee_senses_a_pursuer_at_exactly_r_s():
    # d = r_s = 2 counts as sensed ("within r_s"), so the flight is the deterministic one.
    game = build_game([(7, 5)], [(7, 7)], seeds=MANY[:64], width=15, height=15, r_s=2.0,
                      r_rep=1.0)
    out = step(game, [STAY])
    assert evader_moves(game, out) == Counter({OFF[UP]: 64})


def test_flee_uses_the_nearest_pursuer_only():
    # Squared distance to the nearer of (7,5), (9,9): up 5, left 5, right 5, stay 4, down 1.
    # (A sum of distances would pick left alone; the farther pursuer alone, down.)
    game = build_game([(7, 5), (9, 9)], [(7, 7)], seeds=MANY[:200], width=15, height=15)
    out = step(game, [STAY, STAY])
    assert set(evader_moves(game, out)) == {OFF[UP], OFF[LEFT], OFF[RIGHT]}


def test_flee_ties_are_random_and_only_among_the_best():
    # Diagonal pursuer: up and right both give squared distance 13, the rest less.
    game = build_game([(5, 5)], [(7, 7)], seeds=MANY, width=15, height=15)
    out = step(game, [STAY])
    moves = evader_moves(game, out)
    assert set(moves) == {OFF[UP], OFF[RIGHT]}
    assert min(moves.values()) > 140, f"ties should be near 50/50, got {moves}"


def test_flee_skips_blocked_cells():
    # Best cell (up) holds an obstacle: next best are left/right (sqrt 5 > stay's 2).
    game = build_game([(7, 5)], [(7, 7)], obstacles=[(7, 8)], seeds=MANY[:200], width=15,
                      height=15)
    out = step(game, [STAY])
    assert set(evader_moves(game, out)) == {OFF[LEFT], OFF[RIGHT]}


def test_evader_cannot_enter_another_evader():
    game = build_game([(7, 5)], [(7, 7), (7, 8)], obstacles=[(6, 7), (8, 7)],
                      seeds=MANY[:64], width=15, height=15)
    out = step(game, [STAY])
    # Evader 0 first: up is taken by evader 1, so it stays (down is closer to the pursuer).
    # Evader 1 first: it flees up and evader 0 follows into the cell it left.
    first = out.evader_slot[:, 0]
    assert set(first.tolist()) == {0, 1}
    expect = np.where(first[:, None] == 0, [7, 7], [7, 8])
    np.testing.assert_array_equal(game.evaders[:, 0], expect)
    assert (game.evaders[:, 1] == [7, 9]).all()
    assert_consistent(game)


@pytest.mark.parametrize(("obstacles", "allowed"), [
    ([], {UP, DOWN, LEFT, RIGHT, STAY}),
    ([(6, 7), (7, 6)], {UP, RIGHT, STAY}),
])
def test_no_threat_means_uniform_valid_move(obstacles, allowed):
    game = build_game([(0, 0)], [(7, 7)], obstacles, seeds=range(1000), width=15, height=15)
    out = step(game, [STAY])
    moves = evader_moves(game, out)
    assert set(moves) == {OFF[a] for a in allowed}
    expected = 1000 / len(allowed)
    for count in moves.values():  # > 5 sigma from uniform would fail
        assert abs(count - expected) < 5 * np.sqrt(expected), moves


# ---------------------------------------------------------------------- evader speed
def test_evader_speed_two_makes_two_submoves_each_seeing_the_first():
    game = build_game([(7, 5)], [(7, 7)], width=15, height=15, evader_speed=2)
    out = step(game, [STAY])
    assert out.evader_trace.shape == (1, 2, 1, 2)
    assert cells(out.evader_trace[0, :, 0]) == [(7, 8), (7, 9)]
    assert out.evader_slot[0].tolist() == [0, 0]
    assert cells(game.evaders[0]) == [(7, 9)]


def test_each_evader_makes_all_its_submoves_in_random_evader_order():
    game = build_game([(0, 0)], [(5, 10), (10, 5)], seeds=MANY[:100], width=15, height=15,
                      evader_speed=2)
    out = step(game, [STAY])
    orders = {tuple(row) for row in out.evader_slot.tolist()}
    assert orders == {(0, 0, 1, 1), (1, 1, 0, 0)}
    # Each sub-move is one cell at most from the previous slot's cell of that evader.
    trace = out.evader_trace
    first = np.abs(trace[:, 0] - np.array([[5, 10], [10, 5]])).sum(axis=-1)
    steps = np.abs(np.diff(trace, axis=1)).sum(axis=-1)
    assert first.max() <= 1 and steps.max() <= 1


def test_captured_evader_does_not_move():
    game = build_game([(2, 2)], [(3, 2), (10, 10)], width=15, height=15, evader_speed=2)
    out = step(game, [STAY])
    assert out.captured_phase[0, 0] == CAPTURED_AFTER_PURSUERS
    assert out.evader_slot[0].tolist() == [1, 1, -1, -1]
    assert cells(out.evader_trace[0, :, 0]) == [(3, 2)] * 4


# ------------------------------------------------------------------ dynamic obstacles
def test_dynamic_obstacle_keeps_heading_while_free():
    game = build_game([(0, 0)], [(14, 0)], dynamic=[(1, 7)], headings=[RIGHT], width=15,
                      height=15)
    for t in range(1, 5):
        step(game, [STAY])
        assert cells(game.dynamic_obstacles[0]) == [(1 + t, 7)]
        assert game.headings[0, 0] == RIGHT
    assert_consistent(game)


@pytest.mark.parametrize(("blockers", "free_headings"), [
    ([], {UP, DOWN, LEFT}),
    ([(13, 7)], {UP, DOWN}),
])
def test_dynamic_obstacle_at_wall_turns_to_a_random_free_heading(blockers, free_headings):
    game = build_game([(0, 0)], [(0, 14)], blockers, dynamic=[(14, 7)], headings=[RIGHT],
                      seeds=MANY[:200], width=15, height=15)
    step(game, [STAY])
    assert set(game.headings[:, 0].tolist()) == free_headings
    moved = game.dynamic_obstacles[:, 0] - [14, 7]
    np.testing.assert_array_equal(moved, np.array([OFF[h] for h in game.headings[:, 0]]))


def test_dynamic_obstacle_never_enters_a_pursuer_or_evader():
    game = build_game([(4, 7)], [(3, 8)], dynamic=[(3, 7)], headings=[RIGHT],
                      obstacles=[(3, 6)], seeds=MANY[:100], width=15, height=15, r_s=1.0,
                      r_rep=0.5)
    step(game, [STAY])
    # Right holds a pursuer, down an obstacle; up holds the evader unless it moved away.
    seen = set()
    for b in range(game.num_envs):
        cell = tuple(game.dynamic_obstacles[b, 0].tolist())
        seen.add(cell)
        if cell == (3, 8):
            assert tuple(game.evaders[b, 0].tolist()) != (3, 8)
    assert seen == {(2, 7), (3, 8)}
    assert_consistent(game)


def test_boxed_in_dynamic_obstacle_stays():
    game = build_game([(1, 0)], [(10, 10)], obstacles=[(0, 1)], dynamic=[(0, 0)],
                      headings=[LEFT], width=15, height=15)
    step(game, [STAY])
    assert cells(game.dynamic_obstacles[0]) == [(0, 0)]


def test_two_dynamic_obstacles_never_share_a_cell():
    game = build_game([(0, 0)], [(14, 14)], dynamic=[(2, 7), (4, 7)], headings=[RIGHT, LEFT],
                      seeds=MANY[:64], width=15, height=15)
    step(game, [STAY])
    # One of them takes (3, 7); the other finds it taken and turns to a free heading.
    on_target = (game.dynamic_obstacles == [3, 7]).all(axis=-1)
    assert (on_target.sum(axis=1) == 1).all()
    loser = game.dynamic_obstacles[~on_target]
    assert {tuple(c) for c in loser.tolist()} <= {(1, 7), (2, 8), (2, 6), (5, 7), (4, 8), (4, 6)}
    assert_consistent(game)
