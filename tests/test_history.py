"""The opt-in observation history (Scenario field ``history``, DESIGN §3): its layout and
bounds, the ring of past observations as sensed (after resets, steps and autoresets, on both
backends), batch invariance, every learner training and loading with it, and Multi-Head
DDPG's forces read from the current observation alone."""

from __future__ import annotations

import warnings
from collections import defaultdict

import gymnasium as gym
import numpy as np
import pytest
import torch

from pe_mujoco.algos import load_run_learner, load_run_policy, make_policy
from pe_mujoco.algos.checkpoint import save_checkpoint
from pe_mujoco.algos.common.nets import MultiHeadActor
from pe_mujoco.algos.dqn import DQNConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig, MultiHeadDDPG
from pe_mujoco.algos.ppo import PPOConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import (
    env_spec,
    policy_content,
    resolve_algorithm,
    train,
    with_observation_needs,
)
from pe_mujoco.config import make_scenario
from pe_mujoco.envs import ENV_ID, PursuitEvasionVectorEnv
from pe_mujoco.envs.core import GameFront, observation_bounds
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.observe import OBS_DIM, OBS_LAYOUT, Observer, observation_dim, observation_layout

TINY = {"width": 8, "height": 8, "n_pursuers": 4, "n_evaders": 1, "max_steps": 20}
K = 3


def _frames(obs: np.ndarray, k: int) -> np.ndarray:
    """(..., 1 + k, D): the stacked row cut back into its frames, current first."""
    return obs.reshape(*obs.shape[:-1], 1 + k, obs.shape[-1] // (1 + k))


def _moves(rng: np.random.Generator, B: int, P: int) -> np.ndarray:
    return rng.integers(0, 5, size=(B, P))


def test_layout_sizes_and_bounds():
    assert "history" not in OBS_LAYOUT and "history" not in observation_layout()
    assert observation_layout(history=0) == observation_layout()
    layout = observation_layout(history=K)
    assert layout["history"] == slice(OBS_DIM, OBS_DIM * (1 + K))
    assert observation_dim(history=K) == OBS_DIM * (1 + K) == 212
    # Memory and extra forces are part of every frame; their slots stay in the current one.
    wide = observation_layout(True, ("flank", "search"), 2)
    base = observation_dim(True, ("flank", "search"))
    assert base == 61 and wide["history"] == slice(61, 183)
    assert wide["f_search"] == observation_layout(True, ("flank", "search"))["f_search"]
    assert observation_dim(True, ("flank", "search"), 2) == 183
    sc = make_scenario("paper", memory=True, history=2)
    low, high = observation_bounds(sc)
    low0, high0 = observation_bounds(sc.replace(history=0))
    assert low.shape == (3 * low0.size,)
    np.testing.assert_array_equal(_frames(low, 2), np.tile(low0, (3, 1)))
    np.testing.assert_array_equal(_frames(high, 2), np.tile(high0, (3, 1)))


def test_history_zero_is_todays_observation_and_history_k_leads_with_it():
    """history = 0 gives the observer's own rows bit for bit; with history = 3 the current
    frame is that same row, the game unchanged."""
    sc = make_scenario("paper", **TINY)
    fronts = [GameFront(sc, "grid", 2, {}), GameFront(sc.replace(history=K), "grid", 2, {})]
    reference = Observer(2, sc.n_pursuers, sc.r_s, sc.r_rep)
    for front in fronts:
        front.backend.reset(seeds=[5, 6])
    rng = np.random.default_rng(0)
    for _ in range(sc.max_steps):
        plain, stacked = fronts[0].observe(), fronts[1].observe()
        b = fronts[0].backend
        want = reference.observe(b.pursuers, b.evaders, b.alive, b.occ, t=b.t)
        assert plain.shape == (2, sc.n_pursuers, OBS_DIM) and plain.dtype == np.float32
        np.testing.assert_array_equal(plain, want)
        np.testing.assert_array_equal(stacked[..., :OBS_DIM], plain)
        moves, live = _moves(rng, 2, sc.n_pursuers), ~fronts[0].backend.ended
        if not live.any():
            break
        for front in fronts:
            front.backend.step(moves, active=live)
        np.testing.assert_array_equal(fronts[0].backend.pursuers, fronts[1].backend.pursuers)


def _play_both(backend: str, seed: int, steps: int, k: int, **options):
    """Observations of one episode with history = 0 and with history = k, same moves."""
    sc = make_scenario("paper", **{**TINY, "width": 16, "height": 16})  # long enough
    fronts = [GameFront(sc, backend, 1, dict(options)),
              GameFront(sc.replace(history=k), backend, 1, dict(options))]
    plain, stacked = [], []
    try:
        for front in fronts:
            front.backend.reset(seeds=[seed])
        rng = np.random.default_rng(seed)
        for _ in range(steps):
            plain.append(fronts[0].observe()[0].copy())
            stacked.append(fronts[1].observe()[0].copy())
            moves = _moves(rng, 1, sc.n_pursuers)
            outcomes = [front.backend.step(moves) for front in fronts]
            if outcomes[0].terminated[0] or outcomes[0].truncated[0]:
                break
    finally:
        for front in fronts:
            front.close()
    return plain, stacked


def _assert_ring(plain, stacked, k: int) -> None:
    """Step t's frames are steps t, t-1, ..., t-k, the first observation standing in for
    steps before the start."""
    assert len(plain) > k + 1
    for t, row in enumerate(stacked):
        frames = _frames(row, k)
        for i in range(1 + k):
            np.testing.assert_array_equal(frames[:, i], plain[max(t - i, 0)],
                                          err_msg=f"step {t}, frame {i}")


def test_the_ring_holds_the_previous_k_steps_on_the_grid():
    plain, stacked = _play_both("grid", 11, 12, K)
    _assert_ring(plain, stacked, K)
    first = _frames(stacked[0], K)
    assert all(np.array_equal(first[:, i], first[:, 0]) for i in range(1 + K))
    assert not np.array_equal(plain[1], plain[0])  # the frames really moved


def test_the_ring_holds_the_observations_as_sensed_on_the_arena():
    """Sensor noise, dropout and delay on the arena: the past frames are the faulty
    observations the pursuer saw then, not the true cells."""
    plain, stacked = _play_both("mujoco", 4, 8, 2, obs_noise=0.5, obs_delay=2,
                                obs_dropout=0.2)
    _assert_ring(plain, stacked, 2)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_autoreset_starts_a_fresh_history(mode):
    sc = make_scenario("paper", **{**TINY, "max_steps": 4}, history=2)
    env = PursuitEvasionVectorEnv(2, sc, autoreset_mode=mode)
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=[3, 4])
    previous, restarts = obs, 0
    for _ in range(13):
        obs, _, terminated, truncated, infos = env.step(_moves(rng, 2, sc.n_pursuers))
        assert env.observation_space.contains(obs)
        t = infos["step"]
        for b in range(2):
            frames = _frames(obs[b], 2)
            if t[b] == 0:  # a new episode's first observation: no past yet
                restarts += 1
                assert all(np.array_equal(frames[:, i], frames[:, 0]) for i in (1, 2))
            else:
                np.testing.assert_array_equal(frames[:, 1], _frames(previous[b], 2)[:, 0])
        if mode == "SameStep" and (terminated | truncated).any():
            done = np.flatnonzero(terminated | truncated)
            final = _frames(infos["final_obs"][done], 2)
            np.testing.assert_array_equal(final[:, :, 1], _frames(previous[done], 2)[:, :, 0])
        previous = obs
    assert restarts >= 2
    env.close()


class ObservationRecorder:
    """A policy as it is, that also keeps each episode's observation rows by seed."""

    def __init__(self, policy, n_agents: int):
        self.policy, self.n_agents, self.name = policy, n_agents, policy.name
        self.observation_fields = getattr(policy, "observation_fields", None)
        self.seed_of: dict[int, int] = {}
        self.rows: dict[int, list] = defaultdict(list)

    def reset_rows(self, rows, seeds, agents) -> None:
        for row, seed in zip(rows, seeds, strict=True):
            self.seed_of[int(row) // self.n_agents] = int(seed)

    def watch(self, obs, live, backend) -> None:
        for e in live:
            self.rows[self.seed_of[int(e)]].append(obs[e].copy())

    def act(self, obs, state=None):
        return self.policy.act(obs, state)

    def explain(self, obs):
        return self.policy.explain(obs)


@pytest.fixture(scope="module")
def fresh_run(tmp_path_factory):
    """A freshly initialised Multi-Head DDPG checkpoint trained for history = 3."""
    root = tmp_path_factory.mktemp("history-run")
    cfg = MHDDPGConfig()
    run = with_observation_needs(RunConfig(scenario_overrides={**TINY, "history": K}), cfg)
    learner = MultiHeadDDPG(cfg, env_spec(run), run.seed)
    save_checkpoint(root / "best.pt", "policy", policy_content(run, cfg, learner, 0, None))
    return root


@pytest.mark.parametrize("name", ["pursuit-only", "mhddpg"])
def test_an_episode_sees_the_same_history_at_every_batch_size(name, fresh_run,
                                                              one_torch_thread):
    """Six episodes at B = 1 and B = 4 (the last two start in envs freed by earlier ones):
    each episode's stacked observations are the same."""
    sc = make_scenario("paper", **TINY, history=K)
    played = []
    for B in (1, 4):
        policy = make_policy(str(fresh_run) if name == "mhddpg" else name, sc)
        recorder = ObservationRecorder(policy, sc.n_pursuers)
        result = evaluate(recorder, sc, episodes=6, num_envs=B, watch=recorder.watch)
        played.append((result, recorder))
    (a, rec_a), (b, rec_b) = played
    np.testing.assert_array_equal(a.episode_steps, b.episode_steps)
    assert sorted(rec_a.rows) == sorted(rec_b.rows)
    for seed, rows in rec_a.rows.items():
        np.testing.assert_array_equal(np.stack(rec_b.rows[seed]), np.stack(rows),
                                      err_msg=f"seed {seed}")
        assert rows[0].shape == (sc.n_pursuers, observation_dim(history=K))


def test_a_loaded_policy_plays_the_history_it_was_trained_with(fresh_run):
    """The evaluator sets history on a scenario that has none, from the checkpoint's spec."""
    policy = load_run_policy(fresh_run)
    assert policy.observation_fields["history"] == K
    assert policy.obs_dim == observation_dim(history=K)
    result = evaluate(policy, make_scenario("paper", **TINY), episodes=2, num_envs=2)
    assert result.scenario["history"] == K


LEARNER_CONFIGS = {
    "mhddpg": MHDDPGConfig(batch_size=16),
    "ddpg": None,
    "ppo": PPOConfig(rollout_steps=10, batch_size=16, update_epochs=1),
    "dqn": DQNConfig(batch_size=16, learning_starts=16),
}


@pytest.mark.parametrize("algo", list(LEARNER_CONFIGS))
def test_every_learner_trains_saves_and_loads_with_a_history(algo, tmp_path, one_torch_thread):
    _, cfg_cls = resolve_algorithm(algo)
    cfg = LEARNER_CONFIGS[algo] or cfg_cls(batch_size=16)
    run = RunConfig(algo=algo, scenario_overrides={**TINY, "history": 2}, episodes=2,
                    eval_every=0, checkpoint_every=2, progress=False, tensorboard=False)
    result = train(run, cfg, tmp_path / algo)
    assert result.updates > 0
    learner, content = load_run_learner(tmp_path / algo, "final")
    assert content["spec"]["history"] == 2
    assert learner.spec.obs_dim == observation_dim(history=2)
    policy = load_run_policy(tmp_path / algo, which="final")
    net = getattr(policy, "actor", None) or policy.net
    first = next(m for m in net.modules() if isinstance(m, torch.nn.Linear))
    assert first.in_features == observation_dim(history=2)
    # The loaded network is the trained one, not a fresh initialisation of the same shape.
    fresh_cls, _ = resolve_algorithm(algo)
    fresh = fresh_cls(cfg, env_spec(run), run.seed + 1).policy()
    sc = make_scenario("paper", **TINY, history=2)
    env = PursuitEvasionVectorEnv(1, sc)
    obs, _ = env.reset(seed=0)
    env.close()
    rows = obs[0]
    moves = policy.act(rows)
    assert moves.shape == (sc.n_pursuers,) and ((moves >= 0) & (moves < 5)).all()
    np.testing.assert_array_equal(learner.policy().act(rows), moves)
    fresh_net = getattr(fresh, "actor", None) or fresh.net
    assert any(not torch.equal(a, b) for a, b in zip(net.state_dict().values(),
                                                      fresh_net.state_dict().values(),
                                                      strict=True))


@pytest.mark.parametrize(("heads", "fields"), [
    (("goal", "coh", "sep"), {}),
    (("goal", "coh", "sep", "flank", "search", "hold"), {"memory": True}),
])
def test_history_changes_the_weights_never_the_forces(heads, fields):
    """Multi-Head DDPG: the forces the weights mix are the current observation's (Eq. 9-14,
    §3.1); a different past changes only the weights (Eq. 15-17)."""
    torch.manual_seed(0)
    cfg = MHDDPGConfig(heads=heads)
    run = with_observation_needs(RunConfig(scenario_overrides={**TINY, **fields,
                                                               "history": K}), cfg)
    learner = MultiHeadDDPG(cfg, env_spec(run), 0)
    actor = learner.actor
    assert isinstance(actor, MultiHeadActor)
    sc = run.scenario_value()
    env = PursuitEvasionVectorEnv(2, sc)
    obs, _ = env.reset(seed=7)
    rng = np.random.default_rng(2)
    for _ in range(4):
        obs, *_ = env.step(_moves(rng, 2, sc.n_pursuers))
    env.close()
    rows = torch.as_tensor(obs.reshape(-1, obs.shape[-1]))
    past = observation_layout(sc.memory, sc.extra_forces, K)["history"]
    other = rows.clone()
    other[:, past] = torch.as_tensor(rng.uniform(-1, 1, (len(rows), past.stop - past.start)),
                                     dtype=torch.float32)
    with torch.no_grad():
        _, w_a, f_a = actor.explained(rows)
        _, w_b, f_b = actor.explained(other)
        _, w_c, f_c = actor.explained(rows[:, :past.start].repeat(1, 1 + K))
    assert torch.equal(f_a, f_b) and torch.equal(f_a, f_c)
    assert not torch.allclose(w_a, w_b)
    # The forces are the current frame's own slots.
    layout = observation_layout(sc.memory, sc.extra_forces)
    for i, head in enumerate(heads):
        want = (torch.zeros(len(rows), 2) if head == "hold"
                else rows[:, layout[f"f_{head}"]])
        assert torch.equal(f_a[:, i], want), head


def test_env_checkers_pass_with_a_history():
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from pettingzoo.test import parallel_api_test

    import pe_mujoco

    env = gym.make(ENV_ID, history=2, **TINY)
    assert env.observation_space.shape == (TINY["n_pursuers"], observation_dim(history=2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped, skip_render_check=True)
    parallel_api_test(pe_mujoco.parallel_env(history=2, **TINY), num_cycles=30)
    dm = pe_mujoco.dm_env(history=2, seed=0, **TINY)
    spec = dm.observation_spec()["pursuers"]
    assert spec.shape == (TINY["n_pursuers"], observation_dim(history=2))
    step, rng = dm.reset(), np.random.default_rng(3)
    for _ in range(4):
        spec.validate(step.observation["pursuers"])
        previous = _frames(step.observation["pursuers"], 2)
        step = dm.step(_moves(rng, 1, TINY["n_pursuers"])[0])
        assert step.mid() or step.last()
        np.testing.assert_array_equal(_frames(step.observation["pursuers"], 2)[:, 1:],
                                      previous[:, :2])


def test_resume_with_a_history_equals_the_straight_run(tmp_path, one_torch_thread):
    """Every training segment resets its envs, so a resumed run starts its histories afresh
    exactly where the straight run did: the same final weights."""
    def run(episodes: int) -> RunConfig:
        return RunConfig(scenario_overrides={**TINY, "history": 2}, episodes=episodes,
                         eval_every=0, checkpoint_every=1, progress=False, tensorboard=False)

    cfg = MHDDPGConfig(batch_size=16)
    train(run(3), cfg, tmp_path / "straight")
    train(run(1), cfg, tmp_path / "split")
    train(run(3), cfg, tmp_path / "split", resume=True)
    nets = [load_run_learner(tmp_path / name, "final")[0] for name in ("straight", "split")]
    for part in ("actor", "critic"):
        a, b = (getattr(n, part).state_dict() for n in nets)
        assert all(torch.equal(a[k], b[k]) for k in a), part
