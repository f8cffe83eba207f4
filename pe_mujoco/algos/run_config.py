"""The run configuration of one training (everything that is not an algorithm hyperparameter).

Defaults are the paper protocol (§5.1, DESIGN §6): 1,000 episodes of one env on the grid.
Field names are CLI flags (``episodes`` -> ``--episodes``) and keys of the ``train/`` files.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..config import SCENARIO_FIELDS, ConfigError, Scenario, make_scenario
from ..envs.backends import BACKENDS
from ..validate import check_bool, check_choice, check_int, check_names, flag


@dataclass(frozen=True)
class RunConfig:
    """Where, how long and how observed one training runs."""

    algo: str = "mhddpg"
    """Algorithm: a key of ``pe_mujoco.algos.ALGORITHMS``."""
    scenario: str = "paper"
    """Scenario preset name (DESIGN §4)."""
    scenario_overrides: dict[str, Any] = field(default_factory=dict)
    """Scenario fields changed from the preset (``--set FIELD=VALUE``)."""
    backend: str = "grid"
    """Backend of the training env: 'grid' or 'mujoco'."""
    seed: int = 0
    """Seed of everything random in the run (networks, noise, buffer, env episodes)."""
    episodes: int = 1000
    """Training episodes, summed over the envs (paper §5.1: 1,000)."""
    num_envs: int = 1
    """Envs stepped together (1 = the paper protocol: one gradient step per game step)."""
    eval_every: int = 50
    """Noise-free evaluation on the validation seeds every this many episodes (0 = never)."""
    eval_episodes: int = 100
    """Episodes of each periodic validation evaluation (seeds 20_000 + i)."""
    checkpoint_every: int = 50
    """Write the resumable checkpoint every this many episodes (and at the end)."""
    torch_threads: int = 1
    """torch intra-op threads (1 is fastest for 2x128 MLPs on a shared 2-core machine)."""
    progress: bool = True
    """Show the progress bar (episode, success, return, SPS) on stderr."""
    tensorboard: bool = True
    """Also write TensorBoard event files under OUT/tb (the CSV logs are always written)."""

    def __post_init__(self) -> None:
        if not isinstance(self.algo, str) or not self.algo:
            raise ConfigError(f"--algo must be an algorithm name, got {self.algo!r}")
        check_choice(flag("backend"), self.backend, tuple(BACKENDS))
        if not isinstance(self.scenario_overrides, dict):
            raise ConfigError(f"--set: scenario_overrides must be a dict of scenario fields, "
                              f"got {self.scenario_overrides!r}")
        check_names("--set scenario field(s)", list(self.scenario_overrides), SCENARIO_FIELDS)
        self.scenario_value()  # validates the preset name and the overrides
        check_int(flag("seed"), self.seed, 0)
        for name in ("episodes", "num_envs", "eval_episodes", "checkpoint_every",
                     "torch_threads"):
            check_int(flag(name), getattr(self, name), 1)
        check_int(flag("eval_every"), self.eval_every, 0)
        for name in ("progress", "tensorboard"):
            check_bool(flag(name), getattr(self, name))

    def scenario_value(self) -> Scenario:
        """The validated ``Scenario`` of this run (preset + overrides)."""
        try:
            return make_scenario(self.scenario, **self.scenario_overrides)
        except ConfigError as err:
            raise ConfigError(f"--scenario/--set: {err}") from None

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["scenario_overrides"] = dict(self.scenario_overrides)
        return out

    def replace(self, **changes: Any) -> RunConfig:
        return dataclasses.replace(self, **changes)


# Fields that may differ between a run and its resumption (they do not change the numbers).
RESUMABLE_CHANGES = ("episodes", "progress", "tensorboard", "torch_threads")


def config_from_dict(cls: type, values: dict[str, Any], where: str) -> Any:
    """Build dataclass ``cls`` from ``values``; unknown keys are an error naming ``where``."""
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown setting(s) {', '.join(map(flag, unknown))}; "
                          f"allowed: {', '.join(map(flag, names))}")
    coerced = {}
    for key, value in values.items():
        default = names[key].default
        # JSON/TOML hold tuples as lists; hidden=(128, 128) is a tuple field.
        if isinstance(value, list) and isinstance(default, tuple):
            value = tuple(value)
        coerced[key] = value
    return cls(**coerced)
