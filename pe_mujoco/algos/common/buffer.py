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
    exactly what an uninterrupted one would. When every field is float32 (DDPG, Multi-Head
    DDPG) the fields are column blocks of one ``(capacity, width)`` store, in the order given,
    so that ``sample`` is one gather into a reused batch; ``data[name]`` is then a view of its
    block and the checkpoint format (one array per field) is unchanged. ``spare`` appends
    named float32 columns after the fields, never stored or saved, that each batch carries
    for the learner to write into: with ``span`` a network's input can be a block of the
    batch (e.g. ``[s', O', a']`` with ``a'`` written in) instead of a concatenated copy.
    """

    def __init__(self, capacity: int, fields: dict[str, tuple[tuple[int, ...], Any]],
                 seed: int, spare: dict[str, int] | None = None):
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        spare = dict(spare or {})
        if spare and not all(np.dtype(dtype) == np.float32 for _, dtype in fields.values()):
            raise ValueError("spare columns need every field float32 (one store)")
        if set(spare) & set(fields) or any(int(w) < 1 for w in spare.values()):
            raise ValueError(f"spare columns {spare} must be new names of width >= 1")
        self.capacity = int(capacity)
        self._store: torch.Tensor | None = None
        self._batch: torch.Tensor | None = None
        self._views: dict[str, torch.Tensor] = {}
        if all(np.dtype(dtype) == np.float32 for _, dtype in fields.values()):
            widths = {k: int(np.prod(shape, dtype=np.int64)) for k, (shape, _) in fields.items()}
            store = np.zeros((self.capacity, sum(widths.values()) + sum(spare.values())),
                             np.float32)
            self._store = torch.from_numpy(store)
            self.data, self._columns, start = {}, {}, 0
            for k, (shape, _) in fields.items():
                self._columns[k] = (start, start + widths[k], tuple(shape))
                self.data[k] = store[:, start:start + widths[k]].reshape(self.capacity, *shape)
                start += widths[k]
            for k, width in spare.items():
                self._columns[k] = (start, start + int(width), (int(width),))
                start += int(width)
        else:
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
        """``batch_size`` uniform draws. With the one float32 store the tensors are views of a
        batch that the next ``sample`` overwrites: use them before drawing again."""
        idx = self.rng.integers(0, self.size, size=batch_size)
        if self._store is None:
            return {k: torch.as_tensor(v[idx]) for k, v in self.data.items()}
        if self._batch is None or self._batch.shape[0] != batch_size:
            self._batch = batch = self._store.new_empty((batch_size, self._store.shape[1]))
            self._views = {k: batch[:, start:stop].view(batch_size, *shape)
                           for k, (start, stop, shape) in self._columns.items()}
            self._spans: dict[tuple[str, str], torch.Tensor] = {}
        torch.index_select(self._store, 0, torch.from_numpy(idx), out=self._batch)
        return dict(self._views)

    def span(self, first: str, last: str) -> torch.Tensor:
        """The columns of the last batch from field ``first`` through ``last`` (in the store's
        order, spare columns included), as one (batch, width) view."""
        if self._batch is None:
            raise RuntimeError("span() needs a sample() first (and the one float32 store)")
        view = self._spans.get((first, last))
        if view is None:  # the batch is reused, so is the view
            start, stop = self._columns[first][0], self._columns[last][1]
            if stop <= start:
                raise ValueError(f"span({first!r}, {last!r}): {last!r} comes before {first!r}")
            view = self._spans[first, last] = self._batch[:, start:stop]
        return view

    def __len__(self) -> int:
        return self.size

    def state_dict(self) -> dict[str, Any]:
        """Only the filled part is saved (plain arrays: safe to load with weights_only)."""
        # A copy per field: a view of the shared store would save the whole store with it.
        return {"data": {k: torch.from_numpy(np.ascontiguousarray(v[: self.size]))
                         for k, v in self.data.items()},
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
