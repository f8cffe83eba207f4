"""Multi-Head DDPG (paper §4.2-4.3, Algorithm 1; DESIGN §6).

DDPG (``ddpg``: centralised critic ``Q(s, O_i, a_i)``, Eq. 21-25, per-pursuer replay, Eq. 19
execution) with the paper's actor: Eq. 15-17 role weights from a shared backbone and one head
per behaviour, and the Eq. 18/20 mixture ``a = Σ_k w_k F_k`` of the forces stored in the
observation. The default heads are the paper's three, ``a = α F_goal + β F_coh + γ F_sep``;
``heads`` picks any subset of ``nets.HEADS`` (DESIGN §3.1), the softmax running over the
chosen ones. ``act`` also returns the weights (``extras["weights"]``) for the logs and traces.
With an observation history (Scenario field ``history``) the backbone, hence the weights, and
the critic read the whole stacked row, while the forces the weights mix stay those of the
current observation, so α, β, γ keep their meaning.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from ..observe import observation_layout
from ..validate import ConfigError, check_name_list
from .common.nets import HEADS, PAPER_HEADS, MultiHeadActor, head_forces
from .ddpg import DDPG, DDPGConfig


def check_heads(value: Any) -> tuple[str, ...]:
    """``--heads`` as a tuple: a non-empty list of distinct names from ``HEADS`` (a string is
    read as comma-separated names)."""
    if isinstance(value, str):
        value = tuple(v.strip() for v in value.split(",") if v.strip())
    return check_name_list("--heads", value, HEADS, allow_empty=False)


@dataclass(frozen=True)
class MHDDPGConfig(DDPGConfig):
    """Multi-Head DDPG hyperparameters: DDPG's fields and defaults (Table 2), plus the heads."""

    heads: tuple[str, ...] = PAPER_HEADS
    """Behaviour heads of the actor, comma-separated (goal,coh,sep,flank,search,hold,sep_p,herd);
    the paper's goal,coh,sep by default."""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "heads", check_heads(self.heads))

    def observation_fields(self) -> dict[str, Any]:
        """Scenario fields the heads need in the observation: their extra forces."""
        return {"extra_forces": head_forces(self.heads)}


class MultiHeadDDPG(DDPG):
    """Parameter-shared Multi-Head DDPG with a centralised critic (CTDE, paper §4.3)."""

    name = "mhddpg"

    def make_actor(self) -> nn.Module:
        """μ(O; θ_μ): shared backbone + one head per behaviour (Eq. 15-20)."""
        spec, heads = self.spec, self.cfg.heads
        missing = [f for f in head_forces(heads) if f not in spec.extra_forces]
        if missing:
            raise ConfigError(f"--heads {','.join(heads)} reads F_{', F_'.join(missing)}, which "
                              f"the observation does not carry; set the scenario field "
                              f"extra_forces to include {missing}")
        layout = observation_layout(spec.memory, spec.extra_forces, spec.history)
        return MultiHeadActor(spec.obs_dim, self.cfg.hidden, heads, layout)

    def _control(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Eq. 15-18/20: the continuous control vector of every pursuer, and its weights."""
        action, weights, _ = self.actor.explained(obs)
        return action, {"weights": weights}
