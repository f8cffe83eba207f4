"""The SPEC of a sweep: which learners train where, and the evaluation matrix they face.

A SPEC is a TOML file (``train/protocol-paper.toml``)::

    algos = ["mhddpg", "ddpg", "ppo", "dqn"]
    scenarios = ["paper"]
    seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    episodes = 1000
    heuristics = ["pursuit-only", "equal-weights"]   # optional (this is the default)

    [hyperparameters]        # optional: applied to every algorithm that has the field
    noise_sigma = 0.1

    [hyperparameters.dqn]    # optional: one algorithm only
    epsilon_decay_steps = 30000

    [run]                    # optional: RunConfig fields (eval_every, checkpoint_every, ...)
    eval_every = 50

    [evaluate]
    presets = ["dense-15", "fast-evaders", "dynamic-obstacles", "static-obstacles"]
    backends = ["grid", "mujoco"]
    episodes = 1000          # per grid evaluation
    mujoco_episodes = 200    # per MuJoCo evaluation (conflicts = "physics")
    trace_steps = 1000       # traced steps of each Multi-Head DDPG run (Figs. 7-9)

    [robustness]             # optional: robustness curves of every policy (MuJoCo arena)
    scenario = "paper"       # default: the first of scenarios
    perturbations = ["obs_noise", "obs_delay"]   # default: every one of the table
    levels = 4               # default: every level of the table
    episodes = 100           # per level (the default)
    bodies = ["holonomic"]   # the default

Every policy is evaluated on its training scenario plus ``presets``; the heuristics on every
training scenario plus ``presets``. With ``[robustness]`` every trained run and every
heuristic also gets its robustness curves on the MuJoCo arena (``pe-mujoco robustness``),
and the section may be added to a finished sweep. Every name is checked here, before any
run starts.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import PRESETS
from ..policies import HEURISTICS
from ..validate import ConfigError, check_choice, check_int, check_names

TOP_KEYS = ("algos", "scenarios", "seeds", "episodes", "heuristics", "hyperparameters", "run",
            "evaluate", "robustness")
EVALUATE_KEYS = ("presets", "backends", "episodes", "mujoco_episodes", "trace_steps")
ROBUSTNESS_KEYS = ("scenario", "perturbations", "levels", "episodes", "bodies")
BACKENDS = ("grid", "mujoco")
# Run settings a SPEC may not set: the sweep owns them.
SWEEP_OWNED_RUN_FIELDS = ("algo", "scenario", "seed", "episodes", "progress")
DEFAULT_HEURISTICS = ("pursuit-only", "equal-weights")


@dataclass(frozen=True)
class EvaluateSpec:
    presets: tuple[str, ...] = ()
    backends: tuple[str, ...] = ("grid",)
    episodes: int = 1000
    mujoco_episodes: int = 200
    trace_steps: int = 1000


@dataclass(frozen=True)
class RobustnessSpec:
    """The ``[robustness]`` section: ``levels`` None keeps every level of the table."""

    scenario: str
    perturbations: tuple[str, ...]
    levels: int | None
    episodes: int
    bodies: tuple[str, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A validated SPEC (see the module docstring for the file format)."""

    algos: tuple[str, ...]
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    episodes: int
    heuristics: tuple[str, ...] = DEFAULT_HEURISTICS
    hyperparameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    run: dict[str, Any] = field(default_factory=dict)
    evaluate: EvaluateSpec = EvaluateSpec()
    robustness: RobustnessSpec | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain, order-stable data (the SWEEP_DIR's ``spec.json``); a SPEC without
        ``[robustness]`` has no such key, as before the section existed."""
        data = json.loads(json.dumps(dataclasses.asdict(self)))
        if data["robustness"] is None:
            del data["robustness"]
        return data

    def presets_for(self, scenario: str) -> tuple[str, ...]:
        """The presets a policy trained on ``scenario`` is evaluated on (its own first)."""
        return tuple(dict.fromkeys((scenario, *self.evaluate.presets)))

    def episodes_for(self, backend: str) -> int:
        return self.evaluate.episodes if backend == "grid" else self.evaluate.mujoco_episodes


def _names(where: str, value: Any, allowed: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where} must be a non-empty list, got {value!r}")
    for v in value:
        check_choice(f"{where} entry", v, tuple(allowed))
    if len(set(value)) != len(value):
        raise ConfigError(f"{where} lists a name twice: {value}")
    return tuple(value)


def _hyperparameters(table: Any, algos: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Per-algorithm hyperparameters: shared keys go to every algorithm that has the field."""
    from ..algos import ALGORITHMS
    from ..algos.trainer import resolve_algorithm

    if not isinstance(table, dict):
        raise ConfigError(f"[hyperparameters] must be a table, got {table!r}")
    fields = {a: {f.name for f in dataclasses.fields(resolve_algorithm(a)[1])} for a in algos}
    out: dict[str, dict[str, Any]] = {a: {} for a in algos}
    for key, value in table.items():
        if isinstance(value, dict):
            check_choice("[hyperparameters.ALGO] table", key, tuple(ALGORITHMS))
            if key not in algos:
                raise ConfigError(f"[hyperparameters.{key}]: {key} is not in algos {list(algos)}")
            check_names(f"[hyperparameters.{key}] key(s)", list(value), sorted(fields[key]))
            out[key].update(value)
            continue
        takers = [a for a in algos if key in fields[a]]
        if not takers:
            raise ConfigError(f"[hyperparameters] {key!r} is a field of none of {list(algos)}")
        for a in takers:
            out[a].setdefault(key, value)
    return {a: v for a, v in out.items() if v}


def parse_spec(data: dict[str, Any], where: str = "SPEC") -> SweepSpec:
    """Validate a SPEC's table; every error names the key and the allowed values."""
    from ..algos import ALGORITHMS
    from ..algos.run_config import RunConfig

    check_names(f"{where} key(s)", list(data), TOP_KEYS)
    for key in ("algos", "scenarios", "seeds", "episodes", "evaluate"):
        if key not in data:
            raise ConfigError(f"{where} lacks the key {key!r} (required: algos, scenarios, "
                              f"seeds, episodes, [evaluate])")
    algos = _names("algos", data["algos"], sorted(ALGORITHMS))
    scenarios = _names("scenarios", data["scenarios"], sorted(PRESETS))
    seeds = data["seeds"]
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"seeds must be a non-empty list of ints >= 0, got {seeds!r}")
    seeds = tuple(check_int("seeds entry", s, 0) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds lists a seed twice: {list(seeds)}")
    episodes = check_int("episodes", data["episodes"], 1)
    heuristics = (_names("heuristics", data["heuristics"], HEURISTICS)
                  if "heuristics" in data else DEFAULT_HEURISTICS)
    run = data.get("run", {})
    if not isinstance(run, dict):
        raise ConfigError(f"[run] must be a table, got {run!r}")
    run_fields = [f.name for f in dataclasses.fields(RunConfig)
                  if f.name not in SWEEP_OWNED_RUN_FIELDS]
    check_names("[run] key(s)", list(run), run_fields)
    ev = data["evaluate"]
    if not isinstance(ev, dict):
        raise ConfigError(f"[evaluate] must be a table, got {ev!r}")
    check_names("[evaluate] key(s)", list(ev), EVALUATE_KEYS)
    evaluate = EvaluateSpec(
        presets=_names("[evaluate] presets", ev["presets"], sorted(PRESETS))
        if ev.get("presets") else (),
        backends=_names("[evaluate] backends", ev.get("backends", ["grid"]), BACKENDS),
        episodes=check_int("[evaluate] episodes", ev.get("episodes", 1000), 1),
        mujoco_episodes=check_int("[evaluate] mujoco_episodes", ev.get("mujoco_episodes", 200),
                                  1),
        trace_steps=check_int("[evaluate] trace_steps", ev.get("trace_steps", 1000), 1))
    spec = SweepSpec(algos=algos, scenarios=scenarios, seeds=seeds, episodes=episodes,
                     heuristics=heuristics,
                     hyperparameters=_hyperparameters(data.get("hyperparameters", {}), algos),
                     run=dict(run), evaluate=evaluate,
                     robustness=(_robustness(data["robustness"], scenarios)
                                 if "robustness" in data else None))
    _check_configs(spec)
    return spec


def _robustness(table: Any, scenarios: tuple[str, ...]) -> RobustnessSpec:
    from .robustness import (
        DEFAULT_BODIES,
        DEFAULT_EPISODES,
        check_bodies,
        check_levels,
        check_perturbations,
    )

    if not isinstance(table, dict):
        raise ConfigError(f"[robustness] must be a table, got {table!r}")
    check_names("[robustness] key(s)", list(table), ROBUSTNESS_KEYS)
    scenario = check_choice("[robustness] scenario", table.get("scenario", scenarios[0]),
                            tuple(sorted(PRESETS)))
    lists = {}
    for key in ("perturbations", "bodies"):
        value = table.get(key)
        if value is not None and (not isinstance(value, list) or not value
                                  or not all(isinstance(v, str) for v in value)):
            raise ConfigError(f"[robustness] {key} must be a non-empty list of names, "
                              f"got {value!r}")
        lists[key] = value
    try:
        perturbations = check_perturbations(lists["perturbations"])
        bodies = check_bodies(lists["bodies"] or list(DEFAULT_BODIES))
        levels = check_levels(table.get("levels"))
    except ConfigError as err:
        raise ConfigError(f"[robustness] {err}") from None
    episodes = check_int("[robustness] episodes", table.get("episodes", DEFAULT_EPISODES), 1)
    return RobustnessSpec(scenario, perturbations, levels, episodes, bodies)


def run_configs(algo: str, scenario: str, seed: int, episodes: int, run: dict[str, Any],
                hyperparameters: dict[str, Any]) -> tuple[Any, Any]:
    """``(RunConfig, algorithm config)`` of one run of a sweep (no progress bar, one torch
    thread: the sweep runs one job per core)."""
    from ..algos.run_config import RunConfig, config_from_dict
    from ..algos.trainer import resolve_algorithm

    run_cfg = config_from_dict(RunConfig, {**run, "algo": algo, "scenario": scenario,
                                           "seed": seed, "episodes": episodes,
                                           "progress": False, "torch_threads": 1}, "[run]")
    _, cfg_cls = resolve_algorithm(algo)
    return run_cfg, config_from_dict(cfg_cls, hyperparameters, f"[hyperparameters] of {algo}")


def _check_configs(spec: SweepSpec) -> None:
    """Build every run's configs once, so a bad value stops the sweep before it starts."""
    for algo in spec.algos:
        for scenario in spec.scenarios:
            run_configs(algo, scenario, spec.seeds[0], spec.episodes, spec.run,
                        spec.hyperparameters.get(algo, {}))


def load_spec(path: str | Path) -> SweepSpec:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"SPEC {str(path)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"SPEC {str(path)!r} is not valid TOML: {err}") from None
    return parse_spec(data, f"SPEC {p.name}")
