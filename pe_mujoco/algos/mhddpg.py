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

Two opt-in aids against a mix that collapses early onto one head (DESIGN §6), both off by
default: ``head_entropy`` adds ``- c(t) H(w)`` to the Eq. 24 actor loss, the batch's mean
entropy of the Eq. 15-17 weights, with ``c(t) = head_entropy · max(0, 1 - t / N)`` after
``t`` updates (``N = head_entropy_updates``; ``N = 0`` keeps ``c`` constant); ``logit_bound``
``b`` squashes the logits to ``b tanh(z / b)`` before the softmax (``nets.MultiHeadActor``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from ..observe import observation_layout
from ..validate import ConfigError, check_int, check_name_list, check_number, flag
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
    head_entropy: float = 0.0
    """c: weight of the role-weight entropy bonus -c(t) H(w) in the actor loss (0: off)."""
    head_entropy_updates: int = 0
    """N: c(t) anneals linearly to 0 over the first N updates (0: constant c)."""
    logit_bound: float = 0.0
    """b: the head logits z become b tanh(z / b) before the softmax (0: off)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "heads", check_heads(self.heads))
        check_number(flag("head_entropy"), self.head_entropy, 0.0, 100.0)
        check_int(flag("head_entropy_updates"), self.head_entropy_updates, 0)
        check_number(flag("logit_bound"), self.logit_bound, 0.0, 100.0)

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
        return MultiHeadActor(spec.obs_dim, self.cfg.hidden, heads, layout,
                              logit_bound=self.cfg.logit_bound)

    def _control(self, obs: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Eq. 15-18/20: the continuous control vector of every pursuer, and its weights."""
        action, weights, _ = self.actor.explained(obs)
        return action, {"weights": weights}

    def entropy_coef(self, updates: int) -> float:
        """``c(t) = head_entropy · max(0, 1 - t / head_entropy_updates)`` after ``t`` updates
        (constant ``head_entropy`` when ``head_entropy_updates`` is 0)."""
        c, n = self.cfg.head_entropy, self.cfg.head_entropy_updates
        return c if n == 0 else c * max(0.0, 1.0 - updates / n)

    def actor_regulariser(self, obs: torch.Tensor
                          ) -> tuple[torch.Tensor, dict[str, float]] | None:
        """``- c(t) H(w)``, ``H(w) = -Σ_k w_k log w_k`` of the Eq. 15-17 weights, averaged
        over the batch; maximising it keeps the mix open. None once ``c(t) = 0``: the plain
        Eq. 24 loss."""
        c = self.entropy_coef(self.updates)
        if c <= 0:
            return None
        logits = self.actor.role_logits(obs)
        # log_softmax, not log(w): a weight that underflows to 0 gives 0, not 0 · -inf.
        entropy = -(torch.softmax(logits, dim=-1) * torch.log_softmax(logits, dim=-1)).sum(-1)
        entropy = entropy.mean()
        return -c * entropy, {"head_entropy": entropy.item()}

    def output_regulariser(self, saved: Any, n: int
                           ) -> tuple[torch.Tensor, float, dict[str, float]] | None:
        """``actor_regulariser`` for the hand-written passes, from the saved weights ``w`` and
        (bounded) logits ``z``: with ``H = -Σ_k w_k log w_k`` per row, the gradient of
        ``-c(t) mean H`` is ``(c / n) w_k (log w_k + H)`` on each logit."""
        c = self.entropy_coef(self.updates)
        if c <= 0:
            return None
        weights, logits = saved[0], saved[3]
        log_w = torch.log_softmax(logits, dim=-1)
        row = -(weights * log_w).sum(-1)
        entropy = float(row.mean())
        grad = weights * (log_w + row.unsqueeze(-1)) * (c / n)
        return grad, -c * entropy, {"head_entropy": entropy}
