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
