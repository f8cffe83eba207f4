"""Per-environment counter-free random stream used inside the compiled rules.

Each environment owns one 64-bit SplitMix64 state, seeded at reset from that environment's
``numpy.random.Generator``. Because the stream is per environment (not per process), a batch
of B environments draws exactly what B single environments with the same seeds draw.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


@njit(cache=True, inline="always")
def next_u64(state: np.ndarray, b: int) -> np.uint64:
    """Advance environment ``b``'s SplitMix64 state and return 64 random bits."""
    s = state[b] + _GOLDEN
    state[b] = s
    z = (s ^ (s >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def randbelow(state: np.ndarray, b: int, n: int) -> int:
    """A uniform integer in [0, n) from environment ``b``'s stream (n >= 1)."""
    u = float(next_u64(state, b) >> _S11) * _INV53
    i = int(u * n)
    return i if i < n else n - 1
