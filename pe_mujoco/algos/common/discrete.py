"""The noise-free policy of the discrete-move learners (PPO, DQN): the greedy move."""

from __future__ import annotations

import copy
from typing import TypeVar

import numpy as np
import torch
from torch import nn

from ...observe import OBS_DIM

T = TypeVar("T")


class GreedyPolicy:
    """Noise-free ``Policy``: argmax over a network's five outputs (the mode of PPO's
    categorical, DQN's greedy move), on a snapshot of the weights taken at creation."""

    def __init__(self, name: str, net: nn.Module):
        self.name = name
        self.net = copy.deepcopy(net).eval()

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] != OBS_DIM:
            raise ValueError(f"{self.name}: obs must have shape (N, {OBS_DIM}) (one row per "
                             f"pursuer), got {obs.shape}")
        with torch.inference_mode():
            scores = self.net(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)))
        return scores.argmax(dim=-1).numpy()

    def explain(self, obs: np.ndarray) -> None:
        """No role weights behind these moves (only the Multi-Head actor has them)."""
        return None
