"""The networks of every learner (DESIGN §6, Table 2) and the Polyak update (Eq. 25).

- ``mlp``: the 2x128 ReLU MLP of Table 2 (Q-networks, PPO's policy and value);
- ``MultiHeadActor``: shared 2x128 ReLU backbone -> three heads -> softmax role weights
  (α, β, γ) -> ``a = α F_goal + β F_coh + γ F_sep`` with the forces read from the
  observation itself (paper Eq. 15-20). Gradients reach the backbone and the heads through
  the weights; the forces are inputs, not parameters;
- ``PlainActor``: the standard DDPG actor, a 2x128 ReLU MLP with a tanh 2-D output;
- ``CentralCritic``: ``Q(s, o_i, a_i)``, global state + own observation + own action (CTDE,
  Eq. 22-23), shared across pursuers.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ...observe import OBS_LAYOUT

_FORCES = OBS_LAYOUT["forces"]


def hidden_layers(in_dim: int, hidden: Sequence[int]) -> list[nn.Module]:
    """``Linear -> ReLU`` per hidden width."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    return layers


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int] = (128, 128),
        out_activation: type[nn.Module] | None = None) -> nn.Sequential:
    """``in -> hidden... (ReLU) -> out`` with an optional output activation."""
    layers = [*hidden_layers(in_dim, hidden), nn.Linear(hidden[-1] if hidden else in_dim,
                                                        out_dim)]
    if out_activation is not None:
        layers.append(out_activation())
    return nn.Sequential(*layers)


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Eq. 25: ``θ' <- τ θ + (1 - τ) θ'`` (one fused lerp over all parameters)."""
    targets, sources = list(target.parameters()), list(source.parameters())
    if len(targets) != len(sources):
        raise ValueError(f"polyak_update: {len(targets)} target vs {len(sources)} source "
                         f"parameters")
    # θ' + τ (θ - θ') is Eq. 25 rearranged; one call instead of two ops per tensor.
    torch._foreach_lerp_(targets, sources, tau)


def observed_forces(obs: torch.Tensor) -> torch.Tensor:
    """(N, 3, 2) F_goal, F_coh, F_sep stored in observations (N, 53) (DESIGN §3)."""
    return obs[..., _FORCES].reshape(*obs.shape[:-1], 3, 2)


class MultiHeadActor(nn.Module):
    """μ(O; θ_μ) of Multi-Head DDPG (paper §4.2.4, §4.3)."""

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.backbone = nn.Sequential(*hidden_layers(obs_dim, hidden))
        # The three behavioural heads (pursuit, cohesion, separation), one scalar each,
        # stacked as the rows of one linear layer.
        self.heads = nn.Linear(hidden[-1], 3)

    def role_weights(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 15-17: z = backbone(O), (α̃, β̃, γ̃) = heads(z), (α, β, γ) = softmax(·)."""
        return torch.softmax(self.heads(self.backbone(obs)), dim=-1)

    def explained(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(a, weights (N, 3), forces (N, 3, 2))`` with ``a`` of Eq. 18/20."""
        weights = self.role_weights(obs)
        forces = observed_forces(obs)
        action = torch.einsum("nk,nkd->nd", weights, forces)
        return action, weights, forces

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 20: ``a_cont = α F_goal + β F_coh + γ F_sep`` (N, 2)."""
        weights = self.role_weights(obs)
        return (weights.unsqueeze(-1) * observed_forces(obs)).sum(dim=-2)


class PlainActor(nn.Module):
    """Standard DDPG actor: 2x128 ReLU MLP -> tanh 2-D control vector (DESIGN §6)."""

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.body = nn.Sequential(nn.Sequential(*hidden_layers(obs_dim, hidden)),
                                  nn.Linear(hidden[-1], 2), nn.Tanh())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(obs)


class CentralCritic(nn.Module):
    """``Q(s, o_i, a_i)``: 2x128 ReLU MLP over [state, observation, action] -> scalar."""

    def __init__(self, state_dim: int, obs_dim: int, action_dim: int = 2,
                 hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.body = nn.Sequential(nn.Sequential(*hidden_layers(state_dim + obs_dim + action_dim,
                                                               hidden)),
                                  nn.Linear(hidden[-1], 1))

    def forward(self, state: torch.Tensor, obs: torch.Tensor, action: torch.Tensor
                ) -> torch.Tensor:
        return self.body(torch.cat([state, obs, action], dim=-1)).squeeze(-1)
