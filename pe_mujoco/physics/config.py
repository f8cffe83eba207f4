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

from ..config import SCENARIO_FIELDS, ConfigError, UnexpectedKeywordError
from ..config import check_int as _int
from ..config import check_number as _number

CONFLICT_MODES = ("reserve", "physics")
QUALITIES = ("fast", "high")
# Camera names of assets/arena.xml.
CAMERAS = ("top", "perspective")
MAX_FRAME_SIDE = 1920  # offscreen buffer of assets/arena.xml


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{name} must be one of {allowed}, got {value!r}")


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
    the same faces. Both hold a sphere at ``face - radius``; the boxes cost ~40 % per step."""
    conflicts: str = "reserve"
    """``"reserve"``: the grid referee decides, physics executes; ``"physics"``: collisions
    decide (see ``physics_mode`` for what an invalid move is there)."""
    phase_gap: int = 4
    """Reserve mode: substeps between the starts of successive referee phases."""
    monitor_substeps: bool = False
    """Track penetration after every substep (slower) instead of after every phase."""
    frame_width: int = 480
    """Rendered frame width in pixels (multiple of 16; ``width`` is the grid's)."""
    frame_height: int = 480
    """Rendered frame height in pixels (multiple of 16)."""
    quality: str = "fast"
    """``"fast"``: shadows, reflections, anti-aliasing off; ``"high"``: on."""
    camera: str = "top"
    """Default camera, one of ``CAMERAS``."""

    def __post_init__(self) -> None:
        timestep = _number("timestep", self.timestep)
        if timestep <= 0 or timestep > 0.05:
            raise ConfigError(f"timestep must be > 0 and <= 0.05 s, got {self.timestep}")
        _int("substeps", self.substeps, 1)
        if _number("settle", self.settle) <= 0:
            raise ConfigError(f"settle must be > 0, got {self.settle}")
        if _number("dampratio", self.dampratio) <= 0:
            raise ConfigError(f"dampratio must be > 0, got {self.dampratio}")
        margin = _number("snap_margin", self.snap_margin)
        if not 0 < margin < 0.5:
            raise ConfigError(f"snap_margin must be in (0, 0.5) cell, got {self.snap_margin}")
        radius = _number("collider_radius", self.collider_radius)
        if not 0 < radius < 0.35:
            raise ConfigError(f"collider_radius must be in (0, 0.35) so that two colliders "
                              f"pass at 0.707 cell, got {self.collider_radius}")
        margin_c = _number("contact_margin", self.contact_margin)
        if not 0 <= margin_c < 0.707 - 2 * radius:
            raise ConfigError(f"contact_margin must be in [0, {0.707 - 2 * radius:.3f}) so that "
                              f"2 * collider_radius + margin < 0.707 cell, got "
                              f"{self.contact_margin}")
        ref = self.solref
        if not isinstance(ref, (tuple, list)) or len(ref) != 2:
            raise ConfigError(f"solref must be a pair (timeconst, dampratio), got {ref!r}")
        tc, dr = _number("solref", ref[0]), _number("solref", ref[1])
        if tc < 2 * timestep or dr <= 0:
            raise ConfigError(f"solref must have timeconst >= 2 * timestep ({2 * timestep}) "
                              f"and dampratio > 0, got {tuple(ref)}")
        object.__setattr__(self, "solref", (tc, dr))
        _choice("conflicts", self.conflicts, CONFLICT_MODES)
        _int("phase_gap", self.phase_gap, 1)
        if not isinstance(self.wall_colliders, bool):
            raise ConfigError(f"wall_colliders must be a bool, got {self.wall_colliders!r}")
        if not isinstance(self.monitor_substeps, bool):
            raise ConfigError(f"monitor_substeps must be a bool, got {self.monitor_substeps!r}")
        for name in ("frame_width", "frame_height"):
            side = _int(name, getattr(self, name), 16, MAX_FRAME_SIDE)
            if side % 16:
                raise ConfigError(f"{name} must be a multiple of 16 (video macroblocks), "
                                  f"got {side}")
        _choice("quality", self.quality, QUALITIES)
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
