"""The one ``record`` path of the off-policy learners (DDPG, Multi-Head DDPG, DQN).

Per vector-env step: store the B x P per-pursuer samples, then, once the buffer holds
``learning_starts`` samples, ``updates_per_step`` gradient steps (DESIGN §6: one per env
step). An algorithm module supplies only its networks, ``act`` and ``update``.
"""

from __future__ import annotations

from .buffer import ReplayBuffer
from .learner import Transition
from .persistence import Persistent


class OffPolicyLearner(Persistent):
    """Replay, counters and the record loop; subclasses define ``update``."""

    buffer: ReplayBuffer
    learning_starts: int
    updates_per_step: int

    def __init__(self) -> None:
        self.env_steps = 0
        self.updates = 0

    def on_record(self, transition: Transition) -> None:
        """Hook before the samples are stored (e.g. restart the exploration noise of the
        envs that ended)."""

    def record(self, transition: Transition) -> dict[str, float]:
        """Store the samples; the last update's losses once the buffer is warm, else {}."""
        self.on_record(transition)
        samples = transition.per_pursuer()
        self.buffer.add(**{k: samples[k] for k in self.buffer.data})
        self.env_steps += transition.obs.shape[0]
        if len(self.buffer) < self.learning_starts:
            return {}
        losses: dict[str, float] = {}
        for _ in range(self.updates_per_step):
            losses = self.update()
        return losses

    def update(self) -> dict[str, float]:
        raise NotImplementedError
