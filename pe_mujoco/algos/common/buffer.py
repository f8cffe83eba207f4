"""Uniform replay buffer over named numpy fields (a ring of per-pursuer samples)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class ReplayBuffer:
    """Fixed-capacity ring buffer; ``fields`` maps a name to ``(shape, dtype)`` of one sample.

    Samples are drawn uniformly with the buffer's own seeded generator, so a resumed run draws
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
        self.rng = np.random.default_rng(seed)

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
                "rng": _rng_state_tensor(self.rng)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"buffer capacity mismatch: checkpoint {state['capacity']}, "
                             f"config {self.capacity}")
        self.size, self.pos = int(state["size"]), int(state["pos"])
        for k, v in state["data"].items():
            if k not in self.data:
                raise KeyError(f"checkpoint buffer has unknown field {k!r}")
            self.data[k][: self.size] = v.numpy()
        _set_rng_state(self.rng, state["rng"])


def _rng_state_tensor(rng: np.random.Generator) -> dict[str, Any]:
    """PCG64 state as plain ints (no pickled objects in checkpoints)."""
    s = rng.bit_generator.state
    return {"state": int(s["state"]["state"]), "inc": int(s["state"]["inc"]),
            "has_uint32": int(s["has_uint32"]), "uinteger": int(s["uinteger"])}


def _set_rng_state(rng: np.random.Generator, st: dict[str, Any]) -> None:
    rng.bit_generator.state = {"bit_generator": "PCG64",
                               "state": {"state": int(st["state"]), "inc": int(st["inc"])},
                               "has_uint32": int(st["has_uint32"]),
                               "uinteger": int(st["uinteger"])}
