"""The coordination primitives (DESIGN §3.1): F_flank, F_search, F_hold, F_sep^P and F_herd against
hand-computed values on hand-built neighbourhoods: ties, walls, every side held, no evader.
"""

from __future__ import annotations

import numpy as np
import pytest

from pe_mujoco.forces import (
    FLANK_CHASE,
    FLANK_NONE,
    FLANK_SIDE,
    angular_action,
    flank_force,
    flank_target_one,
    herd_force,
    herd_target_one,
    hold_force,
    search_force,
    separation_force,
    separation_pursuers_force,
)
from pe_mujoco.grid.rules import STAY

S2 = np.sqrt(0.5)
FREE_PATCH = np.zeros((5, 5))


def slots(offsets, k):
    """(k, 2) offsets and (k,) presence from a list of cells (the rest absent)."""
    rel = np.zeros((k, 2))
    pres = np.zeros(k, np.bool_)
    for i, c in enumerate(offsets):
        rel[i], pres[i] = c, True
    return rel, pres


def target(mates, evaders, patch=FREE_PATCH):
    rel_p, pres_p = slots(mates, 4)
    rel_e, pres_e = slots(evaders, 2)
    out = np.zeros(2)
    kind = flank_target_one(rel_p, pres_p, rel_e, pres_e, np.asarray(patch, np.float64), out)
    return kind, tuple(int(v) for v in out)


def blocked(*cells):
    """A patch with the given offsets blocked (row 0 is dy = +2, column 0 is dx = -2)."""
    patch = np.zeros((5, 5))
    for dx, dy in cells:
        patch[2 - dy, dx + 2] = 1.0
    return patch


# ------------------------------------------------------------------ the target cell
def test_alone_the_nearest_free_side_is_the_target():
    # Evader at (3, 1): sides up (3,2) d5, down (3,0) d3, left (2,1) d3, right (4,1) d5.
    # Down and left tie at Manhattan 3: the earlier side in Table 1 order (down) wins.
    assert target([], [(3, 1)]) == (FLANK_SIDE, (3, 0))


def test_nearest_visible_evader_is_the_one_encircled():
    assert target([], [(0, 4), (2, 0)]) == (FLANK_SIDE, (1, 0))  # (2,0) is nearer


def test_a_nearer_teammate_takes_the_side_and_this_pursuer_the_next():
    # Evader (2, 0): sides up (2,1), down (2,-1), left (1,0), right (3,0).
    # Teammate (1, 1) is at d1 from up and left; allocation nearest first gives it up (d1,
    # earlier side); this pursuer then takes left (d1).
    assert target([(1, 1)], [(2, 0)]) == (FLANK_SIDE, (1, 0))
    # A teammate on the left side holds it (d0): this pursuer takes up or down (both d3), up.
    assert target([(1, 0)], [(2, 0)]) == (FLANK_SIDE, (2, 1))


def test_equal_distance_ties_between_pursuers_go_to_the_lower_x_then_lower_y():
    # Evader (0, 2); this pursuer at (0,0) and a teammate at (0,4) are both at d1 from
    # their own side (down / up) but tie at d3 from left and right. The pairs at d1 go first:
    # this pursuer gets down (0,1).
    assert target([(0, 4)], [(0, 2)]) == (FLANK_SIDE, (0, 1))
    # Evader (1, 1); teammate (2, 0): this pursuer is d1 from down (1,0) and left (0,1), the
    # teammate d1 from down and right (2,1). Ties at d1: lower x first, so this pursuer
    # (x 0) picks first and takes the earlier side, down; the teammate then takes right.
    assert target([(2, 0)], [(1, 1)]) == (FLANK_SIDE, (1, 0))
    # Seen from the teammate (offsets negated and shifted): it gets right, consistently.
    assert target([(-2, 0)], [(-1, 1)]) == (FLANK_SIDE, (0, 1))


def test_walls_and_obstacles_remove_sides():
    # Evader (1, 0): up (1,1) d2, down (1,-1) d2, left (0,0) d0 (this pursuer holds it).
    assert target([], [(1, 0)]) == (FLANK_SIDE, (0, 0))
    # Evader (2, 0) with its left side (1,0) and down side (2,-1) blocked: up (2,1) d3,
    # right (3,0) d3: up first.
    assert target([], [(2, 0)], blocked((1, 0), (2, -1))) == (FLANK_SIDE, (2, 1))
    # Sides beyond the patch are unknown, hence free: evader (0, -3) with up (0,-2) blocked;
    # down (0,-4), left and right all at d4: down, the earlier side, although off the patch.
    assert target([], [(0, -3)], blocked((0, -2))) == (FLANK_SIDE, (0, -4))


def test_every_side_held_or_blocked_means_chase_the_evader():
    held = [(2, 1), (2, -1), (1, 0), (3, 0)]
    assert target(held, [(2, 0)]) == (FLANK_CHASE, (2, 0))
    # Evader (1, 1): up (1,2) and left (0,1) held, down (1,0) and right (2,1) blocked.
    assert target([(1, 2), (0, 1)], [(1, 1)], blocked((1, 0), (2, 1))) == (FLANK_CHASE, (1, 1))


def test_no_evader_visible_gives_no_target_and_zero_flank():
    assert target([(1, 0)], []) == (FLANK_NONE, (0, 0))
    rel_p, pres_p = slots([(1, 0)], 4)
    rel_e, pres_e = slots([], 2)
    np.testing.assert_array_equal(flank_force(rel_p, pres_p, rel_e, pres_e, FREE_PATCH), 0.0)


# ------------------------------------------------------------------ forces, batched
def test_flank_force_is_the_unit_vector_to_the_target_over_a_batch():
    rel_p = np.zeros((3, 4, 2))
    pres_p = np.zeros((3, 4), np.bool_)
    rel_e = np.zeros((3, 2, 2))
    pres_e = np.zeros((3, 2), np.bool_)
    rel_e[0, 0], pres_e[0, 0] = (3, 1), True   # target (3, 0): (1, 0)
    rel_e[1, 0], pres_e[1, 0] = (1, 0), True   # on the left side already: zero
    rel_e[2, 0], pres_e[2, 0] = (2, 2), True   # sides down (2,1) and left (1,2) at d3: down
    patch = np.zeros((3, 5, 5))
    f = flank_force(rel_p, pres_p, rel_e, pres_e, patch)
    np.testing.assert_allclose(f, [[1, 0], [0, 0], [2 / np.sqrt(5), 1 / np.sqrt(5)]])
    with pytest.raises(ValueError, match="patch"):
        flank_force(rel_p, pres_p, rel_e, pres_e, np.zeros((3, 5, 4)))


def test_search_force_prefers_memory_then_heading_then_zero():
    memory = np.array([[3.0, -4.0, 1.0], [3.0, -4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    heading = np.array([2, 2, -1, 0])
    # remembered (3,-4); memory absent -> heading left; nothing -> zero; remembered here ->
    # heading up.
    np.testing.assert_allclose(search_force(memory, heading),
                               [[0.6, -0.8], [-1, 0], [0, 0], [0, 1]])
    with pytest.raises(ValueError, match="memory must be"):
        search_force(np.zeros((2, 2)), np.zeros(2))


def test_hold_is_zero_and_reaches_stay_through_eq19():
    h = hold_force((4, 3))
    assert h.shape == (4, 3, 2) and not h.any()
    # A mix dominated by hold: 0.999 F_hold + 0.001 F_goal is shorter than stay_norm 0.01.
    mix = 0.999 * h[0, 0] + 0.001 * np.array([1.0, 0.0])
    assert angular_action(mix, stay_norm=0.01) == STAY
    assert angular_action(h[0, 0]) == STAY


def test_pursuer_only_separation_ignores_evaders():
    # Pursuers at (1, 0) (d 1) and (1, 1) (d² 2 <= r_rep² 2.25) repel; (0, 2) is beyond r_rep.
    rel = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 2.0], [0.0, 0.0]])
    pres = np.array([True, True, True, False])
    f = separation_pursuers_force(rel, pres, 1.5)
    np.testing.assert_allclose(f, [-1 - 0.5, -0.5])
    np.testing.assert_allclose(f, separation_force(rel, pres, 1.5))


# ------------------------------------------------------------------ F_herd
FAR = 5.0  # a wall distance at the r_s cap: unknown


def herd(mates, evaders, walls, patch=FREE_PATCH):
    """(beater?, cell) of the pursuer at (0, 0); ``walls`` up, down, left, right in cells."""
    rel_p, pres_p = slots(mates, 4)
    rel_e, pres_e = slots(evaders, 2)
    out = np.zeros(2)
    beater = herd_target_one(rel_p, pres_p, rel_e, pres_e, np.asarray(patch, np.float64),
                             np.asarray(walls, np.float64), 5.0, out)
    return bool(beater), tuple(int(v) for v in out)


def test_the_beater_cell_lies_between_the_evader_and_its_nearest_known_wall():
    # Pursuer 3 cells from the left wall; the evader 2 left, 1 up: 1 cell from that wall,
    # so the beater cell is (-3, 1), on the wall's column. Up and down walls are unknown.
    assert herd([], [(-2, 1)], [FAR, FAR, 3, FAR]) == (True, (-3, 1))
    # Two known walls: the evader is 2 from the left one, 1 from the bottom one (y: 2 - 1).
    assert herd([], [(-1, -1)], [FAR, 2, 3, FAR]) == (True, (-1, -2))
    # Equally near: the earlier wall in Table 1 order (down before left).
    assert herd([], [(-1, -1)], [FAR, 3, 3, FAR]) == (True, (-1, -2))
    got = herd_force(*slots([], 4), *slots([(-2, 1)], 2), FREE_PATCH,
                     np.array([FAR, FAR, 3, FAR]), 5.0)
    np.testing.assert_allclose(got, np.array([-3, 1]) / np.sqrt(10))


def test_an_evader_on_its_wall_or_far_from_known_walls_has_no_beater_cell():
    # On the left wall (0 cells to it): that wall leaves no cell; the others are unknown.
    assert herd([], [(-3, 0)], [FAR, FAR, 3, FAR]) == (False, (0, 0))
    # On it, but a known bottom wall 2 below: the beater goes there instead.
    assert herd([], [(-3, 0)], [FAR, 2, 3, FAR]) == (True, (-3, -1))
    assert herd([], [(1, 1)], [FAR] * 4) == (False, (0, 0))  # no wall known
    assert herd([], [], [0, 0, 0, 0]) == (False, (0, 0))  # no evader visible


def test_a_nearer_teammate_is_the_beater_and_ties_go_to_the_lower_x_then_lower_y():
    walls = [FAR, FAR, 3, FAR]  # beater cell (-3, 1) for the evader at (-2, 1)
    assert herd([(-3, 3)], [(-2, 1)], walls) == (False, (0, 0))  # the mate is 2 away, we 4
    # The mate at (-4, 4) is 4 away too, with the lower x: the mate is the beater ...
    assert herd([(-4, 4)], [(-2, 1)], walls) == (False, (0, 0))
    # ... while one at (0, 2) ties on x and has the higher y: this pursuer is.
    assert herd([(0, 2)], [(-2, 1)], walls) == (True, (-3, 1))
    # A blocked beater cell (inside the patch; beyond it a cell counts as free): nobody
    # herds that evader.
    assert herd([], [(-1, 1)], [FAR, FAR, 2, FAR]) == (True, (-2, 1))
    assert herd([], [(-1, 1)], [FAR, FAR, 2, FAR], blocked((-2, 1))) == (False, (0, 0))


def test_the_beater_on_its_cell_feels_no_herd_force():
    # The pursuer on the left wall, the evader right of it: the pursuer's own cell is the
    # beater cell (the evader is 1 from that wall).
    assert herd([], [(1, 0)], [FAR, FAR, 0, FAR]) == (True, (0, 0))
    got = herd_force(*slots([], 4), *slots([(1, 0)], 2), FREE_PATCH,
                     np.array([FAR, FAR, 0, FAR]), 5.0)
    np.testing.assert_array_equal(got, [0.0, 0.0])
