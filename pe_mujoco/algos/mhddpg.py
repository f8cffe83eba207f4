"""Multi-Head DDPG (paper §4.2-4.3, Algorithm 1; DESIGN §6).

DDPG (``ddpg``: centralised critic ``Q(s, O_i, a_i)``, Eq. 21-25, per-pursuer replay, Eq. 19
execution) with the paper's actor: Eq. 15-17 role weights from a shared backbone and three
heads, and the Eq. 18/20 mixture ``a = α F_goal + β F_coh + γ F_sep`` of the forces stored in
the observation. ``act`` also returns α β γ (``extras["weights"]``) for the logs and traces.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from .common.nets import MultiHeadActor
from .ddpg import DDPG, DDPGConfig


@dataclass(frozen=True)
class MHDDPGConfig(DDPGConfig):
    """Multi-Head DDPG hyperparameters: DDPG's fields and defaults (Table 2)."""


class MultiHeadDDPG(DDPG):
    """Parameter-shared Multi-Head DDPG with a centralised critic (CTDE, paper §4.3)."""

    name = "mhddpg"

    def make_actor(self) -> nn.Module:
        """μ(O; θ_μ): shared backbone + three heads (Eq. 15-20)."""
        return MultiHeadActor(self.spec.obs_dim, self.cfg.hidden)

    def _control(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Eq. 15-18/20: the continuous control vector of every pursuer, and α β γ."""
        action, weights, _ = self.actor.explained(obs)
        return action, {"weights": weights}
