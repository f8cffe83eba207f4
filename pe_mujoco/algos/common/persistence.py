"""Save and load driven by a list of parts, and the one optimiser factory.

A learner names its parts (``persistent``: networks, optimisers, buffer, noise, random
streams, anything with ``state_dict`` / ``load_state_dict``) and its integer ``counters``;
``state_dict`` walks both. Loading is all or nothing: when any part refuses its state, every
part is put back as it was, so a bad checkpoint never leaves a half-loaded learner.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from typing import Any

import torch
from torch import nn


def adam(groups: Iterable[tuple[nn.Module, float]]) -> torch.optim.Adam:
    """Adam over ``(module, learning rate)`` groups (Table 2's optimiser for every learner).

    The fused kernel is several times faster than the per-tensor loop for these small MLPs
    on a CPU."""
    return torch.optim.Adam([{"params": list(m.parameters()), "lr": lr} for m, lr in groups],
                            fused=True)


def adam_step(opt: torch.optim.Adam) -> None:
    """``opt.step()`` of an ``adam`` optimiser, as one call of the same fused kernel.

    ``Optimizer.step`` spends most of its time in Python around that kernel for these small
    MLPs; this does what its fused branch does (count the step, then ``torch._fused_adam_``)
    on the optimiser's own state, so ``opt.state_dict()`` stays what it is. The first step
    (state not created yet) and any non-default option go through ``opt.step()``."""
    groups = opt.param_groups
    if any(p.grad is not None and p not in opt.state for g in groups for p in g["params"]):
        opt.step()
        return
    # Every group is checked before any is stepped: a fallback after a kernel call would
    # step the groups already done a second time.
    if any(g["amsgrad"] or g["weight_decay"] or g["maximize"]
           or g.get("decoupled_weight_decay") or not g["fused"] for g in groups):
        opt.step()
        return
    for group in groups:
        params = [p for p in group["params"] if p.grad is not None]
        if not params:
            continue
        states = [opt.state[p] for p in params]
        steps = [s["step"] for s in states]
        torch._foreach_add_(steps, 1)
        beta1, beta2 = group["betas"]
        torch._fused_adam_(params, [p.grad for p in params], [s["exp_avg"] for s in states],
                           [s["exp_avg_sq"] for s in states], [], steps, amsgrad=False,
                           lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0,
                           eps=group["eps"], maximize=False, grad_scale=None, found_inf=None)


class Persistent:
    """``state_dict`` / ``load_state_dict`` over the parts named in ``persistent``."""

    name = "learner"
    persistent: tuple[str, ...] = ()
    counters: tuple[str, ...] = ("env_steps", "updates")

    def state_dict(self) -> dict[str, Any]:
        """Every part's state plus the counters (tensors and plain values only)."""
        state: dict[str, Any] = {part: getattr(self, part).state_dict()
                                 for part in self.persistent}
        state.update({c: int(getattr(self, c)) for c in self.counters})
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore every part and counter, or none of them."""
        missing = sorted((set(self.persistent) | set(self.counters)) - set(state))
        if missing:
            raise KeyError(f"{self.name} state is missing {missing}")
        backup = copy.deepcopy(self.state_dict())
        try:
            self._load(state)
        except BaseException:
            self._load(backup)
            raise

    def _load(self, state: dict[str, Any]) -> None:
        for part in self.persistent:
            getattr(self, part).load_state_dict(state[part])
        for c in self.counters:
            setattr(self, c, int(state[c]))
