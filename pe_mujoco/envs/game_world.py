"""The game as a dm_control physics sees it: ``GameWorld`` (one game's cells, the next grid
step's move, the referee's record of the last one) and ``GridPhysics``, the grid backend's
``control.Physics``. Both the dm_control front and the arena physics build on it, so neither
imports the other.
"""

from __future__ import annotations

import numpy as np
from dm_control.rl import control

from ..grid.game import GameStateError, StepOutcome
from ..grid.rules import STAY
from ..physics.config import PhysicsConfig
from .backends import Backend

# Seconds per grid step on the grid backend: the arena's default T (DESIGN §5).
GRID_STEP_SECONDS = PhysicsConfig().step_duration


class GameWorld:
    """What the task asks of a physics, on either backend: one game's cells, the move the
    next grid step plays, and what the referee decided in the last one."""

    backend: Backend
    substeps: int  # physics steps the environment asks for per grid step

    def _bind(self, backend: Backend) -> None:
        if backend.num_envs != 1:
            raise ValueError(f"a dm_control physics holds one game; the backend has "
                             f"num_envs={backend.num_envs}")
        self.backend = backend
        self._moves = np.full((1, backend.scenario.n_pursuers), STAY, np.int64)
        self._outcome: StepOutcome | None = None

    def start_episode(self, seed: int | None, start_state: dict | None) -> None:
        """New episode of the backend (referee placement, bodies at rest on their cells)."""
        self.backend.reset(seeds=[seed], options=[start_state])
        self._outcome = None

    def set_moves(self, moves: np.ndarray) -> None:
        """The joint Table 1 move (P,) that the next grid step plays."""
        self._moves[0] = moves

    def play_grid_step(self) -> None:
        self._outcome = self.backend.step(self._moves)

    @property
    def outcome(self) -> StepOutcome:
        """The referee's record of the last grid step (rewards, captures, episode end)."""
        if self._outcome is None:
            raise GameStateError("no grid step has been played since the episode started")
        return self._outcome

    def pursuer_cells(self) -> np.ndarray:
        return self.backend.pursuers[0]

    def evader_cells(self) -> np.ndarray:
        return self.backend.evaders[0]

    def evaders_alive(self) -> np.ndarray:
        return self.backend.alive[0]

    def occupancy(self) -> np.ndarray:
        return self.backend.occ[0]

    def steps_taken(self) -> int:
        return int(self.backend.t[0])

    def close(self) -> None:
        self.backend.close()


class GridPhysics(GameWorld, control.Physics):
    """The grid game as a dm_control ``Physics``: one ``step`` is one grid step."""

    substeps = 1

    def __init__(self, backend: Backend, step_seconds: float = GRID_STEP_SECONDS):
        self._bind(backend)
        self._step_seconds = float(step_seconds)

    def step(self, n_sub_steps: int = 1) -> None:
        if n_sub_steps != 1:
            raise ValueError(f"n_sub_steps must be 1 on the grid (a grid step cannot be "
                             f"split or repeated with one move), got {n_sub_steps}")
        self.play_grid_step()

    def time(self) -> float:
        return self.steps_taken() * self._step_seconds

    def timestep(self) -> float:
        return self._step_seconds

    # The task's initialize_episode places every body; there is nothing else to reset.
    def reset(self) -> None:
        pass

    def after_reset(self) -> None:
        pass
