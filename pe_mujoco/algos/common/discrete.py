"""The noise-free policy of the discrete-move learners (PPO, DQN): the greedy move."""

from __future__ import annotations

import copy
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

from ...observe import OBS_DIM

T = TypeVar("T")


class GreedyPolicy:
    """Noise-free ``Policy``: argmax over a network's five outputs (the mode of PPO's
    categorical, DQN's greedy move), on a snapshot of the weights taken at creation."""

    def __init__(self, name: str, net: nn.Module, obs_dim: int = OBS_DIM,
                 observation_fields: dict[str, Any] | None = None):
        self.name = name
        self.net = copy.deepcopy(net).eval()
        self.obs_dim = int(obs_dim)
        # The scenario fields (memory, extra_forces, history) of the observation it was
        # trained on.
        self.observation_fields = dict(observation_fields or {})

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(f"{self.name}: obs must have shape (N, {self.obs_dim}) (one row "
                             f"per pursuer), got {obs.shape}")
        with torch.inference_mode():
            scores = self.net(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)))
        return scores.argmax(dim=-1).numpy()

    def explain(self, obs: np.ndarray) -> None:
        """No role weights behind these moves (only the Multi-Head actor has them)."""
        return None
