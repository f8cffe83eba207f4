"""Scenario configuration: one frozen dataclass, its validation and the preset registry.

Every rule that the paper leaves open is a named field here (DESIGN §2-§4), so a scenario is
fully described by its ``Scenario`` value and two runs with equal scenarios play the same game.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any

from .validate import (
    ConfigError,
    UnexpectedKeywordError,
    check_bool,
    check_choice,
    check_int,
    check_name_list,
    check_names,
    check_number,
)

__all__ = ["CAPTURE_MODES", "EXTRA_FORCES", "HISTORY_MAX", "OBSERVATION_FIELDS", "PRESETS",
           "SCENARIO_FIELDS", "ConfigError", "Scenario", "UnexpectedKeywordError", "make_scenario",
           "register_preset"]

CAPTURE_MODES = ("adjacent", "surround")
EXTRA_FORCES = ("flank", "search", "sep_p", "herd")
"""Coordination forces an observation may carry after the 53 floats (DESIGN §3.1), in the
order their slots follow."""
HISTORY_MAX = 32
"""Most past observations ``history`` may stack (the harshest sensing delay is 16 steps)."""


@dataclass(frozen=True)
class Scenario:
    """A pursuit-evasion game (DESIGN §2, §4). Field names are public API."""

    width: int = 20
    """Grid width W in cells (x in [0, W))."""
    height: int = 20
    """Grid height H in cells (y in [0, H), up is +y)."""
    n_pursuers: int = 10
    """Number of learning pursuers."""
    n_evaders: int = 2
    """Number of fleeing evaders."""
    max_steps: int = 100
    """Episode length; ``truncated`` when t reaches it."""
    r_s: float = 5.0
    """Sensing radius (Euclidean, cells): observation and forces see only agents with d <= r_s."""
    r_rep: float = 1.5
    """Repulsion radius of Eq. 11 and Eq. 14."""
    capture: str = "adjacent"
    """``"adjacent"`` (paper §5.1, d_cap = 1) or ``"surround"`` (paper §3.1, k of 4 neighbours)."""
    k: int = 4
    """Neighbour cells that must hold pursuers for a ``surround`` capture (1..4)."""
    walls_count: bool = False
    """With ``surround``: neighbour cells outside the grid or holding an obstacle also count."""
    evader_speed: int = 1
    """Sub-moves each evader makes per step."""
    n_static_obstacles: int = 0
    """Static one-cell obstacles placed at reset."""
    n_dynamic_obstacles: int = 0
    """Moving one-cell obstacles (keep heading while free, else turn at random)."""
    capture_reward: float = 10.0
    """R_c of Eq. 6, paid to each contributor of a capture."""
    invalid_move_penalty: float = 0.1
    """r_m of Eq. 6, paid (negated) for a move into a blocked cell."""
    stay_norm: float = 1e-8
    """Eq. 19: a control vector shorter than this maps to ``stay``."""
    memory: bool = False
    """Append each pursuer's last-seen evader to its observation (DESIGN §3; 57 floats)."""
    extra_forces: tuple[str, ...] = ()
    """Coordination forces appended to the observation, 2 floats each (``EXTRA_FORCES``:
    F_flank, F_search, F_sep^P; DESIGN §3.1). They change what pursuers see, not the game."""
    history: int = 0
    """Past observations stacked after each pursuer's current one, newest first (DESIGN §3;
    0 = none, up to ``HISTORY_MAX``). They change what pursuers see, not the game."""
    dead_reckoning: bool = False
    """Under a sensing delay d, each pursuer sees itself where its own commanded moves since
    the delayed observation have taken it, clamped to the grid (DESIGN §3, §5.1); the other
    agents stay where they were sensed. No change without a delay, nor to the game."""

    def __post_init__(self) -> None:
        check_int("width", self.width, 3, 1024)
        check_int("height", self.height, 3, 1024)
        check_int("n_pursuers", self.n_pursuers, 1)
        check_int("n_evaders", self.n_evaders, 1)
        check_int("max_steps", self.max_steps, 1)
        check_number("r_s", self.r_s, 0.0, low_open=True)
        check_number("r_rep", self.r_rep, 0.0, low_open=True)
        if float(self.r_rep) >= float(self.r_s):
            raise ConfigError(f"r_rep must be < r_s ({self.r_s}), got {self.r_rep}")
        check_choice("capture", self.capture, CAPTURE_MODES)
        check_int("k", self.k, 1, 4)
        check_bool("walls_count", self.walls_count)
        check_int("evader_speed", self.evader_speed, 1, 8)
        check_int("n_static_obstacles", self.n_static_obstacles, 0)
        check_int("n_dynamic_obstacles", self.n_dynamic_obstacles, 0)
        check_number("capture_reward", self.capture_reward, 0.0)
        check_number("invalid_move_penalty", self.invalid_move_penalty, 0.0)
        check_number("stay_norm", self.stay_norm, 0.0, low_open=True)
        check_bool("memory", self.memory)
        object.__setattr__(self, "extra_forces", _canonical_forces(self.extra_forces))
        check_int("history", self.history, 0, HISTORY_MAX)
        check_bool("dead_reckoning", self.dead_reckoning)
        cells = self.width * self.height
        bodies = self.n_agents + self.n_static_obstacles + self.n_dynamic_obstacles
        if bodies > cells:
            raise ConfigError(
                f"n_pursuers + n_evaders + n_static_obstacles + n_dynamic_obstacles = {bodies} "
                f"must fit in width*height = {cells} cells"
            )
        # Floats are stored as floats so that equal scenarios compare and hash equal.
        for name in ("r_s", "r_rep", "capture_reward", "invalid_move_penalty", "stay_norm"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def n_agents(self) -> int:
        return self.n_pursuers + self.n_evaders

    def replace(self, **overrides: Any) -> Scenario:
        """A copy with some fields changed (validated; unknown names are an error)."""
        _check_field_names(overrides)
        return dataclasses.replace(self, **overrides)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


SCENARIO_FIELDS = tuple(f.name for f in fields(Scenario))
OBSERVATION_FIELDS = ("memory", "extra_forces", "history", "dead_reckoning")
"""Scenario fields that change only the observation, never the game."""


def _canonical_forces(value: Any) -> tuple[str, ...]:
    """``extra_forces`` as a tuple in ``EXTRA_FORCES`` order, so equal sets compare equal."""
    names = check_name_list("extra_forces", value, EXTRA_FORCES)
    return tuple(f for f in EXTRA_FORCES if f in names)


def _check_field_names(overrides: dict[str, Any]) -> None:
    check_names("scenario field(s)", list(overrides), SCENARIO_FIELDS)


PRESETS: dict[str, Scenario] = {}


def register_preset(name: str, scenario: Scenario) -> Scenario:
    PRESETS[name] = scenario
    return scenario


PAPER = register_preset("paper", Scenario())
for _k in (2, 3, 4):
    register_preset(f"surround-k{_k}", PAPER.replace(capture="surround", k=_k))
register_preset("dense-15", PAPER.replace(n_pursuers=15))
register_preset("fast-evaders", PAPER.replace(evader_speed=2))
register_preset("dynamic-obstacles", PAPER.replace(n_dynamic_obstacles=6))
register_preset("static-obstacles", PAPER.replace(n_static_obstacles=20))


def make_scenario(scenario: str | Scenario | dict | None = "paper", **overrides: Any) -> Scenario:
    """Resolve a preset name, a ``Scenario`` or a dict of fields, then apply overrides."""
    if scenario is None:
        scenario = "paper"
    if isinstance(scenario, str):
        if scenario not in PRESETS:
            raise ConfigError(f"unknown scenario preset {scenario!r}; allowed: {sorted(PRESETS)}")
        base = PRESETS[scenario]
    elif isinstance(scenario, Scenario):
        base = scenario
    elif isinstance(scenario, dict):
        _check_field_names(scenario)
        base = Scenario(**scenario)
    else:
        raise ConfigError(
            f"scenario must be a preset name {sorted(PRESETS)}, a Scenario or a dict, "
            f"got {type(scenario).__name__}"
        )
    return base.replace(**overrides) if overrides else base
