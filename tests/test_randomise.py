"""Domain randomisation, ``randomise="uniform"`` (DESIGN §5.1): each episode's levels drawn
within [off, value] from a stream of its own seed, the same whatever the batch size and on
both backends; off changes nothing."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from conftest import assert_delayed

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.core import GameFront
from pe_mujoco.envs.registration import ENV_ID
from pe_mujoco.physics.profiles import INTEGER_FIELDS, PROFILES, REALISM_FIELDS, draw_levels
from pe_mujoco.sensing import SENSING_FIELDS, STREAMS, EpisodeStreams

HARSH = PROFILES["harsh"]


def _grid(num_envs: int, max_steps: int = 20, **options) -> GameFront:
    options = {"physics_profile": "harsh", "randomise": "uniform", **options}
    return GameFront(make_scenario("paper", max_steps=max_steps), "grid", num_envs, options)


def _episodes(front: GameFront, seeds: list[int], episodes: int, steps: int):
    """Per episode: each env's levels and its observations over ``steps`` steps. The moves
    of env b come from generator b, so an env plays the same in any batch."""
    backend, P = front.backend, front.scenario.n_pursuers
    moves = [np.random.default_rng(100 + s) for s in seeds]
    record = []
    for k in range(episodes):
        backend.reset(seeds=seeds if k == 0 else None)
        obs = [front.observe().copy()]
        for _ in range(steps):
            backend.step(np.stack([m.integers(0, 5, P) for m in moves]))
            obs.append(front.observe().copy())
        record.append((backend.levels(), np.stack(obs, axis=1)))
    return record


def test_grid_levels_and_observations_are_the_same_for_b_1_and_b_4():
    seeds = [40, 41, 42, 43]
    batch = _episodes(_grid(4), seeds, 3, 12)
    for b, seed in enumerate(seeds):
        single = _episodes(_grid(1), [seed], 3, 12)
        for k, ((lv4, obs4), (lv1, obs1)) in enumerate(zip(batch, single, strict=True)):
            for name in SENSING_FIELDS:
                assert lv4[name][b] == lv1[name][0], (seed, k, name)
            assert np.array_equal(obs4[b], obs1[0]), (seed, k)


def test_arena_levels_and_observations_are_the_same_for_b_1_and_b_4():
    seeds = [7, 8, 9, 10]
    opts = {"physics_profile": "harsh", "randomise": "uniform", "conflicts": "physics"}
    sc = make_scenario("paper", max_steps=10)
    batch = _episodes(GameFront(sc, "mujoco", 4, opts), seeds, 2, 3)
    for b in (0, 3):
        single = _episodes(GameFront(sc, "mujoco", 1, opts), [seeds[b]], 2, 3)
        for (lv4, obs4), (lv1, obs1) in zip(batch, single, strict=True):
            assert set(lv4) == set(REALISM_FIELDS)
            for name in REALISM_FIELDS:
                assert lv4[name][b] == lv1[name][0], name
            assert np.array_equal(obs4[b], obs1[0])


def test_grid_levels_lie_in_zero_to_the_value_and_vary_between_episodes():
    front = _grid(4, max_steps=5, obs_delay=4)
    drawn = {name: [] for name in SENSING_FIELDS}
    for k in range(15):
        front.backend.reset(seeds=[k, 100 + k, 200 + k, 300 + k])
        for name, value in front.backend.levels().items():
            drawn[name] += value.tolist()
    ceiling = {**HARSH, "obs_delay": 4}
    for name, values in drawn.items():
        values = np.array(values)
        assert ((values >= 0) & (values <= ceiling[name])).all(), name
        assert len(set(values.tolist())) > (4 if name == "obs_delay" else 50), name
    assert set(drawn["obs_delay"]) == {0, 1, 2, 3, 4}  # every integer of 0..d occurs
    assert all(isinstance(d, int) for d in drawn["obs_delay"])


def test_each_grid_episode_delays_by_its_own_drawn_level():
    """The observation at t shows the exact cells of t - d for the episode's drawn d."""
    seen_delays = set()
    for seed in range(6):
        late = _grid(1, max_steps=20, obs_delay=6, obs_noise=0.0, obs_dropout=0.0)
        exact = GameFront(late.scenario, "grid", 1, {})

        def drawn(front: GameFront) -> int:
            seen_delays.add(d := int(front.backend.levels()["obs_delay"][0]))
            return d

        assert_delayed(late, exact, seed, drawn, 15, moves_seed=seed)
    assert len(seen_delays) > 1


def test_arena_levels_lie_in_their_ranges_and_drive_the_episode():
    sc = make_scenario("paper", max_steps=20)
    front = GameFront(sc, "mujoco", 1, {"physics_profile": "harsh", "randomise": "uniform"})
    backend = front.backend
    arena, idx = backend.arenas[0], backend.index
    previous = None
    for seed in range(6):
        backend.reset(seeds=[seed])
        levels = {name: value[0] for name, value in backend.levels().items()}
        for name in REALISM_FIELDS:
            low, high = (HARSH[name], 1.0) if name == "weak_actuator_gain" else (0, HARSH[name])
            assert low <= levels[name] <= high, name
        for name in INTEGER_FIELDS:
            assert float(levels[name]).is_integer()
        # The episode runs at its levels: the mass factors within its spread, its latency.
        s = levels["mass_spread"]
        factor = backend.model.body_mass[idx.agent_bodies] / arena.nominal.mass
        assert ((factor >= 1 - s - 1e-12) & (factor <= 1 + s + 1e-12)).all()
        assert arena.latency == levels["command_latency"]
        assert arena.sensor_draws.delay == levels["obs_delay"]
        assert previous is None or previous != levels
        previous = levels
    diag = backend.diagnostics()
    assert diag["level_mass_spread"][0] == levels["mass_spread"]


def test_grid_and_arena_draw_the_same_sensing_levels_for_a_seed():
    sc = make_scenario("paper", max_steps=10)
    opts = {"physics_profile": "harsh", "randomise": "uniform"}
    grid = GameFront(sc, "grid", 3, opts).backend
    arena = GameFront(sc, "mujoco", 3, opts).backend
    for backend in (grid, arena):
        backend.reset(seeds=[1, 2, 3])
    for name in SENSING_FIELDS:
        assert np.array_equal(grid.levels()[name], arena.levels()[name]), name


@pytest.mark.parametrize("backend", ["grid", "mujoco"])
def test_randomise_off_is_bit_identical_to_the_field_left_out(backend):
    sc = make_scenario("paper", max_steps=12)
    runs = [_episodes(GameFront(sc, backend, 2, {"physics_profile": "harsh", **extra}),
                      [5, 6], 2, 6) for extra in ({}, {"randomise": "off"})]
    for (lv_a, obs_a), (lv_b, obs_b) in zip(*runs, strict=True):
        assert np.array_equal(obs_a, obs_b)
        assert all(np.array_equal(lv_a[n], lv_b[n]) for n in lv_a)
        assert all((lv_a[n] == HARSH[n]).all() for n in lv_a)


def test_the_levels_show_in_info_only_when_randomised():
    env = gymnasium.make(ENV_ID, backend="grid", physics_profile="realistic",
                         randomise="uniform")
    _, info = env.reset(seed=3)
    assert 0 <= info["level_obs_noise"] <= PROFILES["realistic"]["obs_noise"]
    _, _, _, _, info = env.step(env.action_space.sample())
    assert {f"level_{n}" for n in SENSING_FIELDS} <= set(info)
    env.close()
    env = gymnasium.make(ENV_ID, backend="grid", physics_profile="realistic")
    _, info = env.reset(seed=3)
    assert not any(key.startswith("level_") for key in info)
    env.close()


def test_the_randomise_stream_comes_last_and_changes_no_earlier_draw():
    """Appended to ``STREAMS``, the new stream leaves every child spawned before it as it was:
    the draws of a configuration without randomise are today's."""
    assert STREAMS[-1] == "randomise" and len(set(STREAMS)) == len(STREAMS)
    seed = np.random.SeedSequence(1234)
    before = np.random.SeedSequence(1234).spawn(len(STREAMS) - 1)
    streams = EpisodeStreams(seed)
    for name, child in zip(STREAMS[:-1], before, strict=True):
        assert streams[name].random() == np.random.default_rng(child).random(), name


def test_draw_levels_takes_one_uniform_per_field_whichever_it_draws():
    values = {name: HARSH[name] for name in REALISM_FIELDS}
    every = draw_levels(values, np.random.default_rng(9))
    sensing = draw_levels({n: values[n] for n in SENSING_FIELDS}, np.random.default_rng(9))
    assert sensing == {n: every[n] for n in SENSING_FIELDS}
    assert every["weak_actuator_gain"] >= HARSH["weak_actuator_gain"]
    zero = draw_levels({name: 0 for name in SENSING_FIELDS}, np.random.default_rng(0))
    assert zero == {"obs_noise": 0.0, "obs_delay": 0, "obs_dropout": 0.0}
