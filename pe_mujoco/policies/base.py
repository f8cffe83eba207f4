"""The policy interface every evaluator, tracer and renderer uses."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from ..config import OBSERVATION_FIELDS, Scenario

DEFAULT_HEADS = ("goal", "coh", "sep")
"""The heads of an ``explain`` result that names none: the paper's α β γ (Eq. 15-17)."""


@runtime_checkable
class Policy(Protocol):
    """Maps pursuer observations (N, 53) to discrete moves (N,) in Table 1 order.

    ``state`` is the global state (N, S) of each observation's env, for policies that want it
    (none of the decentralised actors do; critics are not policies). ``explain`` returns the
    role weights (N, K) and forces (N, K, 2) behind the actions, and the K head names
    under ``"heads"`` (``DEFAULT_HEADS``, α β γ of F_goal F_coh F_sep, when it names none),
    or None.

    A policy with per-row state (a wander heading, a random stream) also has
    ``reset_rows(rows, seeds, agents)``: rows ``rows`` of the next ``act`` batch begin pursuer
    ``agents[i]`` of the episode of seed ``seeds[i]``, and restart their state from those, so
    an episode plays the same whatever the batch and whichever row it lands in. Whoever
    starts episodes tells it through ``start_episodes``.
    """

    name: str

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray: ...

    def explain(self, obs: np.ndarray) -> dict[str, np.ndarray] | None: ...


def start_episodes(policy: object, seeds: Sequence[int] | np.ndarray, n_agents: int,
                   envs: Sequence[int] | np.ndarray | None = None) -> None:
    """Tell ``policy`` that envs ``envs`` (default 0, 1, ...) of its batch begin the episodes
    of ``seeds``; env ``e`` owns the ``n_agents`` observation rows from ``e * n_agents``, one
    per pursuer. Nothing happens for a policy without ``reset_rows``."""
    reset_rows = getattr(policy, "reset_rows", None)
    if reset_rows is None:
        return
    seeds = np.asarray(seeds, np.int64)
    envs = np.arange(len(seeds)) if envs is None else np.asarray(envs, np.int64)
    if envs.shape != seeds.shape:
        raise ValueError(f"start_episodes: one seed per env, got {len(seeds)} seeds for "
                         f"{len(envs)} envs")
    agents = np.arange(n_agents, dtype=np.int64)
    reset_rows((envs[:, None] * n_agents + agents).ravel(), np.repeat(seeds, n_agents),
               np.tile(agents, len(envs)))


def explained_heads(info: dict) -> tuple[str, ...]:
    """The head names of an ``explain`` result, in the order of its weights' columns."""
    heads = info.get("heads")
    return DEFAULT_HEADS if heads is None else tuple(heads)


def observed_scenario(scenario: Scenario, policy: object) -> Scenario:
    """``scenario`` with the observation a policy was trained on: its ``observation_fields``
    (Scenario fields ``memory``, ``extra_forces``, ``history`` and, when it was trained with
    it, ``dead_reckoning``: they change what pursuers see and never the game). Policies
    without the attribute read the scenario's own observation."""
    fields = getattr(policy, "observation_fields", None) or {}
    unknown = set(fields) - set(OBSERVATION_FIELDS)
    if unknown:
        raise ValueError(f"policy {getattr(policy, 'name', policy)!r}: observation_fields may "
                         f"only name {list(OBSERVATION_FIELDS)}, got {sorted(unknown)}")
    return scenario.replace(**fields) if fields else scenario
