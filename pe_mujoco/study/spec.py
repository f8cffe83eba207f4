"""The SPEC of a sweep: which learners train where, and the evaluation matrix they face.

A SPEC is a TOML file (``train/protocol-paper.toml``)::

    algos = ["mhddpg", "ddpg", "ppo", "dqn"]
    scenarios = ["paper"]
    seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    episodes = 1000
    heuristics = ["pursuit-only", "equal-weights"]   # optional (this is the default)
    reference = "mhddpg"     # optional (the default): the row the report tests the others against

    [hyperparameters]        # optional: applied to every algorithm that has the field
    noise_sigma = 0.1

    [hyperparameters.dqn]    # optional: one algorithm only
    epsilon_decay_steps = 30000

    [run]                    # optional: RunConfig fields (eval_every, checkpoint_every, ...)
    eval_every = 50

    [backend]                # optional: where every trained run learns (default: the grid)
    name = "mujoco"          # the backend; the other keys are its options
    conflicts = "physics"

    [evaluate]
    presets = ["dense-15", "fast-evaders", "dynamic-obstacles", "static-obstacles"]
    backends = ["grid", "mujoco"]
    episodes = 1000          # per grid evaluation
    mujoco_episodes = 200    # per MuJoCo evaluation (conflicts = "physics")
    trace_steps = 1000       # traced steps of each Multi-Head DDPG run (Figs. 7-9)
    roles_episodes = 200     # grid episodes of the role weights per situation (0: none)
    profiles = ["ideal", "harsh"]                  # optional: arena evaluations (physics
    profile_presets = {harsh = ["fast-evaders"]}   # mode) under profiles; docs/sweeps.md

    [transfer]               # optional: the report's trained-on x tested-on table
    diffdrive_episodes = 100 # the wheeled robots' evaluation of each group's best row
    diffdrive_profile = "realistic"
    select_profile = "harsh" # the best row: highest mean success on the validation seeds
    select_episodes = 200    # on the arena (physics mode) under this profile, per seed
    [transfer.groups]        # per learner its rows, the first its grid-trained baseline
    mhddpg = ["mhddpg", "mhddpg-arena"]

    [robustness]             # optional: robustness curves of every policy (MuJoCo arena)
    scenario = "paper"       # default: the first of scenarios
    perturbations = ["obs_noise", "obs_delay"]   # default: every one of the table
    levels = 4               # default: every level of the table
    episodes = 100           # per level (the default)
    bodies = ["holonomic"]   # the default

Every policy is evaluated on its training scenario plus ``presets``; the heuristics on every
training scenario plus ``presets``. With ``[robustness]`` every trained run and every
heuristic also gets its robustness curves on the MuJoCo arena (``pe-mujoco robustness``),
and the section may be added to a finished sweep. A saved sweep also accepts a SPEC that only
adds algos, variants, scenarios, seeds or heuristics. Every run of Multi-Head DDPG (or of a
variant of it) and every heuristic with role weights (``pursuit-only``, ``equal-weights``)
gets its role weights per situation (``pe-mujoco roles``) over ``roles_episodes`` grid
episodes of its training preset; 0 turns them off, and a spec.json saved before the key
existed holds its default. ``reference`` names the entry of ``algos`` whose seeds the
report's significance tests and probabilities of improvement set against every other row
(an ablation tests each variant against its base); it changes no job, so it may change on a
saved sweep. Every name is checked here, before any run starts.

Variants: one algorithm in several configurations side by side (an ablation table). An
entry of ``algos`` is an algorithm name or the name of a ``[variants.NAME]`` table::

    algos = ["mhddpg", "mhddpg-plus", "dqn"]

    [variants.mhddpg-plus]
    algo = "mhddpg"                          # required: the algorithm it configures
    label = "MH-DDPG + flank/search/hold"    # optional: its name in tables and legends
    hyperparameters = { heads = ["goal", "coh", "sep", "flank", "search", "hold"] }
    run = { eval_every = 25 }                # optional: RunConfig fields over [run]
    scenario = { memory = true, stay_norm = 0.5 }   # optional: see below

A variant trains like its algorithm, with its ``hyperparameters`` over the SPEC's for that
algorithm and its ``run`` over ``[run]`` (``scenario_overrides`` merges field by field:
they change the training game only). Its ``scenario`` fields change the game it trains on
*and* every game its policies are evaluated, traced and perturbed on, since the policy is
executed under them (``stay_norm``, ``memory``, ...). Its runs are
``<variant>-<scenario>-s<seed>`` and their results record ``"variant"`` beside ``"algo"``;
the report gives it a row and a curve of its own, in ``algos`` order, and tests it against
Multi-Head DDPG itself. Traces are recorded for every variant of ``mhddpg``; the episode
strip stays Multi-Head DDPG's. A variant's name may not be an algorithm's or a heuristic's,
two variants may not share a label, and every defined variant must be listed in ``algos``.

A variant may also set ``backend = {...}`` (its training backend and options over
``[backend]``, option by option while the backend stays; none of the SPEC's options when it
picks another), ``episodes`` (its runs' training budget) and ``init_from = "ENTRY"``: each of
its runs then starts from the networks of ENTRY's run of the same scenario and seed (ENTRY
another entry of the same algorithm; the training waits for that run). The evaluation matrix
is the same for every row whatever it trained on.

Selection (``[selection]``): every choice among candidates made on the validation seeds, the
chosen configuration confirmed on fresh training seeds and reported on the evaluation
seeds::

    [selection]
    episodes = 1000          # validation episodes (seeds 20000+i) of each candidate's run
    metric = "success_rate"  # what picks (ties: fewer steps to capture, then the listed order)
    confirm_seeds = [100, 101, 102, 103, 104]
    [selection.groups]       # per group its candidates, entries of algos
    mhddpg = ["mhddpg", "mhddpg-plus"]

Every candidate trains on ``seeds`` (the selection seeds) like any entry, and each of its
runs also plays ``episodes`` grid episodes of the validation seeds on its training
scenario. Per group, training scenario and confirmation seed, a ``confirm`` job waits for
those results, picks the group's candidate with them alone and trains it on the
confirmation seed (``confirm-<group>-<scenario>-s<seed>``), which is then evaluated on the
evaluation seeds (the training scenario on the grid, ``[evaluate]`` ``episodes``). The
confirmation seeds may not be training seeds a choice used (``seeds``), the validation and
evaluation blocks may not overlap for the episode counts given, a candidate belongs to one
group and may not fine-tune (``init_from``: its source has no run on a confirmation seed).
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import PRESETS, SCENARIO_FIELDS, make_scenario
from ..policies import HEURISTICS
from ..validate import ConfigError, check_choice, check_int, check_names
from .paths import CONFIRM_PREFIX

TOP_KEYS = ("algos", "scenarios", "seeds", "episodes", "heuristics", "reference",
            "hyperparameters", "run", "backend", "evaluate", "robustness", "variants",
            "transfer", "selection")
VARIANT_KEYS = ("algo", "label", "hyperparameters", "run", "scenario", "backend", "init_from",
                "episodes")
# Variant names become directory names and run ids (<variant>-<scenario>-s<seed>).
VARIANT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")
EVALUATE_KEYS = ("presets", "backends", "episodes", "mujoco_episodes", "trace_steps",
                 "roles_episodes", "profiles", "profile_presets")
TRANSFER_KEYS = ("groups", "diffdrive_episodes", "diffdrive_profile", "select_profile",
                 "select_episodes")
# The wheeled robots' evaluation of each group's best row (``[transfer]``).
DEFAULT_DIFFDRIVE_EPISODES = 100
DEFAULT_DIFFDRIVE_PROFILE = "realistic"
DEFAULT_SELECT_PROFILE = "harsh"
DEFAULT_SELECT_EPISODES = 200
DEFAULT_ROLES_EPISODES = 200
SELECTION_KEYS = ("groups", "episodes", "metric", "confirm_seeds")
# What may pick a group's candidate: the higher the better, over its runs' validation.
SELECTION_METRICS = ("success_rate", "avg_reward_mean")
DEFAULT_SELECTION_EPISODES = 1000
DEFAULT_SELECTION_METRIC = "success_rate"
# The first seeds of the episode blocks (evaluation.episodes.SEED_SETS): evaluation
# episodes 10_000 + i, validation episodes 20_000 + i.
EVALUATION_BASE, VALIDATION_BASE = 10_000, 20_000
ROBUSTNESS_KEYS = ("scenario", "perturbations", "levels", "episodes", "bodies")
BACKENDS = ("grid", "mujoco")
# Run settings a SPEC may not set: the sweep owns them.
SWEEP_OWNED_RUN_FIELDS = ("algo", "scenario", "seed", "episodes", "progress")
DEFAULT_HEURISTICS = ("pursuit-only", "equal-weights")
DEFAULT_REFERENCE = "mhddpg"


@dataclass(frozen=True)
class EvaluateSpec:
    presets: tuple[str, ...] = ()
    backends: tuple[str, ...] = ("grid",)
    episodes: int = 1000
    mujoco_episodes: int = 200
    trace_steps: int = 1000
    roles_episodes: int = DEFAULT_ROLES_EPISODES
    profiles: tuple[str, ...] = ()
    """Physics profiles the training scenario is evaluated under on the arena (physics
    mode); ``"ideal"`` is the ``<scenario>-mujoco`` evaluation of ``backends``."""
    profile_presets: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Per physics profile, presets evaluated under it on the arena (physics mode)."""

    def conditions_for(self, scenario: str) -> list[tuple[str, str | None]]:
        """``(preset, profile)`` of every arena evaluation under a profile of a policy
        trained on ``scenario`` (profile None: the ideal arena, today's ``mujoco``)."""
        out = [(scenario, None if p == "ideal" else p) for p in self.profiles]
        out += [(preset, None if p == "ideal" else p)
                for p, presets in self.profile_presets.items() for preset in presets]
        return list(dict.fromkeys(out))


@dataclass(frozen=True)
class TransferSpec:
    """The ``[transfer]`` table: the rows of the trained-on x tested-on table, grouped by
    learner, the first of each group its grid-trained baseline; the best row of each group
    is evaluated on the wheeled robots. Rows trained on different backends validated on
    different games during training, so the best row is chosen on a common one: every
    seed's ``best.pt`` plays ``select_episodes`` validation episodes (seeds 20000+i) on the
    arena in physics mode under ``select_profile``."""

    groups: dict[str, tuple[str, ...]]
    diffdrive_episodes: int = DEFAULT_DIFFDRIVE_EPISODES
    diffdrive_profile: str = DEFAULT_DIFFDRIVE_PROFILE
    select_profile: str = DEFAULT_SELECT_PROFILE
    select_episodes: int = DEFAULT_SELECT_EPISODES


@dataclass(frozen=True)
class SelectionSpec:
    """The ``[selection]`` section (module docstring): per group its candidates, entries of
    ``algos``; the fresh training seeds the chosen one is confirmed on."""

    groups: dict[str, tuple[str, ...]]
    confirm_seeds: tuple[int, ...]
    episodes: int = DEFAULT_SELECTION_EPISODES
    metric: str = DEFAULT_SELECTION_METRIC

    def group_of(self, entry: str) -> str | None:
        """The group ``entry`` is a candidate of (None: of no group)."""
        return next((g for g, rows in self.groups.items() if entry in rows), None)


@dataclass(frozen=True)
class RobustnessSpec:
    """The ``[robustness]`` section: ``levels`` None keeps every level of the table."""

    scenario: str
    perturbations: tuple[str, ...]
    levels: int | None
    episodes: int
    bodies: tuple[str, ...]


@dataclass(frozen=True)
class VariantSpec:
    """A ``[variants.NAME]`` table: ``algo`` with other settings (module docstring)."""

    algo: str
    label: str | None = None
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    run: dict[str, Any] = field(default_factory=dict)
    scenario: dict[str, Any] = field(default_factory=dict)
    backend: dict[str, Any] = field(default_factory=dict)
    """The training backend (``name``) and its options, over the SPEC's ``[backend]``."""
    init_from: str | None = None
    """The entry of ``algos`` whose run of the same scenario and seed this one fine-tunes."""
    episodes: int | None = None
    """Training episodes of its runs (None: the SPEC's), e.g. a fine-tune's shorter budget."""


@dataclass(frozen=True)
class Entry:
    """What one name of ``algos`` trains: its algorithm, the settings of its runs, and the
    scenario fields its policies are executed under (a variant's ``scenario``)."""

    name: str
    algo: str
    hyperparameters: dict[str, Any]
    run: dict[str, Any]
    scenario: dict[str, Any]
    variant: bool
    init_from: str | None = None
    """The entry whose run of the same scenario and seed this one starts from."""
    episodes: int | None = None
    """Its runs' training episodes when not the SPEC's."""

    def meta(self, scenario: str, seed: int) -> dict[str, Any]:
        """The ``meta`` of the results of one run; a plain algorithm's is as it always was."""
        meta: dict[str, Any] = {"kind": "trained", "algo": self.algo}
        if self.variant:
            meta["variant"] = self.name
        meta.update(train_scenario=scenario, seed=seed, checkpoint="best.pt")
        if self.variant:
            meta["scenario_overrides"] = dict(self.scenario)
        return meta


@dataclass(frozen=True)
class SweepSpec:
    """A validated SPEC (see the module docstring for the file format)."""

    algos: tuple[str, ...]
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    episodes: int
    heuristics: tuple[str, ...] = DEFAULT_HEURISTICS
    reference: str = DEFAULT_REFERENCE
    hyperparameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    run: dict[str, Any] = field(default_factory=dict)
    backend: dict[str, Any] = field(default_factory=dict)
    """The ``[backend]`` table: the training backend (``name``) and its options."""
    evaluate: EvaluateSpec = EvaluateSpec()
    robustness: RobustnessSpec | None = None
    variants: dict[str, VariantSpec] = field(default_factory=dict)
    transfer: TransferSpec | None = None
    selection: SelectionSpec | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain, order-stable data (the SWEEP_DIR's ``spec.json``); a SPEC without
        ``[robustness]`` or variants has no such key, and one with the default
        ``roles_episodes`` or ``reference`` none either, as before they existed."""
        data = json.loads(json.dumps(dataclasses.asdict(self)))
        if data["reference"] == DEFAULT_REFERENCE:
            del data["reference"]
        if data["evaluate"]["roles_episodes"] == DEFAULT_ROLES_EPISODES:
            del data["evaluate"]["roles_episodes"]
        for key in ("profiles", "profile_presets"):
            if not data["evaluate"][key]:
                del data["evaluate"][key]
        for key in ("transfer", "selection"):
            if data[key] is None:
                del data[key]
        if "transfer" in data:  # absent at their defaults, as before they existed
            for key, default in (("select_profile", DEFAULT_SELECT_PROFILE),
                                 ("select_episodes", DEFAULT_SELECT_EPISODES)):
                if data["transfer"][key] == default:
                    del data["transfer"][key]
        if data["robustness"] is None:
            del data["robustness"]
        if not data["variants"]:
            del data["variants"]
        if not data["backend"]:
            del data["backend"]
        for variant in data.get("variants", {}).values():
            for key in ("backend", "init_from", "episodes"):  # absent, as before they existed
                if not variant[key]:
                    del variant[key]
        return data

    def entry(self, name: str) -> Entry:
        """The runs' settings of ``name`` (an entry of ``algos``)."""
        variant = self.variants.get(name)
        base = with_backend(self.run, self.backend)
        if variant is None:
            return Entry(name, name, dict(self.hyperparameters.get(name, {})), base, {}, False)
        run = with_backend(over_run(base, variant.run), variant.backend)
        overrides = {**self.run.get("scenario_overrides", {}),
                     **variant.run.get("scenario_overrides", {}), **variant.scenario}
        if overrides:
            run["scenario_overrides"] = overrides
        return Entry(name, variant.algo,
                     {**self.hyperparameters.get(variant.algo, {}), **variant.hyperparameters},
                     run, dict(variant.scenario), True, variant.init_from, variant.episodes)

    def entries(self) -> list[Entry]:
        """Every entry of ``algos``, in order."""
        return [self.entry(name) for name in self.algos]

    def presets_for(self, scenario: str) -> tuple[str, ...]:
        """The presets a policy trained on ``scenario`` is evaluated on (its own first)."""
        return tuple(dict.fromkeys((scenario, *self.evaluate.presets)))

    def episodes_for(self, backend: str) -> int:
        return self.evaluate.episodes if backend == "grid" else self.evaluate.mujoco_episodes


def over_run(run: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """RunConfig fields ``changes`` over ``run``; backend options merge option by option
    while the backend stays, and are dropped when ``changes`` picks another backend."""
    out = {**run, **changes}
    same = out.get("backend", "grid") == run.get("backend", "grid")
    if same and "backend_options" in changes:
        out["backend_options"] = {**run.get("backend_options", {}),
                                  **changes["backend_options"]}
    elif not same and "backend_options" not in changes:
        out.pop("backend_options", None)
    return out


def with_backend(run: dict[str, Any], table: dict[str, Any]) -> dict[str, Any]:
    """``run`` with a ``[backend]`` table over it: ``name`` the backend, the rest options."""
    if not table:
        return dict(run)
    changes: dict[str, Any] = {"backend_options": {k: v for k, v in table.items()
                                                   if k != "name"}}
    if "name" in table:
        changes["backend"] = table["name"]
    return over_run(run, changes)


def _backend_table(table: Any, where: str) -> dict[str, Any]:
    """A ``[backend]`` table: an optional ``name`` (a backend) and that backend's options
    (their values are checked with every run's configs, ``_check_configs``)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table of the training backend's name and "
                          f"options, got {table!r}")
    if "name" in table:
        check_choice(f"{where} name", table["name"], BACKENDS)
    return dict(table)


def _names(where: str, value: Any, allowed: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where} must be a non-empty list, got {value!r}")
    for v in value:
        check_choice(f"{where} entry", v, tuple(allowed))
    if len(set(value)) != len(value):
        raise ConfigError(f"{where} lists a name twice: {value}")
    return tuple(value)


def _hyperparameters(table: Any, algos: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Per-algorithm hyperparameters: shared keys go to every algorithm that has the field
    (``algos``: the algorithms the SPEC trains, its variants' included)."""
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

    check_names(f"{where} key(s)", list(data), TOP_KEYS)
    for key in ("algos", "scenarios", "seeds", "episodes", "evaluate"):
        if key not in data:
            raise ConfigError(f"{where} lacks the key {key!r} (required: algos, scenarios, "
                              f"seeds, episodes, [evaluate])")
    scenarios = _names("scenarios", data["scenarios"], sorted(PRESETS))
    variants = _variants(data.get("variants", {}))
    algos = _names("algos", data["algos"], [*sorted(ALGORITHMS), *variants])
    unlisted = [v for v in variants if v not in algos]
    if unlisted:
        raise ConfigError(f"[variants.{unlisted[0]}] is not listed in algos {list(algos)}; "
                          f"list it there or remove the table")
    trained = tuple(dict.fromkeys(variants[a].algo if a in variants else a for a in algos))
    seeds = seed_list("seeds", data["seeds"])
    episodes = check_int("episodes", data["episodes"], 1)
    heuristics = (_names("heuristics", data["heuristics"], HEURISTICS)
                  if "heuristics" in data else DEFAULT_HEURISTICS)
    reference = (check_choice("reference", data["reference"], algos)
                 if "reference" in data else DEFAULT_REFERENCE)
    run = _run_table(data.get("run", {}), "[run]")
    backend = _backend_table(data.get("backend", {}), "[backend]")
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
        trace_steps=check_int("[evaluate] trace_steps", ev.get("trace_steps", 1000), 1),
        roles_episodes=check_int("[evaluate] roles_episodes",
                                 ev.get("roles_episodes", DEFAULT_ROLES_EPISODES), 0),
        **_profile_keys(ev))
    clashes = [v for v in variants if v in heuristics]
    if clashes:
        raise ConfigError(f"[variants.{clashes[0]}]: a variant may not be named like a "
                          f"heuristic {list(heuristics)}")
    spec = SweepSpec(algos=algos, scenarios=scenarios, seeds=seeds, episodes=episodes,
                     heuristics=heuristics, reference=reference,
                     hyperparameters=_hyperparameters(data.get("hyperparameters", {}), trained),
                     run=dict(run), backend=backend, evaluate=evaluate,
                     robustness=(_robustness(data["robustness"], scenarios)
                                 if "robustness" in data else None),
                     variants=variants,
                     transfer=(_transfer(data["transfer"], algos, variants)
                               if "transfer" in data else None),
                     selection=(parse_selection(data["selection"], algos, seeds,
                                                {v: t.init_from for v, t in variants.items()})
                                if "selection" in data else None))
    if spec.selection is not None:
        check_episode_blocks(spec.selection.episodes, _evaluation_episodes(spec))
    _check_sources(spec)
    _check_configs(spec)
    return spec


def _check_sources(spec: SweepSpec) -> None:
    """A variant's ``init_from`` names another entry of the same algorithm, and following
    the sources from any entry ends at one trained from scratch."""
    for name, variant in spec.variants.items():
        where, source = f"[variants.{name}] init_from", variant.init_from
        if source is None:
            continue
        others = tuple(a for a in spec.algos if a != name)
        check_choice(where, source, others)
        if variant.run.get("init_from"):
            raise ConfigError(f"{where} and run.init_from both set where it starts from; "
                              f"give one")
        if spec.entry(source).algo != variant.algo:
            raise ConfigError(f"{where}: {source!r} trains {spec.entry(source).algo}, not "
                              f"{variant.algo}; a run fine-tunes its own algorithm's networks")
        seen = [name]
        while source is not None:
            if source in seen:
                raise ConfigError(f"{where}: the sources go round in a circle "
                                  f"({' -> '.join([*seen, source])})")
            seen.append(source)
            source = spec.entry(source).init_from


def _profile_keys(ev: dict[str, Any]) -> dict[str, Any]:
    """``[evaluate]``'s ``profiles`` (a list of physics profiles) and ``profile_presets``
    (a table: physics profile -> list of presets)."""
    from ..physics.profiles import PHYSICS_PROFILES

    out: dict[str, Any] = {}
    if "profiles" in ev:
        out["profiles"] = _names("[evaluate] profiles", ev["profiles"], PHYSICS_PROFILES)
    table = ev.get("profile_presets", {})
    if not isinstance(table, dict):
        raise ConfigError(f"[evaluate] profile_presets must be a table of physics profile "
                          f"-> list of presets, e.g. {{harsh = [\"fast-evaders\"]}}, got "
                          f"{table!r}")
    check_names("[evaluate] profile_presets key(s)", list(table), PHYSICS_PROFILES)
    if table:
        out["profile_presets"] = {
            p: _names(f"[evaluate] profile_presets.{p}", v, sorted(PRESETS))
            for p, v in table.items()}
    return out


def _check_name(where: str, name: str, kind: str, taken: Any, like: str) -> None:
    """A variant or group name becomes a directory and figure name (``VARIANT_NAME``), and
    may not be one of ``taken`` (``like`` says what those are)."""
    if not VARIANT_NAME.fullmatch(name):
        raise ConfigError(f"{where}: a {kind} name is letters, digits, '-' and '_', "
                          f"starting with a letter or digit, got {name!r}")
    if name in taken:
        raise ConfigError(f"{where}: a {kind} may not be named like {like}")


def _groups(table: Any, where: str, keys: tuple[str, ...], meaning: str,
            algos: tuple[str, ...], taken: Any, like: str) -> dict[str, tuple[str, ...]]:
    """The ``groups`` of a section (``[transfer]``, ``[selection]``): per group name a
    non-empty list of entries of ``algos`` (``meaning`` says what they are), no entry in two
    groups, no group named like one of ``taken``."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table, got {table!r}")
    check_names(f"{where} key(s)", list(table), keys)
    groups = table.get("groups")
    if not isinstance(groups, dict) or not groups:
        raise ConfigError(f"{where} groups must be a non-empty table of group name -> list "
                          f"of entries of algos ({meaning}), got {groups!r}")
    out: dict[str, tuple[str, ...]] = {}
    seen: dict[str, str] = {}
    for group, rows in groups.items():
        at = f"{where} groups.{group}"
        _check_name(at, group, "group", taken, like.replace("GROUP", group))
        out[group] = _names(at, rows, algos)
        for row in out[group]:
            if row in seen:
                raise ConfigError(f"{at}: {row!r} is in groups.{seen[row]} too; an entry "
                                  f"belongs to one group")
            seen[row] = group
    return out


def _transfer(table: Any, algos: tuple[str, ...], variants: dict[str, VariantSpec]
              ) -> TransferSpec:
    """The ``[transfer]`` table: every group a non-empty list of entries of ``algos`` (its
    first the baseline), no entry in two groups."""
    from ..physics.profiles import PHYSICS_PROFILES

    out = _groups(table, "[transfer]", TRANSFER_KEYS, "the first the baseline", algos, variants,
                  "a variant (its name picks its figures: --policy GROUP)")
    episodes = check_int("[transfer] diffdrive_episodes",
                         table.get("diffdrive_episodes", DEFAULT_DIFFDRIVE_EPISODES), 0)
    profile = check_choice("[transfer] diffdrive_profile",
                           table.get("diffdrive_profile", DEFAULT_DIFFDRIVE_PROFILE),
                           PHYSICS_PROFILES)
    select_profile = check_choice("[transfer] select_profile",
                                  table.get("select_profile", DEFAULT_SELECT_PROFILE),
                                  PHYSICS_PROFILES)
    select_episodes = check_int("[transfer] select_episodes",
                                table.get("select_episodes", DEFAULT_SELECT_EPISODES), 1)
    return TransferSpec(out, episodes, profile, select_profile, select_episodes)


def seed_list(where: str, value: Any) -> tuple[int, ...]:
    """A non-empty list of distinct ints >= 0."""
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where} must be a non-empty list of ints >= 0, got {value!r}")
    seeds = tuple(check_int(f"{where} entry", s, 0) for s in value)
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"{where} lists a seed twice: {list(seeds)}")
    return seeds


def parse_selection(table: Any, algos: Any, seeds: Any, init_from: dict[str, str | None],
                    where: str = "[selection]") -> SelectionSpec:
    """The ``[selection]`` section (or a saved ``spec.json``'s ``selection``): groups of
    entries of ``algos``, no candidate in two groups nor one that fine-tunes (``init_from``:
    entry -> its source), confirmation seeds that no choice trained on (``seeds``, the
    selection seeds)."""
    out = _groups(table, where, SELECTION_KEYS, "its candidates", tuple(algos), (), "")
    for group, rows in out.items():
        at = f"{where} groups.{group}"
        clash = f"{CONFIRM_PREFIX}{group}"
        if clash in algos:
            raise ConfigError(f"{at}: its confirmation runs {clash}-<scenario>-s<seed> would be "
                              f"the runs of the entry {clash!r}; rename one")
        for row in rows:
            if init_from.get(row):
                raise ConfigError(f"{at}: {row!r} fine-tunes {init_from[row]!r}'s runs "
                                  f"(init_from), which have no run on a confirmation seed; a "
                                  f"candidate trains from scratch")
    if "confirm_seeds" not in table:
        raise ConfigError(f"{where} lacks the key 'confirm_seeds' (the fresh training seeds "
                          f"the chosen candidate of each group is confirmed on)")
    confirm = seed_list(f"{where} confirm_seeds", table["confirm_seeds"])
    check_confirm_seeds(confirm, tuple(seeds), where)
    episodes = check_int(f"{where} episodes", table.get("episodes", DEFAULT_SELECTION_EPISODES),
                         1)
    metric = check_choice(f"{where} metric", table.get("metric", DEFAULT_SELECTION_METRIC),
                          SELECTION_METRICS)
    return SelectionSpec(out, confirm, episodes, metric)


def check_confirm_seeds(confirm: tuple[int, ...], chosen_on: tuple[int, ...],
                        where: str = "[selection]") -> None:
    """The confirmation seeds are fresh: none is a training seed of the runs the choice was
    made on (``chosen_on``, the SPEC's ``seeds``). Training env seeds are drawn from the run
    seed far above the episode blocks (``trainer.segment_seeds``), so those are the only
    training seeds a choice uses."""
    shared = sorted(set(confirm) & set(chosen_on))
    if shared:
        raise ConfigError(f"{where} confirm_seeds {shared} are selection seeds too (seeds "
                          f"{list(chosen_on)}): a confirmation trains on seeds no choice "
                          f"used; pick others")


def check_episode_blocks(validation: int, evaluation: int) -> None:
    """The validation episodes (20000+i, ``validation`` of them) and every evaluation's
    episodes (10000+i, at most ``evaluation``) are seeded from disjoint blocks."""
    if EVALUATION_BASE + evaluation > VALIDATION_BASE:
        raise ConfigError(
            f"an evaluation of {evaluation} episodes plays seeds {EVALUATION_BASE} to "
            f"{EVALUATION_BASE + evaluation - 1}, into the validation seeds from "
            f"{VALIDATION_BASE} ([selection] episodes = {validation}); evaluate at most "
            f"{VALIDATION_BASE - EVALUATION_BASE} episodes")


def _evaluation_episodes(spec: SweepSpec) -> int:
    """The most episodes any evaluation of the SPEC plays (from seed 10000)."""
    counts = [spec.evaluate.episodes, spec.evaluate.mujoco_episodes,
              spec.evaluate.roles_episodes]
    if spec.robustness is not None:
        counts.append(spec.robustness.episodes)
    if spec.transfer is not None:
        counts.append(spec.transfer.diffdrive_episodes)
    return max(counts)


def saved_entry(data: dict[str, Any], name: str) -> Entry:
    """The settings of entry ``name`` of a saved ``spec.json`` (``SweepSpec.to_dict``),
    as ``SweepSpec.entry`` gives them."""
    spec = SweepSpec(algos=tuple(data["algos"]), scenarios=tuple(data["scenarios"]),
                     seeds=tuple(data["seeds"]), episodes=data["episodes"],
                     hyperparameters=data.get("hyperparameters", {}),
                     run=data.get("run", {}), backend=data.get("backend", {}),
                     variants={v: VariantSpec(**t) for v, t in data.get("variants", {}).items()})
    return spec.entry(name)


def _run_table(run: Any, where: str) -> dict[str, Any]:
    """RunConfig fields the SPEC may set (every one but those the sweep owns)."""
    from ..algos.run_config import RunConfig

    if not isinstance(run, dict):
        raise ConfigError(f"{where} must be a table, got {run!r}")
    if not isinstance(run.get("scenario_overrides", {}), dict):
        raise ConfigError(f"{where} scenario_overrides must be a table of scenario fields, "
                          f"got {run['scenario_overrides']!r}")
    run_fields = [f.name for f in dataclasses.fields(RunConfig)
                  if f.name not in SWEEP_OWNED_RUN_FIELDS]
    check_names(f"{where} key(s)", list(run), run_fields)
    return dict(run)


def _variants(tables: Any) -> dict[str, VariantSpec]:
    """The ``[variants.NAME]`` tables, each checked on its own (the values of its settings
    are checked with every run's configs, ``_check_configs``)."""
    from ..algos import ALGORITHMS
    from ..algos.trainer import resolve_algorithm

    if not isinstance(tables, dict):
        raise ConfigError(f"[variants] must be a table of [variants.NAME] tables, got "
                          f"{tables!r}")
    out = {}
    for name, table in tables.items():
        where = f"[variants.{name}]"
        _check_name(where, name, "variant", ALGORITHMS, f"an algorithm {sorted(ALGORITHMS)}")
        if not isinstance(table, dict):
            raise ConfigError(f"{where} must be a table, got {table!r}")
        check_names(f"{where} key(s)", list(table), VARIANT_KEYS)
        if "algo" not in table:
            raise ConfigError(f"{where} lacks the key 'algo' (the algorithm it configures, "
                              f"one of {sorted(ALGORITHMS)})")
        algo = check_choice(f"{where} algo", table["algo"], tuple(sorted(ALGORITHMS)))
        label = table.get("label")
        if label is not None and (not isinstance(label, str) or not label.strip()):
            raise ConfigError(f"{where} label must be a non-empty string, got {label!r}")
        tabs = {}
        for key in ("hyperparameters", "run", "scenario"):
            tabs[key] = table.get(key, {})
            if not isinstance(tabs[key], dict):
                raise ConfigError(f"{where} {key} must be a table, got {tabs[key]!r}")
        fields = sorted(f.name for f in dataclasses.fields(resolve_algorithm(algo)[1]))
        check_names(f"{where} hyperparameters key(s) of {algo}", list(tabs["hyperparameters"]),
                    fields)
        run = _run_table(tabs["run"], f"{where} run")
        check_names(f"{where} scenario field(s)", list(tabs["scenario"]), SCENARIO_FIELDS)
        backend = _backend_table(table.get("backend", {}), f"{where} backend")
        episodes = (check_int(f"{where} episodes", table["episodes"], 1)
                    if "episodes" in table else None)
        source = table.get("init_from")
        if source is not None and (not isinstance(source, str) or not source):
            raise ConfigError(f"{where} init_from must name an entry of algos, got {source!r}")
        twin = next((v for v, spec in out.items() if (spec.label or v) == (label or name)), None)
        if twin is not None:
            raise ConfigError(f"{where}: its label {label or name!r} is [variants.{twin}]'s "
                              f"too; each row of the report needs a label of its own")
        out[name] = VariantSpec(algo, label, dict(tabs["hyperparameters"]), run,
                                dict(tabs["scenario"]), backend, source, episodes)
    return out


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
    """Build every run's configs once, and every game a variant's policies play, so a bad
    value stops the sweep before it starts."""
    played = {p for s in spec.scenarios for p in spec.presets_for(s)}
    played |= {p for presets in spec.evaluate.profile_presets.values() for p in presets}
    if spec.robustness is not None:
        played.add(spec.robustness.scenario)
    for entry in spec.entries():
        try:
            for preset in sorted(played):
                try:
                    make_scenario(preset, **entry.scenario)
                except ConfigError as err:
                    raise ConfigError(f"scenario on {preset}: {err}") from None
            for scenario in spec.scenarios:
                run_configs(entry.algo, scenario, spec.seeds[0],
                            entry.episodes or spec.episodes, entry.run, entry.hyperparameters)
        except ConfigError as err:
            if not entry.variant:
                raise
            raise ConfigError(f"[variants.{entry.name}]: {err}") from None


def load_spec(path: str | Path) -> SweepSpec:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"SPEC {str(path)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"SPEC {str(path)!r} is not valid TOML: {err}") from None
    return parse_spec(data, f"SPEC {p.name}")
