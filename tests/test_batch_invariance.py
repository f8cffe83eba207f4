"""An episode plays the same whatever the batch it is evaluated in: the same 32 seeds, cut
to 50 steps, at B = 1, 16 and 32 (the slow tier: 1,000 full episodes at B = 16 and 1,000, the
first 200 also at B = 1) give the same positions, moves, outcome and length, for every
heuristic and every learner loaded the way the evaluator loads a run."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from pe_mujoco.algos import make_policy
from pe_mujoco.algos.checkpoint import save_checkpoint
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import (
    env_spec,
    policy_content,
    resolve_algorithm,
    with_observation_needs,
)
from pe_mujoco.config import make_scenario
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.policies import HEURISTICS, start_episodes

PRESET = "fast-evaders"  # where a batch-dependent wander heading showed first
# The learners as the studies run them; mhddpg-plus is the ablation's reference variant.
LEARNERS = {
    "mhddpg": ("mhddpg", {}, {}),
    "mhddpg-plus": ("mhddpg", {"heads": ["goal", "coh", "sep", "flank", "search", "hold"]},
                    {"memory": True, "stay_norm": 0.5}),
    "ddpg": ("ddpg", {}, {}),
    "ppo": ("ppo", {}, {}),
    "dqn": ("dqn", {}, {}),
}
POLICIES = [*HEURISTICS, *LEARNERS]


class EpisodeRecorder:
    """A policy as it is, that also keeps each episode's steps: the positions it acted on
    and its moves, keyed by the episode's seed (it learns the seeds from ``reset_rows``)."""

    def __init__(self, policy, n_agents: int):
        self.policy, self.n_agents, self.name = policy, n_agents, policy.name
        self.observation_fields = getattr(policy, "observation_fields", None)
        self.seed_of: dict[int, int] = {}
        self.steps: dict[int, list] = defaultdict(list)
        self.live = np.zeros(0, np.int64)

    def reset_rows(self, rows, seeds, agents) -> None:
        for row, seed, agent in zip(rows, seeds, agents, strict=True):
            self.seed_of[int(row) // self.n_agents] = int(seed)
            assert int(row) % self.n_agents == agent
        inner = getattr(self.policy, "reset_rows", None)
        if inner is not None:
            inner(rows, seeds, agents)

    def watch(self, obs, live, backend) -> None:
        self.live = live
        self.state = {int(e): (backend.pursuers[e].copy(), backend.evaders[e].copy(),
                               backend.alive[e].copy()) for e in live}

    def act(self, obs, state=None):
        moves = np.asarray(self.policy.act(obs, state))
        P = self.n_agents
        for e in self.live:
            self.steps[self.seed_of[int(e)]].append(
                (*self.state[int(e)], moves[e * P:(e + 1) * P].copy()))
        return moves

    def explain(self, obs):
        return self.policy.explain(obs)


@pytest.fixture(scope="module")
def learner_runs(tmp_path_factory):
    """One freshly initialised checkpoint per learner (a ``best.pt`` as training writes it)."""
    root = tmp_path_factory.mktemp("fresh-learners")
    for name, (algo, hyperparameters, overrides) in LEARNERS.items():
        learner_cls, cfg_cls = resolve_algorithm(algo)
        cfg = cfg_cls(**hyperparameters)
        run = with_observation_needs(RunConfig(algo=algo, scenario=PRESET,
                                               scenario_overrides=overrides, seed=3), cfg)
        learner = learner_cls(cfg, env_spec(run), run.seed)
        (root / name).mkdir()
        save_checkpoint(root / name / "best.pt", "policy",
                        policy_content(run, cfg, learner, 0, None))
    return root


def _scenario(name: str):
    return make_scenario(PRESET, **LEARNERS[name][2]) if name in LEARNERS else \
        make_scenario(PRESET)


def _play(name: str, runs, episodes: int, num_envs: int, backend: str = "grid", **options):
    """(result, recorder) of ``episodes`` evaluation episodes at batch ``num_envs``, with a
    policy built afresh the way ``pe-mujoco evaluate`` builds it."""
    sc = _scenario(name)
    policy = make_policy(str(runs / name) if name in LEARNERS else name, sc)
    recorder = EpisodeRecorder(policy, sc.n_pursuers)
    result = evaluate(recorder, sc, episodes=episodes, num_envs=num_envs, backend=backend,
                      watch=recorder.watch, **options)
    return result, recorder


def _assert_same_episodes(first, other, batch: int) -> None:
    """``other`` played the episodes of ``first`` (and maybe more after them) identically."""
    (a, rec_a), (b, rec_b) = first, other
    for key in ("episode_success", "episode_steps", "episode_avg_reward"):
        np.testing.assert_array_equal(getattr(b, key)[:a.episodes], getattr(a, key),
                                      err_msg=f"{key} at B = {batch}")
    assert sorted(rec_a.steps) == sorted(rec_b.steps)[:a.episodes]
    for seed, steps in rec_a.steps.items():
        assert len(rec_b.steps[seed]) == len(steps), f"seed {seed} at B = {batch}"
        for t, (want, got) in enumerate(zip(steps, rec_b.steps[seed], strict=True)):
            for part, w, g in zip(("pursuers", "evaders", "alive", "moves"), want, got,
                                  strict=True):
                np.testing.assert_array_equal(
                    g, w, err_msg=f"seed {seed}, step {t}: {part} at B = {batch}")


@pytest.mark.parametrize("name", POLICIES)
def test_an_episode_plays_the_same_at_every_batch_size(name, learner_runs, one_torch_thread):
    runs = [_play(name, learner_runs, 32, b, max_steps=50) for b in (1, 16, 32)]
    assert sum(len(s) for s in runs[0][1].steps.values()) == runs[0][0].episode_steps.sum()
    for batch, other in zip((16, 32), runs[1:], strict=True):
        _assert_same_episodes(runs[0], other, batch)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mhddpg", "dqn"])
def test_learners_ignore_the_batch_on_two_torch_threads(name, learner_runs):
    """torch's matrix products may round a small batch differently on several threads; the
    moves must not change for it (B = 1 is 10 rows, B = 16 is 160)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        runs = [_play(name, learner_runs, 24, b) for b in (1, 2, 3, 16)]
    finally:
        torch.set_num_threads(threads)
    for batch, other in zip((2, 3, 16), runs[1:], strict=True):
        _assert_same_episodes(runs[0], other, batch)


@pytest.mark.parametrize("name", ["herd", "random", "mhddpg"])
def test_arena_episodes_do_not_depend_on_the_batch_size(name, learner_runs, one_torch_thread):
    """The MuJoCo arena with collisions deciding (the studies' arena columns)."""
    kw = dict(backend="mujoco", conflicts="physics", max_steps=15)
    runs = [_play(name, learner_runs, 3, b, **kw) for b in (1, 3)]
    _assert_same_episodes(runs[0], runs[1], 3)


def test_the_policy_seed_still_changes_the_draws():
    sc = make_scenario(PRESET)
    moves = []
    for seed in (0, 1):
        policy = make_policy("random", sc, seed=seed)
        start_episodes(policy, [10_000], sc.n_pursuers)
        moves.append(policy.act(np.zeros((sc.n_pursuers, 53), np.float32)))
    assert not np.array_equal(*moves)


@pytest.mark.slow
@pytest.mark.parametrize("name", POLICIES)
def test_an_episode_plays_the_same_at_every_batch_size_on_a_thousand_seeds(
        name, learner_runs, one_torch_thread):
    """The studies' batches, B = 16 (arena) and 1,000 (grid), on 1,000 full-length episodes,
    and the first 200 of them played one at a time."""
    grid = _play(name, learner_runs, 1000, 1000)
    _assert_same_episodes(_play(name, learner_runs, 1000, 16), grid, 1000)
    _assert_same_episodes(_play(name, learner_runs, 200, 1), grid, 1000)


def test_a_video_plays_the_evaluated_episode():
    """``pe-mujoco render --seed S`` shows episode S as the evaluation played it, wander
    headings included (the player tells the policy of its episode as ``evaluate`` does)."""
    from pe_mujoco.video.player import EpisodePlayer, VideoStyle

    sc = make_scenario(PRESET)
    result = evaluate("herd", sc, episodes=4, num_envs=4)
    player = EpisodePlayer(sc, "grid", {}, make_policy("herd", sc), 10_003, sc.max_steps,
                           VideoStyle(frames_per_step=1, width=96, height=96))
    try:
        player.start()
        while not player.done:
            player.step()
    finally:
        player.close()
    assert player.t == result.episode_steps[3]
    assert player.outcome == ("success" if result.episode_success[3] else "timeout")
