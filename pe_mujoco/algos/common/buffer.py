"""Uniform replay buffer over named numpy fields (a ring of per-pursuer samples).

Field names are the one vocabulary of every learner: ``obs``, ``state``, ``action``,
``reward``, ``next_obs``, ``next_state``, ``terminated`` (a learner stores the ones it uses).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from .seeding import RandomStream


class ReplayBuffer:
    """Fixed-capacity ring buffer; ``fields`` maps a name to ``(shape, dtype)`` of one sample.

    Samples are drawn uniformly with the buffer's own seeded stream, so a resumed run draws
    exactly what an uninterrupted one would.
    """

    def __init__(self, capacity: int, fields: dict[str, tuple[tuple[int, ...], Any]],
                 seed: int):
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.data = {k: np.zeros((self.capacity, *shape), dtype) for k, (shape, dtype)
                     in fields.items()}
        self.pos = 0
        self.size = 0
        self.rng = RandomStream(seed)

    def add(self, **batch: np.ndarray) -> None:
        """Append N samples (every field given, each with leading axis N)."""
        if set(batch) != set(self.data):
            raise KeyError(f"add() needs fields {sorted(self.data)}, got {sorted(batch)}")
        n = len(next(iter(batch.values())))
        idx = (self.pos + np.arange(n)) % self.capacity
        for k, v in batch.items():
            self.data[k][idx] = v
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        idx = self.rng.integers(0, self.size, size=batch_size)
        return {k: torch.as_tensor(v[idx]) for k, v in self.data.items()}

    def __len__(self) -> int:
        return self.size

    def state_dict(self) -> dict[str, Any]:
        """Only the filled part is saved (plain arrays: safe to load with weights_only)."""
        return {"data": {k: torch.as_tensor(v[: self.size]) for k, v in self.data.items()},
                "pos": self.pos, "size": self.size, "capacity": self.capacity,
                "rng": self.rng.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Check capacity, field names and every field's shape before anything is copied."""
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"buffer capacity mismatch: checkpoint {state['capacity']}, "
                             f"config {self.capacity}")
        size, pos, data = int(state["size"]), int(state["pos"]), state["data"]
        if not 0 <= size <= self.capacity or not 0 <= pos < self.capacity:
            raise ValueError(f"buffer size {size} / position {pos} do not fit capacity "
                             f"{self.capacity}")
        if set(data) != set(self.data):
            raise KeyError(f"buffer fields differ: checkpoint {sorted(data)}, "
                           f"learner {sorted(self.data)}")
        for k, v in data.items():
            expected = (size, *self.data[k].shape[1:])
            if tuple(v.shape) != expected:
                raise ValueError(f"buffer field {k!r} has shape {tuple(v.shape)}, "
                                 f"expected {expected}")
        for k, v in data.items():
            self.data[k][:size] = v.numpy()
        self.size, self.pos = size, pos
        self.rng.load_state_dict(state["rng"])
