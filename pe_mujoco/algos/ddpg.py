"""Standard DDPG baseline (paper §5.2, Table 2; DESIGN §6).

Everything is Multi-Head DDPG's (``mhddpg``: centralised critic ``Q(s, O_i, a_i)``, Eq. 21-25,
per-pursuer replay, Eq. 19 execution) except the actor: a plain 2x128 ReLU MLP with a tanh
2-D output instead of the role-weighted mixture of forces. The paper projects its outputs to
moves "via force-based angular mapping" (§5.4), which is Eq. 19 here.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from .common.nets import PlainActor
from .mhddpg import MHDDPGConfig, MultiHeadDDPG


@dataclass(frozen=True)
class DDPGConfig(MHDDPGConfig):
    """DDPG hyperparameters: the same fields and defaults as Multi-Head DDPG (Table 2)."""


class DDPG(MultiHeadDDPG):
    """Parameter-shared DDPG with a centralised critic; the actor outputs ``a`` directly."""

    name = "ddpg"

    def make_actor(self) -> nn.Module:
        """μ(O; θ_μ) = tanh(MLP(O)) in [-1, 1]²."""
        return PlainActor(self.spec.obs_dim, self.cfg.hidden)

    def _control(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        return self.actor(obs), {}
