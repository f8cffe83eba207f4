"""Every constant of the MuJoCo backend (DESIGN §5) as one frozen, validated dataclass.

``PhysicsConfig.from_options(**options)`` is how the backend reads its keyword options
(``gymnasium.make(ENV_ID, backend="mujoco", substeps=20, conflicts="physics")``); every value
is checked with an error naming the field and the allowed values.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

from ..config import SCENARIO_FIELDS
from ..validate import (
    ConfigError,
    UnexpectedKeywordError,
    check_bool,
    check_choice,
    check_int,
    check_number,
)

CONFLICT_MODES = ("reserve", "physics")
QUALITIES = ("fast", "high")
# Camera names of assets/arena.xml.
CAMERAS = ("top", "perspective")
MAX_FRAME_SIDE = 1920  # offscreen buffer of assets/arena.xml


@dataclass(frozen=True)
class PhysicsConfig:
    """Constants of the cell-snapping arena (DESIGN §5). Field names are backend options."""

    timestep: float = 0.005
    """MuJoCo timestep in seconds (integrator ``implicitfast``)."""
    substeps: int = 40
    """Physics steps per grid step; the grid-step duration is T = timestep * substeps."""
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

    def __post_init__(self) -> None:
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
        return PhysicsConfig.from_options(**{**dataclasses.asdict(self), **changes})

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


PHYSICS_FIELDS = tuple(f.name for f in fields(PhysicsConfig))
