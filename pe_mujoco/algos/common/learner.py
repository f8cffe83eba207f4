"""The contract between the trainer and an algorithm.

The trainer owns the environment loop (vector env, SameStep autoreset), logging, evaluation
and checkpoints; an algorithm only chooses actions and learns from transitions. All four
algorithms share parameters across pursuers, so arrays carry a batch axis B (envs) and a
pursuer axis P, and the learner flattens them to B*P samples where it needs to.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class EnvSpec:
    """Sizes an algorithm needs: local observation, global state, pursuers, moves, and the
    observation's opt-in parts (Scenario fields ``memory``, ``extra_forces``, ``history`` and
    ``dead_reckoning``)."""

    obs_dim: int
    state_dim: int
    n_pursuers: int
    n_actions: int = 5
    stay_norm: float = 1e-8
    memory: bool = False
    extra_forces: tuple[str, ...] = ()
    history: int = 0
    dead_reckoning: bool = False

    def __post_init__(self) -> None:
        # Checkpoints store the spec as JSON-like data, where tuples come back as lists.
        object.__setattr__(self, "extra_forces", tuple(self.extra_forces))

    def observation_fields(self) -> dict[str, Any]:
        """The scenario fields an env needs to produce this spec's observations.
        ``dead_reckoning`` is named only when on: it sizes nothing, so a policy trained
        without it also runs with the predictor if the scenario asks for it."""
        fields: dict[str, Any] = {"memory": self.memory, "extra_forces": self.extra_forces,
                                  "history": self.history}
        if self.dead_reckoning:
            fields["dead_reckoning"] = True
        return fields


@dataclass
class ActOutput:
    """What ``act`` returns: the moves to execute and what the learner wants stored."""

    moves: np.ndarray  # (B, P) int, Table 1 order
    stored: np.ndarray  # (B, P, ...) the buffer's ``action``: noisy 2-D vector, or the move
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # log-probs, values, α β γ ...


@dataclass
class Transition:
    """One vector-env step; ``next_*`` are the true successors (final obs where done)."""

    obs: np.ndarray  # (B, P, obs_dim)
    state: np.ndarray  # (B, state_dim)
    act: ActOutput
    reward: np.ndarray  # (B, P) per-pursuer Eq. 6
    next_obs: np.ndarray  # (B, P, obs_dim)
    next_state: np.ndarray  # (B, state_dim)
    terminated: np.ndarray  # (B,) bool: no bootstrap
    truncated: np.ndarray  # (B,) bool: bootstrap (DESIGN §6)

    @classmethod
    def from_vector_step(cls, obs: np.ndarray, state: np.ndarray, act: ActOutput,
                         next_obs: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
                         infos: dict[str, Any]) -> Transition:
        """The transition of one ``SameStep``-autoreset vector-env step: where an env ended,
        its true successor is ``final_obs`` / ``final_info``, not the next episode's start."""
        done = np.asarray(terminated) | np.asarray(truncated)
        next_state = infos["state"]
        if done.any():
            next_obs = np.where(done[:, None, None], infos["final_obs"], next_obs)
            next_state = np.where(done[:, None], infos["final_info"]["state"], next_state)
        return cls(obs, state, act, infos["agent_rewards"], next_obs, next_state,
                   np.asarray(terminated), np.asarray(truncated))

    def per_pursuer(self) -> dict[str, np.ndarray]:
        """The B x P samples of this step, one per pursuer (shared parameters: each is a
        sample of the same networks), under the buffer's field names."""
        B, P, D = self.obs.shape
        stored = self.act.stored
        return {"obs": self.obs.reshape(B * P, D), "state": np.repeat(self.state, P, axis=0),
                "action": stored.reshape(B * P, *stored.shape[2:]),
                "reward": self.reward.reshape(B * P),
                "next_obs": self.next_obs.reshape(B * P, D),
                "next_state": np.repeat(self.next_state, P, axis=0),
                "terminated": np.repeat(np.asarray(self.terminated, np.float32), P)}


class Learner(Protocol):
    """One algorithm. ``record`` does its learning (one gradient step per env step for the
    off-policy ones, a PPO update when a rollout is full) and returns the losses it computed.

    Counters, the same for every learner and the trainer: ``env_steps`` counts game steps
    summed over the envs (a vector step of B envs adds B), ``updates`` gradient updates
    (one minibatch step for DDPG / DQN, one whole rollout update for PPO).
    """

    def act(self, obs: np.ndarray, state: np.ndarray, explore: bool) -> ActOutput: ...

    def record(self, transition: Transition) -> dict[str, float]: ...

    def policy(self) -> Any:
        """A noise-free ``pe_mujoco.policies.base.Policy`` over the current weights."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything to resume exactly: networks, optimisers, buffer, noise and RNG states."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...
