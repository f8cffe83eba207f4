"""Backend ``"mujoco"``: the grid game played by bodies in a MuJoCo arena (DESIGN §5).

``MujocoBackend(scenario, num_envs, **options)`` implements the ``Backend`` protocol of
``pe_mujoco.envs.backends``; its options are the fields of ``PhysicsConfig``. The cell arrays
the fronts read (``pursuers``, ``evaders``, ``alive``, ``occ``, ``t``) are the referee's
(``GridGame``) arrays, kept equal to the cells the discretisation layer reads off the bodies.
Each environment owns one ``mujoco.MjModel`` / ``MjData`` pair (obstacles differ per env).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np

from ..config import ConfigError, Scenario
from ..grid.game import GridGame, StepOutcome
from ..sensing import EpisodeStreams, SensorHistory
from .arena import ArenaIndex, build_arena, compile_arena
from .config import PHYSICS_FIELDS, PhysicsConfig
from .controller import ArenaControl
from .diffdrive import drive_timing
from .discretise import fill_occupancy, settle_agents
from .frames import FrameTap
from .parallel import EnvPool, thread_count
from .physics_mode import PhysicsMode
from .profiles import REALISM_FIELDS
from .reserve_mode import ReserveMode

# Largest w * timestep of a position actuator (kp = m w^2) accepted; explicit limit is 2.
MAX_OMEGA_DT = 1.5


class MujocoBackend:
    """B arenas stepped grid step by grid step; see the module docstring."""

    OPTIONS: tuple[str, ...] = PHYSICS_FIELDS

    def __init__(self, scenario: Scenario, num_envs: int = 1, **options: Any):
        self.config = cfg = PhysicsConfig.from_options(**options)
        self.scenario = sc = scenario
        # Robots: the turn and drive windows of a move (an error when they do not fit).
        self.timing = None if cfg.body == "holonomic" else drive_timing(
            sc, cfg.substeps, cfg.timestep, cfg.conflicts)
        # w * timestep = settle * cells_per_step / substeps.
        least = math.ceil(cfg.settle * sc.evader_speed / MAX_OMEGA_DT)
        if cfg.body == "holonomic" and cfg.substeps < least:
            raise ConfigError(f"substeps must be >= {least} for settle={cfg.settle} and "
                              f"evader_speed={sc.evader_speed} (controller stability: "
                              f"settle * evader_speed / substeps <= {MAX_OMEGA_DT}), "
                              f"got {cfg.substeps}")
        self.game = game = GridGame(scenario, num_envs)
        self.num_envs = B = num_envs
        self.spec = build_arena(sc, cfg)
        base = compile_arena(self.spec)
        self.index = ArenaIndex.of(base, sc, cfg.body)
        # Discretisation reads per grid step: one per evader sub-move slice in physics mode.
        reads = sc.evader_speed if cfg.conflicts == "physics" else 1
        self.arenas = [ArenaControl(base if b == 0 else copy.deepcopy(base), self.index, cfg,
                                    (sc.width, sc.height), sc.max_steps, reads, self.timing)
                       for b in range(B)]
        # The fronts read the referee's arrays; they always equal the physics cells.
        self.pursuers, self.evaders, self.alive = game.pursuers, game.evaders, game.alive
        self.occ, self.t = game.occ, game.t
        P, N = sc.n_pursuers, sc.n_agents
        self.cells = np.zeros((B, N, 2), np.int64)
        # Scratch of the discretisation layer, one row per env (envs may run on any thread).
        self._snaps = np.ones((B, N), np.bool_)
        self._holds = np.ones((B, N), np.bool_)
        self._diag = {"max_snap_error": np.zeros(B, np.float64),
                      "cell_mismatch": np.zeros(B, np.int64)}
        self._n_pursuers = P
        self._pool = EnvPool(thread_count(cfg.threads, B))
        self._filmed = False  # a frame hook is set (set_frame_hook)
        self._mode = ReserveMode(self) if cfg.conflicts == "reserve" else PhysicsMode(self)
        imperfect_sensors = cfg.obs_delay or cfg.obs_noise or cfg.obs_dropout
        self.sensors = SensorHistory(cfg, game, B) if imperfect_sensors else None
        self._renderers: dict[int, Any] = {}
        self._followed: dict[int, int] = {}  # env -> evader of the follow camera

    # ------------------------------------------------------------ inspection
    @property
    def model(self) -> mujoco.MjModel | tuple[mujoco.MjModel, ...]:
        """The compiled arena (one per env when num_envs > 1)."""
        models = tuple(a.model for a in self.arenas)
        return models[0] if self.num_envs == 1 else models

    @property
    def data(self) -> mujoco.MjData | tuple[mujoco.MjData, ...]:
        """The live simulation state (one per env when num_envs > 1)."""
        datas = tuple(a.data for a in self.arenas)
        return datas[0] if self.num_envs == 1 else datas

    @property
    def threads(self) -> int:
        """Threads that step the arenas (``threads`` option resolved, at most ``num_envs``)."""
        return self._pool.n_threads

    # ----------------------------------------------------------------- reset
    def reset(self, seeds: Sequence[int | None] | None = None,
              envs: Sequence[int] | np.ndarray | None = None,
              options: Sequence[dict | None] | None = None) -> None:
        """New episodes (placement by the referee, DESIGN §2), bodies at rest on their cells."""
        game = self.game
        game.reset(seeds=seeds, envs=envs, options=options)
        idx = range(self.num_envs) if envs is None else np.asarray(envs, np.int64)
        P = self._n_pursuers
        for b in idx:
            b = int(b)
            self.cells[b, :P] = game.pursuers[b]
            self.cells[b, P:] = game.evaders[b]
            streams = (EpisodeStreams(game.spawn_episode_seed(b))
                       if self.arenas[b].randomised else None)
            self.arenas[b].place(self.cells[b], game.static_obstacles[b],
                                 game.dynamic_obstacles[b], streams)
            if self.sensors is not None:
                self.sensors.record(game, b, self.arenas[b].sensor_draws, fresh=True)
            for value in self._diag.values():
                value[b] = 0

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepOutcome:
        """One grid step of the ``active`` envs (default all) in the configured conflict mode."""
        if active is not None:
            active = np.asarray(active, np.bool_)
        for arena in self.arenas:
            arena.max_penetration = 0.0
        out = self._mode.step(self, actions, active)
        if self.sensors is not None:
            self.sensors.record_step(self.game, lambda b: self.arenas[b].sensor_draws, active,
                                     self.num_envs, actions)
        return out

    def sensed(self) -> SensorHistory | None:
        """What the pursuers' sensors read (DESIGN §5.1), or None when they are perfect."""
        return self.sensors

    def run_envs(self, step_env, envs) -> None:
        """``step_env(b)`` for every env of ``envs``, spread over the backend's threads.

        ``step_env`` may touch only env ``b``: its arena, its rows of the arrays and its
        scratch rows, so that the split over threads cannot change a result.
        """
        if self._filmed:  # GL contexts belong to the thread that made them
            for b in envs:
                step_env(int(b))
            return
        self._pool.run(step_env, envs)

    def settle_cells(self, envs, alive_before: np.ndarray, referee: bool = True) -> None:
        """Discretise every body of ``envs`` and keep the referee's cells equal to them.

        ``referee``: the referee decided the step (reserve mode), so a difference between
        its cells and the bodies' is a ``cell_mismatch``; in physics mode the bodies decide.
        """
        game, P = self.game, self._n_pursuers
        W, H = self.scenario.width, self.scenario.height
        margin = self.config.snap_margin
        snap_error, mismatch = self._diag["max_snap_error"], self._diag["cell_mismatch"]
        sigma = self.config.position_noise
        for b in envs:
            cells, arena = self.cells[b], self.arenas[b]
            positions = arena.positions
            if sigma:  # the localisation error of what the layer reads
                positions = positions + arena.sensor_draws.next_position_noise()
            snap_error[b], differ = settle_agents(
                positions, cells, alive_before[b], game.alive[b],
                game.pursuers[b], game.evaders[b], margin, W, H, self._snaps[b],
                self._holds[b])
            if differ:
                mismatch[b] += referee
                game.pursuers[b] = cells[:P]
                game.evaders[b] = cells[P:]
                self.rebuild_occupancy(b)

    def rebuild_occupancy(self, b: int) -> None:
        """Write env ``b``'s ``occ`` from its obstacles and live agents' cells."""
        game = self.game
        fill_occupancy(game.occ[b], game.static_obstacles[b], game.dynamic_obstacles[b],
                       game.pursuers[b], game.evaders[b], game.alive[b])

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per env, after the last step: ``contacts`` (active contacts), ``max_penetration``
        (m = cells, over the step), ``max_snap_error`` (body to cell centre, cells),
        ``cell_mismatch`` (steps this episode where physics cells differed from the
        referee's), ``mujoco_warnings`` (``data.warning`` counts this episode); with
        ``randomise`` on, ``level_<field>`` of every realism field (``levels``)."""
        diag = {key: value.copy() for key, value in self._diag.items()}
        diag["contacts"] = np.array([a.data.ncon for a in self.arenas], np.int64)
        diag["max_penetration"] = np.array([a.max_penetration for a in self.arenas])
        diag["mujoco_warnings"] = np.array([a.warnings() for a in self.arenas], np.int64)
        if self.config.randomise != "off":
            diag.update({f"level_{name}": value for name, value in self.levels().items()})
        return diag

    def levels(self) -> dict[str, np.ndarray]:
        """(B,) level of every realism field in each env's current episode: its
        ``randomise`` draw, else the configured value."""
        cfg = self.config
        return {name: np.array([cfg_value if a.levels is None else a.levels[name]
                                for a in self.arenas])
                for name, cfg_value in ((n, getattr(cfg, n)) for n in REALISM_FIELDS)}

    # ---------------------------------------------------------------- render
    def set_frame_hook(self, capture: Callable[[], None] | None, frames_per_step: int = 5,
                       env_index: int = 0) -> None:
        """Call ``capture()`` from inside every grid step of env ``env_index``, after
        substeps ``round(j * substeps / frames_per_step)``, j = 1 .. frames_per_step - 1
        (``physics.frames``); None removes the hook. The physics is unchanged by it. While
        a hook is set, the batch steps in the calling thread, where ``capture`` renders."""
        arena = self.arenas[env_index]
        arena.frames = (None if capture is None
                        else FrameTap(self.config.substeps, frames_per_step, capture))
        self._filmed = any(a.frames is not None for a in self.arenas)

    def render(self, env_index: int = 0, overlay: dict | None = None, **kwargs: Any
               ) -> np.ndarray:
        """RGB frame (height, width, 3) uint8 of env ``env_index`` (DESIGN §5 rendering).

        Keywords: ``camera``, ``width``, ``height``, ``quality`` (defaults from the config);
        ``camera="follow"`` tracks the live evader nearest the pursuers' centroid, kept
        until it is captured.
        """
        from .render import ArenaRenderer

        if not 0 <= env_index < self.num_envs:
            raise ValueError(f"env_index must be in [0, {self.num_envs}), got {env_index}")
        renderer = self._renderers.get(env_index)
        if renderer is None:
            renderer = ArenaRenderer(self.arenas[env_index], self.config)
            self._renderers[env_index] = renderer
        pursuers = self.arenas[env_index].positions[: self._n_pursuers]
        if kwargs.get("camera") == "follow":
            kwargs["look_at"] = self._followed_evader(env_index)
        return renderer.render(overlay=overlay, pursuer_xy=pursuers, **kwargs)

    def _followed_evader(self, b: int) -> np.ndarray:
        """Where the evader the follow camera tracks in env ``b`` is now."""
        P, alive = self._n_pursuers, self.game.alive[b]
        positions = self.arenas[b].positions
        held = self._followed.get(b)
        if held is None or (not alive[held] and alive.any()):
            gap = np.linalg.norm(positions[P:] - positions[:P].mean(axis=0), axis=1)
            held = int(np.argmin(np.where(alive, gap, np.inf))) if alive.any() else 0
            self._followed[b] = held
        return positions[P + held]

    def close(self) -> None:
        self._pool.close()
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
