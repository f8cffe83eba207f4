"""Noise-free policies over a trained actor (the ``Policy`` protocol of ``policies.base``).

The actor's continuous output is executed through the angular mapping of Eq. 19, exactly as
during training but without the exploration noise of Eq. 21.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from ...forces import angular_action
from ...observe import OBS_DIM
from .nets import MultiHeadActor


def _check_obs(obs: np.ndarray, who: str, obs_dim: int = OBS_DIM) -> torch.Tensor:
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1] != obs_dim:
        raise ValueError(f"{who}: obs must have shape (N, {obs_dim}) (one row per pursuer), "
                         f"got {obs.shape}")
    return torch.as_tensor(np.ascontiguousarray(obs, dtype=np.float32))


class ActorPolicy:
    """Deterministic ``μ(O)`` then Eq. 19; ``explain`` gives the role weights and forces
    (Multi-Head). ``observation_fields`` are the scenario fields (memory, extra_forces,
    history) of the observation the actor reads; evaluators set them on the scenario they
    play."""

    def __init__(self, name: str, actor: nn.Module, stay_norm: float = 1e-8,
                 obs_dim: int = OBS_DIM, observation_fields: dict[str, Any] | None = None):
        self.name = name
        self.actor = actor.eval()
        self.stay_norm = float(stay_norm)
        self.obs_dim = int(obs_dim)
        self.observation_fields = dict(observation_fields or {})

    @property
    def heads(self) -> tuple[str, ...] | None:
        """The Multi-Head actor's head names, in weight order; None for a plain actor."""
        return self.actor.head_names if isinstance(self.actor, MultiHeadActor) else None

    def control(self, obs: np.ndarray) -> np.ndarray:
        """The continuous control vectors ``a`` (N, 2) before Eq. 19."""
        with torch.inference_mode():
            return self.actor(_check_obs(obs, self.name, self.obs_dim)).double().numpy()

    def act(self, obs: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        return angular_action(self.control(obs), self.stay_norm)

    def explain(self, obs: np.ndarray) -> dict[str, np.ndarray] | None:
        """``weights`` (N, K), ``forces`` (N, K, 2) and ``action`` (N, 2) of the K heads
        named by ``heads`` (α β γ of F_goal F_coh F_sep by default), or None."""
        if not isinstance(self.actor, MultiHeadActor):
            return None
        x = _check_obs(obs, self.name, self.obs_dim)
        with torch.inference_mode():
            _, weights, forces = self.actor.explained(x)
            # The action ``act`` maps, bit for bit: einsum and the forward pass's sum may
            # differ in the last float, which flips Eq. 19 at a sector edge or at stay_norm.
            action = self.actor(x)
        return {"weights": weights.double().numpy(), "forces": forces.double().numpy(),
                "action": action.double().numpy(), "heads": self.actor.head_names}
