"""The §3 observation: ``OBS_LAYOUT`` slices and the content of every slice on a hand-built
state (neighbour order by distance then index, r_s boundary, wall distances, 5x5 patch
orientation, forces), and the global state layout.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import build_game

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.envs import ENV_ID
from pe_mujoco.grid.rules import FREE
from pe_mujoco.observe import OBS_DIM, OBS_LAYOUT, Observer, forces_from_observation, state_dim

S2 = np.sqrt(0.5)


def test_obs_layout_slices_tile_the_53_floats_in_design_order():
    order = ["pursuers", "evaders", "walls", "patch", "forces"]
    sizes = {"pursuers": 12, "evaders": 6, "walls": 4, "patch": 25, "forces": 6}
    start = 0
    for name in order:
        sl = OBS_LAYOUT[name]
        assert (sl.start, sl.stop) == (start, start + sizes[name]), name
        start = sl.stop
    assert start == OBS_DIM == 53
    forces = OBS_LAYOUT["forces"]
    assert [OBS_LAYOUT[f] for f in ("f_goal", "f_coh", "f_sep")] == [
        slice(forces.start + 2 * i, forces.start + 2 * i + 2) for i in range(3)]


# Pursuer 0 at (1, 6) on a 10x8 grid (r_s 5, r_rep 1.5). Offsets and squared distances:
PURSUERS = [(1, 6),
            (3, 6),  # (2, 0)   4   tie with pursuer 2: lower index first
            (1, 4),  # (0, -2)  4
            (2, 6),  # (1, 0)   1   nearest
            (5, 6),  # (4, 0)   16  fifth nearest: left out
            (1, 3),  # (0, -3)  9
            (7, 6)]  # (6, 0)   36  beyond r_s
EVADERS = [(4, 2),   # (3, -4)  25  exactly r_s: sensed
           (0, 7),   # (-1, 1)  2   nearest
           (2, 7),   # (1, 1)   2   captured: not sensed
           (7, 2)]   # (6, -4)  52  beyond r_s
STATIC, DYNAMIC = [(0, 4)], [(3, 5)]


def expected_row_of_pursuer_0() -> np.ndarray:
    row = np.zeros(OBS_DIM, np.float32)
    row[OBS_LAYOUT["pursuers"]] = [0.2, 0, 1, 0.4, 0, 1, 0, -0.4, 1, 0, -0.6, 1]
    row[OBS_LAYOUT["evaders"]] = [-0.2, 0.2, 1, 0.6, -0.8, 1]
    row[OBS_LAYOUT["walls"]] = [1 / 5, 1.0, 1 / 5, 1.0]  # up 1, down 6 -> r_s, left 1, right 8
    patch = np.zeros((5, 5))  # rows dy = +2 .. -2, columns dx = -2 .. +2
    patch[0, :] = 1           # y = 8 is outside
    patch[:, 0] = 1           # x = -1 is outside
    patch[2 - (-1), 2 + 2] = 1  # dynamic obstacle at offset (2, -1)
    patch[2 - (-2), 2 - 1] = 1  # static obstacle at offset (-1, -2)
    row[OBS_LAYOUT["patch"]] = patch.reshape(-1)
    # F_goal to (-1, 1); F_coh over (2,0), (0,-2), (0,-3) (the (1,0) pursuer is within r_rep);
    # F_sep = -(1,0)/1 - (-1,1)/2 from the adjacent pursuer and the diagonal evader.
    row[OBS_LAYOUT["forces"]] = [-S2, S2, 1 / 3, -2 / 3, -0.5, -0.5]
    return row


def test_observation_content_on_hand_built_state():
    game = build_game(PURSUERS, EVADERS, STATIC, DYNAMIC, headings=[0], width=10, height=8)
    alive = game.alive.copy()
    occ = game.occ.copy()
    alive[0, 2] = False  # a captured evader leaves the grid (DESIGN §2)
    occ[0, 2, 7] = FREE
    observer = Observer(1, len(PURSUERS), 5.0, 1.5)
    obs = observer.observe(game.pursuers, game.evaders, alive, occ)
    assert obs.shape == (1, 7, OBS_DIM) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[0, 0], expected_row_of_pursuer_0(), atol=1e-6)
    np.testing.assert_allclose(observer.forces[0, 0].reshape(-1), obs[0, 0, 47:], atol=1e-6)
    np.testing.assert_allclose(forces_from_observation(obs, 5.0, 1.5), observer.forces,
                               atol=1e-6)
    # Pursuer 6 at (7, 6): mates at offsets (-2,0), (-4,0), (-5,0) (d = r_s, sensed);
    # evaders (0,-4) then (-3,-4); the captured one and the far ones are absent.
    np.testing.assert_allclose(obs[0, 6, :18], [-0.4, 0, 1, -0.8, 0, 1, -1, 0, 1, 0, 0, 0,
                                                0, -0.8, 1, -0.6, -0.8, 1], atol=1e-6)


def test_absent_slots_are_zero_and_flagged_absent():
    game = build_game([(0, 0), (9, 9)], [(9, 0)], width=10, height=10)
    obs = Observer(1, 2, 5.0, 1.5).observe(game.pursuers, game.evaders, game.alive, game.occ)
    for a in range(2):
        assert not obs[0, a, OBS_LAYOUT["pursuers"]].any()
        assert not obs[0, a, OBS_LAYOUT["evaders"]].any()
        assert not obs[0, a, OBS_LAYOUT["forces"]].any()


def test_walls_are_clipped_to_r_s():
    game = build_game([(0, 0), (9, 9), (1, 8)], [(2, 6)], width=10, height=10, r_s=3.0)
    obs = Observer(1, 3, 3.0, 1.5).observe(game.pursuers, game.evaders, game.alive, game.occ)
    np.testing.assert_allclose(obs[0, :, OBS_LAYOUT["walls"]],  # up, down, left, right
                               [[1, 0, 0, 1], [0, 1, 1, 0], [1 / 3, 1, 1 / 3, 1]], atol=1e-6)


def test_env_observation_and_global_state_after_a_capture():
    env = gym.make(ENV_ID, width=6, height=5, n_pursuers=2, n_evaders=2, max_steps=4)
    opts = {"pursuers": [[1, 1], [5, 4]], "evaders": [[2, 1], [0, 4]]}
    obs, info = env.reset(seed=0, options=opts)
    np.testing.assert_allclose(info["state"], [0.2, 0.25, 1, 1, 1, 1, 0.4, 0.25, 1, 0, 1, 1, 0])
    obs, reward, term, trunc, info = env.step(np.array([4, 4]))
    assert info["captured"].tolist() == [True, False]
    state = info["state"]
    assert state.shape == (state_dim(2, 2),) == (13,)
    np.testing.assert_allclose(state[:6], [0.2, 0.25, 1, 1, 1, 1])
    assert state[8] == 0.0 and state[11] == 1.0  # alive flags: evader 0 captured
    assert state[-1] == pytest.approx(0.25)      # t / max_steps
    # Evader 1 (its best flee move from (0, 4) is to stay) is the only one observed.
    np.testing.assert_allclose(state[9:11], [0, 1])
    np.testing.assert_allclose(obs[0, OBS_LAYOUT["evaders"]], [-0.2, 0.6, 1, 0, 0, 0],
                               atol=1e-6)
    np.testing.assert_allclose(obs[1, OBS_LAYOUT["evaders"]], [-1, 0, 1, 0, 0, 0], atol=1e-6)
    assert reward == pytest.approx(info["agent_rewards"].sum()) == pytest.approx(10.0)
