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

Specs: observation ``{"pursuers": (P, 53) float32 (DESIGN §3; wider with the scenario's
opt-in memory, extra forces and history), "state": (3(P+E)+1,) float32}``, action ``(P,)``
int64 in {0..4} (Table 1 order), reward ``(P,)`` float32 per pursuer (Eq. 6; the team reward
is its sum), discount scalar in [0, 1].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from dm_control.rl import control
from dm_env import specs

from ..config import Scenario
from ..grid.game import validate_actions
from ..observe import ObservationHistory, Observer, global_state, state_dim
from .backends import Backend
from .core import GameFront, observation_bounds
from .game_world import GameWorld, GridPhysics


class PursuitEvasionTask(control.Task):
    """The game of DESIGN §2-3 over a ``GameWorld`` physics; see the module docstring."""

    def __init__(self, scenario: Scenario, seed: int | None = None):
        self.scenario = sc = scenario
        self.start_state: dict | None = None
        self._seed = seed
        self._observer = Observer(1, sc.n_pursuers, sc.r_s, sc.r_rep, sc.memory,
                                  sc.extra_forces)
        self._history = (ObservationHistory(1, sc.n_pursuers, self._observer.obs.shape[-1],
                                            sc.history) if sc.history else None)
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
                                           sensed.occ, sensed.seen, sensed.noise, t=t,
                                           own=sensed.own)
        if self._history is not None:
            local = self._history.push(local, t)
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
