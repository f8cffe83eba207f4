"""Parity: ``conflicts="reserve"`` without disturbances plays the grid game exactly.

For each scenario, >= 50 full episodes of random and >= 50 of heuristic actions: at every
step the cells the discretisation layer reads off the bodies, the captures, the rewards,
``terminated`` and ``truncated`` of the mujoco backend equal an independent grid backend's.
"""

from __future__ import annotations

import numpy as np
import pytest

from pe_mujoco.algos import make_policy
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.core import GameFront

EPISODES = 50
SCENARIOS = ("paper", "dense-15", "fast-evaders", "static-obstacles")


def _play(scenario: str, driver: str, episodes: int, seed0: int) -> int:
    """Run ``episodes`` lock-step episodes on both backends; return the steps compared."""
    sc = make_scenario(scenario)
    grid = GameFront(sc, "grid", 1, {})
    phys = GameFront(sc, "mujoco", 1, {})
    P = sc.n_pursuers
    rng = np.random.default_rng(seed0)
    policies = [make_policy("pursuit-only", sc), make_policy("equal-weights", sc)]
    compared = 0
    for ep in range(episodes):
        seed = seed0 + ep
        grid.backend.reset(seeds=[seed])
        phys.backend.reset(seeds=[seed])
        policy = policies[ep % 2]
        for _ in range(sc.max_steps):
            if driver == "random":
                acts = rng.integers(0, 5, size=(1, P))
            else:
                acts = policy.act(grid.observe()[0])[None]
            g = grid.backend.step(acts)
            g_rewards, g_term, g_trunc = g.rewards.copy(), g.terminated[0], g.truncated[0]
            m = phys.backend.step(acts)
            compared += 1
            where = f"{scenario} {driver} episode seed {seed} step {int(grid.backend.t[0])}"
            cells = phys.backend.cells[0]
            np.testing.assert_array_equal(cells[:P], grid.backend.pursuers[0], err_msg=where)
            alive = grid.backend.alive[0]
            np.testing.assert_array_equal(phys.backend.alive[0], alive, err_msg=where)
            np.testing.assert_array_equal(cells[P:][alive], grid.backend.evaders[0][alive],
                                          err_msg=where)
            np.testing.assert_array_equal(m.rewards, g_rewards, err_msg=where)
            assert (m.terminated[0], m.truncated[0]) == (g_term, g_trunc), where
            assert phys.backend.diagnostics()["cell_mismatch"][0] == 0, where
            if g_term or g_trunc:
                break
        else:
            pytest.fail(f"{scenario}: episode seed {seed} did not end in max_steps")
    phys.close()
    return compared


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("driver", ["random", "heuristic"])
def test_reserve_mode_matches_the_grid_step_for_step(scenario, driver):
    steps = _play(scenario, driver, EPISODES, seed0=1000)
    assert steps >= EPISODES  # every episode compared at least one step


def test_dynamic_obstacles_follow_the_referee():
    """Mocap boxes end every step on the referee's cells; agents keep parity around them."""
    sc = make_scenario("dynamic-obstacles")
    _play("dynamic-obstacles", "random", 3, seed0=7)
    phys = GameFront(sc, "mujoco", 1, {})
    b = phys.backend
    b.reset(seeds=[3])
    rng = np.random.default_rng(3)
    rows = b.index.dynamic_mocap
    moved = 0
    for _ in range(30):
        before = b.game.dynamic_obstacles[0].copy()
        b.step(rng.integers(0, 5, size=(1, sc.n_pursuers)))
        after = b.game.dynamic_obstacles[0]
        np.testing.assert_allclose(b.data.mocap_pos[rows, :2], after, atol=1e-12)
        moved += int((before != after).any(axis=1).sum())
    assert moved > 0  # the obstacles really moved, cell by cell
