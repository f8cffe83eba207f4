"""Sensing faults on the grid backend (DESIGN §5.1): the reserve-mode ideal arena observed
through the same faults, bit for bit; every field off is the plain grid game; the options'
errors; no MuJoCo behind the grid."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.backends import GridBackend, make_backend
from pe_mujoco.envs.core import GameFront
from pe_mujoco.envs.registration import ENV_ID
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.grid.game import GridGame
from pe_mujoco.observe import Observer
from pe_mujoco.policies import make_heuristic
from pe_mujoco.sensing import SensingConfig
from pe_mujoco.validate import UnexpectedKeywordError

FAULTS = {"noise": {"obs_noise": 0.4}, "delay": {"obs_delay": 3},
          "dropout": {"obs_dropout": 0.25},
          "all": {"obs_noise": 0.4, "obs_delay": 3, "obs_dropout": 0.25},
          "all, randomised": {"obs_noise": 0.4, "obs_delay": 3, "obs_dropout": 0.25,
                              "randomise": "uniform"}}


def play_episodes(front: GameFront, seeds: list[int], moves_seed: int = 1) -> list[np.ndarray]:
    """Whole episodes of random moves, one per env: the observation before every step
    (an env that has ended stays out of the step)."""
    backend = front.backend
    backend.reset(seeds=seeds)
    rng = np.random.default_rng(moves_seed)
    active = np.ones(len(seeds), np.bool_)
    observed = [front.observe().copy()]
    while active.any():
        out = backend.step(rng.integers(0, 5, size=(len(seeds), front.scenario.n_pursuers)),
                           active=active.copy())
        active &= ~(out.terminated | out.truncated)
        observed.append(front.observe().copy())
    return observed


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_the_grid_observes_as_the_reserve_arena_under_each_fault(fault):
    """The reserve-mode ideal arena is the grid step for step, and both draw a fault from
    the same stream of the episode's seed: every observation is bit-identical."""
    sc = make_scenario("paper", max_steps=30)
    seeds = [3, 8, 21]
    grid = play_episodes(GameFront(sc, "grid", 3, FAULTS[fault]), seeds)
    arena = play_episodes(GameFront(sc, "mujoco", 3, FAULTS[fault]), seeds)
    ideal = play_episodes(GameFront(sc, "grid", 3, {}), seeds)
    assert len(grid) == len(arena) == sc.max_steps + 1
    for t, (g, a) in enumerate(zip(grid, arena, strict=True)):
        assert np.array_equal(g, a), f"step {t}"
    # The fault is there: some observation differs from the exact one.
    assert any(not np.array_equal(g, i) for g, i in zip(grid, ideal, strict=True))


def test_a_later_episode_of_the_stream_draws_as_on_the_arena():
    """A reset without a seed continues the env's stream: the k-th episode's faults are the
    same on both backends."""
    sc = make_scenario("paper", max_steps=12)
    fronts = [GameFront(sc, name, 1, FAULTS["all"]) for name in ("grid", "mujoco")]
    for front in fronts:
        front.backend.reset(seeds=[5])
        front.backend.reset()
        front.backend.reset()
    rng = [np.random.default_rng(2) for _ in fronts]
    for _ in range(sc.max_steps):
        g, a = (f.observe().copy() for f in fronts)
        assert np.array_equal(g, a)
        for front, r in zip(fronts, rng, strict=True):
            front.backend.step(r.integers(0, 5, size=(1, sc.n_pursuers)))


def test_every_field_off_is_the_plain_grid_game():
    """Explicitly off, the grid backend plays and observes as a ``GridGame`` read by an
    ``Observer``, reward for reward."""
    sc = make_scenario("paper", max_steps=40)
    B, P = 3, sc.n_pursuers
    off = dict(physics_profile="ideal", obs_noise=0.0, obs_delay=0, obs_dropout=0.0,
               randomise="off")
    backend = GridBackend(sc, B, **off)
    assert backend.sensed() is None and backend.diagnostics() == {}
    game = GridGame(sc, B)
    observer = Observer(B, P, sc.r_s, sc.r_rep, sc.memory, sc.extra_forces)
    front = GameFront(sc, "grid", B, off)
    front.backend = backend
    policy = make_heuristic("pursuit-only", sc)
    for g in (backend, game):
        g.reset(seeds=[4, 5, 6])
    for _ in range(sc.max_steps):
        obs = front.observe()
        expected = observer.observe(game.pursuers, game.evaders, game.alive, game.occ,
                                    t=game.t)
        assert np.array_equal(obs, expected)
        moves = np.asarray(policy.act(obs.reshape(B * P, -1))).reshape(B, P)
        active = ~game.ended
        if not active.any():
            break
        a, b = backend.step(moves, active.copy()), game.step(moves, active.copy())
        assert np.array_equal(a.rewards, b.rewards) and np.array_equal(a.invalid, b.invalid)
        assert np.array_equal(backend.pursuers, game.pursuers)


def test_a_heuristic_evaluates_the_same_with_the_fields_explicitly_off():
    off = dict(physics_profile="ideal", obs_noise=0.0, obs_delay=0, obs_dropout=0.0,
               randomise="off")
    plain = evaluate("pursuit-only", "paper", episodes=12, num_envs=4)
    explicit = evaluate("pursuit-only", "paper", episodes=12, num_envs=4, **off)
    assert plain.success_rate == explicit.success_rate
    assert np.array_equal(plain.episode_steps, explicit.episode_steps)
    assert np.array_equal(plain.episode_avg_reward, explicit.episode_avg_reward)


# ------------------------------------------------------------------- options
def test_the_options_reach_the_grid_through_every_entry_point():
    env = gymnasium.make(ENV_ID, backend="grid", obs_delay=3)
    assert env.unwrapped.backend.sensing == SensingConfig(obs_delay=3)
    env.close()
    sc = make_scenario("paper")
    backend = make_backend("grid", sc, 2, obs_noise=0.4, obs_dropout=0.1)
    assert backend.sensed().noise.shape == (2, 10, 12, 2)
    assert backend.sensed().seen.shape == (2, 10, 12)


def test_a_profile_brings_only_its_sensing_fields_and_an_explicit_field_wins():
    sc = make_scenario("paper")
    harsh = GridBackend(sc, 1, physics_profile="harsh").sensing
    assert harsh == SensingConfig(obs_noise=0.4, obs_delay=3, obs_dropout=0.25)
    mixed = GridBackend(sc, 1, physics_profile="realistic", obs_delay=0).sensing
    assert (mixed.obs_delay, mixed.obs_noise, mixed.obs_dropout) == (0, 0.1, 0.05)
    assert GridBackend.check_options({"obs_delay": 2, "physics_profile": "harsh",
                                      "obs_noise": 1}) == {
        "obs_delay": 2, "physics_profile": "harsh", "obs_noise": 1.0}
    assert GridBackend.check_options({}) == {}


@pytest.mark.parametrize("field, value, allowed", [
    ("obs_noise", -0.1, r"\[0.0, 3.0\]"), ("obs_noise", "x", "number"),
    ("obs_delay", 1.5, "int"), ("obs_delay", 21, r"\[0, 20\]"),
    ("obs_dropout", 1.0, r"\[0.0, 1.0\)"), ("randomise", "gaussian", "'off', 'uniform'"),
    ("physics_profile", "lab", "'ideal', 'realistic', 'harsh'"),
])
def test_bad_values_name_the_field_and_the_allowed_values(field, value, allowed):
    for check in (GridBackend.check_options,
                  lambda o: GridBackend(make_scenario("paper"), 1, **o)):
        with pytest.raises(ConfigError, match=field) as err:
            check({field: value})
        assert err.match(allowed)


def test_the_arenas_options_on_the_grid_say_they_are_the_arenas():
    with pytest.raises(UnexpectedKeywordError, match=r"'mass_spread'.*arena only") as err:
        GridBackend.check_options({"mass_spread": 0.1, "obs_delay": 1})
    assert "obs_delay" in str(err.value) and "randomise" in str(err.value)
    with pytest.raises(TypeError, match="position_noise.*arena only"):
        gymnasium.make(ENV_ID, backend="grid", position_noise=0.02)
    with pytest.raises(UnexpectedKeywordError, match="'obs_dely'") as err:
        GridBackend.check_options({"obs_dely": 1})
    assert "arena only" not in str(err.value)


def test_the_grid_with_sensing_faults_loads_no_mujoco():
    code = ("import sys\n"
            "from pe_mujoco.config import make_scenario\n"
            "from pe_mujoco.envs.core import GameFront\n"
            "front = GameFront(make_scenario('paper', max_steps=5), 'grid', 2,\n"
            "                  {'physics_profile': 'harsh', 'randomise': 'uniform'})\n"
            "front.backend.reset(seeds=[0, 1])\n"
            "front.backend.step([[0] * 10] * 2)\n"
            "front.observe()\n"
            "assert 'mujoco' not in sys.modules, 'mujoco was imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True)
