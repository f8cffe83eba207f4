"""The dm_control front: ``pe_mujoco.dm_env(scenario=..., backend=...)``.

The game is a ``dm_control.rl.control.Environment`` over a ``Physics`` and a ``Task``, as in
dm_control's suite. The physics answers physical questions about one game (cells, bodies,
time) and advances it one grid step at a time through the backend (referee, then the
``substeps`` MuJoCo steps on the arena); the task holds the game: Table 1 moves, the §3
observation, Eq. 6 rewards, episode ends, seeding and hand-built start states.

- ``backend="mujoco"``: ``env.physics`` is a real ``dm_control.mujoco.Physics``
  (``ArenaPhysics``) bound to the backend's own ``MjModel`` / ``MjData``, so
  ``physics.named.data.xpos["pursuer_0/agent"]``, ``physics.render(camera_id="top")`` and
  dm_control's viewer see the live arena::

      from dm_control import viewer
      import pe_mujoco
      from pe_mujoco.policies import make_heuristic

      env = pe_mujoco.dm_env(scenario="paper", backend="mujoco", seed=0)
      pursuit = make_heuristic("pursuit-only")
      viewer.launch(env, policy=lambda ts: pursuit.act(ts.observation["pursuers"]))

  (the viewer needs a display; it plays one grid step per T = 0.2 s of simulated time).
- ``backend="grid"``: there is no MuJoCo model, so ``env.physics`` is a small
  ``control.Physics`` over the grid game (``GridPhysics``: time = t * T); the same task runs
  on it, and everything but rendering and the viewer works alike.

Contract (as the gymnasium front, in dm_env's terms): ``TimeStep`` with ``FIRST`` / ``MID``
/ ``LAST``; all evaders captured ends the episode with discount 0 (termination), ``max_steps``
with discount 1 (truncation: bootstrap); a termination on the last allowed step is a
termination. A ``step`` on a fresh environment or after ``LAST`` starts a new episode. The
first episode uses ``seed``, later ones continue its stream. ``env.task.start_state`` (the
``options`` dict of a backend reset: ``pursuers``, ``evaders``, ...) fixes the start of every
following episode while it is set.

Specs: observation ``{"pursuers": (P, 53) float32 (DESIGN §3), "state": (3(P+E)+1,)
float32}``, action ``(P,)`` int64 in {0..4} (Table 1 order), reward ``(P,)`` float32 per
pursuer (Eq. 6; the team reward is its sum), discount scalar in [0, 1].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from dm_control.rl import control
from dm_env import specs

from ..config import Scenario
from ..grid.game import GameStateError, StepOutcome, validate_actions
from ..grid.rules import STAY
from ..observe import Observer, global_state, state_dim
from ..physics.config import PhysicsConfig
from .backends import Backend
from .core import GameFront, observation_bounds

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


class PursuitEvasionTask(control.Task):
    """The game of DESIGN §2-3 over a ``GameWorld`` physics; see the module docstring."""

    def __init__(self, scenario: Scenario, seed: int | None = None):
        self.scenario = sc = scenario
        self.start_state: dict | None = None
        self._seed = seed
        self._observer = Observer(1, sc.n_pursuers, sc.r_s, sc.r_rep, sc.memory,
                                  sc.extra_forces)
        P = sc.n_pursuers
        low, high = observation_bounds(sc)
        self._observation_spec = {
            "pursuers": specs.BoundedArray((P, low.size), np.float32, np.tile(low, (P, 1)),
                                           np.tile(high, (P, 1)), name="pursuers"),
            "state": specs.BoundedArray((state_dim(P, sc.n_evaders),), np.float32, 0.0, 1.0,
                                        name="state"),
        }
        self._action_spec = specs.BoundedArray((P,), np.int64, 0, 4, name="moves")
        self._reward_spec = specs.Array((P,), np.float32, name="agent_rewards")

    def initialize_episode(self, physics: GameWorld) -> None:
        seed, self._seed = self._seed, None
        physics.start_episode(seed, self.start_state)

    def before_step(self, action, physics: GameWorld) -> None:
        physics.set_moves(validate_actions(np.asarray(action), (self.scenario.n_pursuers,)))

    def get_observation(self, physics: GameWorld) -> dict[str, np.ndarray]:
        sc = self.scenario
        pursuers, evaders = physics.pursuer_cells()[None], physics.evader_cells()[None]
        alive = physics.evaders_alive()[None]
        sensed = physics.backend.sensed()
        t = np.array([physics.steps_taken()])
        if sensed is None:
            local = self._observer.observe(pursuers, evaders, alive, physics.occupancy()[None],
                                           t=t)
        else:  # imperfect sensors (DESIGN §5.1)
            local = self._observer.observe(sensed.pursuers, sensed.evaders, sensed.alive,
                                           sensed.occ, sensed.seen, sensed.noise, t=t)
        state = global_state(pursuers, evaders, alive, t,
                             sc.width, sc.height, sc.max_steps)
        return {"pursuers": local[0].copy(), "state": state[0]}

    def get_reward(self, physics: GameWorld) -> np.ndarray:
        return physics.outcome.rewards[0].astype(np.float32)

    def get_termination(self, physics: GameWorld) -> float | None:
        # The task's own limit, not the environment's time_limit: dm_control's limit would
        # give discount 1 to a capture on the last allowed step.
        outcome = physics.outcome
        if outcome.terminated[0]:
            return 0.0
        if outcome.truncated[0]:
            return 1.0
        return None

    def observation_spec(self, physics: GameWorld) -> dict[str, specs.BoundedArray]:
        return self._observation_spec

    def action_spec(self, physics: GameWorld) -> specs.BoundedArray:
        return self._action_spec

    def reward_spec(self) -> specs.Array:
        return self._reward_spec


class PursuitEvasionEnvironment(control.Environment):
    """``control.Environment`` of one game; one ``step`` is one grid step (T seconds)."""

    def __init__(self, physics: GameWorld, task: PursuitEvasionTask):
        super().__init__(physics, task, n_sub_steps=physics.substeps)

    @property
    def scenario(self) -> Scenario:
        return self.task.scenario

    @property
    def backend(self) -> Backend:
        """The backend object (``backend.model`` / ``backend.data`` on MuJoCo)."""
        return self.physics.backend

    def reward_spec(self) -> specs.Array:
        return self.task.reward_spec()

    def close(self) -> None:
        self.physics.close()


def dm_env(scenario: str | Scenario | dict | None = "paper", backend: str = "grid",
           seed: int | None = None, **kwargs: Any) -> PursuitEvasionEnvironment:
    """A ``dm_control.rl.control.Environment``; keywords: scenario fields, backend options."""
    front = GameFront.from_arguments(scenario, backend, 1, kwargs)
    if backend == "mujoco":
        from .dm_control_physics import ArenaPhysics

        physics: GameWorld = ArenaPhysics(front.backend)
    else:
        physics = GridPhysics(front.backend)
    return PursuitEvasionEnvironment(physics, PursuitEvasionTask(front.scenario, seed))
