"""The jobs of a sweep and what each writes: one function per kind, run in any worker.

A job is plain data (picklable for a process pool, serialisable for Ray) and is *done* when
its output file exists; every output is written atomically, so a killed job leaves either
nothing or its whole result. Layout of a SWEEP_DIR::

    spec.json                                   the validated SPEC it was started with
    <algo>-<scenario>-s<seed>/                  a run directory (checkpoints, logs); a
                                                variant's runs are <variant>-<scenario>-s<seed>
    results/<policy>/<preset>-<backend>.json    one evaluation (per-episode arrays included)
    results/<policy>/<preset>-mujoco-<profile>.json   one under a physics profile
    results/transfer-<group>/best-row-<scenario>.json the wheeled robots' evaluation of a
                                                [transfer] group's best row
    results/<run>/validation-<preset>-grid.json a [selection] candidate's run on the
                                                validation seeds
    confirm-<group>-<scenario>-s<seed>/         the run of a [selection] group's pick on a
                                                confirmation seed (its results/ folder holds
                                                its training.json, with the pick, and its
                                                evaluation)
    results/<run>/training.json                 learning curves of one run
    results/<run>/trace.json                    role weights and force norms of 1,000 steps
    results/<run>/roles.json                    role weights per situation (training preset)
    results/<heuristic>/roles-<preset>.json     the same of a heuristic with role weights
    results/<policy>/robustness.json            robustness curves ([robustness] SPECs)
    robustness/<policy>/robustness.json         their points while they are measured
    results/strip.json, results/strip.png       an episode strip from the MuJoCo renderer
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write_json
from .paths import CONFIRM_PREFIX, STRIP_PNG, evaluation_output

# The MuJoCo evaluations let collisions decide (DESIGN §5): reserve mode equals the grid
# step for step, so running it again would only repeat the grid numbers.
MUJOCO_OPTIONS = {"conflicts": "physics"}
STRIP_FRAMES = 6
TRACE_WEIGHTS = ("alpha", "beta", "gamma")  # the paper's heads; other heads trace as w_<head>
# The kinds of result meta whose policy is a run directory of the sweep.
RUN_KINDS = ("trained", "confirmed")


@dataclass(frozen=True)
class Job:
    """``kind`` names the function of ``RUNNERS``; ``output`` (relative to SWEEP_DIR) marks
    it done; ``needs`` are the keys of the jobs it waits for."""

    kind: str
    key: str
    output: str
    args: tuple[tuple[str, Any], ...]
    needs: tuple[str, ...] = ()

    def arguments(self) -> dict[str, Any]:
        return dict(self.args)

    def done(self, sweep_dir: Path) -> bool:
        """Its output exists; a group's best row must also have been chosen among the
        group's rows of today (rows appended to a ``[transfer]`` group choose again)."""
        path = sweep_dir / self.output
        if not path.is_file():
            return False
        if self.kind == "best-row":
            chosen_among = json.loads(path.read_text()).get("validation", {})
            return list(chosen_among) == list(self.arguments()["runs"])
        return True


def run_id(algo: str, scenario: str, seed: int) -> str:
    """The run of ``algo`` (an algorithm or a variant name) on ``scenario`` with ``seed``."""
    return f"{algo}-{scenario}-s{seed}"


def confirm_run_id(group: str, scenario: str, seed: int) -> str:
    """The run of a ``[selection]`` group's pick on the confirmation seed ``seed``."""
    return run_id(f"{CONFIRM_PREFIX}{group}", scenario, seed)


def _variant_fields(variant: str | None, overrides: dict[str, Any] | None) -> dict[str, Any]:
    """What a variant's result files record of it (nothing for a plain algorithm)."""
    if variant is None:
        return {}
    return {"variant": variant, "scenario_overrides": dict(overrides or {})}


def _timing(start: float) -> dict[str, float]:
    return {"wall_time_s": round(time.perf_counter() - start, 3)}


def train_job(sweep_dir: Path, output: Path, algo: str, scenario: str, seed: int, episodes: int,
              run: dict[str, Any], hyperparameters: dict[str, Any],
              variant: str | None = None, overrides: dict[str, Any] | None = None,
              init_entry: str | None = None, name: str | None = None,
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train one run (resuming its checkpoint if a killed sweep left one), then write its
    learning curves. A variant's ``run`` already holds its scenario ``overrides``, its
    training backend and options; the overrides are recorded beside its name. With
    ``init_entry`` it fine-tunes that entry's run of the same scenario and seed. ``name``:
    its run directory when not ``run_id``'s; ``extra``: more fields of its result."""
    from ..algos.trainer import CHECKPOINT, train
    from .spec import run_configs

    start = time.perf_counter()
    name = name or run_id(variant or algo, scenario, seed)
    out = sweep_dir / name
    if init_entry is not None:
        run = {**run, "init_from": str(sweep_dir / run_id(init_entry, scenario, seed))}
    run_cfg, algo_cfg = run_configs(algo, scenario, seed, episodes, run, hyperparameters)
    result = train(run_cfg, algo_cfg, out, resume=(out / CHECKPOINT).is_file())
    curves = learning_curves(out)
    atomic_write_json(output, {
        "run": name, "algo": algo, **_variant_fields(variant, overrides), "scenario": scenario,
        "seed": seed, "episodes": episodes,
        "env_steps": result.env_steps, "updates": result.updates,
        "best_validation_success": result.best_validation_success, **curves,
        **(extra or {}), "timing": _timing(start)})
    return {"run": name}


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def learning_curves(run_dir: Path) -> dict[str, list]:
    """Per-episode training return and success, and the periodic validation success."""
    episodes = _read_csv(run_dir / "episodes.csv")
    evaluations = _read_csv(run_dir / "eval.csv") if (run_dir / "eval.csv").is_file() else []
    return {"episode": [int(r["episode"]) for r in episodes],
            "return": [round(float(r["return"]), 6) for r in episodes],
            "success": [int(r["success"] in ("1", "True", "true")) for r in episodes],
            "eval_episode": [int(r["episode"]) for r in evaluations],
            "eval_success": [float(r["success_rate"]) for r in evaluations]}


def evaluate_job(sweep_dir: Path, output: Path, policy_id: str, policy: str, preset: str,
                 backend: str, episodes: int, meta: dict[str, Any],
                 overrides: dict[str, Any] | None = None, profile: str | None = None,
                 seeds: str = "evaluation") -> dict[str, Any]:
    """Noise-free evaluation of a run's ``best.pt`` or a heuristic on one preset (with a
    variant's scenario ``overrides``: its policy is executed under them); ``profile``: on
    the arena under that physics profile (recorded as ``"profile"`` and in
    ``backend_options``); ``seeds``: the episode block (``"validation"`` for a
    ``[selection]`` candidate's choice; the result records it)."""
    from ..algos import make_policy
    from ..config import make_scenario
    from ..evaluation.episodes import evaluate

    start = time.perf_counter()
    spec = str(sweep_dir / policy) if meta.get("kind") in RUN_KINDS else policy
    options = dict(MUJOCO_OPTIONS) if backend == "mujoco" else {}
    if profile is not None:
        options["physics_profile"] = profile
    scenario = make_scenario(preset, **(overrides or {}))
    result = evaluate(make_policy(spec, scenario), scenario=scenario, backend=backend,
                      episodes=episodes, seeds=seeds, **options)
    data = result.to_dict(per_episode=True)
    data.pop("wall_time_s")  # the job's own time, policy loading included, is the timing
    atomic_write_json(output, {
        "policy_id": policy_id, "preset": preset, **meta,
        **({"profile": profile} if profile is not None else {}), "backend_options": options,
        **data, "timing": _timing(start)})
    return {"policy": policy_id, "preset": preset, "backend": backend}


def best_row(validation: dict[str, list[float | None]]) -> str | None:
    """The row with the highest mean validation success over its seeds (the first listed
    on a tie; rows without a validation number are passed over): the choice is made on the
    validation seeds 20000+i only, never on the evaluation seeds."""
    means = {r: float(np.mean(v)) for r, v in validation.items()
             if v and all(x is not None for x in v)}
    return max(means, key=means.__getitem__) if means else None


def best_row_job(sweep_dir: Path, output: Path, group: str, scenario: str,
                 runs: dict[str, list[str]], metas: dict[str, list[dict[str, Any]]],
                 overrides: dict[str, dict[str, Any]], profile: str, episodes: int,
                 select_profile: str = "harsh", select_episodes: int = 200
                 ) -> dict[str, Any]:
    """The wheeled robots (``body="diffdrive"``, physics mode, ``profile``) playing
    ``episodes`` evaluation episodes with every seed of a ``[transfer]`` group's best row.

    The rows trained on different games, so the success their trainings recorded is not
    comparable between them: every seed's ``best.pt`` first plays ``select_episodes``
    validation episodes (seeds 20000+i) on the holonomic arena in physics mode under
    ``select_profile``, and ``best_row`` picks on those."""
    from ..algos import make_policy
    from ..config import make_scenario
    from ..evaluation.episodes import evaluate

    def play(row: str, run: str, episodes: int, seeds: str, options: dict[str, Any]) -> Any:
        """``run``'s ``best.pt`` on the arena, under its row's scenario fields."""
        scenario_cfg = make_scenario(scenario, **overrides[row])
        return evaluate(make_policy(str(sweep_dir / run), scenario_cfg), scenario=scenario_cfg,
                        backend="mujoco", episodes=episodes, seeds=seeds, **options)

    start = time.perf_counter()
    select_options = {**MUJOCO_OPTIONS, "physics_profile": select_profile}
    validation: dict[str, list[float | None]] = {
        row: [float(play(row, run, select_episodes, "validation", select_options).success_rate)
              for run in names]
        for row, names in runs.items()}
    chosen = best_row(validation)
    options = {**MUJOCO_OPTIONS, "physics_profile": profile, "body": "diffdrive"}
    evaluations = []
    if chosen is not None:
        for run, meta in zip(runs[chosen], metas[chosen], strict=True):
            data = play(chosen, run, episodes, "evaluation", options).to_dict()
            data.pop("wall_time_s")
            evaluations.append({"policy_id": run, **meta, **data})
    atomic_write_json(output, {
        "best_of": group, "scenario": scenario, "validation": validation,
        "validation_options": select_options, "validation_episodes": select_episodes,
        "chosen": chosen, "backend_options": options, "episodes": episodes,
        "evaluations": evaluations, "timing": _timing(start)})
    return {"group": group, "chosen": chosen}


@dataclass(frozen=True)
class Choice:
    """A ``[selection]`` group's choice: ``chosen`` None while ``missing`` names candidates
    without every validation result; ``scores`` per candidate its per-seed ``values`` of
    the metric, their ``mean`` and ``std``, and the mean ``steps`` to capture (the
    tie-break; None without a capture)."""

    chosen: str | None
    missing: tuple[str, ...]
    scores: dict[str, dict[str, Any]]


def choose(results: dict[str, list[dict[str, Any] | None]], metric: str) -> Choice:
    """The candidate with the highest mean ``metric`` over its runs' validation results
    (seeds 20000+i, never the evaluation seeds); ties: the fewer mean steps to capture
    (a candidate without a capture ranks after every one with), then the listed order.

    ``results``: per candidate, in the group's order, its runs' validation results in seed
    order (None: not there yet). A function of those numbers alone, so every confirmation
    job of the group, and a resumed sweep, make the same choice; with any result missing
    there is none."""
    scores: dict[str, dict[str, Any]] = {}
    missing = tuple(c for c, runs in results.items() if not runs or None in runs)
    for c, runs in results.items():
        values = [float(r[metric]) for r in runs if r is not None]
        steps = [r["steps_to_capture_mean"] for r in runs
                 if r is not None and r["steps_to_capture_mean"] is not None]
        scores[c] = {"values": values,
                     "mean": float(np.mean(values)) if values else None,
                     "std": float(np.std(values, ddof=1)) if len(values) > 1 else None,
                     "steps": float(np.mean(steps)) if steps else None}
    if missing:
        return Choice(None, missing, scores)
    order = list(results)
    chosen = min(order, key=lambda c: (-scores[c]["mean"],
                                       np.inf if scores[c]["steps"] is None
                                       else scores[c]["steps"], order.index(c)))
    return Choice(chosen, (), scores)


def _read_json(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def confirm_job(sweep_dir: Path, output: Path, group: str, scenario: str, seed: int,
                validation: dict[str, list[str]], settings: dict[str, dict[str, Any]],
                metric: str) -> dict[str, Any]:
    """Pick a ``[selection]`` group's candidate from its runs' validation results
    (``choose``; ``validation``: per candidate its result files) and train it on the
    confirmation seed ``seed`` into ``confirm-<group>-<scenario>-s<seed>``; its result
    records the pick, the numbers it was made on and the settings trained (``confirm``)."""
    results = {c: [_read_json(sweep_dir / p) for p in paths] for c, paths in validation.items()}
    choice = choose(results, metric)
    if choice.chosen is None:
        raise RuntimeError(f"confirm {group} on {scenario}: no validation result yet of "
                           f"{list(choice.missing)}; it runs after their evaluations")
    chosen = settings[choice.chosen]
    record = {"group": group, "entry": choice.chosen, "metric": metric,
              "candidates": choice.scores, "settings": chosen}
    return {**train_job(sweep_dir, output, chosen["algo"], scenario, seed, chosen["episodes"],
                        chosen["run"], chosen["hyperparameters"],
                        name=confirm_run_id(group, scenario, seed),
                        extra={"confirm": record}), "chosen": choice.chosen}


def confirmed_evaluate_job(sweep_dir: Path, output: Path, run: str, preset: str,
                           episodes: int) -> dict[str, Any]:
    """The evaluation of a confirmation run on the evaluation seeds (grid), under the
    scenario fields of the candidate it trained (read from its ``training.json``)."""
    from .paths import training_output

    training = json.loads((sweep_dir / training_output(run)).read_text())
    record = training["confirm"]
    overrides = record["settings"]["scenario"]
    meta = {"kind": "confirmed", "algo": training["algo"], "group": record["group"],
            "entry": record["entry"], "train_scenario": training["scenario"],
            "seed": training["seed"], "checkpoint": "best.pt", "scenario_overrides": overrides}
    return evaluate_job(sweep_dir, output, run, run, preset, "grid", episodes, meta, overrides)


def trace_job(sweep_dir: Path, output: Path, run: str, scenario: str, steps: int = 1000,
              variant: str | None = None, overrides: dict[str, Any] | None = None
              ) -> dict[str, Any]:
    """Role weights and force norms of the noise-free policy over ``steps`` steps (a
    variant's under its scenario ``overrides``).

    Every weight series of the trace is kept, the paper's ``alpha`` ``beta`` ``gamma`` or
    one ``w_<head>`` per head, and every force norm ``f_<name>``, in the trace's order."""
    from ..algos import make_policy
    from ..config import make_scenario
    from ..evaluation.trace import record_trace

    start = time.perf_counter()
    sc = make_scenario(scenario, **(overrides or {}))
    trace = record_trace(make_policy(str(sweep_dir / run), sc), sc, steps, 10_000)
    keys = [k for k in trace if k in TRACE_WEIGHTS or k.startswith(("w_", "f_"))]
    atomic_write_json(output, {
        "run": run, **_variant_fields(variant, overrides), "scenario": scenario,
        "steps": steps, "first_seed": 10_000, "episode": trace["episode"].tolist(),
        **{k: np.round(trace[k], 4).tolist() for k in keys}, "timing": _timing(start)})
    return {"run": run}


def roles_job(sweep_dir: Path, output: Path, policy_id: str, policy: str, preset: str,
              episodes: int, meta: dict[str, Any], overrides: dict[str, Any] | None = None
              ) -> dict[str, Any]:
    """Role weights per situation (``role_situations.situation_weights``) of a run's
    ``best.pt`` or a heuristic over ``episodes`` noise-free grid episodes of the evaluation
    seeds on ``preset`` (a variant's under its scenario ``overrides``). A policy without
    role weights gets ``"heads"`` and ``"situations"`` None, so the job is done."""
    from ..algos import make_policy
    from ..config import make_scenario
    from ..evaluation.roles import situation_weights

    start = time.perf_counter()
    spec = str(sweep_dir / policy) if meta.get("kind") in RUN_KINDS else policy
    scenario = make_scenario(preset, **(overrides or {}))
    loaded = make_policy(spec, scenario)
    found = situation_weights(loaded, scenario, episodes=episodes, seeds="evaluation",
                              backend="grid")
    if found is None:
        found = {"policy": loaded.name, "episodes": episodes, "heads": None,
                 "situations": None}
    atomic_write_json(output, {
        "meta": {"policy_id": policy_id, "preset": preset, **meta}, **found,
        "timing": _timing(start)})
    return {"policy": policy_id, "preset": preset}


def strip_job(sweep_dir: Path, output: Path, candidates: list[str], scenario: str
              ) -> dict[str, Any]:
    """Fig. 10: frames of one episode of the best Multi-Head DDPG run on the MuJoCo arena.

    The run with the highest grid success on ``scenario`` (ties: the first listed) plays
    the first evaluation seed on which it captures every evader; reserve mode equals the
    grid, so that seed is read from the grid evaluation. Runs without a checkpoint (a
    SWEEP_DIR restored from a report keeps none) are passed over."""
    import imageio.v3 as iio

    from ..algos import make_policy
    from ..algos.runs import has_policy
    from ..envs.gym_env import PursuitEvasionEnv
    from ..files import atomic_path

    start = time.perf_counter()
    best, best_success, seed = None, -1.0, None
    runs = [r for r in candidates if has_policy(sweep_dir / r)]
    if not runs:
        atomic_write_json(output, {"run": None, "reason": "no candidate run has a checkpoint"})
        return {"run": None}
    for run in runs:
        data = json.loads((sweep_dir / evaluation_output(run, scenario, "grid")).read_text())
        if data["success_rate"] > best_success and any(data["episode_success"]):
            best, best_success = run, data["success_rate"]
            seed = data["first_seed"] + data["episode_success"].index(True)
    if best is None:
        atomic_write_json(output, {"run": None, "reason": "no run captured every evader"})
        return {"run": None}
    env = PursuitEvasionEnv(scenario=scenario, backend="mujoco", render_mode="rgb_array",
                            camera="top", frame_width=320, frame_height=320)
    policy = make_policy(str(sweep_dir / best), scenario)
    obs, _ = env.reset(seed=seed)
    frames, steps = [], [0]
    done = False
    while not done:
        env.set_overlay(policy.explain(obs))
        frames.append(env.render())
        obs, _, terminated, truncated, info = env.step(np.asarray(policy.act(obs), np.int64))
        done = terminated or truncated
        steps.append(int(info["step"]))
    env.set_overlay(None)
    frames.append(env.render())
    env.close()
    pick = np.unique(np.linspace(0, len(frames) - 1, STRIP_FRAMES).round().astype(int))
    strip = np.concatenate([frames[i] for i in pick], axis=1)
    with atomic_path(output.with_name(STRIP_PNG)) as tmp:
        iio.imwrite(tmp, strip, extension=".png")
    atomic_write_json(output, {
        "run": best, "scenario": scenario, "seed": seed, "steps": [steps[i] for i in pick],
        "success_rate": best_success, "timing": _timing(start)})
    return {"run": best}


def robustness_job(sweep_dir: Path, output: Path, policy_id: str, policy: str,
                   meta: dict[str, Any], scenario: str, perturbations: list[str],
                   levels: int | None, episodes: int, bodies: list[str],
                   overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The robustness curves of one policy (``pe-mujoco robustness``; a variant's under its
    scenario ``overrides``). The points accumulate in ``robustness/<policy>/`` (a killed
    job resumes from them); the result file appears once every point is measured."""
    from ..config import make_scenario
    from .robustness import ROBUSTNESS_JSON, measure

    spec = str(sweep_dir / policy) if meta.get("kind") == "trained" else policy
    data = measure([spec], make_scenario(scenario, **(overrides or {})), scenario,
                   sweep_dir / "robustness" / policy_id / ROBUSTNESS_JSON,
                   perturbations=perturbations, levels=levels, bodies=bodies,
                   episodes=episodes)
    # The timing is the evaluations' own, summed over the attempts of a resumed job.
    atomic_write_json(output, {"meta": {"policy_id": policy_id, **meta}, **data})
    return {"policy": policy_id}


RUNNERS = {"train": train_job, "evaluate": evaluate_job, "trace": trace_job,
           "roles": roles_job, "strip": strip_job, "robustness": robustness_job,
           "best-row": best_row_job, "confirm": confirm_job,
           "evaluate-confirmed": confirmed_evaluate_job}


def run_job(sweep_dir: str, job: Job) -> dict[str, Any]:
    """Entry point of every worker (local process or Ray task): one torch thread, since the
    sweep runs one job per core."""
    import torch

    torch.set_num_threads(1)
    return RUNNERS[job.kind](Path(sweep_dir), Path(sweep_dir) / job.output, **job.arguments())
