"""Forces (paper Eq. 9-14, DESIGN §3.1) against hand-computed values and an independent
reference from raw positions; the Eq. 19 angular mapping on every Table 1 boundary.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import DOWN, LEFT, RIGHT, UP

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.envs import ENV_ID
from pe_mujoco.forces import (
    angular_action,
    behaviour_forces,
    cohesion_force,
    mix_forces,
    pursuit_force,
    separation_force,
)
from pe_mujoco.grid.rules import STAY
from pe_mujoco.observe import forces_from_observation, observation_forces

S2 = np.sqrt(0.5)


# ------------------------------------------------------------------ Eq. 9-14 by hand
def test_pursuit_force_is_unit_vector_to_nearest_present_evader():
    rel = np.array([[3.0, 4.0], [0.0, -2.0], [1.0, 0.0]])
    np.testing.assert_allclose(pursuit_force(rel, np.array([True, True, False])), [0, -1])
    np.testing.assert_allclose(pursuit_force(rel[:1], np.array([True])), [0.6, 0.8])
    np.testing.assert_allclose(pursuit_force(rel, np.zeros(3, bool)), [0, 0])


def test_cohesion_force_is_mean_unit_vector_beyond_r_rep():
    rel = np.array([[3.0, 0.0], [0.0, -2.0], [1.0, 0.0], [5.0, 5.0]])
    present = np.array([True, True, True, False])
    # (1, 0) is inside r_rep and (5, 5) absent: mean of (1, 0) and (0, -1).
    np.testing.assert_allclose(cohesion_force(rel, present, 1.5), [0.5, -0.5])
    # d == r_rep is not "r_rep < d" (Eq. 11): excluded.
    np.testing.assert_allclose(cohesion_force(np.array([[0.0, 2.0]]), np.array([True]), 2.0),
                               [0, 0])
    np.testing.assert_allclose(cohesion_force(np.array([[3.0, 4.0]]), np.array([True]), 1.5),
                               [0.6, 0.8])


def test_separation_force_is_unnormalised_inverse_square_push():
    rel = np.array([[1.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    # -( (1,0)/1 + (1,1)/2 ); (2,0) is beyond r_rep.
    np.testing.assert_allclose(separation_force(rel, np.ones(3, bool), 1.5), [-1.5, -0.5])
    # d == r_rep is inside N'_a (Eq. 14: d <= r_rep).
    np.testing.assert_allclose(separation_force(np.array([[0.0, 2.0]]), np.array([True]), 2.0),
                               [0, -0.5])
    np.testing.assert_allclose(separation_force(np.zeros((1, 2)), np.array([True]), 1.5),
                               [0, 0])


def test_behaviour_forces_include_evaders_in_separation_and_batch():
    rel_p = np.array([[[1.0, 0.0], [0.0, -3.0]], [[0.0, 0.0], [0.0, 0.0]]])
    pres_p = np.array([[True, True], [False, False]])
    rel_e = np.array([[[-1.0, 1.0]], [[0.0, 4.0]]])
    pres_e = np.array([[True], [True]])
    f = behaviour_forces(rel_p, pres_p, rel_e, pres_e, 1.5)
    assert f.shape == (2, 3, 2)
    np.testing.assert_allclose(f[0], [[-S2, S2], [0, -1], [-1 + 0.5, -0.5]])
    np.testing.assert_allclose(f[1], [[0, 1], [0, 0], [0, 0]])
    batched = behaviour_forces(rel_p[None].repeat(3, 0), pres_p[None].repeat(3, 0),
                               rel_e[None].repeat(3, 0), pres_e[None].repeat(3, 0), 1.5)
    np.testing.assert_allclose(batched, np.broadcast_to(f, (3, 2, 3, 2)))


def test_mix_forces_is_the_weighted_sum_of_eq18():
    forces = np.array([[1.0, 0.0], [0.0, 2.0], [-4.0, 1.0]])
    np.testing.assert_allclose(mix_forces(np.array([0.5, 0.25, 0.25]), forces), [-0.5, 0.75])
    w = np.random.default_rng(0).dirichlet(np.ones(3), size=(4, 6))
    fs = np.random.default_rng(1).normal(size=(4, 6, 3, 2))
    np.testing.assert_allclose(mix_forces(w, fs), (w[..., None] * fs).sum(axis=-2))


# --------------------------------------------------------------- Eq. 19, Table 1
def _at(deg: float, norm: float = 1.0) -> np.ndarray:
    rad = np.radians(deg)
    return norm * np.array([np.cos(rad), np.sin(rad)])


EPS = 1e-6
BOUNDARIES = [  # (angle, move at the angle, move just below it)
    (45.0, UP, RIGHT), (135.0, LEFT, UP), (225.0, DOWN, LEFT), (315.0, RIGHT, DOWN),
]


@pytest.mark.parametrize(("deg", "at", "below"), BOUNDARIES)
def test_angular_mapping_boundaries(deg, at, below):
    exact = {45.0: [1, 1], 135.0: [-1, 1], 225.0: [-1, -1], 315.0: [1, -1]}[deg]
    assert angular_action(np.array(exact, float)) == at  # sectors are closed below
    assert angular_action(_at(deg + EPS)) == at
    assert angular_action(_at(deg - EPS)) == below


@pytest.mark.parametrize(("deg", "move"), [(0, RIGHT), (90, UP), (180, LEFT), (270, DOWN),
                                           (359.9999, RIGHT), (-0.0001, RIGHT), (44, RIGHT),
                                           (46, UP), (200, LEFT), (300, DOWN)])
def test_angular_mapping_sector_interiors(deg, move):
    assert angular_action(_at(deg)) == move


def test_angular_mapping_zero_and_tiny_vectors_stay():
    assert angular_action(np.zeros(2)) == STAY
    assert angular_action(np.array([-0.0, -0.0])) == STAY
    assert angular_action(_at(10, 0.5e-8)) == STAY           # below default stay_norm 1e-8
    assert angular_action(_at(10, 2e-8)) == RIGHT
    assert angular_action(_at(100, 0.49), stay_norm=0.5) == STAY
    assert angular_action(_at(100, 0.5), stay_norm=0.5) == UP  # "stay when < stay_norm"


def test_angular_mapping_is_batched():
    degs = np.linspace(0, 359, 360)
    vecs = np.stack([np.cos(np.radians(degs)), np.sin(np.radians(degs))], -1)
    expected = np.select([(degs >= 45) & (degs < 135), (degs >= 135) & (degs < 225),
                          (degs >= 225) & (degs < 315)], [UP, LEFT, DOWN], RIGHT)
    got = angular_action(vecs.reshape(3, 120, 2))
    assert got.shape == (3, 120)
    np.testing.assert_array_equal(got.reshape(-1), expected)


# ------------------------------------------------- forces of the env vs. references
def _sensed(pa, others, keep, r_s, n):
    """Offsets of the ``n`` nearest kept cells within r_s, ties by index (DESIGN §3)."""
    d = np.hypot(*(others - pa).T)
    idx = [j for j in np.argsort(d, kind="stable") if keep[j] and d[j] <= r_s]
    return [(others[j] - pa).astype(float) for j in idx[:n]]


def reference_forces(pursuers, evaders, alive, r_s, r_rep):
    """DESIGN §3.1 from raw cells, written independently: (P, 3, 2)."""
    out = np.zeros((len(pursuers), 3, 2))
    for a, pa in enumerate(pursuers):
        mates = _sensed(pa, pursuers, np.arange(len(pursuers)) != a, r_s, 4)
        prey = _sensed(pa, evaders, alive, r_s, 2)
        if prey:
            out[a, 0] = prey[0] / np.linalg.norm(prey[0])
        coh = [v / np.linalg.norm(v) for v in mates if np.linalg.norm(v) > r_rep]
        if coh:
            out[a, 1] = np.mean(coh, axis=0)
        for v in mates + prey:
            if 0 < np.linalg.norm(v) <= r_rep:
                out[a, 2] -= v / (v @ v)
    return out


@pytest.mark.parametrize("overrides", [
    {},
    {"n_pursuers": 15, "r_s": 3.7, "r_rep": 2.0},
    {"n_static_obstacles": 20, "width": 10, "height": 10, "n_pursuers": 8, "n_evaders": 3},
])
def test_env_forces_match_reference_and_observation(overrides):
    env = gym.make(ENV_ID, **overrides)
    sc = env.unwrapped.scenario
    rng = np.random.default_rng(3)
    obs, info = env.reset(seed=11)
    for _ in range(60):
        back = env.unwrapped.backend
        ref = reference_forces(back.pursuers[0], back.evaders[0], back.alive[0], sc.r_s,
                               sc.r_rep)
        np.testing.assert_allclose(info["forces"], ref, atol=1e-6)
        np.testing.assert_allclose(forces_from_observation(obs, sc.r_s, sc.r_rep),
                                   info["forces"], atol=1e-6)
        np.testing.assert_array_equal(observation_forces(obs), info["forces"])
        obs, _, term, trunc, info = env.step(rng.integers(0, 5, sc.n_pursuers))
        if term or trunc:
            obs, info = env.reset()
    env.close()
