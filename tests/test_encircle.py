"""The ``encircle`` heuristic and the opt-in evader memory (DESIGN §3, §6) on hand-built
states: the documented target cell and move, wander headings, age and reset semantics, and
the default 53-float layout left as it was.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import LEFT, RIGHT, UP, build_game

from pe_mujoco.commands.cli import main
from pe_mujoco.config import ConfigError, Scenario, make_scenario
from pe_mujoco.envs.core import GameFront, observation_bounds
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.grid.rules import STAY
from pe_mujoco.observe import (
    MEMORY_AGE_CAP,
    OBS_DIM,
    OBS_LAYOUT,
    Observer,
    observation_dim,
    observation_layout,
)
from pe_mujoco.policies import (
    HEURISTICS,
    EncirclePolicy,
    HerdPolicy,
    ObservationLayout,
    make_heuristic,
    start_episodes,
)


def observe(pursuers, evaders, obstacles=(), memory=False, t=0, observer=None, size=10):
    """Observations of a hand-built 10x10 state (r_s 5), one row per pursuer."""
    game = build_game(pursuers, evaders, obstacles, width=size, height=size)
    observer = observer or Observer(1, len(pursuers), 5.0, 1.5, memory)
    obs = observer.observe(game.pursuers, game.evaders, game.alive, game.occ, t=np.array([t]))
    return obs[0].copy()


def act(pursuers, evaders, obstacles=(), seed=0):
    return EncirclePolicy(5.0, seed).act(observe(pursuers, evaders, obstacles)).tolist()


# ------------------------------------------------------------------ encircle
def test_encircle_heads_for_the_nearest_free_side():
    # Evader (5,3) from (2,2): down (5,2) and left (4,3) tie at d3, down first in Table 1
    # order; the offset (3,0) maps to right (Eq. 19).
    assert act([(2, 2)], [(5, 3)]) == [RIGHT]


def test_encircle_holds_a_side_it_already_takes():
    assert act([(2, 2)], [(3, 2)]) == [STAY]


def test_encircle_splits_tied_pursuers_over_different_sides():
    # Evader (3,3), pursuers (2,2) and (4,2) both at d1 from the down side (3,2): the lower x
    # takes it (right); the other takes the right side (4,3) (up).
    assert act([(2, 2), (4, 2)], [(3, 3)]) == [RIGHT, UP]


def test_encircle_steps_round_an_obstacle():
    # Target (5,2) straight right of (2,2) behind an obstacle at (3,2): sidestep up.
    assert act([(2, 2)], [(6, 2)], obstacles=[(3, 2)]) == [UP]
    # Target straight up beyond another pursuer: sidestep right, the first of right/left.
    assert act([(2, 2), (2, 3)], [(2, 6)])[0] == RIGHT


def test_encircle_with_every_side_taken_chases_and_never_walks_into_the_evader():
    # Evader (1,1): teammates hold up (1,2) and right (2,1); from (0,0) down (1,0) and left
    # (0,1) tie at d1, down first: the offset (1,0) maps to right.
    assert act([(0, 0), (1, 2), (2, 1)], [(1, 1)])[0] == RIGHT
    # All four sides of (4,3) held: the fifth pursuer chases the evader; the straight way
    # (3,3) is a teammate's cell, so it sidesteps (up, the first of up/down).
    rows = act([(3, 3), (5, 3), (4, 4), (4, 2), (2, 3)], [(4, 3)])
    assert rows == [STAY] * 4 + [UP]
    # One cell further back it moves straight toward the evader, onto the free (2,3).
    assert act([(3, 3), (5, 3), (4, 4), (4, 2), (1, 3)], [(4, 3)])[4] == RIGHT


def test_wander_heading_is_seeded_kept_and_redrawn_when_blocked():
    far = [(9, 9)]  # beyond r_s from every pursuer below
    obs = observe([(2, 2), (3, 5)], far)
    a, b = EncirclePolicy(5.0, 7), EncirclePolicy(5.0, 7)
    first = a.act(obs)
    np.testing.assert_array_equal(first, b.act(obs))
    for _ in range(3):  # kept while the way is free
        np.testing.assert_array_equal(a.act(obs), first)
    # In the corner (0,0) a left or down heading is blocked: redrawn to up or right, kept.
    corner = observe([(0, 0)], far)
    p = EncirclePolicy(5.0, 3)
    p.act(corner)
    p.heading[:] = LEFT
    move = p.act(corner)[0]
    assert move in (UP, RIGHT) and p.heading[0] == move
    assert p.act(corner)[0] == move
    # Boxed in on every side: stay.
    boxed = observe([(0, 0), (1, 0), (0, 1)], far)[:1]
    assert EncirclePolicy(5.0, 0).act(boxed).tolist() == [STAY]


def test_encircle_searches_toward_the_remembered_evader():
    observer = Observer(1, 1, 5.0, 1.5, memory=True)
    observe([(1, 1)], [(1, 5)], observer=observer, t=0)   # seen 4 up
    obs = observe([(1, 1)], [(8, 9)], observer=observer, t=1)  # gone out of sight
    assert EncirclePolicy(5.0, layout=ObservationLayout(memory=True)).act(obs).tolist() == [UP]
    assert make_heuristic("encircle", Scenario(memory=True)).layout.memory
    # The same observation without the memory slot wanders instead, each seed its own way.
    wanderers = [EncirclePolicy(5.0, seed) for seed in range(8)]
    moves = [int(w.act(obs[:, :OBS_DIM])[0]) for w in wanderers]
    assert moves == [int(w.heading[0]) for w in wanderers] and len(set(moves)) > 1


def test_a_wander_heading_follows_its_episode_not_its_row():
    """The evaluator starts each episode's rows (``start_episodes``): a pursuer's heading and
    its redraws come from its episode's seed and its index, wherever the episode sits in the
    batch, and a row that starts a new episode draws afresh."""
    far = [(9, 9)]
    one = observe([(0, 0), (4, 4)], far)  # pursuer 0 in a corner: its redraws matter
    alone, batched = EncirclePolicy(5.0, 1), EncirclePolicy(5.0, 1)
    start_episodes(alone, [10_007], 2)
    start_episodes(batched, [10_003, 10_005, 10_007], 2)
    wide = np.concatenate([observe([(3, 3), (6, 6)], far), observe([(1, 1), (2, 7)], far), one])
    for _ in range(4):
        np.testing.assert_array_equal(batched.act(wide)[4:], alone.act(one))
        np.testing.assert_array_equal(batched.heading[4:], alone.heading)
    start_episodes(batched, [10_007], 2, envs=[0])  # env 0 now plays the same episode
    fresh = EncirclePolicy(5.0, 1)
    start_episodes(fresh, [10_007], 2)
    np.testing.assert_array_equal(batched.act(np.concatenate([one, one, one]))[:2],
                                  fresh.act(one))
    other = EncirclePolicy(5.0, 1)
    start_episodes(other, [10_008], 2)
    starts = [other.heading.copy()]
    for seed in range(10_009, 10_040):
        start_episodes(other, [seed], 2)
        starts.append(other.heading.copy())
    assert len({tuple(h) for h in starts}) > 4  # the seed decides, not the row


def test_heuristics_read_the_layout_they_are_built_for_not_a_guess_from_the_width():
    """57 floats are 53 + the memory or 53 + two extra forces: the layout decides, and a row
    of another width than the layout's is refused with both named."""
    far = [(9, 9)]  # out of sight: encircle searches, so a memory would steer it
    forces = ("flank", "search")
    game = build_game([(2, 2)], far, width=10, height=10)
    observer = Observer(1, 1, 5.0, 1.5, extra_forces=forces)
    observer.observe(game.pursuers, game.evaders, game.alive, game.occ, t=np.array([0]))
    wide = observer.obs[0].copy()
    plain = observe([(2, 2)], far)
    assert wide.shape == (1, 57) and np.array_equal(wide[:, :OBS_DIM], plain)
    # F_search (the wander heading, up for pursuer 0) ends the row: read as the memory's
    # slot, its y = 1 would be a present memory at offset (F_flank) = (0, 0).
    assert wide[0, 56] == 1.0 and np.all(wide[0, 53:55] == 0)
    layout = ObservationLayout(extra_forces=forces)
    assert (EncirclePolicy(5.0, 0, layout).act(wide).tolist()
            == EncirclePolicy(5.0, 0).act(plain).tolist() != [STAY])
    sc = Scenario(extra_forces=forces)
    assert make_heuristic("encircle", sc).layout.obs_dim == 57
    for name in ("pursuit-only", "equal-weights", "random"):
        assert make_heuristic(name, sc).act(wide).shape == (1,)
    with pytest.raises(ValueError, match=r"encircle: obs must have shape \(N, 53\) .*"
                                         r"memory = False, extra_forces = \[\]\), got \(1, 57\)"):
        EncirclePolicy(5.0).act(wide)
    with pytest.raises(ValueError, match=r"pursuit-only: obs must have shape \(N, 57\) "
                                         r"\(one row per pursuer: 53 \+ 4 memory, "):
        make_heuristic("pursuit-only", Scenario(memory=True)).act(plain)


def test_encircle_is_registered_and_deterministic_in_evaluation():
    assert "encircle" in HEURISTICS
    assert isinstance(make_heuristic("encircle", "surround-k3", seed=2), EncirclePolicy)
    kw = dict(episodes=8, num_envs=4, max_steps=40)
    r1 = evaluate(make_heuristic("encircle", "surround-k3"), "surround-k3", **kw)
    r2 = evaluate("encircle", "surround-k3", **kw)
    np.testing.assert_array_equal(r1.episode_steps, r2.episode_steps)
    np.testing.assert_array_equal(r1.episode_success, r2.episode_success)
    with pytest.raises(ValueError, match="encircle: obs must have shape"):
        EncirclePolicy(5.0).act(np.zeros((3, 50)))


def test_unknown_heuristic_lists_encircle():
    with pytest.raises(ValueError, match=r"allowed: \[.*'encircle', 'herd'\]"):
        make_heuristic("circle", "paper")


def test_cli_evaluates_encircle(capsys):
    rc = main(["evaluate", "--policy", "encircle", "--scenario", "surround-k3", "--episodes",
               "2", "--no-progress"])
    assert rc == 0 and "encircle" in capsys.readouterr().out


# ------------------------------------------------------------------ memory
def test_default_layout_has_no_memory():
    assert "memory" not in OBS_LAYOUT and OBS_DIM == 53 and observation_dim() == 53
    assert observation_layout() == OBS_LAYOUT
    assert observation_layout(memory=True) == {**OBS_LAYOUT, "memory": slice(53, 57)}
    assert observation_dim(True) == 57
    assert Scenario().memory is False
    assert GameFront(make_scenario("paper"), "grid", 1, {}).observe().shape == (1, 10, 53)
    assert observation_bounds()[0].shape == (53,)
    with pytest.raises(ConfigError, match="memory must be a bool"):
        Scenario(memory=1)


def test_memory_age_and_expiry():
    mem = observation_layout(memory=True)["memory"]
    obsr = Observer(1, 1, 5.0, 1.5, memory=True)
    row = observe([(0, 0)], [(3, 0)], observer=obsr, t=0)[0]
    np.testing.assert_allclose(row[mem], [0.6, 0, 0, 1])   # seeing is remembering, age 0
    row = observe([(1, 0)], [(9, 9)], observer=obsr, t=1)[0]
    np.testing.assert_allclose(row[mem], [0.4, 0, 1 / MEMORY_AGE_CAP, 1])  # relative to now
    row = observe([(1, 1)], [(9, 9)], observer=obsr, t=MEMORY_AGE_CAP)[0]
    np.testing.assert_allclose(row[mem], [0.4, -0.2, 1, 1])   # at the cap, still known
    row = observe([(1, 1)], [(9, 9)], observer=obsr, t=MEMORY_AGE_CAP + 1)[0]
    np.testing.assert_array_equal(row[mem], 0)                # past the cap, forgotten
    # Reaching the remembered cell without seeing the evader forgets it.
    observe([(0, 0)], [(3, 0)], observer=obsr, t=2)
    row = observe([(3, 0)], [(9, 9)], observer=obsr, t=5)[0]
    np.testing.assert_array_equal(row[mem], 0)


def test_memory_is_reset_with_the_episode_and_kept_per_pursuer():
    mem = observation_layout(memory=True)["memory"]
    obsr = Observer(1, 2, 5.0, 1.5, memory=True)
    rows = observe([(0, 0), (9, 0)], [(2, 0)], observer=obsr, t=3)
    np.testing.assert_allclose(rows[0, mem], [0.4, 0, 0, 1])
    np.testing.assert_array_equal(rows[1, mem], 0)  # pursuer 1 never saw it: no sharing
    rows = observe([(0, 0), (9, 0)], [(9, 9)], observer=obsr, t=0)  # a new episode
    np.testing.assert_array_equal(rows[:, mem], 0)
    with pytest.raises(ValueError, match="needs the step counters t"):
        obsr.observe(np.zeros((1, 2, 2), np.int64), np.zeros((1, 1, 2), np.int64),
                     np.ones((1, 1), np.bool_), np.zeros((1, 10, 10), np.int8))


def test_memory_in_an_env_episode_stays_in_bounds_and_clears_on_reset():
    sc = make_scenario("paper", memory=True, max_steps=30)
    front = GameFront(sc, "grid", 2, {})
    low, high = observation_bounds(sc)
    assert low.shape == (57,)
    mem = observation_layout(True)["memory"]
    front.backend.reset(seeds=[1, 2])
    policy = make_heuristic("pursuit-only", sc)
    seen_memory = False
    for _ in range(30):
        obs = front.observe()
        assert np.all(obs >= low) and np.all(obs <= high)
        seen_memory |= bool((obs[..., mem.stop - 1] > 0).any())
        out = front.backend.step(policy.act(obs.reshape(20, -1)).reshape(2, 10))
        if (out.terminated | out.truncated).any():
            break
    assert seen_memory
    front.backend.reset(seeds=[1, 2])
    obs = front.observe()
    visible = obs[..., OBS_LAYOUT["evaders"].start + 2] > 0
    np.testing.assert_array_equal(obs[..., mem.stop - 1] > 0, visible)  # fresh: only sightings


# ------------------------------------------------------------------ herd
def test_herd_sends_the_beater_to_the_wall_side_and_the_rest_encircle():
    # 10x10: the evader at (5, 8) is 1 cell below the top wall; the beater cell is (5, 9).
    # The pursuer at (5, 7) holds its down side: encircle stays, herd goes round the evader
    # (up is blocked by it, so the sidestep right).
    pursuers, evaders = [(5, 7)], [(5, 8)]
    herd = make_heuristic("herd", "paper")
    assert isinstance(herd, HerdPolicy) and "herd" in HEURISTICS
    assert herd.act(observe(pursuers, evaders)).tolist() == [RIGHT]
    assert act(pursuers, evaders) == [STAY]
    # With a nearer teammate at (4, 9) beside the beater cell, that one is the beater and
    # this pursuer encircles (it stays on the down side); the teammate heads right onto it.
    assert make_heuristic("herd", "paper").act(
        observe([(5, 7), (4, 9)], evaders)).tolist() == [STAY, RIGHT]
    # The beater on its cell holds there: the evader at (1, 5), 1 from the left wall.
    assert make_heuristic("herd", "paper").act(observe([(0, 5)], [(1, 5)])).tolist() == [STAY]


def test_herd_is_deterministic_and_observation_only_in_evaluation():
    kw = dict(episodes=8, num_envs=4, max_steps=40)
    r1 = evaluate(make_heuristic("herd", "surround-k3"), "surround-k3", **kw)
    r2 = evaluate("herd", "surround-k3", **kw)
    np.testing.assert_array_equal(r1.episode_steps, r2.episode_steps)
    np.testing.assert_array_equal(r1.episode_success, r2.episode_success)
