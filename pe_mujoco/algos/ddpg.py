"""DDPG with a centralised critic (paper §5.2, Algorithm 1 steps vi-x, Table 2; DESIGN §6).

The learner that Multi-Head DDPG (``mhddpg``) specialises; read in the order of the paper's
equations:

- acting (``act``): the deterministic actor ``μ(O)``, Eq. 21 exploration noise
  ``a_noisy = a + N``, Eq. 19 angular mapping for execution (the paper projects DDPG's outputs
  to moves "via force-based angular mapping", §5.4);
- storing (``record``, shared by every off-policy learner): ``(s, O_i, a_noisy_i, r_i, s',
  O'_i, terminated)`` per pursuer;
- learning (``update``): Eq. 22-23 critic TD loss with target networks, Eq. 24 deterministic
  policy gradient through the centralised critic ``Q(s, O_i, a_i)``, Eq. 25 Polyak update.

Choices the paper leaves open (each a config field):

- **buffer capacity counts per-pursuer samples**: parameters are shared, so every pursuer's
  transition is one sample of the same actor and critic; 1e5 samples hold 1e4 env steps of
  the 10-pursuer paper game.
- **noise σ = 0.1** on each component of ``a``. ``F_goal`` and ``F_coh`` are at most unit
  vectors, so σ = 0.1 turns the executed direction (Eq. 19 sectors are 90° wide) only near
  a sector border: the executed move stays the policy's intent while the critic still sees
  the action spread it needs for ``∇_a Q``. Where all forces vanish (no one within r_s) the
  noise alone picks the move, a random walk that explores the grid.
- **Eq. 23 uses the target critic Q'** (Algorithm 1, step viii); the equation's plain Q is
  read as a typo. ``terminated`` only stops the bootstrap: truncation at max_steps
  bootstraps.

Opt-in aids from TD3 (Fujimoto et al. 2018; DESIGN §6), off by default and then absent:
``twin_critic`` (clipped double-Q: a second critic, Eq. 23 bootstraps from the smaller
target, Eq. 24 still ascends the first) and ``target_noise`` (target policy smoothing of
``μ'(O')`` in Eq. 23). No delayed policy updates: one actor step per env step stays.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.functional import mse_loss

from ..forces import angular_action
from ..validate import ConfigError, check_bool, check_choice, check_int, check_number, flag
from .common.buffer import ReplayBuffer
from .common.config import AlgoConfig
from .common.learner import ActOutput, EnvSpec, Transition
from .common.nets import CentralCritic, MLPPass, PlainActor, flatten_parameters, polyak_update
from .common.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from .common.off_policy import OffPolicyLearner
from .common.persistence import FlatAdam, adam
from .common.policy import ActorPolicy
from .common.seeding import RandomStream, child_seeds, seeded_init

NOISE_KINDS = ("gaussian", "ou")
ACTION_DIM = 2


@dataclass(frozen=True)
class DDPGConfig(AlgoConfig):
    """Hyperparameters of DDPG and Multi-Head DDPG (paper Table 2, §5.1; DESIGN §6)."""

    actor_lr: float = 1e-4
    """Adam learning rate of the actor (Table 2)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic (Table 2)."""
    buffer_size: int = 100_000
    """Replay capacity in per-pursuer samples (Table 2: 1e5)."""
    tau: float = 0.005
    """Polyak coefficient of the target networks (Eq. 25, Table 2)."""
    noise: str = "gaussian"
    """Exploration process of Eq. 21: 'gaussian' N(0, σ²) or 'ou' (Ornstein-Uhlenbeck)."""
    noise_sigma: float = 0.1
    """σ of the exploration noise added to each component of the control vector."""
    ou_theta: float = 0.15
    """Mean reversion θ of the OU process (used with --noise ou)."""
    updates_per_step: int = 1
    """Gradient steps per environment step once the buffer holds a batch (DESIGN §6: 1)."""
    twin_critic: bool = False
    """TD3's clipped double-Q: a second critic, and Eq. 23 bootstraps from the smaller of the
    two target critics (DESIGN §6)."""
    target_noise: float = 0.0
    """σ of TD3's target policy smoothing: clipped N(0, σ²) noise on μ'(O') in Eq. 23 (0: off)."""
    target_noise_clip: float = 0.5
    """c: the target smoothing noise is clipped to [-c, c] per component."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_number(flag("actor_lr"), self.actor_lr, 0.0, low_open=True)
        check_number(flag("critic_lr"), self.critic_lr, 0.0, low_open=True)
        check_int(flag("buffer_size"), self.buffer_size, 1)
        check_number(flag("tau"), self.tau, 0.0, 1.0, low_open=True)
        check_choice(flag("noise"), self.noise, NOISE_KINDS)
        check_number(flag("noise_sigma"), self.noise_sigma, 0.0, 100.0)
        check_number(flag("ou_theta"), self.ou_theta, 0.0, 1.0)
        check_int(flag("updates_per_step"), self.updates_per_step, 1)
        check_bool(flag("twin_critic"), self.twin_critic)
        check_number(flag("target_noise"), self.target_noise, 0.0, 100.0)
        check_number(flag("target_noise_clip"), self.target_noise_clip, 0.0, 100.0,
                     low_open=True)
        if self.buffer_size < self.batch_size:
            raise ConfigError(f"--buffer-size ({self.buffer_size}) must be >= --batch-size "
                              f"({self.batch_size})")


class UpdatePasses:
    """The hand-written passes of ``DDPG.update`` over the learner's four networks, and the
    constant ∂L_μ/∂Q they reuse. The critics' inputs ``[s, O, a]`` are blocks of the replay
    batch (``ReplayBuffer.span``), in ``CentralCritic``'s order."""

    def __init__(self, actor: nn.Module, critic: nn.Module, actor_target: nn.Module,
                 critic_target: nn.Module, actor_opt: torch.optim.Adam,
                 critic_opt: torch.optim.Adam, action_start: int):
        self.actor_net, self.actor_target_net = actor, actor_target
        # Each network's parameters become views of one flat tensor, its gradients views of
        # another: Adam and Eq. 25 are then one kernel call per network.
        flat = {net: flatten_parameters(net) for net in (actor, critic, actor_target,
                                                         critic_target)}
        actor_grads, critic_grads = torch.zeros_like(flat[actor]), torch.zeros_like(flat[critic])
        self.actor, self.critic = MLPPass(actor, actor_grads), MLPPass(critic, critic_grads)
        self.actor_target, self.critic_target = MLPPass(actor_target), MLPPass(critic_target)
        self.actor_adam = FlatAdam(actor_opt, flat[actor], actor_grads)
        self.critic_adam = FlatAdam(critic_opt, flat[critic], critic_grads)
        self.action_columns = slice(action_start, None)
        self.targets = [flat[critic_target], flat[actor_target]]
        self.sources = [flat[critic], flat[actor]]
        self._mean_grad: dict[int, torch.Tensor] = {}

    def act(self, net: MLPPass, obs: torch.Tensor) -> tuple[torch.Tensor, Any]:
        """μ(O) of the actor (or target actor) ``net``, and what its ``output_grad`` needs."""
        module = self.actor_net if net is self.actor else self.actor_target_net
        return module.output(net.forward(obs), obs)

    def mean_grad(self, n: int) -> torch.Tensor:
        """∂(-mean Q)/∂Q: -1/N for each of the N rows, (N, 1)."""
        if n not in self._mean_grad:
            self._mean_grad[n] = torch.full((n, 1), -1.0 / n)
        return self._mean_grad[n]


class DDPG(OffPolicyLearner):
    """Parameter-shared DDPG with a centralised critic (CTDE); the actor outputs ``a``."""

    name = "ddpg"
    persistent = ("actor", "critic", "actor_target", "critic_target", "actor_opt",
                  "critic_opt", "buffer", "noise")

    def __init__(self, cfg: DDPGConfig, spec: EnvSpec, seed: int):
        if not isinstance(cfg, AlgoConfig):
            raise TypeError(f"{self.name}: cfg must be a config dataclass, got {type(cfg)}")
        super().__init__()
        self.cfg, self.spec, self.seed = cfg, spec, int(seed)
        # Adding a stream never shifts the others (child_seeds), so the aids' streams leave
        # the plain learner's numbers as they are.
        init_seed, buffer_seed, noise_seed, twin_seed, smoothing_seed = child_seeds(seed, 5)
        self.actor, self.critic = seeded_init(init_seed, lambda: (
            self.make_actor(), self.make_critic()))
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = adam([(self.actor, cfg.actor_lr)])
        critics = [(self.critic, cfg.critic_lr)]
        # Without an aid its parts do not exist: the checkpoint holds exactly the plain keys.
        self.critic2: nn.Module | None = None
        self.critic2_target: nn.Module | None = None
        if cfg.twin_critic:
            self.critic2 = seeded_init(twin_seed, self.make_critic)
            self.critic2_target = copy.deepcopy(self.critic2).requires_grad_(False)
            critics.append((self.critic2, cfg.critic_lr))
            self.persistent = (*self.persistent, "critic2", "critic2_target")
        # Adam is elementwise, so one optimiser over both critics steps each as its own would.
        self.critic_opt = adam(critics)
        if cfg.target_noise > 0:
            self.smoothing_rng = RandomStream(smoothing_seed)
            self.persistent = (*self.persistent, "smoothing_rng")
        f32 = np.float32
        # [s, O, a] and [s', O', a'] lie side by side in each batch (a' in a spare column the
        # update writes), so the critics read blocks of it, not concatenated copies.
        self.buffer = ReplayBuffer(cfg.buffer_size, {
            "state": ((spec.state_dim,), f32), "obs": ((spec.obs_dim,), f32),
            "action": ((ACTION_DIM,), f32), "reward": ((), f32), "terminated": ((), f32),
            "next_state": ((spec.state_dim,), f32), "next_obs": ((spec.obs_dim,), f32)},
            seed=buffer_seed, spare={"next_action": ACTION_DIM})
        self.noise = (OrnsteinUhlenbeckNoise(cfg.noise_sigma, noise_seed, theta=cfg.ou_theta)
                      if cfg.noise == "ou" else GaussianNoise(cfg.noise_sigma, noise_seed))
        self.learning_starts = cfg.batch_size
        self.updates_per_step = cfg.updates_per_step
        # The hand-written passes need the actor's output layer and its gradient
        # (``output`` / ``output_grad``) and cover the plain Eq. 22-25; an actor without them,
        # or an opt-in aid, learns through autograd.
        self._fast = UpdatePasses(self.actor, self.critic, self.actor_target,
                                  self.critic_target, self.actor_opt, self.critic_opt,
                                  spec.state_dim + spec.obs_dim
                                  ) if hasattr(self.actor, "output_grad") and not self.aids_on(
                                  ) else None

    def aids_on(self) -> bool:
        """Whether an opt-in aid (DESIGN §6) is on: its terms learn through autograd
        (``update_autograd``)."""
        return bool(self.cfg.twin_critic or self.cfg.target_noise > 0)

    def make_actor(self) -> nn.Module:
        """μ(O; θ_μ) = tanh(MLP(O)) in [-1, 1]²."""
        return PlainActor(self.spec.obs_dim, self.cfg.hidden)

    def make_critic(self) -> nn.Module:
        """Q(s, O, a; θ_Q), the centralised critic (Eq. 22-23)."""
        return CentralCritic(self.spec.state_dim, self.spec.obs_dim, ACTION_DIM, self.cfg.hidden)

    # ----------------------------------------------------------------- acting
    def _control(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The continuous control vector of every pursuer, and what explains it."""
        return self.actor(obs), {}

    def act(self, obs: np.ndarray, state: np.ndarray, explore: bool) -> ActOutput:
        """μ(O), Eq. 21 noise when exploring, Eq. 19 for execution."""
        B, P, D = obs.shape
        flat = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32).reshape(B * P, D))
        with torch.inference_mode():
            action, extras = self._control(flat)
        a = action.numpy().astype(np.float64).reshape(B, P, ACTION_DIM)
        if explore:
            a = a + self.noise(a.shape)
        moves = angular_action(a, self.spec.stay_norm)
        return ActOutput(moves=moves, stored=a.astype(np.float32),
                         extras={k: v.numpy().reshape(B, P, -1) for k, v in extras.items()})

    def on_record(self, transition: Transition) -> None:
        self.noise.reset(np.asarray(transition.terminated) | np.asarray(transition.truncated))

    # --------------------------------------------------------------- learning
    def target_action(self, next_obs: torch.Tensor) -> torch.Tensor:
        """μ'(O') of Eq. 23; with ``target_noise`` σ > 0, TD3's smoothed
        ``ã' = clip(μ'(O') + clip(ε, -c, c))``, ε ~ N(0, σ²) from the learner's own stream,
        clipped to the range the actor's outputs can take (``clip_to_range``)."""
        action = self.actor_target(next_obs)
        if self.cfg.target_noise > 0:
            eps = self.smoothing_rng.normal(0.0, self.cfg.target_noise, size=action.shape)
            clip = self.cfg.target_noise_clip
            eps = torch.from_numpy(eps.astype(np.float32)).clamp(-clip, clip)
            action = self.actor_target.clip_to_range(next_obs, action + eps)
        return action

    def td_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """Eq. 23: ``y = r + γ (1 - terminated) Q'(s', O', ã')``; with ``twin_critic``
        the smaller of the two target critics, ``min(Q1', Q2')`` (TD3's clipped double-Q)."""
        with torch.no_grad():
            next_action = self.target_action(b["next_obs"])
            next_q = self.critic_target(b["next_state"], b["next_obs"], next_action)
            if self.critic2_target is not None:
                next_q = torch.minimum(next_q, self.critic2_target(
                    b["next_state"], b["next_obs"], next_action))
            return b["reward"] + self.cfg.gamma * (1.0 - b["terminated"]) * next_q

    def twin_critic_loss(self, b: dict[str, torch.Tensor], y: torch.Tensor
                         ) -> torch.Tensor | None:
        """Eq. 22 for the second critic, onto the same ``y``; None without ``twin_critic``."""
        if self.critic2 is None:
            return None
        return mse_loss(self.critic2(b["state"], b["obs"], b["action"]), y)

    def actor_regulariser(self, obs: torch.Tensor
                          ) -> tuple[torch.Tensor, dict[str, float]] | None:
        """A term added to the Eq. 24 actor loss and what to log of it; None: the plain
        loss. DDPG has none."""
        return None

    def update(self) -> dict[str, float]:
        """One gradient step of critic and actor, then the target networks (Eq. 22-25).

        The math of ``update_autograd``, in its order, through hand-written passes
        (``nets.MLPPass``): no autograd graph, the batch gathered into one reused tensor whose
        column blocks are the critics' inputs, the fused Adam kernel called once per network
        on flat tensors (``FlatAdam``). Equal to ``update_autograd`` to float rounding
        (``tests/test_fast_update.py`` checks it against a plain autograd step at each of 200
        updates)."""
        cfg, fast = self.cfg, self._fast
        if fast is None:
            return self.update_autograd()
        b = self.buffer.sample(cfg.batch_size)
        critic_input = self.buffer.span("state", "action")  # [s, O, a]
        with torch.no_grad():
            # Eq. 23: y = r + (1 - terminated) γ Q'(s', O', μ'(O')).
            next_action, _ = fast.act(fast.actor_target, b["next_obs"])
            b["next_action"].copy_(next_action)
            next_q = fast.critic_target.forward(
                self.buffer.span("next_state", "next_action")).squeeze(-1)
            y = b["reward"] + cfg.gamma * (1.0 - b["terminated"]) * next_q
            # Eq. 22: L_Q = mean (y - Q(s, O, a_noisy))²; ∂L_Q/∂Q = 2 (Q - y) / N.
            q = fast.critic.forward(critic_input).squeeze(-1)
            td = q - y
            critic_loss = self._finite(td.square().mean(), "critic", 22)
            q_mean = q.mean().item()  # now: the next critic pass reuses q's buffer
            fast.critic.backward(td.unsqueeze(-1).mul_(2.0 / td.shape[0]))
            fast.critic_adam.step()
            # Eq. 24: L_μ = -mean Q(s, O, μ(O)) through the updated critic; ∂L_μ/∂Q = -1/N,
            # carried to the action only (the critic's weights stay as they are), then into
            # the actor.
            # The stored a has served Eq. 22: μ(O) takes its columns of the critic's input.
            action, saved = fast.act(fast.actor, b["obs"])
            b["action"].copy_(action)
            term = self.output_regulariser(saved, td.shape[0])
            loss = -fast.critic.forward(critic_input).mean()
            actor_loss = self._finite(loss if term is None else loss + term[1], "actor", 24)
            grad_a = fast.critic.backward(fast.mean_grad(td.shape[0]), weight_grads=False,
                                          input_columns=fast.action_columns)
            fast.actor.backward(self.actor.output_grad(saved, grad_a) if term is None
                                else self.actor.output_grad(saved, grad_a, term[0]))
            fast.actor_adam.step()
            # Eq. 25: θ' <- τ θ + (1 - τ) θ' (critic and actor in one fused lerp).
            torch._foreach_lerp_(fast.targets, fast.sources, cfg.tau)
        self.updates += 1
        losses = {"critic_loss": critic_loss, "actor_loss": actor_loss, "q_mean": q_mean}
        return losses if term is None else {**losses, **term[2]}

    def output_regulariser(self, saved: Any, n: int
                           ) -> tuple[torch.Tensor, float, dict[str, float]] | None:
        """``actor_regulariser`` for the hand-written passes: the term's gradient with respect
        to the actor's output layer (what ``output_grad`` takes as ``extra``), its value and
        what to log, from what ``output`` saved on a batch of ``n``. DDPG has none."""
        return None

    def update_autograd(self) -> dict[str, float]:
        """``update`` written plainly with autograd: the reference of the fast path (and the
        path for a loss term ``nets.MLPPass`` does not differentiate)."""
        cfg = self.cfg
        b = self.buffer.sample(cfg.batch_size)
        y = self.td_target(b)
        # Eq. 22: L_Q = mean (y - Q(s, O, a_noisy))².
        q = self.critic(b["state"], b["obs"], b["action"])
        critic_loss = mse_loss(q, y)
        twin_loss = self.twin_critic_loss(b, y)
        fit_loss = critic_loss if twin_loss is None else critic_loss + twin_loss
        self._finite(fit_loss, "critic", 22)
        self.critic_opt.zero_grad(set_to_none=True)
        fit_loss.backward()
        self.critic_opt.step()
        # Eq. 24: ascend Q(s, O, μ(O)); gradients w.r.t. the actor's parameters only.
        actor_loss = -self.critic(b["state"], b["obs"], self.actor(b["obs"])).mean()
        regulariser = self.actor_regulariser(b["obs"])
        if regulariser is not None:
            actor_loss = actor_loss + regulariser[0]
        self._finite(actor_loss, "actor", 24)
        params = list(self.actor.parameters())
        for p, g in zip(params, torch.autograd.grad(actor_loss, params), strict=True):
            p.grad = g
        self.actor_opt.step()
        # Eq. 25: θ' <- τ θ + (1 - τ) θ'.
        polyak_update(self.critic_target, self.critic, cfg.tau)
        polyak_update(self.actor_target, self.actor, cfg.tau)
        if self.critic2 is not None:
            polyak_update(self.critic2_target, self.critic2, cfg.tau)
        self.updates += 1
        losses = {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(),
                  "q_mean": q.detach().mean().item()}
        if twin_loss is not None:
            losses["critic2_loss"] = twin_loss.item()
        return losses if regulariser is None else {**losses, **regulariser[1]}

    def _finite(self, loss: torch.Tensor, which: str, equation: int) -> float:
        """The loss as a float, refused when not finite; called before that network's
        optimiser step, so a refused update leaves the learner's last good weights."""
        value = loss.item()
        if not math.isfinite(value):
            raise FloatingPointError(f"{self.name} update {self.updates + 1}: {which} loss "
                                     f"{value} (Eq. {equation}) is not finite")
        return value

    # ------------------------------------------------------------ inference
    def policy(self) -> ActorPolicy:
        """Noise-free policy over a copy of the current actor (μ(O), then Eq. 19)."""
        return ActorPolicy(self.name, copy.deepcopy(self.actor), self.spec.stay_norm,
                           self.spec.obs_dim, self.spec.observation_fields())
