"""Machinery shared by every algorithm: interface, replay, noise, networks, persistence,
seeding and the off-policy record path."""

from .buffer import ReplayBuffer
from .learner import ActOutput, EnvSpec, Learner, Transition
from .nets import mlp, polyak_update
from .noise import GaussianNoise, OrnsteinUhlenbeckNoise
from .off_policy import OffPolicyLearner
from .persistence import Persistent, adam
from .seeding import RandomStream, child_seeds, seeded_init

__all__ = ["ActOutput", "EnvSpec", "GaussianNoise", "Learner", "OffPolicyLearner",
           "OrnsteinUhlenbeckNoise", "Persistent", "RandomStream", "ReplayBuffer",
           "Transition", "adam", "child_seeds", "mlp", "polyak_update", "seeded_init"]
