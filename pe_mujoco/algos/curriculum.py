"""The trainer's vector env across a curriculum (DESIGN §6, ``RunConfig.curriculum``).

The first ``run.curriculum_segments()`` training segments play the stage scenario, the rest
the run's own. Every segment already starts by resetting all envs from seeds of ``(seed,
segment)``, so rebuilding the env between two segments changes nothing else, and a run
resumed on either side of the switch replays the uninterrupted one exactly.
"""

from __future__ import annotations

from ..config import Scenario
from ..envs.vector_env import PursuitEvasionVectorEnv
from .run_config import RunConfig


class CurriculumEnvs:
    """Holds the training env; ``for_segment`` rebuilds it when the stage begins or ends."""

    def __init__(self, run: RunConfig):
        self.run = run
        self.env: PursuitEvasionVectorEnv | None = None
        self.on_stage = False

    def scenario_of(self, segment: int) -> Scenario:
        """The scenario training segment ``segment`` plays."""
        if segment < self.run.curriculum_segments():
            return self.run.curriculum_scenario()
        return self.run.scenario_value()

    def for_segment(self, segment: int) -> PursuitEvasionVectorEnv:
        """The env of training segment ``segment`` (the same object while the stage holds)."""
        on_stage = segment < self.run.curriculum_segments()
        if self.env is None or on_stage != self.on_stage:
            self.close()
            self.env = PursuitEvasionVectorEnv(self.run.num_envs, self.scenario_of(segment),
                                               backend=self.run.backend,
                                               autoreset_mode="SameStep",
                                               **self.run.backend_options)
            self.on_stage = on_stage
        return self.env

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None
