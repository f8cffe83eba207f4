"""Every constant of the MuJoCo backend (DESIGN §5) as one frozen, validated dataclass.

``PhysicsConfig.from_options(**options)`` is how the backend reads its keyword options
(``gymnasium.make(ENV_ID, backend="mujoco", substeps=20, conflicts="physics")``); every value
is checked with an error naming the field and the allowed values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from ..config import SCENARIO_FIELDS
from ..sensing import check_randomise, check_sensing
from ..validate import (
    ConfigError,
    UnexpectedKeywordError,
    check_bool,
    check_choice,
    check_int,
    check_number,
)
from .profiles import PHYSICS_PROFILES, PROFILES, REALISM_FIELDS

CONFLICT_MODES = ("reserve", "physics")
# Agent bodies: point masses on slide joints, or wheeled robots (physics/diffdrive.py).
BODIES = ("holonomic", "diffdrive")
# Substeps per grid step when ``substeps`` is not given; DESIGN §5 has the measurement behind
# the diffdrive value (a wheeled robot's turn and drive within the grid step).
DEFAULT_SUBSTEPS = {"holonomic": 40, "diffdrive": 300}
FLOOR_FRICTION_MODELS = ("coulomb", "viscous")
QUALITIES = ("fast", "high")
# Camera names of assets/arena.xml.
CAMERAS = ("top", "perspective")
MAX_FRAME_SIDE = 1920  # offscreen buffer of assets/arena.xml


@dataclass(frozen=True)
class PhysicsConfig:
    """Constants of the cell-snapping arena (DESIGN §5). Field names are backend options."""

    timestep: float = 0.005
    """MuJoCo timestep in seconds (integrator ``implicitfast``)."""
    substeps: int | None = None
    """Physics steps per grid step; the grid-step duration is T = timestep * substeps.
    Not given: the body's default (``DEFAULT_SUBSTEPS``: 40 holonomic, 300 diffdrive)."""
    body: str = "holonomic"
    """``"holonomic"``: each agent a body on slide-x/slide-y joints held by position
    actuators; ``"diffdrive"``: a two-wheeled differential-drive robot on the floor
    (``assets/diffdrive_*.xml``, controller ``physics/diffdrive.py``)."""
    settle: float = 5.8
    """kp = m (settle / T)^2: a critically damped move of one cell ends within ~2 % at T."""
    dampratio: float = 1.0
    """Damping ratio of the position actuators (1 = critical)."""
    snap_margin: float = 0.25
    """An agent's cell switches once its body is this close to the new cell's centre."""
    collider_radius: float = 0.3
    """Sphere collider radius; diameter must stay below 0.707 (right-angle chain moves)."""
    contact_margin: float = 0.1
    """Contacts act from this gap on; 2 radius + margin must stay below 0.707 cell."""
    solref: tuple[float, float] = (0.01, 1.0)
    """Contact (timeconst, dampratio) of every collider."""
    wall_colliders: bool = False
    """Walls as colliding world boxes (DESIGN §5 as written) instead of slide-joint limits at
    the same faces. Both hold a sphere at ``face - radius``; the boxes add contacts to every
    step (``pe-mujoco bench physics`` measures the cost)."""
    conflicts: str = "reserve"
    """``"reserve"``: the grid referee decides, physics executes; ``"physics"``: collisions
    decide (see ``physics_mode`` for what an invalid move is there)."""
    phase_gap: int = 4
    """Reserve mode: substeps between the starts of successive referee phases."""
    monitor_substeps: bool = False
    """Track penetration after every substep (slower) instead of after every phase."""
    threads: int = 0
    """Threads stepping the arenas of a batch: 0 = one per available core, 1 = all in the
    calling thread, n = n (never more than the envs). Results do not depend on it."""
    frame_width: int = 480
    """Rendered frame width in pixels (multiple of 16; ``width`` is the grid's)."""
    frame_height: int = 480
    """Rendered frame height in pixels (multiple of 16)."""
    quality: str = "fast"
    """``"fast"``: shadows, reflections, anti-aliasing off; ``"high"``: on."""
    camera: str = "top"
    """Default camera, one of ``CAMERAS``."""

    # --- Realism (DESIGN §5.1). ``None``: the value of ``physics_profile``. Every quantity
    # drawn per episode comes from the episode's own stream (``realism.EpisodeStreams``).
    physics_profile: str = "ideal"
    """A named set of the realism fields below (``profiles.PROFILES``): ``"ideal"`` (all
    off, the exact arena), ``"realistic"`` or ``"harsh"``; a field given explicitly wins."""
    randomise: str = "off"
    """Domain randomisation: ``"off"`` (every episode at the levels below) or ``"uniform"``:
    each episode draws the level of every realism field between off and its value here,
    independently (``profiles.draw_levels``; its own stream of the episode's seed)."""
    mass_spread: float | None = None
    """s in [0, 0.5]: each body's mass (and inertia) x U(1 - s, 1 + s) per episode; the
    controller keeps the gains of the nominal mass."""
    gain_spread: float | None = None
    """s in [0, 0.5]: each agent's actuator stiffness kp x U(1 - s, 1 + s) per episode."""
    damping_spread: float | None = None
    """s in [0, 0.5]: each agent's damping ratio x U(1 - s, 1 + s) per episode."""
    radius_spread: float | None = None
    """s in [0, 0.5]: each collider's radius x U(1 - s, 1) per episode (never above
    ``collider_radius``, the chain-move bound of §5)."""
    floor_friction: float | None = None
    """mu in [0, 2]: Coulomb friction against the floor, each body's coefficient
    mu x U(0.4, 1) per episode (a friction loss of mu m g on each slide joint)."""
    floor_friction_model: str = "coulomb"
    """``"coulomb"``: a friction loss of mu m g on each slide joint (exact dry friction; its
    constraint rows make the solver run every substep); ``"viscous"``: a drag of mu m g per
    cell/s of speed (implicit joint damping, almost free), equal to it at 1 cell/s."""
    wall_friction: float | None = None
    """mu in [0, 2]: sliding friction of walls and obstacles, mu x U(0.4, 1) per episode;
    above 0 the walls collide as boxes (a joint limit has no friction)."""
    agent_friction: float | None = None
    """mu in [0, 2]: sliding friction between bodies, each body's coefficient mu x U(0.4, 1)
    per episode (MuJoCo takes the larger of a pair)."""
    push_rate: float | None = None
    """Random kicks per agent per simulated second, in [0, 20] (a Poisson process)."""
    push_impulse: float | None = None
    """Impulse of one kick in N s, in [0, 20], in a uniform random direction, delivered
    within one substep (a 1 kg body gains this many m/s)."""
    position_noise: float | None = None
    """sigma in cells, in [0, 0.5]: Gaussian noise on the body positions the
    discretisation layer reads (it decides cells, invalid moves and captures)."""
    obs_noise: float | None = None
    """sigma in cells, in [0, 3]: Gaussian noise on every neighbour offset an observation
    reads (each observer draws its own), before the range test and the forces."""
    obs_delay: int | None = None
    """d grid steps, in [0, 20]: the observation at step t shows the cells of step t - d
    (of step 0 while t < d)."""
    obs_dropout: float | None = None
    """p in [0, 1): each neighbour within r_s is missed by each observer with probability p
    per step."""
    command_latency: int | None = None
    """d substeps, in [0, substeps]: a new target reaches the actuators d substeps after the
    controller set it."""
    weak_actuator_prob: float | None = None
    """p in [0, 1]: per episode, each pursuer's actuators are weakened with probability p."""
    weak_actuator_gain: float | None = None
    """Factor in (0, 1] on a weakened actuator's force (stiffness and damping alike)."""
    dead_actuator_prob: float | None = None
    """p in [0, 1]: per episode, each pursuer's actuators are dead (no force) with
    probability p; weak and dead together at most 1."""

    substeps_given: bool = field(default=False, init=False, repr=False, compare=False)
    """Whether ``substeps`` was given (else it follows ``body`` through ``replace``)."""

    def __post_init__(self) -> None:
        body = check_choice("body", self.body, BODIES)
        object.__setattr__(self, "substeps_given", self.substeps is not None)
        if self.substeps is None:
            object.__setattr__(self, "substeps", DEFAULT_SUBSTEPS[body])
        self._check_realism()
        timestep = check_number("timestep", self.timestep, 0.0, 0.05, low_open=True)
        check_int("substeps", self.substeps, 1)
        check_number("settle", self.settle, 0.0, low_open=True)
        check_number("dampratio", self.dampratio, 0.0, low_open=True)
        check_number("snap_margin", self.snap_margin, 0.0, 0.5, low_open=True, high_open=True)
        # Two colliders must pass each other at 0.707 cell (right-angle chain moves, §5).
        radius = check_number("collider_radius", self.collider_radius, 0.0, 0.35,
                              low_open=True, high_open=True)
        check_number("contact_margin", self.contact_margin, 0.0, 0.707 - 2 * radius,
                     high_open=True)
        ref = self.solref
        if not isinstance(ref, (tuple, list)) or len(ref) != 2:
            raise ConfigError(f"solref must be a pair (timeconst, dampratio), got {ref!r}")
        tc = check_number("solref timeconst", ref[0], 2 * timestep)
        dr = check_number("solref dampratio", ref[1], 0.0, low_open=True)
        object.__setattr__(self, "solref", (tc, dr))
        check_choice("conflicts", self.conflicts, CONFLICT_MODES)
        check_int("phase_gap", self.phase_gap, 1)
        check_bool("wall_colliders", self.wall_colliders)
        check_bool("monitor_substeps", self.monitor_substeps)
        check_int("threads", self.threads, 0)
        for name in ("frame_width", "frame_height"):
            side = check_int(name, getattr(self, name), 16, MAX_FRAME_SIDE)
            if side % 16:
                raise ConfigError(f"{name} must be a multiple of 16 (video macroblocks), "
                                  f"got {side}")
        check_choice("quality", self.quality, QUALITIES)
        check_camera(self.camera)
        for name in ("timestep", "settle", "dampratio", "snap_margin", "collider_radius",
                     "contact_margin"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def _check_realism(self) -> None:
        profile = check_choice("physics_profile", self.physics_profile, PHYSICS_PROFILES)
        for name in REALISM_FIELDS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, PROFILES[profile][name])
        for name in ("mass_spread", "gain_spread", "damping_spread", "radius_spread"):
            check_number(name, getattr(self, name), 0.0, 0.5)
        for name in ("floor_friction", "wall_friction", "agent_friction"):
            check_number(name, getattr(self, name), 0.0, 2.0)
        check_choice("floor_friction_model", self.floor_friction_model, FLOOR_FRICTION_MODELS)
        check_number("push_rate", self.push_rate, 0.0, 20.0)
        check_number("push_impulse", self.push_impulse, 0.0, 20.0)
        check_number("position_noise", self.position_noise, 0.0, 0.5)
        check_sensing(self.obs_noise, self.obs_delay, self.obs_dropout)
        check_randomise(self.randomise)
        substeps = check_int("substeps", self.substeps, 1)
        check_int("command_latency", self.command_latency, 0, substeps)
        weak = check_number("weak_actuator_prob", self.weak_actuator_prob, 0.0, 1.0)
        check_number("weak_actuator_gain", self.weak_actuator_gain, 0.0, 1.0, low_open=True)
        dead = check_number("dead_actuator_prob", self.dead_actuator_prob, 0.0, 1.0)
        if weak + dead > 1.0:
            raise ConfigError(f"weak_actuator_prob + dead_actuator_prob must be <= 1, got "
                              f"{weak} + {dead}")
        for name in REALISM_FIELDS:
            if name not in ("obs_delay", "command_latency"):
                object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def walls_collide(self) -> bool:
        """Walls as colliding boxes: asked for, or needed for wall friction."""
        return self.wall_colliders or self.wall_friction > 0

    @property
    def realism_on(self) -> bool:
        """Whether any realism field differs from the ideal arena."""
        ideal = PROFILES["ideal"]
        return any(getattr(self, name) != ideal[name] for name in REALISM_FIELDS
                   if name != "weak_actuator_gain")

    @property
    def step_duration(self) -> float:
        """T: simulated seconds per grid step."""
        return self.timestep * self.substeps

    def gains(self, mass: float, cells_per_step: int = 1) -> tuple[float, float]:
        """(kp, kv) of a position actuator moving ``mass`` one cell in T / cells_per_step.

        kp = m (settle / T')^2 (DESIGN §5), kv = 2 dampratio sqrt(kp m) (critical at 1).
        """
        duration = self.step_duration / cells_per_step
        kp = mass * (self.settle / duration) ** 2
        return kp, 2.0 * self.dampratio * math.sqrt(kp * mass)

    def replace(self, **changes: Any) -> PhysicsConfig:
        """A copy with ``changes``; a new ``physics_profile`` also brings its own values of
        the realism fields not named in ``changes``."""
        base = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        if not self.substeps_given:
            base["substeps"] = None  # still the body's default, whichever body
        if "physics_profile" in changes:
            for name in REALISM_FIELDS:
                base.pop(name)
        return PhysicsConfig.from_options(**{**base, **changes})

    @classmethod
    def from_options(cls, **options: Any) -> PhysicsConfig:
        """Build from backend keyword options; unknown names are an error listing the fields."""
        unknown = [name for name in options if name not in PHYSICS_FIELDS]
        if unknown:
            raise UnexpectedKeywordError.naming(
                "backend 'mujoco'", unknown,
                f"the physics options {list(PHYSICS_FIELDS)} and the scenario fields "
                f"{list(SCENARIO_FIELDS)}")
        return cls(**options)


def check_camera(camera: Any) -> str:
    """Return ``camera`` if it names a camera of the arena, else an error listing them."""
    if camera not in CAMERAS:
        raise ConfigError(f"camera must be one of the arena's cameras {CAMERAS}, "
                          f"got {camera!r}")
    return camera


PHYSICS_FIELDS = tuple(f.name for f in fields(PhysicsConfig) if f.init)
