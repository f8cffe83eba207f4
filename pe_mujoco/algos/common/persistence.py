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

from .nets import flat_views


def adam(groups: Iterable[tuple[nn.Module, float]]) -> torch.optim.Adam:
    """Adam over ``(module, learning rate)`` groups (Table 2's optimiser for every learner).

    The fused kernel is several times faster than the per-tensor loop for these small MLPs
    on a CPU."""
    return torch.optim.Adam([{"params": list(m.parameters()), "lr": lr} for m, lr in groups],
                            fused=True)


class FlatAdam:
    """The fused Adam step of an ``adam`` optimiser over one flat module, as one kernel call.

    ``Optimizer.step`` spends most of its time in Python and per-tensor work around the
    fused kernel for these small MLPs. Here the parameters are views of one flat tensor
    (``nets.flatten_parameters``), their gradients views of ``grads``, and the optimiser's
    own state is bound to views of one flat ``exp_avg``, one flat ``exp_avg_sq`` and one
    vector of steps (element i is parameter i's ``step``). A ``step`` is then one increment
    and one ``torch._fused_adam_`` call on four tensors: elementwise, the math of
    ``opt.step()`` on each parameter. ``opt.state_dict()`` keeps its layout (and stays empty
    until a first step), ``opt.step()`` still works on the bound state, and a loaded state is
    bound again (its moments and steps copied in) on the next ``step``. The optimiser must
    have one plain fused group."""

    def __init__(self, opt: torch.optim.Adam, params: torch.Tensor, grads: torch.Tensor):
        (group,) = opt.param_groups
        if group["amsgrad"] or group["weight_decay"] or group["maximize"] \
                or group.get("decoupled_weight_decay") or not group["fused"]:
            raise ValueError("FlatAdam needs a plain fused Adam (no amsgrad, weight decay, "
                             "maximize)")
        members = group["params"]
        if sum(p.numel() for p in members) != params.numel() or grads.shape != params.shape:
            raise ValueError("FlatAdam: the flat parameters and gradients do not cover the "
                             "group")
        if any(p.data_ptr() != v.data_ptr() for p, v in zip(members, flat_views(members, params),
                                                             strict=True)):
            raise ValueError("FlatAdam: the parameters are not the flat tensor's views, "
                             "in order")
        self.opt, self.group, self.members = opt, group, members
        self.params, self.grads = params, grads
        self.exp_avg, self.exp_avg_sq = torch.zeros_like(params), torch.zeros_like(params)
        self._moments = list(zip(flat_views(members, self.exp_avg),
                                 flat_views(members, self.exp_avg_sq), strict=True))
        self.steps = torch.zeros(len(members))
        # Bound on the first step, so an optimiser that never stepped saves no state, as
        # Adam's own; a loaded state is bound again on the step after it.
        self.bound = False
        opt.register_load_state_dict_post_hook(lambda _opt: setattr(self, "bound", False))

    def bind(self) -> None:
        """Point the optimiser's state at the flat tensors, taking over what it holds."""
        for i, (p, (m, v)) in enumerate(zip(self.members, self._moments, strict=True)):
            state = self.opt.state.get(p)
            if state:
                m.copy_(state["exp_avg"])
                v.copy_(state["exp_avg_sq"])
                self.steps[i] = state["step"]
            else:
                m.zero_()
                v.zero_()
                self.steps[i] = 0.0
            self.opt.state[p] = {"step": self.steps[i], "exp_avg": m, "exp_avg_sq": v}
        if not bool((self.steps == self.steps[0]).all()):
            raise ValueError(f"FlatAdam: the parameters' step counts differ "
                             f"({self.steps.tolist()}); one flat step needs them equal")
        self.bound = True

    def step(self) -> None:
        """``opt.step()`` on the flat gradients ``grads``."""
        if not self.bound:
            self.bind()
        g = self.group
        self.steps.add_(1.0)
        beta1, beta2 = g["betas"]
        torch._fused_adam_([self.params], [self.grads], [self.exp_avg], [self.exp_avg_sq], [],
                           [self.steps[0]], amsgrad=False, lr=g["lr"], beta1=beta1,
                           beta2=beta2, weight_decay=0.0, eps=g["eps"], maximize=False,
                           grad_scale=None, found_inf=None)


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
