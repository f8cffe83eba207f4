"""Sim-to-robot realism on the arena (DESIGN §5.1): per-episode dynamics, pushes, imperfect
sensing and actuation, profiles; reproducibility, off = exact, pinned delay semantics."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from conftest import RIGHT, assert_delayed, scenario_for, state_options

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.bench.realism import shared_cells
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.core import GameFront
from pe_mujoco.envs.registration import ENV_ID
from pe_mujoco.observe import Observer
from pe_mujoco.physics.backend import MujocoBackend
from pe_mujoco.physics.config import PhysicsConfig
from pe_mujoco.physics.profiles import PROFILES, REALISM_FIELDS

STAY = 4


def _front(scenario="paper", num_envs=1, **options) -> GameFront:
    return GameFront(make_scenario(scenario), "mujoco", num_envs, options)


def _play(front: GameFront, seeds, steps: int, moves_seed: int = 5):
    """Run ``steps`` random grid steps; per step, the cells, bodies and observations."""
    backend = front.backend
    backend.reset(seeds=list(seeds))
    rng = np.random.default_rng(moves_seed)
    P = front.scenario.n_pursuers
    record = [(backend.pursuers.copy(), backend.arenas[0].positions.copy(),
               front.observe().copy())]
    for _ in range(steps):
        backend.step(rng.integers(0, 5, size=(front.num_envs, P)))
        record.append((backend.pursuers.copy(),
                       np.stack([a.positions.copy() for a in backend.arenas]),
                       front.observe().copy()))
    return record


# ----------------------------------------------------------------- the config
def test_profiles_fill_every_realism_field_and_explicit_fields_win():
    ideal = PhysicsConfig()
    assert not ideal.realism_on
    assert all(getattr(ideal, name) == PROFILES["ideal"][name] for name in REALISM_FIELDS)
    harsh = PhysicsConfig(physics_profile="harsh", obs_delay=0, mass_spread=0.05)
    assert harsh.realism_on and harsh.obs_delay == 0 and harsh.mass_spread == 0.05
    assert harsh.gain_spread == PROFILES["harsh"]["gain_spread"]
    realistic = PhysicsConfig(physics_profile="realistic")
    assert all(getattr(realistic, name) == value
               for name, value in PROFILES["realistic"].items())
    # A new profile brings its own values; the fields named in the change stay.
    back = harsh.replace(physics_profile="ideal", obs_noise=0.2)
    assert back.mass_spread == 0.0 and back.obs_noise == 0.2
    env = gymnasium.make(ENV_ID, backend="mujoco", physics_profile="realistic",
                         command_latency=3)
    cfg = env.unwrapped.backend.config
    assert cfg.command_latency == 3 and cfg.agent_friction == PROFILES["realistic"][
        "agent_friction"]
    env.close()


@pytest.mark.parametrize("field, value", [
    ("physics_profile", "lab"), ("mass_spread", 0.6), ("gain_spread", -0.1),
    ("damping_spread", 0.51), ("radius_spread", 1.0), ("floor_friction", -1.0),
    ("floor_friction_model", "stribeck"), ("wall_friction", 2.5), ("agent_friction", "x"),
    ("push_rate", -1.0), ("push_impulse", 21.0), ("position_noise", 0.6),
    ("obs_noise", -0.1), ("obs_delay", -1), ("obs_delay", 1.5), ("obs_dropout", 1.0),
    ("command_latency", 41), ("command_latency", -2), ("weak_actuator_prob", 1.5),
    ("weak_actuator_gain", 0.0), ("dead_actuator_prob", -0.5),
])
def test_bad_realism_values_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        PhysicsConfig(**{field: value})
    with pytest.raises(ConfigError, match=field):
        MujocoBackend(make_scenario("paper"), 1, **{field: value})


def test_unknown_realism_field_and_impossible_actuator_mix_are_named():
    with pytest.raises(ConfigError, match="mass_sprad"):
        MujocoBackend(make_scenario("paper"), 1, mass_sprad=0.1)
    with pytest.raises(ConfigError, match="weak_actuator_prob.*dead_actuator_prob"):
        PhysicsConfig(weak_actuator_prob=0.7, dead_actuator_prob=0.5)


# -------------------------------------------------------- off = today's arena
@pytest.mark.parametrize("conflicts", ["reserve", "physics"])
def test_every_field_explicitly_off_is_bit_identical_to_the_default(conflicts):
    off = {name: PROFILES["ideal"][name] for name in REALISM_FIELDS}
    a = _play(_front("paper", 2, conflicts=conflicts), [3, 4], 30)
    b = _play(_front("paper", 2, conflicts=conflicts, physics_profile="ideal", **off),
              [3, 4], 30)
    for (pa, xa, oa), (pb, xb, ob) in zip(a, b, strict=True):
        assert np.array_equal(pa, pb) and np.array_equal(xa, xb) and np.array_equal(oa, ob)


def test_sensor_imperfections_leave_the_game_and_the_bodies_untouched():
    """Observation noise, delay and dropout change what pursuers read, nothing else: the
    referee's cells and every body follow the ideal run exactly (reserve mode)."""
    ideal = _play(_front(conflicts="reserve"), [7], 25)
    sensed = _play(_front(conflicts="reserve", obs_noise=0.5, obs_delay=2, obs_dropout=0.3),
                   [7], 25)
    for (pa, xa, _), (pb, xb, _) in zip(ideal, sensed, strict=True):
        assert np.array_equal(pa, pb) and np.array_equal(xa, xb)
    assert any(not np.array_equal(oa, ob) for (_, _, oa), (_, _, ob) in zip(ideal, sensed,
                                                                             strict=True))


# ---------------------------------------------------------- reproducibility
def _episode_draws(backend: MujocoBackend, b: int) -> dict[str, np.ndarray]:
    arena = backend.arenas[b]
    model, draws, sensors = arena.model, arena.draws, arena.sensor_draws
    return {"mass": model.body_mass.copy(), "gain": model.actuator_gainprm[:, 0].copy(),
            "bias": model.actuator_biasprm[:, :3].copy(), "size": model.geom_size.copy(),
            "friction": model.geom_friction.copy(), "loss": model.dof_frictionloss.copy(),
            "range": model.jnt_range.copy(), "actuator": draws.actuator.copy(),
            "kicks": np.array(arena.kicks.when), "noise": sensors.noise.copy(),
            "seen": sensors.seen.copy(), "position": sensors.position.copy()}


def test_every_draw_comes_from_the_episode_seed_whatever_the_batch_size():
    seeds = [11, 12, 13, 14, 15, 16, 17, 18]
    batch = _front("paper", 8, physics_profile="harsh", conflicts="physics")
    record8 = _play(batch, seeds, 15)
    for b in (0, 5):
        single = _front("paper", 1, physics_profile="harsh", conflicts="physics")
        record1 = _play(single, [seeds[b]], 15)
        d8, d1 = _episode_draws(batch.backend, b), _episode_draws(single.backend, 0)
        for key in d8:
            assert np.array_equal(d8[key], d1[key]), key
        # Same moves for env b in both runs? The batch drew (8, P) per step: replay them.
        rng = np.random.default_rng(5)
        single.backend.reset(seeds=[seeds[b]])
        assert np.array_equal(single.observe()[0], record8[0][2][b])
        for t in range(15):
            single.backend.step(rng.integers(0, 5, size=(8, 10))[b:b + 1])
            pursuers, positions, obs = record8[t + 1]
            assert np.array_equal(single.backend.pursuers[0], pursuers[b])
            assert np.array_equal(single.backend.arenas[0].positions, positions[b])
            assert np.array_equal(single.observe()[0], obs[b])
        assert record1[0][0].shape == (1, 10, 2)
    # Different episodes draw differently.
    assert not np.array_equal(_episode_draws(batch.backend, 0)["mass"],
                              _episode_draws(batch.backend, 1)["mass"])


def test_the_next_episode_draws_anew_and_a_reseed_repeats_it():
    front = _front("paper", 1, mass_spread=0.3, push_rate=5.0, push_impulse=1.0)
    backend = front.backend
    backend.reset(seeds=[2])
    first = _episode_draws_light(backend)
    backend.reset()
    second = _episode_draws_light(backend)
    backend.reset(seeds=[2])
    assert not np.array_equal(first[0], second[0])
    assert np.array_equal(first[0], _episode_draws_light(backend)[0])
    assert first[1] == _episode_draws_light(backend)[1]


def _episode_draws_light(backend):
    return backend.model.body_mass.copy(), list(backend.arenas[0].kicks.when)


# ------------------------------------------------------- per-episode dynamics
def test_dynamics_stay_inside_their_documented_ranges():
    s, mu = 0.3, 0.8
    front = _front("dense-15", 1, mass_spread=s, gain_spread=s, damping_spread=s,
                   radius_spread=s, floor_friction=mu, agent_friction=mu, wall_friction=mu)
    backend = front.backend
    backend.reset(seeds=[4])
    model, arena = backend.model, backend.arenas[0]
    nominal, idx = arena.nominal, backend.index
    mass = model.body_mass[idx.agent_bodies]
    assert ((mass >= nominal.mass * (1 - s)) & (mass <= nominal.mass * (1 + s))).all()
    kp = model.actuator_gainprm[: 2 * idx.n_agents, 0].reshape(-1, 2)
    assert ((kp >= nominal.kp * (1 - s)) & (kp <= nominal.kp * (1 + s))).all()
    assert np.array_equal(kp[:, 0], kp[:, 1])  # one draw per agent, both axes
    radius = model.geom_size[idx.colliders, 0]
    assert ((radius >= 0.3 * (1 - s)) & (radius <= 0.3)).all()
    loss = model.dof_frictionloss[: 2 * idx.n_agents].reshape(-1, 2)[:, 0]
    g_m = 9.81 * mass
    assert ((loss >= 0.4 * mu * g_m - 1e-9) & (loss <= mu * g_m + 1e-9)).all()
    assert (model.geom_condim[idx.colliders] == 3).all()
    walls = [model.geom(f"wall_{side}").id for side in ("north", "south", "east", "west")]
    assert (model.geom_contype[walls] == 1).all() and (model.geom_priority[walls] == 1).all()
    assert np.ptp(mass) > 0 and np.ptp(radius) > 0


def test_viscous_floor_friction_is_joint_damping_of_mu_m_g_per_cell_per_second():
    front = _front("paper", 1, floor_friction=1.0, floor_friction_model="viscous")
    front.backend.reset(seeds=[0])
    model, idx = front.backend.model, front.backend.index
    damping = model.dof_damping[: 2 * idx.n_agents]
    assert (damping >= 0.4 * 9.81).all() and (damping <= 9.81).all()
    assert (model.dof_frictionloss == 0).all()


def test_a_dead_actuator_never_moves_its_pursuer_and_a_weak_one_has_the_weak_gain():
    pursuers, evaders = [[2, 2], [6, 6]], [[15, 15]]
    sc = scenario_for(pursuers, evaders)
    dead = MujocoBackend(sc, 1, conflicts="physics", dead_actuator_prob=1.0)
    dead.reset(seeds=[0], options=[state_options(pursuers, evaders)])
    for _ in range(3):
        out = dead.step(np.array([[RIGHT, RIGHT]]))
        assert out.invalid[0].all()
    assert dead.pursuers[0].tolist() == pursuers
    assert np.abs(dead.arenas[0].positions[:2] - pursuers).max() < 1e-9
    assert dead.model.actuator_gainprm[:4, 0].max() == 0.0
    assert dead.model.actuator_gainprm[4:6, 0].min() > 0  # the evader's motors work
    weak = MujocoBackend(sc, 1, weak_actuator_prob=1.0, weak_actuator_gain=0.25)
    weak.reset(seeds=[0], options=[state_options(pursuers, evaders)])
    kp = weak.config.gains(1.0)[0]
    np.testing.assert_allclose(weak.model.actuator_gainprm[:4, 0], 0.25 * kp)
    np.testing.assert_allclose(weak.model.actuator_gainprm[4:6, 0], kp)


def test_kicks_follow_their_rate_and_push_resting_bodies():
    rate, steps = 4.0, 100
    front = _front("paper", 1, push_rate=rate, push_impulse=4.0, conflicts="physics")
    backend = front.backend
    counts = []
    for seed in range(6):
        backend.reset(seeds=[seed])
        counts.append(len(backend.arenas[0].kicks.when))
    expected = rate * 12 * 0.2 * steps  # per agent per second x agents x T x steps
    assert abs(np.mean(counts) - expected) < 4 * np.sqrt(expected / len(counts))
    backend.reset(seeds=[0])
    start = backend.arenas[0].positions.copy()
    moved = 0.0
    for _ in range(10):
        backend.step(np.full((1, 10), STAY))
        moved = max(moved, np.abs(backend.arenas[0].positions[:10] - start[:10]).max())
    assert moved > 0.01  # holding still, the pursuers were knocked off their centres
    assert backend.diagnostics()["mujoco_warnings"][0] == 0


# --------------------------------------------------------------- latency
def test_a_command_reaches_the_actuators_exactly_latency_substeps_later():
    pursuers, evaders = [[2, 2]], [[15, 15]]
    sc = scenario_for(pursuers, evaders)
    latency = 7
    backend = MujocoBackend(sc, 1, command_latency=latency, conflicts="physics")
    backend.reset(seeds=[0], options=[state_options(pursuers, evaders)])
    arena = backend.arenas[0]
    arena.targets[0] = [3.0, 2.0]
    arena.advance(latency - 1)
    assert arena.applied[0].tolist() == [2.0, 2.0]
    assert abs(arena.positions[0, 0] - 2.0) < 1e-12  # nothing moved yet
    arena.advance(1)
    # At substep ``latency`` the target arrives; the body starts on the next substep.
    assert arena.applied[0].tolist() == [2.0, 2.0]
    arena.advance(1)
    assert arena.applied[0].tolist() == [3.0, 2.0]
    assert arena.positions[0, 0] > 2.0
    arena.targets[0] = [4.0, 2.0]
    arena.advance(latency)
    assert arena.applied[0].tolist() == [3.0, 2.0]
    arena.advance(1)
    assert arena.applied[0].tolist() == [4.0, 2.0]


def test_with_latency_a_move_still_completes_within_the_step():
    pursuers, evaders = [[2, 2]], [[15, 15]]
    sc = scenario_for(pursuers, evaders)
    backend = MujocoBackend(sc, 1, command_latency=4, conflicts="physics")
    backend.reset(seeds=[0], options=[state_options(pursuers, evaders)])
    out = backend.step(np.array([[RIGHT]]))
    assert not out.invalid[0, 0] and backend.pursuers[0, 0].tolist() == [3, 2]


# ------------------------------------------------------------ sensing
def test_the_observation_at_t_shows_the_cells_of_t_minus_delay():
    ideal = _front("paper", 1, conflicts="reserve")
    late = _front("paper", 1, conflicts="reserve", obs_delay=3)
    assert_delayed(late, ideal, 9, 3, 12)
    # Reading twice changes nothing, and a reset starts the delay over.
    assert np.array_equal(late.observe(), late.observe())
    late.backend.reset(seeds=[9])
    ideal.backend.reset(seeds=[9])
    assert np.array_equal(late.observe(), ideal.observe())


def test_dropout_and_noise_act_on_each_neighbour_as_the_sensors_drew():
    """Observer on a hand-built board: pursuer 0 misses pursuer 1, reads pursuer 2 offset."""
    pursuers = np.array([[[5, 5], [6, 5], [5, 7]]])
    evaders = np.array([[[9, 5]]])
    alive = np.ones((1, 1), bool)
    occ = np.zeros((1, 20, 20), np.int8)
    r_s = 5.0
    seen = np.ones((1, 3, 4), bool)
    seen[0, 0, 1] = False
    noise = np.zeros((1, 3, 4, 2))
    noise[0, 0, 2] = [0.25, -0.5]
    noise[0, 0, 3] = [0.0, 0.5]  # on the evader (index P + 0)
    obs = Observer(1, 3, r_s, 2.0).observe(pursuers, evaders, alive, occ, seen, noise)[0, 0]
    # The only pursuer seen: pursuer 2 at (0, 2) + noise; slot 2 empty.
    np.testing.assert_allclose(obs[0:3], [0.25 / r_s, 1.5 / r_s, 1.0])
    np.testing.assert_allclose(obs[3:6], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(obs[12:15], [4.0 / r_s, 0.5 / r_s, 1.0])
    # Pursuer 1 sees pursuer 0 (nothing dropped for it): exact offsets.
    obs1 = Observer(1, 3, r_s, 2.0).observe(pursuers, evaders, alive, occ, seen, noise)[0, 1]
    np.testing.assert_allclose(obs1[0:3], [-1.0 / r_s, 0.0, 1.0])


def test_noise_can_push_a_neighbour_out_of_range():
    pursuers = np.array([[[5, 5], [10, 5]]])  # exactly at r_s
    evaders = np.array([[[19, 19]]])
    occ = np.zeros((1, 20, 20), np.int8)
    noise = np.zeros((1, 2, 3, 2))
    noise[0, 0, 1, 0] = 0.1
    obs = Observer(1, 2, 5.0, 2.0).observe(pursuers, evaders, np.ones((1, 1), bool), occ,
                                           None, noise)
    assert obs[0, 0, 2] == 0.0 and obs[0, 1, 2] == 1.0


def test_position_noise_acts_on_the_discretisation_layer_only():
    """A large localisation error makes some completed moves read as not done (invalid),
    while the bodies themselves move as in the ideal arena on the first step."""
    pursuers, evaders = [[2, 2], [8, 8]], [[15, 15]]
    sc = scenario_for(pursuers, evaders)
    invalid = 0
    noisy = MujocoBackend(sc, 1, conflicts="physics", position_noise=0.3)
    ideal = MujocoBackend(sc, 1, conflicts="physics")
    for seed in range(8):
        for backend in (noisy, ideal):
            backend.reset(seeds=[seed], options=[state_options(pursuers, evaders)])
        out = noisy.step(np.array([[RIGHT, RIGHT]]))
        ideal.step(np.array([[RIGHT, RIGHT]]))
        invalid += int(out.invalid.sum())
        np.testing.assert_array_equal(noisy.arenas[0].positions[:2],
                                      ideal.arenas[0].positions[:2])
    assert invalid > 0


# --------------------------------------------------------------- crowding
@pytest.mark.parametrize("conflicts", ["reserve", "physics"])
def test_the_harsh_arena_crowded_keeps_the_rules(conflicts):
    sc = make_scenario("dense-15", n_static_obstacles=20)
    backend = MujocoBackend(sc, 1, conflicts=conflicts, physics_profile="harsh")
    backend.reset(seeds=[3])
    rng = np.random.default_rng(3)
    for step in range(300):
        out = backend.step(rng.integers(0, 5, size=(1, sc.n_pursuers)))
        diag = backend.diagnostics()
        assert diag["mujoco_warnings"][0] == 0, f"step {step}"
        assert diag["max_penetration"][0] < 0.1, f"step {step}"
        assert shared_cells(backend) == 0, f"step {step}"
        if out.terminated[0] or out.truncated[0]:
            backend.reset()


def test_gymnasium_checker_and_vector_autoreset_with_the_harsh_profile():
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ENV_ID, backend="mujoco", conflicts="physics",
                         physics_profile="harsh", max_steps=15)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()
    vec = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                             backend="mujoco", physics_profile="harsh", max_steps=6)
    obs, _ = vec.reset(seed=[1, 2, 3])
    for _ in range(14):  # two autoresets per env, the delay ring restarting each time
        obs, _, _, _, _ = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(obs)
    vec.close()
