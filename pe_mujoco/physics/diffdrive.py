"""The cell-snapping controller of the wheeled robots (``body="diffdrive"``, DESIGN §5).

A differential-drive robot cannot slide sideways, so a move is three things in a row: turn on
the spot to the move's heading, drive to the new cell's centre, stop and hold. It turns to the
nearer of the heading and its reverse (a robot facing west drives backwards to the east), so
no turn exceeds 90 degrees.

Every robot follows the same clock. When the target in effect at a robot's actuators changes,
the robot plans from its pose at that substep: a turn window of ``turn`` substeps, then a drive
window of ``drive`` substeps, each a minimum-jerk reference (zero speed and acceleration at
both ends). Robots given their targets at the same substep (one referee phase, one sub-move
slot) start driving at the same moment and move along the same time profile, so a chain move
(one robot enters the cell another leaves) keeps the distances of the holonomic bodies: in
line 1 cell, at right angles at least 0.707 at the midpoint. Feedback on the pose (along the
path, across it and the heading) turns the reference into the two wheels' speeds, which the
wheels' velocity servos follow. After the drive window the robot holds the target: the same
feedback brakes it where it is. A robot held off its target by more than ``RETRY_DISTANCE``
(blocked, pushed) a whole sub-move window after its plan started plans again from where it
stands; a robot that only lags its reference keeps closing in on the target meanwhile.

The wheel commands of all robots of an arena are computed at once, every substep, by one
compiled function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..config import ConfigError, Scenario

MOTION_SHARE = 0.85
"""Share of a sub-move window given to the motion (turn + drive); the rest lets the feedback
settle before the discretisation layer reads the cells."""
TURN_SHARE = 1.0 / 3.0
"""Share of the motion given to the turn: a 90-degree turn on the spot and a 1-cell drive ask
about the same share of the motors' torque at these shares (wheel track 0.4 m, chassis
inertia of ``assets/diffdrive_*.xml``)."""
MIN_MOVE_TIME = 0.75
"""Seconds of motion (turn + drive) below which no move of a robot of
``assets/diffdrive_*.xml`` can end within ``snap_margin`` of its cell: from rest, even at the
motors' full torque, 0.75 cell takes 0.7 s, more than the drive window and the settling time
together. Fewer substeps are refused; between this and the default, a share of the moves
falls short (DESIGN §5.2 has the measurement)."""
RETRY_DISTANCE = 0.1
"""A robot holding further than this (cells) from its target plans the move again."""
SMALL_MOVE = 0.05
"""A move shorter than this (cells) is made along the robot's heading, without a turn."""

# Feedback gains on the pose error (a 1-cell move of a lone robot ends within 2 cm of the
# centre at the default substeps; the parity tests check every robot ends its grid steps
# within 0.1 cell of its target): along the path (1/s), heading (1/s), across the path
# (1/m^2, scaled by the reference speed as in Kanayama's tracking law).
GAIN_ALONG, GAIN_HEADING, GAIN_ACROSS = 8.0, 10.0, 4.0
# Feedback commands are capped (m/s, rad/s), so a blocked robot pushes with a bounded effort.
MAX_SPEED, MAX_TURN_RATE = 2.5, 8.0


BOX_LAG = 0.6
"""Share of the robots' drive window that passes before a dynamic obstacle starts gliding
into a cell a robot leaves. A box is 0.9 cell wide: for a robot leaving the cell at right
angles to the box's move, the box must stay within 0.15 of its cell until the robot is 0.85
out; the minimum-jerk drive is there at 71 % of its window, the box's smoothstep glide is at
0.15 after a quarter of its own."""


@dataclass(frozen=True)
class DriveTiming:
    """Substep schedule of one move: ``turn`` then ``drive`` substeps, from a window of
    ``window`` substeps (a sub-move slot)."""

    turn: int
    drive: int
    window: int

    @property
    def motion(self) -> int:
        return self.turn + self.drive

    def box_glide(self, room: int) -> tuple[int, int]:
        """(wait, glide) substeps of dynamic obstacles whose phase starts ``room`` substeps
        before the end of the window: boxes follow the robots of the phases before (see
        ``BOX_LAG``) and arrive at the end."""
        wait = self.turn + math.ceil(BOX_LAG * self.drive)
        return wait, room - wait


def windows_per_step(sc: Scenario, conflicts: str) -> int:
    """Sub-move windows a grid step is split into, one robot motion each in a row.

    Physics mode: ``evader_speed`` slices, an evader's sub-move in each. Reserve mode replays
    the referee's order: each evader makes all its sub-moves before the next evader's first
    one starts, and a robot's sub-moves cannot overlap, so the critical path holds
    ``n_evaders * (evader_speed - 1) + 1`` motions one after another (1 at speed 1).
    """
    if conflicts == "physics":
        return sc.evader_speed
    return sc.n_evaders * (sc.evader_speed - 1) + 1


def drive_timing(sc: Scenario, substeps: int, timestep: float, conflicts: str
                 ) -> DriveTiming:
    """The turn and drive windows of every move; an error naming ``substeps`` and ``body``
    when the motion would be shorter than ``MIN_MOVE_TIME``."""
    windows = windows_per_step(sc, conflicts)
    window = substeps // windows
    motion = int(MOTION_SHARE * window)
    least = math.ceil(MIN_MOVE_TIME / timestep / MOTION_SHARE) * windows
    if motion * timestep < MIN_MOVE_TIME:
        raise ConfigError(
            f"substeps must be >= {least} for body='diffdrive' with timestep={timestep}, "
            f"evader_speed={sc.evader_speed}, conflicts={conflicts!r} (a wheeled robot needs "
            f"{MIN_MOVE_TIME} s to turn and drive one cell, in each of {windows} sub-move "
            f"window(s) per grid step), got {substeps}")
    turn = int(round(TURN_SHARE * motion))
    return DriveTiming(turn, motion - turn, window)


def reserve_starts(sc: Scenario, gap: int, timing: DriveTiming, substeps: int) -> list[int]:
    """Substep at which each referee phase of reserve mode gets its targets: the pursuers,
    each evader sub-move slot, the dynamic obstacles (if any).

    A phase starts ``gap`` substeps after the one before, so a robot entering a cell always
    starts driving after the robot leaving it; an evader's next sub-move starts once its last
    one has ended. An error naming ``substeps`` and ``body`` when the last phase would not
    end within the grid step.
    """
    starts = [0]
    for _ in range(sc.n_evaders):
        for j in range(sc.evader_speed):
            starts.append(starts[-1] + (timing.motion if j else gap))
    if sc.n_dynamic_obstacles:
        starts.append(starts[-1] + gap)
    # The boxes' glide ends with the step; it is shorter than a drive when it starts later.
    if starts[-1] + timing.motion > substeps:
        raise ConfigError(
            f"substeps must be >= {starts[-1] + timing.motion} for body='diffdrive' in "
            f"reserve mode with {sc.n_evaders} evaders at evader_speed={sc.evader_speed} "
            f"(each referee phase starts {gap} substeps after the last and moves for "
            f"{timing.motion}), got {substeps}")
    return starts


@njit(cache=True, inline="always")
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always")
def _min_jerk(a):
    """Position and rate of the minimum-jerk profile 10a^3 - 15a^4 + 6a^5 on [0, 1]."""
    if a <= 0.0:
        return 0.0, 0.0
    if a >= 1.0:
        return 1.0, 0.0
    a2 = a * a
    return a2 * a * (10.0 - 15.0 * a + 6.0 * a2), 30.0 * a2 * (1.0 - a) * (1.0 - a)


@njit(cache=True, inline="always")
def _stoppable(command, to_go, decel, cap):
    """``command`` capped at ``cap`` and at the speed from which ``decel`` still stops the
    robot within ``to_go``: a robot whose motors cannot follow its reference closes in on
    the target without overshooting it."""
    limit = min(cap, math.sqrt(2.0 * decel * abs(to_go)))
    if to_go >= 0.0:
        return min(max(command, -cap), limit)
    return max(min(command, cap), -limit)


@njit(cache=True, nogil=True)
def steer(clock, applied, pos, quat, plan_target, plan_start, origin, direction, length,
          heading0, turn_by, reverse, turn, drive, window, dt, wheel_radius, half_track,
          brake, brake_turn, ctrl):
    """Wheel-speed commands ``ctrl`` (N, 2: left, right, rad/s) of every robot for the
    substep starting at ``clock``; (re)plans robots whose ``applied`` target changed or who
    hold too far from it. The plan arrays (N, ...) are updated in place."""
    n = pos.shape[0]
    motion = turn + drive
    for i in range(n):
        x, y = pos[i, 0], pos[i, 1]
        w, qx, qy, qz = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        tx, ty = applied[i, 0], applied[i, 1]
        gx, gy = tx - x, ty - y
        far = gx * gx + gy * gy > RETRY_DISTANCE * RETRY_DISTANCE
        if (tx != plan_target[i, 0] or ty != plan_target[i, 1]
                or (far and clock - plan_start[i] >= window)):
            plan_target[i, 0], plan_target[i, 1] = tx, ty
            plan_start[i] = clock
            origin[i, 0], origin[i, 1] = x, y
            dist = math.sqrt(gx * gx + gy * gy)
            if dist < SMALL_MOVE:  # along the heading as it is: no turn to a noisy bearing
                ux, uy = math.cos(yaw), math.sin(yaw)
                direction[i, 0], direction[i, 1] = ux, uy
                length[i] = gx * ux + gy * uy
                reverse[i] = False
                heading0[i] = yaw
                turn_by[i] = 0.0
            else:
                direction[i, 0], direction[i, 1] = gx / dist, gy / dist
                length[i] = dist
                bearing = math.atan2(gy, gx)
                reverse[i] = abs(_wrap(bearing - yaw)) > 0.5 * math.pi
                heading0[i] = _wrap(yaw + math.pi) if reverse[i] else yaw
                turn_by[i] = _wrap(bearing - heading0[i])
        # The reference at the end of this substep, and its rate.
        tau = clock + 1 - plan_start[i]
        q_turn, r_turn = _min_jerk(tau / turn) if turn > 0 else (1.0, 0.0)
        q_drive, r_drive = _min_jerk((tau - turn) / drive)
        heading_ref = heading0[i] + turn_by[i] * q_turn
        rate_ref = turn_by[i] * r_turn / (turn * dt) if turn > 0 else 0.0
        along_ref = length[i] * q_drive
        speed_ref = length[i] * r_drive / (drive * dt)
        ux, uy = direction[i, 0], direction[i, 1]
        dx, dy = x - origin[i, 0], y - origin[i, 1]
        along = dx * ux + dy * uy
        across = dy * ux - dx * uy  # left of the path is positive
        # The robot's effective heading: the rear faces forward when it drives backwards.
        facing = _wrap(yaw + math.pi) if reverse[i] else yaw
        speed = _stoppable(speed_ref + GAIN_ALONG * (along_ref - along),
                           length[i] - along, brake[i], MAX_SPEED)
        rate = _stoppable(rate_ref + GAIN_HEADING * _wrap(heading_ref - facing),
                          _wrap(heading0[i] + turn_by[i] - facing), brake_turn[i],
                          MAX_TURN_RATE) - GAIN_ACROSS * speed_ref * across
        if reverse[i]:
            speed = -speed
        ctrl[i, 0] = (speed - rate * half_track[i]) / wheel_radius[i]
        ctrl[i, 1] = (speed + rate * half_track[i]) / wheel_radius[i]
    return motion


def chassis_views(qpos: np.ndarray, n: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) world xy and (N, 4) orientation quaternions of ``n`` chassis on free joints,
    as writable views of ``qpos`` (each robot holds ``stride`` coordinates, its free joint's
    first)."""
    step = qpos.strides[0]
    xy = np.lib.stride_tricks.as_strided(qpos, (n, 2), (stride * step, step))
    quat = np.lib.stride_tricks.as_strided(qpos[3:], (n, 4), (stride * step, step))
    return xy, quat


BRAKE_SHARE = 0.7
"""Share of the motors' largest deceleration that the stopping cap plans with (the rest is
left for the servos' own lag and the tyres' creep)."""


@dataclass(frozen=True)
class Robots:
    """The wheel geometry and motor limits of an arena's robots, read from the model by name
    (each robot ``<name>/``: chassis ``agent``, wheel bodies and servos ``wheel_left`` and
    ``wheel_right``, tyres ``tyre_left``)."""

    wheel_radius: np.ndarray  # (N,) m
    half_track: np.ndarray  # (N,) m, axle midpoint to each wheel
    brake: np.ndarray  # (N,) m/s^2 the stopping cap plans with
    brake_turn: np.ndarray  # (N,) rad/s^2

    @staticmethod
    def of(model, names) -> Robots:
        radius, half, brake, brake_turn = [], [], [], []
        for name in names:
            chassis = model.body(f"{name}/agent").id
            r = float(model.geom(f"{name}/tyre_left").size[0])
            torque, spin, turn_inertia = 0.0, 0.0, float(model.body_inertia[chassis, 2])
            h = 0.0
            for side in ("left", "right"):
                wheel = model.body(f"{name}/wheel_{side}")
                act = model.actuator(f"{name}/wheel_{side}")
                torque += float(act.forcerange[1]) if model.actuator_forcelimited[act.id] \
                    else float(act.ctrlrange[1] * act.gainprm[0])
                h = abs(float(wheel.pos[1]))
                spin += float(wheel.inertia[1]) / (r * r)
                turn_inertia += float(wheel.inertia[2]) + float(wheel.mass[0]) * h * h
            mass = float(model.body_subtreemass[chassis])
            radius.append(r)
            half.append(h)
            # Both motors' torque at the tyres against the robot's mass and the wheels' spin.
            brake.append(BRAKE_SHARE * torque / r / (mass + spin))
            brake_turn.append(BRAKE_SHARE * torque / r * h / (turn_inertia + spin * h * h))
        arrays = (np.array(a, np.float64) for a in (radius, half, brake, brake_turn))
        return Robots(*arrays)


class DiffDrive:
    """The plans and wheel commands of one arena's robots (see the module docstring)."""

    def __init__(self, robots: Robots, timing: DriveTiming, timestep: float):
        n = len(robots.wheel_radius)
        self.robots = robots
        self.timing = timing
        self.timestep = timestep
        self.plan_target = np.zeros((n, 2))
        self.plan_start = np.zeros(n, np.int64)
        self.origin = np.zeros((n, 2))
        self.direction = np.zeros((n, 2))
        self.length = np.zeros(n)
        self.heading0 = np.zeros(n)
        self.turn_by = np.zeros(n)
        self.reverse = np.zeros(n, np.bool_)

    def reset(self, positions: np.ndarray, yaw: np.ndarray, clock: int = 0) -> None:
        """Robots at rest where they stand, holding: plans that ended long ago."""
        self.plan_target[:] = positions
        self.origin[:] = positions
        self.plan_start[:] = clock - self.timing.window
        self.direction[:, 0], self.direction[:, 1] = np.cos(yaw), np.sin(yaw)
        self.length[:] = 0.0
        self.heading0[:] = yaw
        self.turn_by[:] = 0.0
        self.reverse[:] = False

    def command(self, clock: int, applied: np.ndarray, positions: np.ndarray,
                quats: np.ndarray, ctrl: np.ndarray) -> None:
        """Write the wheel speeds of the substep starting at ``clock`` into ``ctrl``."""
        t, r = self.timing, self.robots
        steer(clock, applied, positions, quats, self.plan_target, self.plan_start,
              self.origin, self.direction, self.length, self.heading0, self.turn_by,
              self.reverse, t.turn, t.drive, t.window, self.timestep, r.wheel_radius,
              r.half_track, r.brake, r.brake_turn, ctrl)


def yaw_of(quats: np.ndarray) -> np.ndarray:
    """Heading (rad, from +x) of each (w, x, y, z) quaternion of (N, 4)."""
    w, x, y, z = quats[:, 0], quats[:, 1], quats[:, 2], quats[:, 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
