"""Exploration noise added to continuous actions (Eq. 21): Gaussian or Ornstein-Uhlenbeck.

A process is sized by the actions it perturbs at each call, so one object serves any number
of envs and pursuers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .seeding import RandomStream


class GaussianNoise:
    """``N(0, σ²)`` per action component, from its own seeded stream."""

    def __init__(self, sigma: float, seed: int):
        self.sigma = float(sigma)
        self.rng = RandomStream(seed)

    def __call__(self, shape: tuple[int, ...]) -> np.ndarray:
        return self.rng.normal(0.0, self.sigma, size=shape)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Gaussian noise has no memory to restart."""

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.load_state_dict(state["rng"])


class OrnsteinUhlenbeckNoise(GaussianNoise):
    """Temporally correlated noise ``x += θ(μ - x)dt + σ√dt N(0, 1)`` (Lillicrap et al.)."""

    def __init__(self, sigma: float, seed: int, theta: float = 0.15, dt: float = 1.0):
        super().__init__(sigma, seed)
        self.theta, self.dt = float(theta), float(dt)
        self.x = np.zeros(0)

    def __call__(self, shape: tuple[int, ...]) -> np.ndarray:
        if self.x.shape != tuple(shape):
            self.x = np.zeros(shape)
        dx = -self.theta * self.x * self.dt
        self.x = self.x + dx + self.sigma * np.sqrt(self.dt) * self.rng.normal(size=shape)
        return self.x.copy()

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Restart the process (for the envs in ``mask`` along axis 0, or all)."""
        if mask is None or self.x.ndim == 0 or not self.x.size:
            self.x[...] = 0.0
        else:
            self.x[np.asarray(mask)] = 0.0

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.state_dict(), "x": self.x.tolist(),
                "shape": list(self.x.shape)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        x = np.array(state["x"], np.float64).reshape([int(s) for s in state["shape"]])
        self.rng.load_state_dict(state["rng"])
        self.x = x
