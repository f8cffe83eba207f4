"""Noise-free policies over a trained actor (the ``Policy`` protocol of ``policies.base``).

The actor's continuous output is executed through the angular mapping of Eq. 19, exactly as
during training but without the exploration noise of Eq. 21.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ...forces import angular_action
from ...observe import OBS_DIM
from .nets import MultiHeadActor


def _check_obs(obs: np.ndarray, who: str) -> torch.Tensor:
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1] != OBS_DIM:
        raise ValueError(f"{who}: obs must have shape (N, {OBS_DIM}) (one row per pursuer), "
                         f"got {obs.shape}")
    return torch.as_tensor(np.ascontiguousarray(obs, dtype=np.float32))


class ActorPolicy:
    """Deterministic ``μ(O)`` then Eq. 19; ``explain`` gives α β γ and forces (Multi-Head)."""

    def __init__(self, name: str, actor: nn.Module, stay_norm: float = 1e-8):
        self.name = name
        self.actor = actor.eval()
        self.stay_norm = float(stay_norm)

    def control(self, obs: np.ndarray) -> np.ndarray:
        """The continuous control vectors ``a`` (N, 2) before Eq. 19."""
        with torch.inference_mode():
            return self.actor(_check_obs(obs, self.name)).double().numpy()

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        return angular_action(self.control(obs), self.stay_norm)

    def explain(self, obs: np.ndarray) -> dict[str, np.ndarray] | None:
        """``weights`` (N, 3) α β γ, ``forces`` (N, 3, 2) and ``action`` (N, 2), or None."""
        if not isinstance(self.actor, MultiHeadActor):
            return None
        with torch.inference_mode():
            action, weights, forces = self.actor.explained(_check_obs(obs, self.name))
        return {"weights": weights.double().numpy(), "forces": forces.double().numpy(),
                "action": action.double().numpy()}
