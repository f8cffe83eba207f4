"""The backend interface shared by every front, and the registry of backends.

A backend owns the batched game state of B environments and advances it; the fronts
(gymnasium, vector, PettingZoo, dm_env) only read its cell arrays to build observations.
Both backends expose the referee's arrays under the same names, so observation, reward and
metrics code never asks which backend it runs on.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from ..config import SCENARIO_FIELDS, ConfigError, Scenario, UnexpectedKeywordError
from ..grid.game import GridGame, StepOutcome
from ..physics.profiles import PROFILES, draw_levels
from ..sensing import (
    SENSING_FIELDS,
    EpisodeStreams,
    SensingConfig,
    SensorDraws,
    SensorHistory,
    check_randomise,
)
from ..validate import check_choice

BACKENDS: dict[str, str] = {
    "grid": "pe_mujoco.envs.backends:GridBackend",
    "mujoco": "pe_mujoco.physics.backend:MujocoBackend",
}


class Backend(Protocol):
    """What a front needs from a backend. Arrays have a leading batch axis B."""

    scenario: Scenario
    num_envs: int
    pursuers: np.ndarray  # (B, P, 2) cells
    evaders: np.ndarray  # (B, E, 2) cells
    alive: np.ndarray  # (B, E) bool
    occ: np.ndarray  # (B, W, H) occupancy codes (grid.rules)
    t: np.ndarray  # (B,) steps taken

    def reset(self, seeds: Sequence[int | None] | None = None,
              envs: Sequence[int] | np.ndarray | None = None,
              options: Sequence[dict | None] | None = None) -> None: ...

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> StepOutcome:
        """Advance the ``active`` envs (default all) by one grid step."""
        ...

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-env extra numbers for ``info`` (physics diagnostics); empty for the grid."""
        ...

    def sensed(self) -> Any:
        """Imperfect sensors' view (``pursuers``, ``evaders``, ``alive``, ``occ``, ``seen``,
        ``noise``, as ``Observer.observe`` takes them), or None when sensing is exact."""
        ...

    def render(self, env_index: int = 0, overlay: dict | None = None, **kwargs: Any
               ) -> np.ndarray: ...

    def close(self) -> None: ...


class GridBackend(GridGame):
    """The exact grid game (DESIGN §2) as a backend, with imperfect sensors (§5.1).

    Options: ``obs_noise``, ``obs_delay``, ``obs_dropout`` (the arena's fields, drawn from the
    same per-episode streams, so an episode senses the same faults on both backends),
    ``physics_profile`` (of a profile only its sensing fields; an explicit field wins) and
    ``randomise``. With every field off the backend is the plain ``GridGame``.
    """

    OPTIONS: tuple[str, ...] = ("physics_profile", *SENSING_FIELDS, "randomise")

    def __init__(self, scenario: Scenario, num_envs: int = 1, **options: Any):
        self.sensing = cfg = self.sensing_config(options)
        super().__init__(scenario, num_envs)
        self._renderer = None
        self.sensors = SensorHistory(cfg, self, num_envs) if cfg.sensing_on else None
        self._draws: list[SensorDraws | None] = [None] * num_envs
        self._levels = {name: np.full(num_envs, getattr(cfg, name)) for name in SENSING_FIELDS}

    @classmethod
    def sensing_config(cls, options: dict[str, Any]) -> SensingConfig:
        """The ``SensingConfig`` of grid options, validated (errors name the field)."""
        unknown = [name for name in options if name not in cls.OPTIONS]
        if unknown:
            from ..physics.config import PHYSICS_FIELDS  # no MuJoCo behind it

            arena = [name for name in unknown if name in PHYSICS_FIELDS]
            note = (f"; {', '.join(arena)}: of the arena only (backend 'mujoco')"
                    if arena else "")
            raise UnexpectedKeywordError.naming(
                "backend 'grid'", unknown,
                f"the scenario fields {list(SCENARIO_FIELDS)} and the grid's options "
                f"{list(cls.OPTIONS)}{note}")
        profile = check_choice("physics_profile", options.get("physics_profile", "ideal"),
                               tuple(PROFILES))
        values = {name: PROFILES[profile][name] if options.get(name) is None else options[name]
                  for name in SENSING_FIELDS}
        return SensingConfig(**values, randomise=check_randomise(options.get("randomise",
                                                                             "off")))

    @classmethod
    def check_options(cls, options: dict[str, Any]) -> dict[str, Any]:
        """The validated options of a grid backend, as it reads them, in the order given."""
        cfg = cls.sensing_config(options)
        return {name: options[name] if name == "physics_profile" else getattr(cfg, name)
                for name in options}

    # ------------------------------------------------------------ episodes
    def reset(self, seeds: Sequence[int | None] | None = None,
              envs: Sequence[int] | np.ndarray | None = None,
              options: Sequence[dict | None] | None = None) -> None:
        super().reset(seeds=seeds, envs=envs, options=options)
        if self.sensors is None:
            return
        cfg, sc = self.sensing, self.scenario
        for b in range(self.num_envs) if envs is None else np.asarray(envs, np.int64):
            b = int(b)
            # As the arena: one child of the episode seed per episode, its streams by name.
            streams = EpisodeStreams(self.spawn_episode_seed(b))
            levels = None
            if cfg.randomise == "uniform":
                drawn = draw_levels({name: getattr(cfg, name) for name in SENSING_FIELDS},
                                    streams["randomise"])
                levels = SensingConfig(**drawn)
                for name, value in drawn.items():
                    self._levels[name][b] = value
            self._draws[b] = draws = SensorDraws(cfg, sc.n_agents, sc.n_pursuers, 0,
                                                 sc.max_steps + 1, streams, levels)
            self.sensors.record(self, b, draws, fresh=True)

    def step(self, actions: Any, active: np.ndarray | None = None) -> StepOutcome:
        out = super().step(actions, active)
        if self.sensors is not None:
            self.sensors.record_step(self, self._draws.__getitem__, active, self.num_envs,
                                     actions)
        return out

    def levels(self) -> dict[str, np.ndarray]:
        """(B,) level of each sensing field in each env's current episode: its
        ``randomise`` draw, else the configured value."""
        return {name: value.copy() for name, value in self._levels.items()}

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Empty, or with ``randomise`` on, ``level_<field>`` of each sensing field."""
        if self.sensing.randomise == "off":
            return {}
        return {f"level_{name}": value for name, value in self.levels().items()}

    def sensed(self) -> SensorHistory | None:
        return self.sensors

    def render(self, env_index: int = 0, overlay: dict | None = None, **kwargs: Any
               ) -> np.ndarray:
        from .render_grid import render_grid

        return render_grid(self, env_index, overlay=overlay, **kwargs)

    def close(self) -> None:
        pass


def backend_class(name: str) -> type:
    """Resolve a backend name to its class, with an error listing the allowed names."""
    if not isinstance(name, str) or name not in BACKENDS:
        raise ConfigError(f"backend must be one of {tuple(BACKENDS)}, got {name!r}")
    module, _, attr = BACKENDS[name].partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except ModuleNotFoundError as err:
        raise ConfigError(f"backend {name!r} is not available here: {err}") from err


def make_backend(name: str, scenario: Scenario, num_envs: int = 1, **options: Any) -> Backend:
    """Build backend ``name`` for ``num_envs`` environments of ``scenario``."""
    return backend_class(name)(scenario, num_envs, **options)


def check_backend_options(backend: str, options: dict[str, Any]) -> dict[str, Any]:
    """The options of backend ``backend`` validated and normalised (values as the backend
    reads them), in the order given. Every error starts with the name of the option at
    fault, so a caller can put its own spelling in front (``--backend-option NAME``)."""
    if not isinstance(options, dict) or not all(isinstance(k, str) for k in options):
        raise ConfigError(f"backend options must be a table of NAME=VALUE, got {options!r}")
    from ..physics.config import PHYSICS_FIELDS, PhysicsConfig

    if backend == "grid":
        check, allowed = GridBackend.check_options, GridBackend.OPTIONS
    elif backend == "mujoco":
        def check(given: dict[str, Any]) -> dict[str, Any]:
            config = PhysicsConfig.from_options(**given)
            # Realism fields given as None take the profile's value: record what is used.
            return {name: getattr(config, name) for name in given}
        allowed = PHYSICS_FIELDS
    else:
        backend_class(backend)  # the error listing the allowed names
        return dict(options)
    for name in options:
        if name not in allowed:
            other = {"grid": GridBackend.OPTIONS, "mujoco": PHYSICS_FIELDS}
            owner = [b for b in other if b != backend and name in other[b]]
            hint = (" (a scenario field: give it with --set)" if name in SCENARIO_FIELDS
                    else f" (an option of backend {owner[0]!r})" if owner else "")
            raise ConfigError(f"{name} is not an option of backend {backend!r}{hint}; "
                              f"allowed: {', '.join(allowed) or 'none'}")
    try:
        return check(dict(options))
    except ConfigError as err:
        # Name the option whose value is wrong on its own, else all (a joint bound).
        for name, value in options.items():
            try:
                check({name: value})
            except ConfigError as alone:
                raise ConfigError(f"{name}={value!r}: {alone}") from None
        raise ConfigError(f"{', '.join(options)}: {err}") from None
