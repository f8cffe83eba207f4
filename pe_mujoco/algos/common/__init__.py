"""Machinery shared by every algorithm: interface, replay buffer, noise, networks, Polyak."""

from .buffer import ReplayBuffer
from .learner import ActOutput, EnvSpec, Learner, Transition
from .nets import mlp, polyak_update
from .noise import GaussianNoise, OrnsteinUhlenbeckNoise

__all__ = ["ActOutput", "EnvSpec", "GaussianNoise", "Learner", "OrnsteinUhlenbeckNoise",
           "ReplayBuffer", "Transition", "mlp", "polyak_update"]
