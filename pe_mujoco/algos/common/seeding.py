"""Seeding: every random stream of a learner derives from its one run seed.

``child_seeds`` splits the run seed into independent streams (network init, replay
sampling, exploration), so adding a stream never shifts the others. ``RandomStream`` is a
numpy generator whose state saves as plain ints, so a checkpoint stays loadable with
``torch.load(weights_only=True)`` and a resumed run draws exactly what the uninterrupted one
would.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
import torch

T = TypeVar("T")


def child_seeds(seed: int, n: int) -> list[int]:
    """``n`` independent seeds derived from ``seed`` (numpy's ``SeedSequence``)."""
    return [int(s) for s in np.random.SeedSequence(int(seed)).generate_state(n)]


def seeded_init(seed: int, build: Callable[[], T]) -> T:
    """Build networks from ``seed`` without touching the caller's global torch RNG."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return build()


class RandomStream:
    """A seeded ``numpy.random.Generator`` (its methods are this object's) with a
    ``state_dict`` of plain ints."""

    def __init__(self, seed: int):
        self.generator = np.random.default_rng(int(seed))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["generator"], name)

    def state_dict(self) -> dict[str, int]:
        s = self.generator.bit_generator.state
        return {"state": int(s["state"]["state"]), "inc": int(s["state"]["inc"]),
                "has_uint32": int(s["has_uint32"]), "uinteger": int(s["uinteger"])}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.bit_generator.state = {
            "bit_generator": "PCG64",
            "state": {"state": int(state["state"]), "inc": int(state["inc"])},
            "has_uint32": int(state["has_uint32"]), "uinteger": int(state["uinteger"])}
