"""Robustness curves (DESIGN §5.1): how a policy's success falls as one imperfection of the
arena grows from nothing to strong, each alone, and under each named physics profile.

A point is one ``(body, perturbation, level, policy)``: ``evaluate`` on the MuJoCo arena with
``conflicts="physics"`` (collisions decide), the noise-free policy, the evaluation seeds
10_000 + i. The first level of every perturbation is 0, the ideal arena itself: it is
measured once per body and policy and shared by every curve (and by the ``ideal`` profile),
since every seed then plays the same episode.

The results live in one JSON (``robustness.json``), rewritten atomically after every
measured point, so a killed run resumes from the points already in it.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import Scenario
from ..files import atomic_write_json
from ..physics.config import PhysicsConfig
from ..physics.profiles import PHYSICS_PROFILES
from ..validate import ConfigError, check_int, check_names
from .paths import ROBUSTNESS

ROBUSTNESS_JSON = ROBUSTNESS  # the file of the points as they are measured
DEFAULT_EPISODES = 100
DEFAULT_BODIES = ("holonomic", "diffdrive")
HOLONOMIC = "holonomic"  # the arena's own bodies: no ``body`` option is passed for it
PROFILE = "profile"  # the pseudo-perturbation whose levels are the physics profiles
CONFLICTS = "physics"
SEEDS = "evaluation"


@dataclass(frozen=True)
class Perturbation:
    """One ``PhysicsConfig`` field swept alone; ``fixed`` fields join it above level 0."""

    field: str
    levels: tuple[float, ...]
    label: str
    fixed: dict[str, float] = field(default_factory=dict)

    def options(self, level: float) -> dict[str, Any]:
        """Backend options of ``level``; 0 is the ideal arena (no option at all)."""
        return {} if level == 0 else {**self.fixed, self.field: level}

    def thinned(self, count: int | None) -> tuple[float, ...]:
        """``count`` levels spread over the table's, the first (0) and the last kept."""
        n = len(self.levels)
        if count is None or count >= n:
            return self.levels
        picks = sorted({round(i * (n - 1) / (count - 1)) for i in range(count)})
        return tuple(self.levels[i] for i in picks)


# Each range runs from the ideal arena to the field's documented bound (PhysicsConfig),
# or to where both heuristics have clearly broken on `paper` when that comes first.
SPREAD_LEVELS = (0, 0.1, 0.2, 0.3, 0.4, 0.5)
FRICTION_LEVELS = (0, 0.25, 0.5, 1.0, 1.5, 2.0)


def _by_field(*perturbations: Perturbation) -> dict[str, Perturbation]:
    return {p.field: p for p in perturbations}


PERTURBATIONS: dict[str, Perturbation] = _by_field(
    Perturbation("mass_spread", SPREAD_LEVELS, "mass x U(1 - s, 1 + s)"),
    Perturbation("gain_spread", SPREAD_LEVELS, "actuator kp x U(1 - s, 1 + s)"),
    Perturbation("damping_spread", SPREAD_LEVELS, "damping ratio x U(1 - s, 1 + s)"),
    Perturbation("radius_spread", SPREAD_LEVELS, "radius x U(1 - s, 1)"),
    Perturbation("floor_friction", FRICTION_LEVELS, "floor friction mu"),
    Perturbation("wall_friction", FRICTION_LEVELS, "wall friction mu"),
    Perturbation("agent_friction", FRICTION_LEVELS, "body-body friction mu"),
    # Two kicks per agent per second (about 40 in a 100-step episode) of a growing impulse.
    Perturbation("push_impulse", (0, 1, 2, 5, 10, 20), "kick impulse N s (2 kicks / s)",
                 {"push_rate": 2.0}),
    Perturbation("position_noise", (0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5),
                 "position noise sigma, cells"),
    Perturbation("obs_noise", (0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0), "observation noise sigma, cells"),
    Perturbation("obs_delay", (0, 1, 2, 4, 8, 16), "observation delay, steps"),
    Perturbation("obs_dropout", (0, 0.1, 0.2, 0.4, 0.6, 0.8), "neighbour dropout p"),
    # Up to a whole grid step (40 substeps): a move then starts one step late.
    Perturbation("command_latency", (0, 5, 10, 20, 30, 40), "command latency, substeps"),
    # At a tenth of the force a move no longer ends within its step (at 0.3 it still does).
    Perturbation("weak_actuator_prob", (0, 0.2, 0.4, 0.6, 0.8, 1.0), "P(pursuer at 0.1 force)",
                 {"weak_actuator_gain": 0.1}),
    Perturbation("dead_actuator_prob", SPREAD_LEVELS, "P(pursuer dead)"),
)
PROFILE_LABEL = "physics profile"
SETTINGS = ("scenario", "scenario_fields", "conflicts", "seeds", "first_seed", "episodes")


def profile_options(profile: str) -> dict[str, Any]:
    return {} if profile == "ideal" else {"physics_profile": profile}


def check_perturbations(names: Sequence[str] | None) -> tuple[str, ...]:
    """Perturbation names of the table (``None``: all of them, in table order)."""
    if names is None:
        return tuple(PERTURBATIONS)
    names = [n.strip() for n in names if n.strip()]
    if not names:
        raise ConfigError(f"perturbations must name at least one of {list(PERTURBATIONS)}")
    check_names("perturbation(s)", names, list(PERTURBATIONS))
    return tuple(dict.fromkeys(names))


def check_levels(levels: int | None) -> int | None:
    """Levels kept per perturbation: None (all) or an int >= 2 (0 and the strongest)."""
    return None if levels is None else check_int("levels", levels, 2)


def body_options(body: str) -> dict[str, Any]:
    return {} if body == HOLONOMIC else {"body": body}


def check_bodies(names: Sequence[str]) -> tuple[str, ...]:
    """Body names the arena accepts; the arena's own error names the allowed ones."""
    names = [n.strip() for n in names if n.strip()]
    if not names:
        raise ConfigError("bodies must name at least one body")
    for name in names:
        if name != HOLONOMIC:
            try:
                PhysicsConfig.from_options(**body_options(name))
            except ConfigError as err:
                raise ConfigError(f"body {name!r}: {err}") from None
    return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class Point:
    """One level of one perturbation (or one profile)."""

    perturbation: str
    level: float | str
    options: dict[str, Any]


def points(perturbations: Sequence[str], levels: int | None) -> list[Point]:
    """Every point of a sweep: each perturbation's (thinned) levels, then the profiles."""
    out = [Point(name, level, PERTURBATIONS[name].options(level))
           for name in perturbations for level in PERTURBATIONS[name].thinned(levels)]
    return out + [Point(PROFILE, p, profile_options(p)) for p in PHYSICS_PROFILES]


def _options_key(options: dict[str, Any]) -> str:
    return json.dumps(options, sort_keys=True)


def settings(scenario: Scenario, preset: str, episodes: int) -> dict[str, Any]:
    """What makes two runs' points comparable; a JSON of other settings is not resumed."""
    from ..evaluation.episodes import SEED_SETS

    fields = json.loads(json.dumps(scenario.to_dict()))  # tuples as the JSON holds them
    return {"scenario": preset, "scenario_fields": fields, "conflicts": CONFLICTS,
            "seeds": SEEDS, "first_seed": SEED_SETS[SEEDS], "episodes": episodes}


def load_results(path: Path, wanted: dict[str, Any]) -> dict[str, Any]:
    """The JSON at ``path`` to resume (its settings must be ``wanted``), or a fresh one."""
    if not path.is_file():
        return {**wanted, "policies": [], "perturbations": {}, "results": [],
                "timing": {"wall_time_s": 0.0}}
    data = json.loads(path.read_text())
    # Scenario fields added since a JSON was written hold their defaults there.
    defaults = json.loads(json.dumps(Scenario().to_dict()))
    if isinstance(data.get("scenario_fields"), dict):
        data["scenario_fields"] = {**defaults, **data["scenario_fields"]}
    differ = [k for k in SETTINGS if data.get(k) != wanted[k]]
    if differ:
        raise ConfigError(f"{str(path)!r} holds robustness results of other settings "
                          f"({', '.join(differ)} differ); choose another output folder or "
                          f"remove it")
    return data


def _sort_results(data: dict[str, Any]) -> None:
    order = {name: i for i, name in enumerate([*PERTURBATIONS, PROFILE])}
    policies = {name: i for i, name in enumerate(data["policies"])}

    def key(r: dict[str, Any]) -> tuple:
        level = (PHYSICS_PROFILES.index(r["level"]) if r["perturbation"] == PROFILE
                 else r["level"])
        return (r["body"] != HOLONOMIC, r["body"], order[r["perturbation"]], level,
                policies[r["policy"]])

    data["results"].sort(key=key)


def _table_entry(name: str) -> dict[str, Any]:
    if name == PROFILE:
        return {"field": "physics_profile", "label": PROFILE_LABEL, "fixed": {},
                "levels": list(PHYSICS_PROFILES)}
    p = PERTURBATIONS[name]
    return {"field": p.field, "label": p.label, "fixed": dict(p.fixed),
            "levels": list(p.levels)}


def _record(body: str, point: Point, policy: str, result: Any) -> dict[str, Any]:
    lo, hi = result.success_ci95
    return {"body": body, "perturbation": point.perturbation, "level": point.level,
            "options": point.options, "policy": policy, "episodes": result.episodes,
            "success_rate": result.success_rate, "success_ci95": [lo, hi],
            "steps_mean": float(result.episode_steps.mean()),
            "steps_to_capture_mean": result.steps_to_capture_mean,
            "avg_reward_mean": result.avg_reward_mean,
            "invalid_move_rate": result.invalid_move_rate}


def measure(policies: Sequence[str], scenario: Scenario, preset: str, path: str | Path, *,
            perturbations: Sequence[str] | None = None,
            levels: int | None = None, bodies: Sequence[str] = DEFAULT_BODIES,
            episodes: int = DEFAULT_EPISODES, num_envs: int | None = None,
            progress: bool = False) -> dict[str, Any]:
    """Measure every point missing from the JSON at ``path`` for every policy and body;
    returns the JSON's content. ``policies`` are heuristic names, run directories or
    checkpoint files (``pe_mujoco.algos.make_policy``)."""
    from tqdm import tqdm

    from ..algos import make_policy
    from ..evaluation.episodes import evaluate

    path = Path(path)
    perturbations = check_perturbations(perturbations)
    levels = check_levels(levels)
    bodies = check_bodies(bodies)
    episodes = check_int("episodes", episodes, 1)
    loaded = {}
    for spec in policies:
        try:
            policy = make_policy(spec, scenario)
        except (ValueError, FileNotFoundError) as err:
            raise ConfigError(f"POLICY {str(spec)!r}: {err}") from err
        loaded[policy.name] = policy
    data = load_results(path, settings(scenario, preset, episodes))
    data["policies"] += [name for name in loaded if name not in data["policies"]]
    wanted = points(perturbations, levels)
    for name in dict.fromkeys(p.perturbation for p in wanted):
        data["perturbations"].setdefault(name, _table_entry(name))
    done = {(r["body"], r["policy"], r["perturbation"], r["level"]) for r in data["results"]}
    measured = {(r["body"], r["policy"], _options_key(r["options"])): r
                for r in data["results"]}
    todo = [(b, name, pt) for b in bodies for name in loaded for pt in wanted
            if (b, name, pt.perturbation, pt.level) not in done]
    runs = {(b, name, _options_key(pt.options)) for b, name, pt in todo} - set(measured)
    bar = tqdm(total=len(runs), unit="level", desc="robustness", disable=not progress,
               file=sys.stderr, dynamic_ncols=True)
    try:
        for body, name, point in todo:
            key = (body, name, _options_key(point.options))
            if key not in measured:
                bar.set_postfix_str(f"{name} {body} {point.perturbation}={point.level}")
                start = time.perf_counter()
                result = evaluate(loaded[name], scenario, episodes=episodes,
                                  backend="mujoco", seeds=SEEDS, num_envs=num_envs,
                                  conflicts=CONFLICTS, **body_options(body), **point.options)
                data["timing"]["wall_time_s"] = round(
                    data["timing"]["wall_time_s"] + time.perf_counter() - start, 3)
                measured[key] = _record(body, point, name, result)
                bar.update(1)
            record = {**measured[key], "perturbation": point.perturbation,
                      "level": point.level}
            data["results"].append(record)
            _sort_results(data)
            atomic_write_json(path, data)
    finally:
        bar.close()
    if not path.is_file():  # nothing was missing, but the folder gets its JSON
        atomic_write_json(path, data)
    return data


def curves(data: dict[str, Any], body: str) -> dict[str, dict[str, dict[str, list]]]:
    """``{perturbation: {policy: {"level", "success", "lo", "hi"}}}`` of one body, in the
    table's order (profiles last), levels ascending."""
    out: dict[str, dict[str, dict[str, list]]] = {}
    for r in data["results"]:  # sorted by body, perturbation, level, policy
        if r["body"] != body:
            continue
        c = out.setdefault(r["perturbation"], {}).setdefault(
            r["policy"], {"level": [], "success": [], "lo": [], "hi": []})
        c["level"].append(r["level"])
        c["success"].append(r["success_rate"])
        c["lo"].append(r["success_ci95"][0])
        c["hi"].append(r["success_ci95"][1])
    return out


def bodies_of(data: dict[str, Any]) -> list[str]:
    return list(dict.fromkeys(r["body"] for r in data["results"]))


def strongest(data: dict[str, Any], body: str) -> dict[str, dict[str, dict[str, Any]]]:
    """``{perturbation: {policy: record}}`` at each perturbation's strongest measured level
    (the last profile for the profiles)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for r in data["results"]:  # ascending levels: the last one seen is the strongest
        if r["body"] == body:
            out.setdefault(r["perturbation"], {})[r["policy"]] = r
    return out
