"""Per-env episode accumulators of the trainer: returns, invalid moves, losses, role weights
and, with ``--shaping``, the learner's shaping terms.

Role weights are averaged twice: over all pursuer-steps, and over the steps where
an evader is within r_s (F_goal != 0). Without an evader in range α multiplies a zero force,
so the plain mean says little about pursuit.
"""

from __future__ import annotations

from collections import deque

import numpy as np

ROLE_NAMES = ("alpha", "beta", "gamma")
"""Log columns of the paper's three heads (goal, coh, sep)."""


def role_names(heads: tuple[str, ...] | None) -> tuple[str, ...]:
    """Log columns of the role weights: α β γ for the paper's heads, else ``w_<head>``."""
    if heads is None or tuple(heads) == ("goal", "coh", "sep"):
        return ROLE_NAMES
    return tuple(f"w_{h}" for h in heads)


class EpisodeStats:
    """Accumulates B envs' current episodes; ``finish(b, ...)`` returns env b's log row."""

    def __init__(self, num_envs: int, n_pursuers: int, window: int = 50,
                 heads: tuple[str, ...] | None = None, shaping: bool = False):
        self.B, self.P = num_envs, n_pursuers
        self.with_shaping = shaping
        self.names = role_names(heads)
        self.loss_sum: dict[str, float] = {}
        self.loss_n: dict[str, int] = {}
        self.recent_succ: deque[float] = deque(maxlen=window)
        self.recent_ret: deque[float] = deque(maxlen=window)
        self.restart()

    def restart(self) -> None:
        """Forget the episodes in flight (every env starts a new one)."""
        B, P = self.B, self.P
        self.returns = np.zeros((B, P))
        self.shaping = np.zeros(B)
        self.invalid = np.zeros(B, np.int64)
        self.w_sum = np.zeros((B, len(self.names)))
        self.w_n = np.zeros(B)
        self.w_in_sum = np.zeros((B, len(self.names)))
        self.w_in_n = np.zeros(B)
        self.loss_start = [self._loss_snapshot() for _ in range(B)]

    def _loss_snapshot(self) -> dict[str, tuple[float, int]]:
        return {k: (self.loss_sum[k], self.loss_n[k]) for k in self.loss_sum}

    def step(self, rewards: np.ndarray, invalid: np.ndarray, losses: dict[str, float],
             weights: np.ndarray | None, in_range: np.ndarray,
             shaping: np.ndarray | None = None) -> None:
        """One env step: rewards (B, P), invalid (B, P), weights (B, P, K), in_range (B, P),
        the learner's shaping terms (B, P) when shaping is on."""
        self.returns += rewards
        if shaping is not None:
            self.shaping += shaping.sum(axis=1)
        self.invalid += invalid.sum(axis=1)
        for k, v in losses.items():
            self.loss_sum[k] = self.loss_sum.get(k, 0.0) + float(v)
            self.loss_n[k] = self.loss_n.get(k, 0) + 1
        if weights is not None:
            w = np.asarray(weights, np.float64)
            self.w_sum += w.sum(axis=1)
            self.w_n += self.P
            self.w_in_sum += (w * in_range[..., None]).sum(axis=1)
            self.w_in_n += in_range.sum(axis=1)

    def finish(self, b: int, success: bool, steps: int) -> dict[str, float | int | bool]:
        """The row of env b's ended episode, then reset its accumulators."""
        team = float(self.returns[b].sum())
        row: dict[str, float | int | bool] = {
            "return": team, "avg_reward": team / self.P, "success": success, "steps": steps,
            "invalid_moves": int(self.invalid[b])}
        if self.with_shaping:
            row["shaping"] = float(self.shaping[b])
        start = self.loss_start[b]
        for k in self.loss_sum:
            s0, n0 = start.get(k, (0.0, 0))
            n = self.loss_n[k] - n0
            row[k] = (self.loss_sum[k] - s0) / n if n else float("nan")
        if self.w_n[b]:
            nan = float("nan")
            for i, name in enumerate(self.names):
                row[name] = self.w_sum[b, i] / self.w_n[b]
                row[f"{name}_in_range"] = (self.w_in_sum[b, i] / self.w_in_n[b]
                                           if self.w_in_n[b] else nan)
            row["in_range_fraction"] = self.w_in_n[b] / self.w_n[b]
        self.recent_succ.append(float(success))
        self.recent_ret.append(team)
        self.returns[b] = 0.0
        self.shaping[b] = 0.0
        self.invalid[b] = 0
        self.w_sum[b] = self.w_in_sum[b] = 0.0
        self.w_n[b] = self.w_in_n[b] = 0.0
        self.loss_start[b] = self._loss_snapshot()
        return row

    def recent_success(self) -> float:
        return float(np.mean(self.recent_succ)) if self.recent_succ else 0.0

    def recent_return(self) -> float:
        return float(np.mean(self.recent_ret)) if self.recent_ret else 0.0
