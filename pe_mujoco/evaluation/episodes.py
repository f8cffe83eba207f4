"""Noise-free evaluation of a policy on the evaluation seeds, with the metrics of DESIGN §2.

Episodes run batched: B games step together, and a game that finishes takes the next
episode's seed at once, so episode ``i`` always starts from seed ``first_seed + i`` whatever
B is. The policy is told of every episode it starts (``policies.start_episodes``), so one that
draws (a wander heading, random moves) draws from the episode's seed: every policy gives the
same episodes for every B.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import binomtest

from ..config import Scenario
from ..envs.core import GameFront, resolve_arguments
from ..policies import Policy, make_heuristic, observed_scenario, start_episodes

# DESIGN §2: evaluation never uses a training seed; validation has its own block.
SEED_SETS: dict[str, int] = {"evaluation": 10_000, "validation": 20_000}
DEFAULT_NUM_ENVS = {"grid": 1000}
DEFAULT_NUM_ENVS_OTHER = 16  # physics backends hold one model per env

StepWatch = Callable[[np.ndarray, np.ndarray, Any], None]
"""``watch(obs (B, P, D), live (L,) game indices, backend)``: a reader of every evaluated step."""


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy's ``binomtest``)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
        raise ValueError(f"n must be >= 1 episodes, got {n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n = {n}], got {successes}")
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence,
                                                         method="wilson")
    return float(ci.low), float(ci.high)


def episode_seeds(seeds: str, episodes: int) -> np.ndarray:
    """Seeds of episodes 0..episodes-1 of the named block (``evaluation`` or ``validation``)."""
    if seeds not in SEED_SETS:
        raise ValueError(f"seeds must be one of {list(SEED_SETS)}, got {seeds!r}")
    return SEED_SETS[seeds] + np.arange(episodes, dtype=np.int64)


@dataclass
class EvalResult:
    """Metrics of one evaluation (DESIGN §2 Metrics) plus the per-episode numbers."""

    policy: str
    scenario: dict[str, Any]
    backend: str
    seeds: str
    first_seed: int
    episodes: int
    num_envs: int
    success_rate: float
    success_ci95: tuple[float, float]
    avg_reward_mean: float
    avg_reward_std: float
    steps_to_capture_mean: float | None
    steps_to_capture_std: float | None
    invalid_move_rate: float
    wall_time_s: float
    episode_success: np.ndarray = field(repr=False)
    episode_steps: np.ndarray = field(repr=False)
    episode_avg_reward: np.ndarray = field(repr=False)

    def to_dict(self, per_episode: bool = False) -> dict[str, Any]:
        """JSON-ready summary; ``per_episode`` adds the per-episode lists."""
        out = {
            "policy": self.policy, "scenario": dict(self.scenario), "backend": self.backend,
            "seeds": self.seeds, "first_seed": self.first_seed, "episodes": self.episodes,
            "num_envs": self.num_envs, "success_rate": self.success_rate,
            "success_ci95": list(self.success_ci95), "avg_reward_mean": self.avg_reward_mean,
            "avg_reward_std": self.avg_reward_std,
            "steps_to_capture_mean": self.steps_to_capture_mean,
            "steps_to_capture_std": self.steps_to_capture_std,
            "invalid_move_rate": self.invalid_move_rate, "wall_time_s": self.wall_time_s,
        }
        if per_episode:
            out["episode_success"] = self.episode_success.astype(bool).tolist()
            out["episode_steps"] = self.episode_steps.astype(int).tolist()
            out["episode_avg_reward"] = self.episode_avg_reward.astype(float).tolist()
        return out


def summarise(success: np.ndarray, steps: np.ndarray, returns: np.ndarray,
              invalid_moves: np.ndarray) -> dict[str, Any]:
    """DESIGN §2 metrics from per-episode arrays.

    ``success`` (N,) every evader captured before truncation; ``steps`` (N,) episode length
    (the step of the last capture when successful); ``returns`` (N, P) undiscounted return
    of each pursuer; ``invalid_moves`` (N,) invalid moves of all pursuers in the episode.
    """
    success = np.asarray(success, np.bool_)
    steps = np.asarray(steps, np.int64)
    returns = np.asarray(returns, np.float64)
    n = len(success)
    if n == 0 or returns.ndim != 2 or returns.shape[0] != n or steps.shape != (n,):
        raise ValueError(f"need N >= 1 episodes with success (N,), steps (N,), returns (N, P); "
                         f"got {success.shape}, {steps.shape}, {returns.shape}")
    avg_reward = returns.mean(axis=1)  # the "normalised" reward of Table 3
    won = steps[success]
    pursuer_steps = int(steps.sum()) * returns.shape[1]
    return {
        "success_rate": float(success.mean()),
        "success_ci95": wilson_interval(int(success.sum()), n),
        "avg_reward_mean": float(avg_reward.mean()),
        "avg_reward_std": float(avg_reward.std(ddof=1)) if n > 1 else 0.0,
        "steps_to_capture_mean": float(won.mean()) if len(won) else None,
        "steps_to_capture_std": (float(won.std(ddof=1)) if len(won) > 1
                                 else 0.0 if len(won) else None),
        "invalid_move_rate": float(np.sum(invalid_moves)) / max(pursuer_steps, 1),
        "episode_avg_reward": avg_reward,
    }


def evaluate(policy: Policy | str, scenario: str | Scenario | dict | None = "paper",
             episodes: int = 1000, backend: str = "grid", seeds: str = "evaluation",
             num_envs: int | None = None, progress: bool = False,
             reset_options: dict | None = None, watch: StepWatch | None = None,
             **backend_options: Any) -> EvalResult:
    """Run ``policy`` without exploration noise for ``episodes`` episodes (DESIGN §2).

    ``policy`` is a ``Policy`` or a heuristic's name (trained runs:
    ``pe_mujoco.algos.make_policy``). Episode ``i`` starts from seed
    ``10_000 + i`` (``seeds="evaluation"``) or ``20_000 + i`` (``"validation"``);
    ``reset_options`` fixes the start state of every episode (``GridGame.reset`` keys).
    ``watch(obs, live, backend)`` sees every step before the policy acts: the observations
    (B, P, D), the indices of the games still playing and the backend (its state is the one
    the policy acts on); it only reads. Keyword arguments that are scenario fields override
    the scenario, the rest go to the backend. ``num_envs`` games step together (default
    1000 on the grid, 16 otherwise).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    seed_list = episode_seeds(seeds, episodes)
    sc, options = resolve_arguments(scenario, backend_options)
    if isinstance(policy, str):
        policy = make_heuristic(policy, sc)
    sc = observed_scenario(sc, policy)
    if num_envs is None:
        num_envs = DEFAULT_NUM_ENVS.get(backend, DEFAULT_NUM_ENVS_OTHER)
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    B = min(num_envs, episodes)
    P = sc.n_pursuers
    start = time.perf_counter()
    front = GameFront(sc, backend, B, options)
    try:
        success, steps, returns, invalid = _run_episodes(front, policy, seed_list, B, P,
                                                         reset_options, progress, watch)
    finally:
        front.close()
    metrics = summarise(success, steps, returns, invalid)
    return EvalResult(
        policy=policy.name, scenario=sc.to_dict(), backend=backend, seeds=seeds,
        first_seed=int(seed_list[0]), episodes=episodes, num_envs=B,
        success_rate=metrics["success_rate"], success_ci95=metrics["success_ci95"],
        avg_reward_mean=metrics["avg_reward_mean"], avg_reward_std=metrics["avg_reward_std"],
        steps_to_capture_mean=metrics["steps_to_capture_mean"],
        steps_to_capture_std=metrics["steps_to_capture_std"],
        invalid_move_rate=metrics["invalid_move_rate"],
        wall_time_s=time.perf_counter() - start,
        episode_success=success, episode_steps=steps,
        episode_avg_reward=metrics["episode_avg_reward"])


def _run_episodes(front: GameFront, policy: Policy, seed_list: np.ndarray, B: int, P: int,
                  reset_options: dict | None, progress: bool, watch: StepWatch | None = None):
    """Step B games until every episode of ``seed_list`` has ended; per-episode arrays."""
    from tqdm import tqdm

    n = len(seed_list)
    success = np.zeros(n, np.bool_)
    steps = np.zeros(n, np.int64)
    returns = np.zeros((n, P), np.float64)
    invalid = np.zeros(n, np.int64)
    backend = front.backend
    episode_of = np.arange(B, dtype=np.int64)  # which episode each game is playing
    backend.reset(seeds=seed_list[:B].tolist(), options=[reset_options] * B)
    start_episodes(policy, seed_list[:B], P)
    next_episode = B
    active = np.ones(B, np.bool_)
    bar = tqdm(total=n, disable=not progress, file=sys.stderr, desc=policy.name, unit="ep",
               leave=False)
    try:
        while active.any():
            obs = front.observe()
            if watch is not None:
                watch(obs, np.flatnonzero(active), backend)
            actions = np.asarray(policy.act(obs.reshape(B * P, -1)))
            if actions.shape != (B * P,):
                raise ValueError(f"policy {policy.name!r}: act() must return ({B * P},) moves "
                                 f"for ({B * P}, {obs.shape[-1]}) observations, "
                                 f"got shape {actions.shape}")
            outcome = backend.step(actions.reshape(B, P), active=active)
            live = np.flatnonzero(active)
            eps = episode_of[live]
            returns[eps] += outcome.rewards[live]
            invalid[eps] += outcome.invalid[live].sum(axis=1)
            ended = live[(outcome.terminated | outcome.truncated)[live]]
            if not len(ended):
                continue
            done_eps = episode_of[ended]
            success[done_eps] = outcome.terminated[ended]
            steps[done_eps] = backend.t[ended]
            bar.update(len(ended))
            restart = ended[:max(0, min(len(ended), n - next_episode))]
            active[ended[len(restart):]] = False
            if len(restart):
                new_eps = np.arange(next_episode, next_episode + len(restart))
                next_episode += len(restart)
                backend.reset(seeds=seed_list[new_eps].tolist(), envs=restart,
                              options=[reset_options] * len(restart))
                start_episodes(policy, seed_list[new_eps], P, restart)
                episode_of[restart] = new_eps
    finally:
        bar.close()
    return success, steps, returns, invalid
