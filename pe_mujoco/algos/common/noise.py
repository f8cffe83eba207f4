"""Exploration noise added to continuous actions (Eq. 21): Gaussian or Ornstein-Uhlenbeck."""

from __future__ import annotations

import numpy as np


class GaussianNoise:
    """``N(0, σ²)`` per action component, from its own seeded generator."""

    def __init__(self, shape: tuple[int, ...], sigma: float, seed: int):
        self.shape, self.sigma = shape, float(sigma)
        self.rng = np.random.default_rng(seed)

    def __call__(self) -> np.ndarray:
        return self.rng.normal(0.0, self.sigma, size=self.shape)

    def reset(self, mask: np.ndarray | None = None) -> None:
        pass

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]


class OrnsteinUhlenbeckNoise(GaussianNoise):
    """Temporally correlated noise ``x += θ(μ - x)dt + σ√dt N(0, 1)`` (Lillicrap et al.)."""

    def __init__(self, shape: tuple[int, ...], sigma: float, seed: int, theta: float = 0.15,
                 dt: float = 1.0):
        super().__init__(shape, sigma, seed)
        self.theta, self.dt = float(theta), float(dt)
        self.x = np.zeros(shape)

    def __call__(self) -> np.ndarray:
        dx = -self.theta * self.x * self.dt
        self.x = self.x + dx + self.sigma * np.sqrt(self.dt) * self.rng.normal(size=self.shape)
        return self.x.copy()

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Restart the process (for the envs in ``mask`` along axis 0, or all)."""
        if mask is None:
            self.x[:] = 0.0
        else:
            self.x[np.asarray(mask)] = 0.0

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "x": self.x.copy()}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.x = np.array(state["x"])
