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
    """The exact grid game (DESIGN §2) as a backend; takes no options."""

    OPTIONS: tuple[str, ...] = ()

    def __init__(self, scenario: Scenario, num_envs: int = 1, **options: Any):
        if options:
            raise UnexpectedKeywordError.naming(
                "backend 'grid'", list(options),
                f"the scenario fields {list(SCENARIO_FIELDS)} (the grid has no options)")
        super().__init__(scenario, num_envs)
        self._renderer = None

    def diagnostics(self) -> dict[str, np.ndarray]:
        return {}

    def sensed(self) -> None:
        return None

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
