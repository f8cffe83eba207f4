"""The networks of every learner (DESIGN §6, Table 2) and the Polyak update (Eq. 25).

- ``mlp``: the 2x128 ReLU MLP of Table 2 (Q-networks, PPO's policy and value);
- ``MultiHeadActor``: shared 2x128 ReLU backbone -> one head per behaviour -> softmax role
  weights -> ``a = Σ_k w_k F_k`` with the forces read from the observation itself (paper
  Eq. 15-20; by default the paper's three heads, α F_goal + β F_coh + γ F_sep). Gradients
  reach the backbone and the heads through the weights; the forces are inputs, not
  parameters. An optional logit bound ``b`` squashes the logits to ``b tanh(z / b)`` first
  (DESIGN §6), so no weight can take the whole mix;
- ``PlainActor``: the standard DDPG actor, a 2x128 ReLU MLP with a tanh 2-D output;
- ``CentralCritic``: ``Q(s, o_i, a_i)``, global state + own observation + own action (CTDE,
  Eq. 22-23), shared across pursuers.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ...config import EXTRA_FORCES
from ...observe import OBS_LAYOUT, observation_layout

_FORCES = OBS_LAYOUT["forces"]

HEADS = ("goal", "coh", "sep", "flank", "search", "hold", "sep_p", "herd")
"""Behaviour heads of the Multi-Head actor and the force each mixes (DESIGN §3.1): F_goal,
F_coh, F_sep (paper Eq. 9-14), F_flank, F_search, F_hold = 0, F_sep^P and F_herd."""
PAPER_HEADS = ("goal", "coh", "sep")
"""The paper's three heads (α, β, γ), the default."""


def head_forces(heads: Sequence[str]) -> tuple[str, ...]:
    """The extra observation forces (``config.EXTRA_FORCES``) that ``heads`` read."""
    return tuple(f for f in EXTRA_FORCES if f in heads)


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
    """μ(O; θ_μ) of Multi-Head DDPG (paper §4.2.4, §4.3) over any subset of ``HEADS``.

    ``layout`` names the observation's slices (``observe.observation_layout``); every head
    but ``hold`` reads its force ``f_<head>`` there, ``hold`` mixes the zero vector. Those
    slices lie in the current observation, which leads the row: with a history the backbone
    (the weights, Eq. 15-17) reads the past observations too, the forces never do.

    ``logit_bound`` ``b > 0`` maps the logits ``z`` to ``b tanh(z / b)`` before the softmax, so
    no head's weight exceeds ``e^b / (e^b + (K - 1) e^-b)``; 0 leaves them as they are. It is
    a constant of the network, not a parameter: acting, evaluation and export all see it.
    """

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128),
                 heads: Sequence[str] = PAPER_HEADS, layout: dict[str, slice] | None = None,
                 logit_bound: float = 0.0):
        super().__init__()
        self.head_names = tuple(heads)
        self.logit_bound = float(logit_bound)
        layout = observation_layout(False, head_forces(self.head_names)) if layout is None \
            else layout
        self.backbone = nn.Sequential(*hidden_layers(obs_dim, hidden))
        # The behavioural heads, one scalar each, stacked as the rows of one linear layer.
        self.heads = nn.Linear(hidden[-1], len(self.head_names))
        self._paper = self.head_names == PAPER_HEADS
        columns, mask = [], []
        for name in self.head_names:
            if name == "hold":
                columns += [0, 0]
                mask.append(0.0)
            else:
                start = layout[f"f_{name}"].start
                columns += [start, start + 1]
                mask.append(1.0)
        self.register_buffer("_columns", torch.tensor(columns, dtype=torch.long),
                             persistent=False)
        self.register_buffer("_mask", torch.tensor(mask).unsqueeze(-1), persistent=False)
        self._has_hold = "hold" in self.head_names

    def head_forces(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, K, 2): the force of each head, read from the observation (F_hold = 0)."""
        if self._paper:  # the 6 contiguous floats of OBS_LAYOUT, as the paper's actor reads
            return observed_forces(obs)
        forces = obs[..., self._columns].reshape(*obs.shape[:-1], len(self.head_names), 2)
        return forces * self._mask if self._has_hold else forces

    def role_logits(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 15-16: (α̃, β̃, γ̃, ...) = heads(backbone(O)), as ``b tanh(· / b)`` under a
        logit bound ``b``."""
        logits = self.heads(self.backbone(obs))
        if self.logit_bound > 0:
            logits = self.logit_bound * torch.tanh(logits / self.logit_bound)
        return logits

    def role_weights(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 17: weights = softmax of the role logits."""
        return torch.softmax(self.role_logits(obs), dim=-1)

    def clip_to_range(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``action`` clipped per component to what ``Σ_k w_k F_k`` can take at ``obs``: a
        convex mix lies in the box between the least and the greatest of the head forces."""
        forces = self.head_forces(obs)
        return torch.minimum(torch.maximum(action, forces.amin(dim=-2)), forces.amax(dim=-2))

    def explained(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(a, weights (N, K), forces (N, K, 2))`` with ``a`` of Eq. 18/20."""
        weights = self.role_weights(obs)
        forces = self.head_forces(obs)
        action = torch.einsum("nk,nkd->nd", weights, forces)
        return action, weights, forces

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 20: ``a_cont = Σ_k w_k F_k`` (α F_goal + β F_coh + γ F_sep by default) (N, 2)."""
        weights = self.role_weights(obs)
        return (weights.unsqueeze(-1) * self.head_forces(obs)).sum(dim=-2)


class PlainActor(nn.Module):
    """Standard DDPG actor: 2x128 ReLU MLP -> tanh 2-D control vector (DESIGN §6)."""

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.body = nn.Sequential(nn.Sequential(*hidden_layers(obs_dim, hidden)),
                                  nn.Linear(hidden[-1], 2), nn.Tanh())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(obs)

    def clip_to_range(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``action`` clipped to the tanh output's range [-1, 1]."""
        return action.clamp(-1.0, 1.0)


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
