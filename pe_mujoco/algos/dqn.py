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

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional

from ..validate import ConfigError, check_int, check_number, flag
from .common.buffer import ReplayBuffer
from .common.config import AlgoConfig
from .common.discrete import GreedyPolicy
from .common.learner import ActOutput, EnvSpec
from .common.nets import mlp
from .common.off_policy import OffPolicyLearner
from .common.persistence import adam
from .common.seeding import RandomStream, child_seeds, seeded_init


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
    """Env steps (summed over envs) of the linear annealing; chosen so that ε reaches its end
    value in the last part of a 1,000-episode paper run (its env steps are in episodes.csv)."""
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


class DQN(OffPolicyLearner):
    """Parameter-shared DQN over ``B`` envs x ``P`` pursuers (the ``Learner`` protocol)."""

    name = "dqn"
    persistent = ("q_net", "target_net", "optimizer", "buffer", "rng")

    def __init__(self, cfg: DQNConfig, spec: EnvSpec, seed: int):
        super().__init__()
        self.cfg, self.spec = cfg, spec
        init_seed, buffer_seed, explore_seed = child_seeds(seed, 3)
        self.q_net, self.target_net = seeded_init(init_seed, lambda: (
            mlp(spec.obs_dim, spec.n_actions, cfg.hidden),
            mlp(spec.obs_dim, spec.n_actions, cfg.hidden)))
        self.target_net.load_state_dict(self.q_net.state_dict())
        self.optimizer = adam([(self.q_net, cfg.lr)])
        self.buffer = ReplayBuffer(cfg.buffer_size, {
            "obs": ((spec.obs_dim,), np.float32), "action": ((), np.int64),
            "reward": ((), np.float32), "next_obs": ((spec.obs_dim,), np.float32),
            "terminated": ((), np.float32)}, seed=buffer_seed)
        self.rng = RandomStream(explore_seed)  # ε-greedy draws
        self.learning_starts = cfg.learning_starts
        self.updates_per_step = cfg.updates_per_step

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
        return ActOutput(moves=moves, stored=moves)

    def policy(self) -> GreedyPolicy:
        return GreedyPolicy(self.name, self.q_net, self.spec.obs_dim,
                            self.spec.observation_fields())

    def update(self) -> dict[str, float]:
        """Steps 3-5 on one minibatch; returns ``td_loss`` and mean ``q_values``."""
        cfg = self.cfg
        batch = self.buffer.sample(cfg.batch_size)
        # Step 3: TD target from the target network.
        with torch.no_grad():
            next_q = self.target_net(batch["next_obs"]).max(-1).values
            target = batch["reward"] + cfg.gamma * (1.0 - batch["terminated"]) * next_q
        q = self.q_net(batch["obs"]).gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)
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
