"""Proximal Policy Optimization with a centralised value (DESIGN §6, paper §5.2, Table 2).

Every pursuer runs one shared categorical policy ``π(a | o_i)`` over the five moves of Table 1
on its local observation; one shared value ``V(s, o_i)`` reads the global state and the
pursuer's own observation (centralised training, decentralised execution) and is trained on
that pursuer's own return (Eq. 6 rewards). The update follows Schulman et al. (2017):

1. GAE (Schulman et al. 2016): ``δ_t = r_t + γ (1 - term_t) V(s_{t+1}) - V(s_t)``,
   ``A_t = δ_t + γ λ (1 - done_t) A_{t+1}``, return ``R_t = A_t + V(s_t)``. Truncation
   bootstraps with the value of the final state, termination does not (DESIGN §6); the
   chain also stops where step t+1 does not continue step t (envs reset by the trainer);
2. probability ratio ``ρ = π(a|o) / π_old(a|o)``;
3. clipped surrogate ``L_π = -E[min(ρ A, clip(ρ, 1-ε, 1+ε) A)]``;
4. value loss ``L_V = ½ E[(V(s, o) - R)²]``;
5. entropy bonus ``H = E[-Σ_a π log π]``; loss ``L_π + c_V L_V - c_H H``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from ..validate import check_bool, check_int, check_number, flag
from .common.config import AlgoConfig
from .common.discrete import GreedyPolicy
from .common.learner import ActOutput, EnvSpec, Transition
from .common.nets import mlp
from .common.persistence import Persistent, adam
from .common.seeding import RandomStream, child_seeds, seeded_init


@dataclass(frozen=True)
class PPOConfig(AlgoConfig):
    """PPO hyperparameters; ``batch_size`` (128) is the minibatch of every gradient step."""

    actor_lr: float = 3e-4
    """Adam learning rate of the policy network (Table 2: 3e-4)."""
    critic_lr: float = 3e-4
    """Adam learning rate of the centralised value network (Table 2: 3e-4)."""
    gae_lambda: float = 0.95
    """λ of generalised advantage estimation (Schulman et al. 2016)."""
    clip_coef: float = 0.2
    """ε of the clipped surrogate objective (DESIGN §6: 0.2)."""
    ent_coef: float = 0.01
    """Weight c_H of the entropy bonus."""
    vf_coef: float = 0.5
    """Weight c_V of the value loss."""
    rollout_steps: int = 128
    """Vector-env steps collected per update (each gives num_envs x n_pursuers samples)."""
    update_epochs: int = 4
    """Passes over the rollout per update, in shuffled minibatches of ``batch_size``."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip of each step (0 disables it)."""
    normalize_advantages: bool = True
    """Standardise the advantages of each minibatch."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("actor_lr", "critic_lr", "vf_coef"):
            check_number(flag(name), getattr(self, name), 0.0, low_open=True)
        check_number(flag("gae_lambda"), self.gae_lambda, 0.0, 1.0)
        check_number(flag("clip_coef"), self.clip_coef, 0.0, 1.0, low_open=True)
        check_number(flag("ent_coef"), self.ent_coef, 0.0)
        check_number(flag("max_grad_norm"), self.max_grad_norm, 0.0)
        check_int(flag("rollout_steps"), self.rollout_steps, 1)
        check_int(flag("update_epochs"), self.update_epochs, 1)
        check_bool(flag("normalize_advantages"), self.normalize_advantages)


class Rollout:
    """The last ``steps`` vector-env steps of B envs, as tensors (T, B, ...) per field."""

    FIELDS = ("obs", "state", "action", "reward", "next_obs", "next_state", "terminated",
              "done")

    def __init__(self, steps: int, spec: EnvSpec):
        self.steps, self.spec = steps, spec
        self.data: dict[str, torch.Tensor] = {}
        self.pos = 0

    def _allocate(self, B: int) -> dict[str, torch.Tensor]:
        T, P = self.steps, self.spec.n_pursuers
        D, S = self.spec.obs_dim, self.spec.state_dim
        return {"obs": torch.zeros(T, B, P, D), "state": torch.zeros(T, B, S),
                "action": torch.zeros(T, B, P, dtype=torch.int64),
                "reward": torch.zeros(T, B, P), "next_obs": torch.zeros(T, B, P, D),
                "next_state": torch.zeros(T, B, S), "terminated": torch.zeros(T, B),
                "done": torch.zeros(T, B)}

    def add(self, tr: Transition) -> bool:
        """Store one step; True when the rollout is full (and starts over)."""
        B = tr.obs.shape[0]
        if not self.data or self.data["obs"].shape[1] != B:
            if self.pos:
                raise ValueError(f"num_envs changed from {self.data['obs'].shape[1]} to {B} "
                                 f"in the middle of a rollout")
            self.data = self._allocate(B)
        row = {"obs": tr.obs, "state": tr.state, "action": tr.act.moves, "reward": tr.reward,
               "next_obs": tr.next_obs, "next_state": tr.next_state,
               "terminated": tr.terminated, "done": tr.terminated | tr.truncated}
        for k, v in row.items():
            self.data[k][self.pos] = torch.as_tensor(np.asarray(v)).to(self.data[k].dtype)
        self.pos += 1
        if self.pos < self.steps:
            return False
        self.pos = 0
        return True

    def state_dict(self) -> dict[str, Any]:
        """The filled part only."""
        n = self.pos
        return {"pos": n, "data": {k: v[:n].clone() for k, v in self.data.items()} if n
                else {}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n, saved = int(state["pos"]), state["data"]
        if not 0 <= n < self.steps:
            raise ValueError(f"checkpoint rollout holds {n} steps, config --rollout-steps is "
                             f"{self.steps}")
        data: dict[str, torch.Tensor] = {}
        if n:
            data = self._allocate(int(saved["obs"].shape[1]))
            if set(saved) != set(data):
                raise KeyError(f"rollout fields differ: checkpoint {sorted(saved)}, "
                               f"PPO {sorted(data)}")
            for k, v in data.items():
                if tuple(saved[k].shape) != (n, *v.shape[1:]):
                    raise ValueError(f"rollout field {k!r} has shape "
                                     f"{tuple(saved[k].shape)}, expected {(n, *v.shape[1:])}")
                v[:n] = saved[k]
        self.data, self.pos = data, n


class PPO(Persistent):
    """Parameter-shared PPO over ``B`` envs x ``P`` pursuers (the ``Learner`` protocol)."""

    name = "ppo"
    persistent = ("actor", "critic", "optimizer", "rng", "rollout")

    def __init__(self, cfg: PPOConfig, spec: EnvSpec, seed: int):
        self.cfg, self.spec = cfg, spec
        init_seed, sample_seed = child_seeds(seed, 2)
        self.actor, self.critic = seeded_init(init_seed, lambda: (
            mlp(spec.obs_dim, spec.n_actions, cfg.hidden),
            mlp(spec.state_dim + spec.obs_dim, 1, cfg.hidden)))
        self.optimizer = adam([(self.actor, cfg.actor_lr), (self.critic, cfg.critic_lr)])
        self.rng = RandomStream(sample_seed)  # move sampling and minibatch order
        self.rollout = Rollout(cfg.rollout_steps, spec)
        self.env_steps = 0
        self.updates = 0

    # --- acting ---------------------------------------------------------------------------
    def act(self, obs: np.ndarray, state: np.ndarray, explore: bool) -> ActOutput:
        B, P, _ = obs.shape
        with torch.inference_mode():
            logits = self.actor(torch.as_tensor(obs, dtype=torch.float32).reshape(B * P, -1))
        if explore:
            # Inverse-CDF sampling from the seeded numpy stream keeps runs reproducible.
            cdf = np.cumsum(torch.softmax(logits, -1).double().numpy(), axis=-1)
            u = self.rng.random((B * P, 1)) * cdf[:, -1:]
            moves = np.minimum((cdf < u).sum(-1), self.spec.n_actions - 1)
        else:
            moves = logits.argmax(-1).numpy()
        moves = moves.reshape(B, P).astype(np.int64)
        return ActOutput(moves=moves, stored=moves)

    def policy(self) -> GreedyPolicy:
        return GreedyPolicy(self.name, self.actor, self.spec.obs_dim,
                            self.spec.observation_fields())

    def record(self, transition: Transition) -> dict[str, float]:
        """Store one vector-env step; when ``rollout_steps`` are stored, update and return the
        update's mean ``policy_loss``, ``value_loss``, ``entropy``, ``approx_kl`` and
        ``clipfrac`` (logged as ``losses/<name>``); an empty dict otherwise."""
        self.env_steps += transition.obs.shape[0]
        return self._update() if self.rollout.add(transition) else {}

    def _value(self, state: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """``V(s, o_i)`` for (..., P, obs) observations and their (..., S) env states."""
        s = state.unsqueeze(-2).expand(*obs.shape[:-1], state.shape[-1])
        return self.critic(torch.cat([s, obs], dim=-1)).squeeze(-1)

    def _advantages(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Step 1 (GAE) plus the old log-probabilities, for the whole rollout in one batch (the
        networks have not changed since these moves were sampled)."""
        r, cfg = self.rollout.data, self.cfg
        with torch.no_grad():
            values = self._value(r["state"], r["obs"])
            next_values = self._value(r["next_state"], r["next_obs"])
            old_logp = torch.log_softmax(self.actor(r["obs"]), -1).gather(
                -1, r["action"].unsqueeze(-1)).squeeze(-1)
        not_term = (1.0 - r["terminated"]).unsqueeze(-1)
        # The recursion stops where an episode ended and also where the next stored step does
        # not continue this one (the trainer reset its envs between checkpoint segments).
        follows = torch.zeros_like(r["done"])
        follows[:-1] = (r["next_state"][:-1] == r["state"][1:]).all(-1).float()
        carry = ((1.0 - r["done"]) * follows).unsqueeze(-1)
        delta = r["reward"] + cfg.gamma * not_term * next_values - values
        adv = torch.zeros_like(delta)
        running = torch.zeros_like(delta[0])
        for t in reversed(range(cfg.rollout_steps)):
            running = delta[t] + cfg.gamma * cfg.gae_lambda * carry[t] * running
            adv[t] = running
        return adv, adv + values, old_logp

    def _update(self) -> dict[str, float]:
        cfg, r = self.cfg, self.rollout.data
        adv, returns, old_logp = self._advantages()
        P, D, S = self.spec.n_pursuers, self.spec.obs_dim, self.spec.state_dim
        obs = r["obs"].reshape(-1, D)
        state = r["state"].unsqueeze(-2).expand(-1, -1, P, S).reshape(-1, S)
        moves, adv, returns, old_logp = (x.reshape(-1) for x in (r["action"], adv, returns,
                                                                 old_logp))
        params = [*self.actor.parameters(), *self.critic.parameters()]
        sums = dict.fromkeys(("policy_loss", "value_loss", "entropy", "approx_kl",
                              "clipfrac"), 0.0)
        n_steps = 0
        for _ in range(cfg.update_epochs):
            order = torch.as_tensor(self.rng.permutation(len(obs)))
            for mb in order.split(cfg.batch_size):
                logp_all = torch.log_softmax(self.actor(obs[mb]), -1)
                logp = logp_all.gather(-1, moves[mb].unsqueeze(-1)).squeeze(-1)
                # Step 2: probability ratio.
                log_ratio = logp - old_logp[mb]
                ratio = log_ratio.exp()
                a = adv[mb]
                if cfg.normalize_advantages and len(a) > 1:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                # Step 3: clipped surrogate.
                policy_loss = torch.max(
                    -a * ratio, -a * ratio.clamp(1.0 - cfg.clip_coef, 1.0 + cfg.clip_coef)
                ).mean()
                # Step 4: value loss on the GAE returns.
                value = self.critic(torch.cat([state[mb], obs[mb]], -1)).squeeze(-1)
                value_loss = 0.5 * (value - returns[mb]).pow(2).mean()
                # Step 5: entropy bonus.
                entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
                loss = policy_loss + cfg.vf_coef * value_loss - cfg.ent_coef * entropy
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.max_grad_norm > 0:
                    nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
                self.optimizer.step()
                with torch.no_grad():
                    # Schulman's low-variance KL estimator E[(ρ - 1) - log ρ].
                    sums["approx_kl"] += float(((ratio - 1.0) - log_ratio).mean())
                    sums["clipfrac"] += float(((ratio - 1.0).abs() > cfg.clip_coef)
                                              .float().mean())
                sums["policy_loss"] += float(policy_loss.detach())
                sums["value_loss"] += float(value_loss.detach())
                sums["entropy"] += float(entropy.detach())
                n_steps += 1
        self.updates += 1
        return {k: v / n_steps for k, v in sums.items()}
