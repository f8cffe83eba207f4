"""Multi-Head DDPG (paper §4.2-4.3, Algorithm 1; DESIGN §6).

Read beside the paper, in the order of its equations:

- acting (``act``): Eq. 15-17 role weights from the shared backbone and three heads, Eq. 18/20
  mixture ``a = α F_goal + β F_coh + γ F_sep`` of the forces stored in the observation,
  Eq. 21 exploration noise ``a_noisy = a + N``, Eq. 19 angular mapping for execution;
- storing (``record``): ``(s, O_i, a_noisy_i, r_i, s', O'_i, done)`` per pursuer;
- learning (``update``): Eq. 22-23 critic TD loss with target networks, Eq. 24 deterministic
  policy gradient through the centralised critic ``Q(s, O_i, a_i)``, Eq. 25 Polyak update.

Choices the paper leaves open (each a config field):

- **buffer capacity counts per-pursuer samples**: parameters are shared, so every pursuer's
  transition is one sample of the same actor and critic; 1e5 samples hold 1e4 env steps of
  the 10-pursuer paper game (about 500 of its ~20-step training episodes).
- **noise σ = 0.1** on each component of ``a``. ``F_goal`` and ``F_coh`` are at most unit
  vectors, so σ = 0.1 turns the executed direction (Eq. 19 sectors are 90° wide) only near
  a sector border: the executed move stays the policy's intent while the critic still sees
  the action spread it needs for ``∇_a Q``. Where all forces vanish (no one within r_s) the
  noise alone picks the move, a random walk that explores the grid. (Measured on ``paper``,
  seed 0: σ = 0.3 gave 94.3 % evaluation success against 95.3 % with σ = 0.1.)
- **Eq. 23 uses the target critic Q'** (Algorithm 1, step viii); the equation's plain Q is
  read as a typo. ``done`` is termination only: truncation at max_steps bootstraps.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.functional import mse_loss

from ..config import ConfigError
from ..forces import angular_action
from ..validate import check_choice, check_int, check_number, flag
from .common.buffer import ReplayBuffer
from .common.config import AlgoConfig
from .common.learner import ActOutput, EnvSpec, Transition
from .common.nets import CentralCritic, MultiHeadActor, polyak_update
from .common.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from .common.policy import ActorPolicy

NOISE_KINDS = ("gaussian", "ou")
ACTION_DIM = 2


@dataclass(frozen=True)
class MHDDPGConfig(AlgoConfig):
    """Hyperparameters of Multi-Head DDPG (paper Table 2, §5.1; DESIGN §6)."""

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
        if self.buffer_size < self.batch_size:
            raise ConfigError(f"--buffer-size ({self.buffer_size}) must be >= --batch-size "
                              f"({self.batch_size})")


class MultiHeadDDPG:
    """Parameter-shared Multi-Head DDPG with a centralised critic (CTDE, paper §4.3)."""

    name = "mhddpg"

    def __init__(self, cfg: MHDDPGConfig, spec: EnvSpec, seed: int):
        if not isinstance(cfg, AlgoConfig):
            raise TypeError(f"{self.name}: cfg must be a config dataclass, got {type(cfg)}")
        self.cfg, self.spec, self.seed = cfg, spec, int(seed)
        init_seed, buffer_seed, noise_seed = np.random.SeedSequence(self.seed).generate_state(3)
        self._noise_seed = int(noise_seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(init_seed))
            self.actor = self.make_actor()
            self.critic = CentralCritic(spec.state_dim, spec.obs_dim, ACTION_DIM, cfg.hidden)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = _adam(self.actor, cfg.actor_lr)
        self.critic_opt = _adam(self.critic, cfg.critic_lr)
        f32 = np.float32
        self.buffer = ReplayBuffer(cfg.buffer_size, {
            "state": ((spec.state_dim,), f32), "obs": ((spec.obs_dim,), f32),
            "action": ((ACTION_DIM,), f32), "reward": ((), f32),
            "next_state": ((spec.state_dim,), f32), "next_obs": ((spec.obs_dim,), f32),
            "done": ((), f32)}, seed=int(buffer_seed))
        self.noise: GaussianNoise | None = None
        self.env_steps = 0
        self.updates = 0

    def make_actor(self) -> nn.Module:
        """μ(O; θ_μ): shared backbone + three heads (Eq. 15-20)."""
        return MultiHeadActor(self.spec.obs_dim, self.cfg.hidden)

    @property
    def _actor_params(self) -> list[nn.Parameter]:
        return list(self.actor.parameters())

    # ----------------------------------------------------------------- acting
    def _make_noise(self, shape: tuple[int, ...]) -> GaussianNoise:
        if self.cfg.noise == "ou":
            return OrnsteinUhlenbeckNoise(shape, self.cfg.noise_sigma, self._noise_seed,
                                          theta=self.cfg.ou_theta)
        return GaussianNoise(shape, self.cfg.noise_sigma, self._noise_seed)

    def _control(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Eq. 15-18/20: the continuous control vector of every pursuer, and α β γ."""
        action, weights, _ = self.actor.explained(obs)
        return action, {"weights": weights}

    def act(self, obs: np.ndarray, state: np.ndarray, explore: bool) -> ActOutput:
        """Eq. 15-20 (actor), Eq. 21 (noise, when exploring), Eq. 19 (execution)."""
        B, P, D = obs.shape
        flat = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32).reshape(B * P, D))
        with torch.inference_mode():
            action, extras = self._control(flat)
        a = action.numpy().astype(np.float64).reshape(B, P, ACTION_DIM)
        if explore:
            if self.noise is None or self.noise.shape != a.shape:
                self.noise = self._make_noise(a.shape)
            a = a + self.noise()
        moves = angular_action(a, self.spec.stay_norm)
        return ActOutput(moves=moves, stored=a.astype(np.float32),
                         extras={k: v.numpy().reshape(B, P, -1) for k, v in extras.items()})

    # --------------------------------------------------------------- learning
    def record(self, transition: Transition) -> dict[str, float]:
        """Store the B*P per-pursuer samples; one update per env step once a batch is held."""
        tr = transition
        B, P, D = tr.obs.shape
        if self.noise is not None:
            self.noise.reset(np.asarray(tr.terminated) | np.asarray(tr.truncated))
        self.buffer.add(
            state=np.repeat(tr.state, P, axis=0), obs=tr.obs.reshape(B * P, D),
            action=tr.act.stored.reshape(B * P, ACTION_DIM),
            reward=tr.rewards.reshape(B * P),
            next_state=np.repeat(tr.next_state, P, axis=0),
            next_obs=tr.next_obs.reshape(B * P, D),
            done=np.repeat(np.asarray(tr.terminated, np.float32), P))
        self.env_steps += 1
        if len(self.buffer) < self.cfg.batch_size:
            return {}
        losses: dict[str, float] = {}
        for _ in range(self.cfg.updates_per_step):
            losses = self.update()
        return losses

    def update(self) -> dict[str, float]:
        """One gradient step of critic and actor, then the target networks (Eq. 22-25)."""
        cfg = self.cfg
        b = self.buffer.sample(cfg.batch_size)
        # Eq. 23: y = r + (1 - done) γ Q'(s', O', μ'(O')).
        with torch.no_grad():
            next_q = self.critic_target(b["next_state"], b["next_obs"],
                                        self.actor_target(b["next_obs"]))
            y = b["reward"] + cfg.gamma * (1.0 - b["done"]) * next_q
        # Eq. 22: L_Q = mean (y - Q(s, O, a_noisy))².
        q = self.critic(b["state"], b["obs"], b["action"])
        critic_loss = mse_loss(q, y)
        if not torch.isfinite(critic_loss):
            # Checked before any optimiser step, so the learner keeps its last good weights.
            raise FloatingPointError(f"{self.name} update {self.updates + 1}: critic loss "
                                     f"{critic_loss.item()} (Eq. 22) is not finite")
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        # Eq. 24: ascend Q(s, O, μ(O)); gradients w.r.t. the actor's parameters only.
        actor_loss = -self.critic(b["state"], b["obs"], self.actor(b["obs"])).mean()
        if not torch.isfinite(actor_loss):
            raise FloatingPointError(f"{self.name} update {self.updates + 1}: actor loss "
                                     f"{actor_loss.item()} (Eq. 24) is not finite")
        params = self._actor_params
        for p, g in zip(params, torch.autograd.grad(actor_loss, params), strict=True):
            p.grad = g
        self.actor_opt.step()
        # Eq. 25: θ' <- τ θ + (1 - τ) θ'.
        polyak_update(self.critic_target, self.critic, cfg.tau)
        polyak_update(self.actor_target, self.actor, cfg.tau)
        self.updates += 1
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(),
                "q_mean": q.detach().mean().item()}

    # ------------------------------------------------------------ inference
    def policy(self) -> ActorPolicy:
        """Noise-free policy over a copy of the current actor (Eq. 15-20, then Eq. 19)."""
        return ActorPolicy(self.name, copy.deepcopy(self.actor), self.spec.stay_norm)

    # ---------------------------------------------------------- persistence
    _MODULES = ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt")

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimisers, buffer, noise and counters (tensors and plain values only)."""
        state: dict[str, Any] = {k: getattr(self, k).state_dict() for k in self._MODULES}
        state["buffer"] = self.buffer.state_dict()
        state["noise"] = ({} if self.noise is None else
                          {"shape": list(self.noise.shape), **self.noise.state_dict()})
        state["counters"] = {"env_steps": self.env_steps, "updates": self.updates}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore everything or nothing: every part is loaded into fresh copies first."""
        missing = sorted((set(self._MODULES) | {"buffer", "noise", "counters"}) - set(state))
        if missing:
            raise KeyError(f"{self.name} state is missing {missing}")
        actor, critic = copy.deepcopy(self.actor), copy.deepcopy(self.critic)
        actor_t, critic_t = copy.deepcopy(self.actor_target), copy.deepcopy(self.critic_target)
        for module, key in ((actor, "actor"), (critic, "critic"), (actor_t, "actor_target"),
                            (critic_t, "critic_target")):
            module.load_state_dict(state[key])
        actor_opt = _adam(actor, self.cfg.actor_lr)
        critic_opt = _adam(critic, self.cfg.critic_lr)
        actor_opt.load_state_dict(state["actor_opt"])
        critic_opt.load_state_dict(state["critic_opt"])
        buffer = copy.deepcopy(self.buffer)
        _check_buffer_fields(buffer, state["buffer"])
        buffer.load_state_dict(state["buffer"])
        noise = None
        if state["noise"]:
            noise = self._make_noise(tuple(int(s) for s in state["noise"]["shape"]))
            noise.load_state_dict(state["noise"])
        counters = state["counters"]
        self.actor, self.critic, self.actor_target, self.critic_target = (actor, critic, actor_t,
                                                                          critic_t)
        self.actor_opt, self.critic_opt, self.buffer, self.noise = (actor_opt, critic_opt,
                                                                    buffer, noise)
        self.env_steps, self.updates = int(counters["env_steps"]), int(counters["updates"])


def _adam(module: nn.Module, lr: float) -> torch.optim.Adam:
    # The fused kernel is 4-5x faster than the per-tensor loop for these small MLPs on CPU.
    return torch.optim.Adam(module.parameters(), lr=lr, fused=True)


def _check_buffer_fields(buffer: ReplayBuffer, state: dict[str, Any]) -> None:
    """Field names and per-sample shapes must match before anything is copied."""
    data = state["data"]
    if set(data) != set(buffer.data):
        raise KeyError(f"buffer fields differ: checkpoint {sorted(data)}, "
                       f"learner {sorted(buffer.data)}")
    for k, v in data.items():
        if tuple(v.shape[1:]) != buffer.data[k].shape[1:] or v.shape[0] != int(state["size"]):
            raise ValueError(f"buffer field {k!r} has shape {tuple(v.shape)}, expected "
                             f"({state['size']}, {', '.join(map(str, buffer.data[k].shape[1:]))})")
