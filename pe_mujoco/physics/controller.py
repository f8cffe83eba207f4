"""Cell-snapping controllers of one arena (DESIGN §5) and the substep schedule of a grid step.

Every agent's two position actuators aim at a cell centre (``qpos`` is the world coordinate,
see ``arena``); a move is a jump of the target by one cell, executed by the critically
damped actuator within the grid step. Wheeled robots (``body="diffdrive"``) get their wheel
speeds from ``diffdrive.DiffDrive`` before every substep, from the same target cells.
Dynamic obstacles are mocap bodies whose position is interpolated every substep.

With realism on (DESIGN §5.1) the arena keeps a substep clock and a queue of timed events:
targets that reach the actuators ``command_latency`` substeps after they were set, and
random kicks. Stepping runs from event to event, so events cost no per-substep Python.
"""

from __future__ import annotations

import dataclasses
import heapq

import mujoco
import numpy as np

from ..config import ConfigError
from ..sensing import EpisodeStreams, SensorDraws
from .arena import AGENT_BIT, ArenaIndex
from .config import PhysicsConfig
from .diffdrive import DiffDrive, DriveTiming, Robots, chassis_views, yaw_of
from .frames import FrameTap
from .profiles import REALISM_FIELDS, draw_levels
from .realism import BodyDraws, KickSchedule, NominalBodies, apply_bodies
from .robot_realism import NominalRobots, apply_robots

QVEL_PER_ROBOT = 8  # a free joint (6) and two wheel hinges


def phase_starts(n_phases: int, cfg: PhysicsConfig) -> np.ndarray:
    """Substep at which each referee phase gets its targets (reserve mode).

    Phases start ``phase_gap`` substeps apart: a body entering a cell always starts after the
    body leaving it. The gap shrinks (to 1) when needed so that the last phase still has
    60 % of the step to settle.
    """
    if cfg.substeps < n_phases:
        raise ConfigError(f"substeps must be >= {n_phases} (one per referee phase: pursuers, "
                          f"each evader sub-move, dynamic obstacles), got {cfg.substeps}")
    room = int(0.4 * cfg.substeps / max(1, n_phases - 1))
    gap = max(1, min(cfg.phase_gap, room))
    return np.arange(n_phases, dtype=np.int64) * gap


class ArenaControl:
    """One environment's ``MjModel``/``MjData`` with (N, 2) views of agents and obstacles."""

    def __init__(self, model: mujoco.MjModel, index: ArenaIndex, cfg: PhysicsConfig,
                 grid_size: tuple[int, int], max_steps: int = 100, reads_per_step: int = 1,
                 timing: DriveTiming | None = None):
        self.model = model
        self.grid_size = grid_size  # (W, H) cells
        self.data = mujoco.MjData(model)
        self.index = index
        self.monitor = cfg.monitor_substeps
        n = index.n_agents
        # ``applied``: the targets the actuators track; ``targets``: those the modes set.
        # They are one array unless commands arrive late.
        self.drive: DiffDrive | None = None
        if index.body == "holonomic":
            self.positions = self.data.qpos[: 2 * n].reshape(n, 2)  # world x, y of each agent
            self.velocities = self.data.qvel[: 2 * n].reshape(n, 2)
            self.applied = self.data.ctrl[: 2 * n].reshape(n, 2)
        else:  # robots: chassis x, y in qpos, wheel speeds in ctrl, target cells apart
            if timing is None:
                raise ValueError("a diffdrive arena needs its DriveTiming")
            self.positions, self.headings = chassis_views(self.data.qpos, n,
                                                          index.qpos_per_agent)
            self.velocities = chassis_views(self.data.qvel, n, QVEL_PER_ROBOT)[0]
            self.applied = np.zeros((n, 2))
            self.wheels = self.data.ctrl[: 2 * n].reshape(n, 2)
            self.drive = DiffDrive(Robots.of(model, index.names), timing, cfg.timestep)
        # ``late``: commands go through the event queue; ``latency``: this episode's delay.
        self.late = bool(cfg.command_latency)
        self.latency = cfg.command_latency
        self.targets = self.applied if not self.late else np.zeros((n, 2))
        self._sent = np.zeros((n, 2))  # the last targets queued for the actuators
        self.mocap = self.data.mocap_pos
        self.config = cfg
        self.randomised = cfg.realism_on
        self.pushes = cfg.push_rate > 0 and cfg.push_impulse > 0
        self.timed = self.late or self.pushes
        self.nominal = (NominalBodies(model, index.agent_bodies, index.colliders,
                                      index.world_colliders) if self.drive is None else
                        NominalRobots(model, index.agent_bodies, index.colliders,
                                      index.world_colliders, index.names))
        self.draws: BodyDraws | None = None
        self.levels: dict[str, float | int] | None = None  # this episode's, when randomised
        self.sensor_draws: SensorDraws | None = None
        self.kicks: KickSchedule | None = None
        self.max_steps, self.reads_per_step = max_steps, reads_per_step
        self.clock = 0  # substeps since the episode started
        # Targets on their way to the actuators: (substep they arrive, order, targets).
        self._events: list[tuple[int, int, np.ndarray]] = []
        self._seq = 0
        self._collide = {int(g): (int(model.geom_contype[g]), int(model.geom_conaffinity[g]))
                         for g in index.evader_geoms.ravel()}
        self._alpha = {int(g): float(model.geom_rgba[g, 3]) for g in index.evader_geoms.ravel()}
        self.max_penetration = 0.0
        self.frames: FrameTap | None = None  # a video's hook inside the grid step

    # -------------------------------------------------------------- episode
    def place(self, agents: np.ndarray, obstacles: np.ndarray, dynamic: np.ndarray,
              streams: EpisodeStreams | None = None) -> None:
        """Start an episode: bodies at rest on their cells, targets on them, obstacles set;
        with realism on, the episode's dynamics drawn from ``streams`` (at levels of its own
        with ``randomise="uniform"``)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if self.randomised:
            if streams is None:
                raise ValueError("a randomised arena needs the episode's streams")
            cfg, n = self.config, self.index.n_agents
            n_pursuers = n - len(self.index.evader_geoms)
            episode = cfg
            if cfg.randomise == "uniform":
                self.levels = draw_levels({name: getattr(cfg, name) for name in REALISM_FIELDS},
                                          streams["randomise"])
                episode = dataclasses.replace(cfg, **self.levels)
            self.draws = BodyDraws.draw(episode, n, n_pursuers, streams)
            # ``cfg``: what the arena varies (each varied quantity is written every episode).
            apply = apply_bodies if self.drive is None else apply_robots
            apply(m, d, self.nominal, cfg, self.draws)
            self.sensor_draws = SensorDraws(cfg, n, n_pursuers,
                                            self.reads_per_step * self.max_steps + 1,
                                            self.max_steps + 1, streams, episode)
            if self.pushes:
                self.kicks = KickSchedule(episode, self.nominal.bodies, self.max_steps,
                                          streams["pushes"])
            self.latency = episode.command_latency
        self.clock = 0
        if self.frames is not None:
            self.frames.position = 0
        self._events.clear()
        self.positions[:] = agents
        self.targets[:] = agents
        self.applied[:] = agents
        self._sent[:] = agents
        if self.drive is not None:
            self.drive.reset(self.positions, yaw_of(self.headings))
        if len(obstacles):
            m.geom_pos[self.index.static_geoms, :2] = obstacles
        if len(dynamic):
            self.mocap[self.index.dynamic_mocap, :2] = dynamic
        for e in range(len(self.index.evader_geoms)):
            self.show_evader(e, True)
        mujoco.mj_forward(m, d)
        self.max_penetration = 0.0

    def show_evader(self, e: int, visible: bool) -> None:
        """A captured evader leaves the grid: its geoms stop colliding with the agents, walls
        and obstacles and turn invisible (a robot keeps standing on the floor)."""
        m = self.model
        for g in self.index.evader_geoms[e]:
            g = int(g)
            contype, conaff = self._collide[g]
            if not visible:
                contype, conaff = contype & ~AGENT_BIT, conaff & ~AGENT_BIT
            m.geom_contype[g] = contype
            m.geom_conaffinity[g] = conaff
            m.geom_rgba[g, 3] = self._alpha[g] if visible else 0.0

    # ------------------------------------------------------------- stepping
    def advance(self, nstep: int) -> None:
        """Run ``nstep`` substeps with the current targets."""
        if nstep <= 0:
            return
        if self.timed:
            self._run(self.clock + nstep)
        else:
            self._step(nstep)
            self.clock += nstep

    def _step(self, nstep: int) -> None:
        """``nstep`` MuJoCo steps, tracking penetration after each (monitor) or after all;
        robots get their wheel speeds before each (the caller moves ``clock`` on)."""
        self._run_substeps(nstep)
        if not self.monitor:
            self._track_penetration()

    def _run_substeps(self, nstep: int) -> None:
        """``nstep`` MuJoCo steps, cut where a frame tap captures (the same physics calls in
        order); penetration after each only when monitoring."""
        tap = self.frames
        if tap is None:
            self._substeps(nstep, self.clock)
            return
        done = 0
        while done < nstep:
            k = min(nstep - done, tap.until_next())
            self._substeps(k, self.clock + done)
            done += k
            tap.advance(k)

    def _substeps(self, nstep: int, clock: int) -> None:
        """``nstep`` MuJoCo steps from substep ``clock``: wheel speeds before each for robots,
        penetration after each when monitoring."""
        m, d = self.model, self.data
        if self.drive is not None:
            for k in range(nstep):
                self.drive.command(clock + k, self.applied, self.positions, self.headings,
                                   self.wheels)
                mujoco.mj_step(m, d)
                if self.monitor:
                    self._track_penetration()
        elif self.monitor:
            for _ in range(nstep):
                mujoco.mj_step(m, d)
                self._track_penetration()
        else:
            mujoco.mj_step(m, d, nstep=nstep)

    def glide(self, old: np.ndarray, new: np.ndarray, nstep: int, done: int = 0,
              total: int | None = None) -> None:
        """Move dynamic obstacles ``old`` -> ``new`` cells: substeps ``done + 1 .. done +
        nstep`` of a glide lasting ``total`` (default ``nstep``) substeps."""
        rows = self.index.dynamic_mocap
        total = nstep if total is None else total
        delta = (new - old).astype(np.float64)
        for k in range(done + 1, done + nstep + 1):
            s = k / total
            # Smoothstep: zero speed at both ends, so a box never jolts a touching body.
            self.mocap[rows, :2] = old + delta * (s * s * (3.0 - 2.0 * s))
            if self.timed or self.drive is not None:
                self.advance(1)
            else:  # penetration once after the glide, as after any phase
                self._run_substeps(1)
        if not self.monitor:
            self._track_penetration()

    # ----------------------------------------------------------------- events
    def _queue_commands(self) -> None:
        """New targets from the modes reach the actuators ``latency`` substeps later."""
        if self.late and not np.array_equal(self.targets, self._sent):
            self._sent[:] = self.targets
            self._seq += 1
            heapq.heappush(self._events, (self.clock + self.latency, self._seq,
                                          self.targets.copy()))

    def _run(self, end: int) -> None:
        """Step to substep ``end``, delivering late targets and kicks on their substeps."""
        d, events = self.data, self._events
        self._queue_commands()
        while self.clock < end:
            while events and events[0][0] <= self.clock:
                self.applied[:] = heapq.heappop(events)[2]
            nxt = min(end, events[0][0]) if events else end
            if self.kicks is not None:
                nxt = self.kicks.apply(d.xfrc_applied, self.clock, nxt)
            self._step(nxt - self.clock)
            self.clock = nxt

    def _track_penetration(self) -> None:
        d = self.data
        if d.ncon:
            deepest = -float(d.contact.dist[: d.ncon].min())
            if deepest > self.max_penetration:
                self.max_penetration = deepest

    def warnings(self) -> int:
        """How many MuJoCo warnings (``data.warning``) fired since the episode started."""
        return int(self.data.warning.number.sum())
