"""Small network helpers: the 2x128 ReLU MLP of Table 2 and the Polyak update (Eq. 25)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int] = (128, 128),
        out_activation: type[nn.Module] | None = None) -> nn.Sequential:
    """``in -> hidden... (ReLU) -> out`` with an optional output activation."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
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
