"""Random streams per observation row, for the policies that draw (``random``, the wander
headings of ``encircle`` and ``herd``).

A row is one pursuer of one episode. Its draws come from a SplitMix64 stream keyed by the
policy's seed, the episode's seed and the pursuer's index (numpy's ``SeedSequence`` mixes the
three), so an episode draws the same whatever the batch size and whichever row it plays in:
the evaluator announces each episode it starts (``base.start_episodes``). Rows no episode
was announced for are keyed by the policy's seed and their index alone.
"""

from __future__ import annotations

import numpy as np

_GAMMA = np.uint64(0x9E3779B97F4A7C15)  # SplitMix64's increment: the stream's counter step
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def _splitmix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's output function on a uint64 array (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


def _key(*words: int) -> np.uint64:
    return np.random.SeedSequence([int(w) for w in words]).generate_state(1, np.uint64)[0]


class RowStreams:
    """One stream per observation row: ``key`` names it, ``count`` is how many draws it has
    given."""

    def __init__(self, seed: int = 0):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        self.seed = int(seed)
        self.key = np.zeros(0, np.uint64)
        self.count = np.zeros(0, np.uint64)

    def __len__(self) -> int:
        return len(self.key)

    def fit(self, n: int) -> bool:
        """Hold exactly ``n`` rows. A batch of another size, that no episode was announced
        for, restarts every row from its index alone; returns whether that happened."""
        if len(self.key) == n:
            return False
        self.key = np.array([_key(self.seed, i) for i in range(n)], np.uint64)
        self.count = np.zeros(n, np.uint64)
        return True

    def reset(self, rows: np.ndarray, seeds: np.ndarray, agents: np.ndarray) -> None:
        """Rows ``rows`` start pursuer ``agents[i]`` of the episode of seed ``seeds[i]``
        (rows beyond the current ones are added, keyed by their index)."""
        rows = np.asarray(rows, np.int64)
        if len(rows) and rows.max() >= len(self.key):
            old, n = len(self.key), int(rows.max()) + 1
            self.key = np.concatenate(
                [self.key, np.array([_key(self.seed, i) for i in range(old, n)], np.uint64)])
            self.count = np.concatenate([self.count, np.zeros(n - old, np.uint64)])
        self.key[rows] = [_key(self.seed, s, a) for s, a in zip(seeds, agents, strict=True)]
        self.count[rows] = 0

    def draw(self, rows: np.ndarray, n: int | np.ndarray) -> np.ndarray:
        """One draw in ``0 .. n - 1`` for each row of ``rows`` (``n`` per row or shared),
        advancing those rows' streams; the modulo bias is below 2**-60."""
        rows = np.asarray(rows, np.int64)
        self.count[rows] += np.uint64(1)
        raw = _splitmix64(self.key[rows] + self.count[rows] * _GAMMA)
        return (raw % np.asarray(n, np.uint64)).astype(np.int64)
