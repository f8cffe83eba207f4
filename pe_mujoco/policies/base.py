"""The policy interface every evaluator, tracer and renderer uses."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """Maps pursuer observations (N, 53) to discrete moves (N,) in Table 1 order.

    ``state`` is the global state (N, S) of each observation's env, for policies that want it
    (none of the decentralised actors do; critics are not policies). ``explain`` returns the
    role weights (N, 3) α β γ and forces (N, 3, 2) behind the last actions, or None.
    """

    name: str

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray: ...

    def explain(self, obs: np.ndarray) -> dict[str, np.ndarray] | None: ...
