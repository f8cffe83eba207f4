"""The dead-reckoned own cell (Scenario field ``dead_reckoning``, DESIGN §3 and §5.1): off,
or without a delay, the observation is today's bit for bit on both backends; a hand-built
case against the formula; grid and reserve-mode arena agree; batch invariance under
``randomise``; the numpy runtime of an exported policy builds the same observation; a run
trained with it records it and is evaluated with it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import RIGHT, STAY, scenario_for, state_options

from pe_mujoco.algos import load_run_policy, make_policy
from pe_mujoco.algos.checkpoint import load_checkpoint
from pe_mujoco.algos.mhddpg import MHDDPGConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.core import GameFront
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.export.graph import policy_graph
from pe_mujoco.export.runtime import PolicyRuntime
from pe_mujoco.grid.rules import DYNAMIC, STATIC
from pe_mujoco.observe import OBS_DIM, OBS_LAYOUT, observation_dim
from pe_mujoco.policies.base import observed_scenario

TINY = {"width": 8, "height": 8, "n_pursuers": 4, "n_evaders": 1, "max_steps": 16,
        "n_static_obstacles": 3}


def episodes(front: GameFront, seeds: list[int]) -> list[np.ndarray]:
    """Whole episodes of random moves, one per env, each drawn from its own seed's stream
    (so an episode plays the same in any batch): every observation, the one after the last
    step included (an env that has ended stays out of the steps after it)."""
    backend = front.backend
    backend.reset(seeds=seeds)
    rngs = [np.random.default_rng(seed) for seed in seeds]
    active = np.ones(len(seeds), np.bool_)
    seen = [front.observe().copy()]
    while active.any():
        moves = np.stack([rng.integers(0, 5, front.scenario.n_pursuers) for rng in rngs])
        out = backend.step(moves, active=active.copy())
        active &= ~(out.terminated | out.truncated)
        seen.append(front.observe().copy())
    return seen


def assert_same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        assert np.array_equal(x, y), f"step {t}"


@pytest.mark.parametrize("backend", ["grid", "mujoco"])
def test_off_or_without_a_delay_the_observation_is_todays(backend):
    """Without a delay the estimate is the sensed cell; off, a delayed observation is the
    exact one of d steps before (today's delay), whatever the other faults."""
    sc = make_scenario("paper", **TINY, memory=True, extra_forces=("flank", "search"))
    on = sc.replace(dead_reckoning=True)
    seeds = [3, 8]
    exact = episodes(GameFront(sc, backend, 2, {}), seeds)
    assert_same(episodes(GameFront(on, backend, 2, {}), seeds), exact)
    noisy = {"obs_noise": 0.4, "obs_dropout": 0.2, "obs_delay": 0}
    assert_same(episodes(GameFront(on, backend, 2, noisy), seeds),
                episodes(GameFront(sc, backend, 2, noisy), seeds))
    late = episodes(GameFront(sc, backend, 2, {"obs_delay": 2}), seeds)
    assert_same(late, [exact[max(0, t - 2)] for t in range(len(exact))])
    # On with the delay, the own cells move ahead of the delayed ones.
    reckoned = episodes(GameFront(on, backend, 2, {"obs_delay": 2}), seeds)
    assert any(not np.array_equal(r, x) for r, x in zip(reckoned, late, strict=True))


def test_a_pursuer_commanded_right_three_times_sees_itself_three_cells_on():
    """d = 3: at step t the sensed cells are those of step max(0, t - 3); pursuer 0 sees
    itself at its sensed x plus its t rights, pursuer 1 the same clamped at the border, and
    everything it observes is relative to that cell; the other bodies stay where sensed."""
    pursuers, evaders = [(5, 3), (18, 10), (6, 6)], [(10, 5)]
    sc = scenario_for(pursuers, evaders, max_steps=10, dead_reckoning=True)
    front = GameFront(sc, "grid", 1, {"obs_delay": 3})
    plain = GameFront(sc.replace(dead_reckoning=False), "grid", 1, {"obs_delay": 3})
    for f in (front, plain):
        f.backend.reset(seeds=[0], options=[state_options(pursuers, evaders)])
    moves = np.array([[RIGHT, RIGHT, STAY]])
    r_s = sc.r_s
    for t in range(1, 4):
        for f in (front, plain):
            f.backend.step(moves)
        assert np.array_equal(front.backend.sensed().pursuers[0], pursuers)  # step 0
        assert front.backend.sensed().own[0].tolist() == [[5 + t, 3], [min(18 + t, 19), 10],
                                                          [6, 6]]
    obs = front.observe()[0]
    # Pursuer 0 at (8, 3): pursuer 2 sensed at (6, 6), the evader sensed at (10, 5).
    np.testing.assert_allclose(obs[0, OBS_LAYOUT["pursuers"]],
                               [-2 / r_s, 3 / r_s, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0], rtol=1e-6)
    np.testing.assert_allclose(obs[0, OBS_LAYOUT["evaders"]], [2 / r_s, 2 / r_s, 1, 0, 0, 0],
                               rtol=1e-6)
    np.testing.assert_allclose(obs[0, OBS_LAYOUT["f_goal"]], [2 ** -0.5, 2 ** -0.5], rtol=1e-6)
    np.testing.assert_allclose(obs[0, OBS_LAYOUT["f_coh"]], np.array([-2, 3]) / 13 ** 0.5,
                               rtol=1e-6)
    # Pursuer 1 at the right border (19, 10): no wall distance left, the patch's two right
    # columns are outside.
    assert obs[1, OBS_LAYOUT["walls"]].tolist() == [1.0, 1.0, 1.0, 0.0]
    patch = obs[1, OBS_LAYOUT["patch"]].reshape(5, 5)
    assert (patch[:, 3:] == 1).all() and (patch[:, :3] == 0).all()
    # Pursuer 2 stayed: itself where sensed, pursuer 0 at its sensed cell (5, 3).
    np.testing.assert_allclose(obs[2, OBS_LAYOUT["pursuers"]][:3], [-1 / r_s, -3 / r_s, 1],
                               rtol=1e-6)
    # Without the estimate pursuer 0 is at (5, 3): the evader is 5.4 cells away, unseen.
    old = plain.observe()[0]
    assert old[0, OBS_LAYOUT["evaders"]].tolist() == [0.0] * 6
    assert old[0, OBS_LAYOUT["f_goal"]].tolist() == [0.0, 0.0]


def test_the_grid_observes_as_the_reserve_arena_with_the_estimate():
    sc = make_scenario("paper", **TINY, dead_reckoning=True, memory=True,
                       extra_forces=("search",))
    options = {"obs_delay": 2, "obs_noise": 0.3}
    seeds = [4, 9]
    grid = episodes(GameFront(sc, "grid", 2, options), seeds)
    assert_same(episodes(GameFront(sc, "mujoco", 2, options), seeds), grid)
    plain = episodes(GameFront(sc.replace(dead_reckoning=False), "grid", 2, options), seeds)
    assert any(not np.array_equal(g, p) for g, p in zip(grid, plain, strict=True))


def test_an_episode_observes_the_same_at_every_batch_size_under_randomise():
    """Each env draws its own delay (0..4) and keeps its own ring of commands: an episode
    at B = 4 observes what it observes alone; one that drew no delay observes exactly."""
    sc = make_scenario("paper", **TINY, dead_reckoning=True)
    options = {"obs_delay": 4, "randomise": "uniform"}
    probe = GameFront(sc, "grid", 16, options).backend
    probe.reset(seeds=list(range(16)))
    drawn = probe.levels()["obs_delay"]
    # One episode without a delay and three with different ones.
    seeds = [int(np.flatnonzero(drawn == 0)[0])]
    for d in sorted(set(drawn.tolist()) - {0})[:3]:
        seeds.append(int(np.flatnonzero(drawn == d)[0]))
    assert len(seeds) == 4
    batch = GameFront(sc, "grid", 4, options)
    together = episodes(batch, seeds)
    assert batch.backend.levels()["obs_delay"].tolist() == drawn[seeds].tolist()
    for b, seed in enumerate(seeds):
        alone = episodes(GameFront(sc, "grid", 1, options), [seed])
        for t, obs in enumerate(alone):
            assert np.array_equal(obs[0], together[t][b]), f"seed {seed} step {t}"
        if b == 0:
            exact = episodes(GameFront(sc.replace(dead_reckoning=False), "grid", 1, {}),
                             [seed])
            assert_same(alone, exact)


def sidecar(sc, obs_dim: int) -> dict:
    """The sidecar an export of a run trained on ``sc`` writes (runtime fields only)."""
    return {"runtime_version": 1, "obs_dim": obs_dim, "stay_norm": sc.stay_norm,
            "action": "eq19",
            "scenario": {"width": sc.width, "height": sc.height, "r_s": sc.r_s,
                         "r_rep": sc.r_rep, "memory": sc.memory,
                         "extra_forces": list(sc.extra_forces), "history": sc.history,
                         "dead_reckoning": sc.dead_reckoning, "stay_norm": sc.stay_norm}}


def test_the_runtime_reckons_with_the_moves_it_returned_as_the_env_does():
    """The runtime is given the sensed cells and their age, returns moves from random
    controls, and those moves step the env: its observation is the env's, float for float,
    through episodes of different drawn delays (memory and every extra force on)."""
    sc = make_scenario("paper", **TINY, n_dynamic_obstacles=2, dead_reckoning=True,
                       memory=True, extra_forces=("flank", "search", "sep_p", "herd"))
    B = 3
    front = GameFront(sc, "grid", B, {"obs_delay": 3, "randomise": "uniform"})
    backend = front.backend
    rng = np.random.default_rng(7)
    checked = reckoned = 0
    for episode in range(3):
        backend.reset(seeds=[100 + 10 * episode + b for b in range(B)])
        runtimes = [PolicyRuntime(sidecar(sc, observation_dim(True, sc.extra_forces)))
                    for _ in range(B)]
        ages = backend.levels()["obs_delay"]
        while not backend.ended.all():
            obs = front.observe()
            s = backend.sensed()
            moves = np.full((B, sc.n_pursuers), STAY)
            for b, runtime in enumerate(runtimes):
                if backend.ended[b]:
                    continue
                blocked = np.argwhere((s.occ[b] == STATIC) | (s.occ[b] == DYNAMIC))
                mine = runtime.observe(s.pursuers[b], s.evaders[b], s.alive[b], blocked,
                                       t=int(backend.t[b]), age=int(ages[b]))
                np.testing.assert_array_equal(mine, obs[b], err_msg=f"env {b} t={backend.t[b]}")
                checked += 1
                reckoned += not np.array_equal(s.own[b], s.pursuers[b])
                moves[b] = runtime.move(rng.normal(size=(sc.n_pursuers, 2)))
            backend.step(moves, active=~backend.ended)
    assert checked > 30 and reckoned > 10
    assert len(set(ages.tolist())) > 1 or ages.max() > 0


def test_the_runtime_counts_the_moves_commanded_and_refuses_bad_input():
    """A pursuer at (3, 3) commanded right at step 0 sees itself at (4, 3) in cells one step
    old; a move the robot replaced (``commanded``) counts instead of the one returned."""
    sc = make_scenario("paper", dead_reckoning=True)
    runtime = PolicyRuntime(sidecar(sc, 53))
    left = OBS_LAYOUT["walls"].start + 2
    runtime.observe([[3, 3]], [[9, 9]], t=0)
    assert runtime.move(np.array([[1.0, 0.0]])).tolist() == [RIGHT]
    assert runtime.observe([[3, 3]], [[9, 9]], t=1, age=1)[0, left] == np.float32(4 / sc.r_s)
    assert runtime.observe([[3, 3]], [[9, 9]], t=1, age=0)[0, left] == np.float32(3 / sc.r_s)
    runtime.move(np.array([[1.0, 0.0]]))
    runtime.commanded([STAY])
    assert runtime.observe([[3, 3]], [[9, 9]], t=2, age=2)[0, left] == np.float32(4 / sc.r_s)
    for age in (-1, 21, 1.5, True):
        with pytest.raises(ValueError, match=r"age: must be an int in \[0, 20\]"):
            runtime.observe([[0, 0]], [[3, 3]], age=age)
    with pytest.raises(ValueError, match=r"moves: each must be in 0..4"):
        runtime.commanded([5])
    with pytest.raises(ValueError, match="dead_reckoning: must be true or false"):
        PolicyRuntime({**sidecar(sc, 53), "scenario": {**sidecar(sc, 53)["scenario"],
                                                       "dead_reckoning": "yes"}})


def test_a_run_trained_with_it_records_it_and_plays_with_it(tmp_path, one_torch_thread):
    run = RunConfig(algo="mhddpg", scenario_overrides={**TINY, "dead_reckoning": True},
                    backend_options={"obs_delay": 2}, episodes=2, eval_every=0,
                    checkpoint_every=2, progress=False, tensorboard=False)
    train(run, MHDDPGConfig(batch_size=16), tmp_path / "run")
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["scenario"]["dead_reckoning"] is True
    content = load_checkpoint(tmp_path / "run" / "final.pt", kinds=("policy",))
    assert content["spec"]["dead_reckoning"] is True
    policy = load_run_policy(tmp_path / "run", which="final")
    assert policy.observation_fields["dead_reckoning"] is True
    result = evaluate(policy, make_scenario("paper", **TINY), episodes=2, num_envs=2,
                      obs_delay=2)
    assert result.scenario["dead_reckoning"] is True
    # The export's sidecar carries it, in the form the runtime test above builds by hand.
    _, meta = policy_graph(tmp_path / "run", "final")
    trained = make_scenario("paper", **TINY, dead_reckoning=True)
    assert meta["scenario"] == sidecar(trained, OBS_DIM)["scenario"]
    assert PolicyRuntime(meta).dead_reckoning
    # A policy trained without it names nothing: the scenario chooses.
    plain = make_policy("pursuit-only", "paper")
    sc = make_scenario("paper", dead_reckoning=True)
    assert observed_scenario(sc, plain).dead_reckoning
