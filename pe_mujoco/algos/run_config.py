"""The run configuration of one training (everything that is not an algorithm hyperparameter).

Defaults are the paper protocol (§5.1, DESIGN §6): 1,000 episodes of one env on the grid.
Field names are CLI flags (``episodes`` -> ``--episodes``) and keys of the ``train/`` files.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..config import SCENARIO_FIELDS, ConfigError, Scenario, make_scenario
from ..envs.backends import BACKENDS, check_backend_options
from ..validate import check_bool, check_choice, check_int, check_names, check_number, flag

SHAPING_TARGETS = ("flank", "herd")  # whose target cell the shaping distance d measures
STAGE_KEEPS = ("n_pursuers", "n_evaders", "memory", "extra_forces", "history", "stay_norm")
"""Scenario fields a curriculum stage keeps: they fix the observation layout, the global
state's size and Eq. 19 of the learner built for the run's scenario."""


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
    """Backend of the training env and of the validation evaluations: 'grid' or 'mujoco'."""
    backend_options: dict[str, Any] = field(default_factory=dict)
    """Options of the backend (``--backend-option NAME=VALUE``, repeatable; a [backend] table
    in files), e.g. conflicts=physics physics_profile=harsh on 'mujoco' (DESIGN §5). The
    training envs and the validation evaluations both run with them."""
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
    shaping: float = 0.0
    """Potential-based reward shaping from the flank distance, coefficient c >= 0 (DESIGN §6;
    0 = off): the learner is paid r + γ Φ(o') - Φ(o), Φ(o') = 0 after termination, with
    Φ = -c d / r_s, d the Manhattan length of the pursuer's encircle target offset, or
    √2 r_s + 1 with no evader in sight. Logged returns and evaluations stay Eq. 6; the
    episode's shaping sum is the ``shaping`` column."""
    shaping_target: str = "flank"
    """Whose target cell d measures (DESIGN §6): ``flank``, the encircle target; ``herd``, the
    herd heuristic's, i.e. the beater cell b for the pursuer F_herd makes the beater and the
    encircle target for every other."""
    curriculum: dict[str, Any] = field(default_factory=dict)
    """Scenario fields of the curriculum stage (FIELD=VALUE, repeatable; a [curriculum] table
    in files), applied over the run's scenario for the first --curriculum-episodes, e.g. k=2
    on surround-k3. The stage keeps n_pursuers, n_evaders, memory, extra_forces, history
    and stay_norm; validation always plays the run's own scenario."""
    curriculum_episodes: int = 0
    """Training episodes played on the --curriculum stage, rounded up to a multiple of
    --checkpoint-every (the env switches only between segments, so resume stays exact)."""
    penalty_warmup: int = 0
    """The learner is not charged the invalid-move penalty r_m of Eq. 6 until this many
    training episodes have ended (0 = off); logged returns and evaluations keep it."""
    init_from: str = ""
    """Fine-tune: start from the networks of this run directory (its best.pt) or checkpoint
    file, whose architecture must match ('' = from scratch; DESIGN §6 says what is taken
    over). The lineage goes into config.json and every checkpoint."""

    def __post_init__(self) -> None:
        if not isinstance(self.algo, str) or not self.algo:
            raise ConfigError(f"--algo must be an algorithm name, got {self.algo!r}")
        check_choice(flag("backend"), self.backend, tuple(BACKENDS))
        self._check_backend_options()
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
        object.__setattr__(self, "shaping", check_number(flag("shaping"), self.shaping, 0.0))
        check_choice(flag("shaping_target"), self.shaping_target, SHAPING_TARGETS)
        check_int(flag("penalty_warmup"), self.penalty_warmup, 0)
        if not isinstance(self.init_from, str):
            raise ConfigError(f"--init-from must be a run directory or a checkpoint file "
                              f"(a path), got {self.init_from!r}")
        self._check_curriculum()

    def _check_backend_options(self) -> None:
        if not isinstance(self.backend_options, dict):
            raise ConfigError(f"--backend-option: backend_options must be a table of the "
                              f"backend's options (NAME=VALUE), got {self.backend_options!r}")
        try:
            options = check_backend_options(self.backend, self.backend_options)
        except ConfigError as err:
            raise ConfigError(f"--backend-option {err} (--backend {self.backend})") from None
        object.__setattr__(self, "backend_options", options)

    def _check_curriculum(self) -> None:
        check_int(flag("curriculum_episodes"), self.curriculum_episodes, 0)
        if not isinstance(self.curriculum, dict):
            raise ConfigError(f"--curriculum must be a table of scenario fields "
                              f"(FIELD=VALUE), got {self.curriculum!r}")
        if not self.curriculum:
            if self.curriculum_episodes:
                raise ConfigError(f"--curriculum-episodes {self.curriculum_episodes} needs "
                                  f"--curriculum FIELD=VALUE: the scenario fields of the stage")
            return
        check_names("--curriculum scenario field(s)", list(self.curriculum), SCENARIO_FIELDS)
        if self.curriculum_episodes < 1:
            raise ConfigError(f"--curriculum-episodes must be >= 1 with --curriculum (the "
                              f"training episodes played on the stage), got "
                              f"{self.curriculum_episodes}")
        stage, real = self.curriculum_scenario(), self.scenario_value()
        if stage == real:
            raise ConfigError(f"--curriculum {self.curriculum}: the stage equals the run's "
                              f"scenario; give at least one field that differs")
        kept = [f"{k} {getattr(stage, k)!r} (the run has {getattr(real, k)!r})"
                for k in STAGE_KEEPS if getattr(stage, k) != getattr(real, k)]
        if kept:
            raise ConfigError(f"--curriculum may not change {', '.join(kept)}: the stage must "
                              f"keep {', '.join(STAGE_KEEPS)}, which size the learner's "
                              f"observation, state and actions")

    def scenario_value(self) -> Scenario:
        """The validated ``Scenario`` of this run (preset + overrides)."""
        try:
            return make_scenario(self.scenario, **self.scenario_overrides)
        except ConfigError as err:
            raise ConfigError(f"--scenario/--set: {err}") from None

    def curriculum_scenario(self) -> Scenario:
        """The validated ``Scenario`` of the curriculum stage: the run's with --curriculum."""
        try:
            return make_scenario(self.scenario, **{**self.scenario_overrides,
                                                   **self.curriculum})
        except ConfigError as err:
            raise ConfigError(f"--curriculum: {err}") from None

    def curriculum_segments(self) -> int:
        """Training segments (``checkpoint_every`` episodes each) played on the stage."""
        return -(-self.curriculum_episodes // self.checkpoint_every)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["scenario_overrides"] = dict(self.scenario_overrides)
        out["backend_options"] = dict(self.backend_options)
        out["curriculum"] = dict(self.curriculum)
        return out

    def replace(self, **changes: Any) -> RunConfig:
        return dataclasses.replace(self, **changes)


# Fields that may differ between a run and its resumption (they do not change the numbers).
RESUMABLE_CHANGES = ("episodes", "progress", "tensorboard", "torch_threads")
# Backend options of that kind: how many threads step the arenas.
RESUMABLE_BACKEND_OPTIONS = ("threads",)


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
