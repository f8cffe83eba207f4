"""Deep Q-Network over the five moves (DESIGN §6, paper §5.2, Table 2; Mnih et al. 2015).

One Q-network ``Q(o_i, ·)`` (2x128 on the local observation) is shared by every pursuer; each
pursuer-step is one replay sample with that pursuer's own Eq. 6 reward. Per env step:

1. ε-greedy acting, ε annealed linearly from ``epsilon_start`` to ``epsilon_end`` over the
   first ``epsilon_decay_steps`` env steps;
2. store the B x P samples; once the buffer holds ``learning_starts`` samples, one gradient
   step (``updates_per_step``) on a uniform minibatch per vector-env step;
3. TD target ``y = r + γ (1 - term) max_a' Q'(o', a')`` with the target network ``Q'``
   (truncation bootstraps, termination does not, DESIGN §6);
4. Huber loss ``L = E[huber(Q(o, a) - y)]``: capture rewards (R_c = 10) make rare, large TD
   errors, and the Huber loss keeps their gradient bounded (Mnih et al. clip the error alike),
   so no gradient-norm clip is needed;
5. every ``target_update_period`` gradient steps, hard copy ``Q' <- Q``. Table 2 gives DQN no τ,
   so the target network is the periodic hard copy of the original DQN, not a Polyak average.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.nn import functional

from ..config import ConfigError
from ..validate import check_int, check_number, flag
from .common.buffer import ReplayBuffer, _rng_state_tensor, _set_rng_state
from .common.config import AlgoConfig
from .common.discrete import GreedyPolicy, seeded_init
from .common.learner import ActOutput, EnvSpec, Transition
from .common.nets import mlp


@dataclass(frozen=True)
class DQNConfig(AlgoConfig):
    """DQN hyperparameters; ``batch_size`` (128) and ``gamma`` (0.95) come from the base."""

    lr: float = 1e-4
    """Adam learning rate of the Q-network (Table 2: 1e-4)."""
    buffer_size: int = 100_000
    """Replay capacity in pursuer samples (Table 2: 1e5)."""
    learning_starts: int = 128
    """Samples the buffer must hold before the first gradient step (>= --batch-size)."""
    epsilon_start: float = 1.0
    """Exploration probability at the first env step."""
    epsilon_end: float = 0.05
    """Exploration probability after the annealing."""
    epsilon_decay_steps: int = 30_000
    """Env steps (summed over envs) of the linear annealing. The paper protocol's 1,000
    episodes took about 36,000 env steps, so ε reaches its end value near episode 700 (about
    5/6 of the run's steps; 15,000, i.e. episode ~180, gave the same success)."""
    target_update_period: int = 500
    """Gradient steps between hard copies of the Q-network into the target network."""
    updates_per_step: int = 1
    """Gradient steps per vector-env step once the buffer is warm (DESIGN §6: 1)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_number(flag("lr"), self.lr, 0.0, low_open=True)
        check_int(flag("buffer_size"), self.buffer_size, 1)
        check_int(flag("learning_starts"), self.learning_starts, self.batch_size)
        if self.buffer_size < self.learning_starts:
            raise ConfigError(f"--buffer-size must be >= --learning-starts "
                              f"({self.learning_starts}), got {self.buffer_size}")
        check_number(flag("epsilon_start"), self.epsilon_start, 0.0, 1.0)
        check_number(flag("epsilon_end"), self.epsilon_end, 0.0, self.epsilon_start)
        check_int(flag("epsilon_decay_steps"), self.epsilon_decay_steps, 1)
        check_int(flag("target_update_period"), self.target_update_period, 1)
        check_int(flag("updates_per_step"), self.updates_per_step, 1)


class DQN:
    """Parameter-shared DQN over ``B`` envs x ``P`` pursuers (the ``Learner`` protocol)."""

    name = "dqn"

    def __init__(self, cfg: DQNConfig, spec: EnvSpec, seed: int):
        self.cfg, self.spec = cfg, spec
        self.q_net, self.target_net = seeded_init(seed, lambda: (
            mlp(spec.obs_dim, spec.n_actions, cfg.hidden),
            mlp(spec.obs_dim, spec.n_actions, cfg.hidden)))
        self.target_net.load_state_dict(self.q_net.state_dict())
        # The fused kernel is several times faster than the per-tensor loop for small MLPs.
        self.optimizer = torch.optim.Adam(self.q_net.parameters(), lr=cfg.lr, fused=True)
        self.buffer = ReplayBuffer(cfg.buffer_size, {
            "obs": ((spec.obs_dim,), np.float32), "moves": ((), np.int64),
            "rewards": ((), np.float32), "next_obs": ((spec.obs_dim,), np.float32),
            "terminated": ((), np.float32)}, seed=seed)
        self.rng = np.random.default_rng([seed, 1])  # ε-greedy draws
        self.env_steps = 0
        self.updates = 0

    def epsilon(self) -> float:
        """Step 1: the linear schedule at the current env step."""
        c = self.cfg
        frac = min(1.0, self.env_steps / c.epsilon_decay_steps)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def act(self, obs: np.ndarray, state: np.ndarray, explore: bool) -> ActOutput:
        B, P, _ = obs.shape
        with torch.inference_mode():
            q = self.q_net(torch.as_tensor(obs, dtype=torch.float32).reshape(B * P, -1))
        moves = q.argmax(-1).numpy()
        if explore:
            # Both draws every step, so the stream does not depend on how many explore.
            random_moves = self.rng.integers(0, self.spec.n_actions, B * P)
            explore_mask = self.rng.random(B * P) < self.epsilon()
            moves = np.where(explore_mask, random_moves, moves)
        moves = moves.reshape(B, P).astype(np.int64)
        return ActOutput(moves=moves, stored=moves[..., None])

    def policy(self) -> GreedyPolicy:
        return GreedyPolicy(self.name, self.q_net)

    def record(self, transition: Transition) -> dict[str, float]:
        """Step 2: add the B x P samples; once the buffer is warm, gradient steps whose last
        ``td_loss`` and mean ``q_values`` are returned (logged as ``losses/<name>``)."""
        tr = transition
        B, P, D = tr.obs.shape
        self.buffer.add(
            obs=tr.obs.reshape(B * P, D), moves=tr.act.moves.reshape(B * P),
            rewards=tr.rewards.reshape(B * P), next_obs=tr.next_obs.reshape(B * P, D),
            terminated=np.repeat(np.asarray(tr.terminated, np.float32), P))
        self.env_steps += B
        if len(self.buffer) < self.cfg.learning_starts:
            return {}
        losses: dict[str, float] = {}
        for _ in range(self.cfg.updates_per_step):
            losses = self._update()
        return losses

    def _update(self) -> dict[str, float]:
        cfg = self.cfg
        batch = self.buffer.sample(cfg.batch_size)
        # Step 3: TD target from the target network.
        with torch.no_grad():
            next_q = self.target_net(batch["next_obs"]).max(-1).values
            target = batch["rewards"] + cfg.gamma * (1.0 - batch["terminated"]) * next_q
        q = self.q_net(batch["obs"]).gather(-1, batch["moves"].unsqueeze(-1)).squeeze(-1)
        # Step 4: Huber loss.
        loss = functional.smooth_l1_loss(q, target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        # Step 5: periodic hard target update.
        if self.updates % cfg.target_update_period == 0:
            self.target_net.load_state_dict(self.q_net.state_dict())
        return {"td_loss": float(loss.detach()), "q_values": float(q.detach().mean())}

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimiser, replay buffer, RNG and counters (the ε schedule position is
        ``env_steps``); tensors and plain numbers only, for ``torch.load(weights_only=True)``."""
        return {"q_net": self.q_net.state_dict(), "target_net": self.target_net.state_dict(),
                "optimizer": self.optimizer.state_dict(), "buffer": self.buffer.state_dict(),
                "rng": _rng_state_tensor(self.rng), "env_steps": self.env_steps,
                "updates": self.updates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore everything or nothing: each part is loaded into a fresh copy first."""
        missing = {"q_net", "target_net", "optimizer", "buffer", "rng", "env_steps",
                   "updates"} - set(state)
        if missing:
            raise KeyError(f"DQN checkpoint lacks {sorted(missing)}")
        q_net, target_net = copy.deepcopy(self.q_net), copy.deepcopy(self.target_net)
        q_net.load_state_dict(state["q_net"])
        target_net.load_state_dict(state["target_net"])
        optimizer = torch.optim.Adam(q_net.parameters(), lr=self.cfg.lr, fused=True)
        optimizer.load_state_dict(state["optimizer"])
        buffer = copy.deepcopy(self.buffer)
        _check_buffer(buffer, state["buffer"])
        buffer.load_state_dict(state["buffer"])
        rng = np.random.default_rng()
        _set_rng_state(rng, state["rng"])
        self.q_net, self.target_net, self.optimizer = q_net, target_net, optimizer
        self.buffer, self.rng = buffer, rng
        self.env_steps, self.updates = int(state["env_steps"]), int(state["updates"])


def _check_buffer(buffer: ReplayBuffer, state: dict[str, Any]) -> None:
    """Fields and per-sample shapes must match before anything is copied."""
    data, size = state["data"], int(state["size"])
    if set(data) != set(buffer.data):
        raise KeyError(f"replay buffer fields differ: checkpoint {sorted(data)}, "
                       f"DQN {sorted(buffer.data)}")
    for k, v in data.items():
        expected = (size, *buffer.data[k].shape[1:])
        if tuple(v.shape) != expected:
            raise ValueError(f"replay buffer field {k!r} has shape {tuple(v.shape)}, "
                             f"expected {expected}")
