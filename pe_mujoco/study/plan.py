"""A sweep: plan every job of a SPEC, skip the finished ones, run the rest on an executor.

Jobs are released as soon as the jobs they need are done (an evaluation or a robustness
sweep waits for its training, the episode strip for the grid evaluations of Multi-Head
DDPG), so the workers stay busy. Executors:

- ``local``: a process pool, one job per worker (default: one worker per core), torch with
  one thread each;
- ``ray``: Ray tasks with ``num_cpus=1`` and retries, on a local ``ray.init()`` or the
  cluster at ``ray_address`` (the SWEEP_DIR must then be on storage every node shares).

A killed sweep loses at most the jobs in flight: a training resumes from its checkpoint, and
every result file is written atomically, so the rerun's results equal an uninterrupted
sweep's.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from ..files import atomic_write_json
from ..validate import ConfigError
from .jobs import Job, confirm_run_id, run_id, run_job
from .paths import (
    best_row_output,
    evaluation_output,
    robustness_output,
    roles_output,
    strip_output,
    trace_output,
    training_output,
    validation_output,
)
from .spec import Entry, EvaluateSpec, SweepSpec

EXECUTORS = ("local", "ray")


def plan(spec: SweepSpec) -> list[Job]:
    """Every job of the SPEC, in the order of priority: the heuristics' evaluations (short,
    no dependencies), then entry by entry (the SPEC's ``algos`` order), scenario by scenario
    and seed by seed, each training followed by the evaluations, trace and roles of its
    run, so a sweep that spans several sittings reports its first entries whole early."""
    from ..evaluation.roles import heuristic_has_role_weights

    jobs: list[Job] = []
    presets = tuple(dict.fromkeys(p for s in spec.scenarios for p in spec.presets_for(s)))
    for heuristic in spec.heuristics:
        meta = {"kind": "heuristic", "algo": heuristic, "train_scenario": None, "seed": None,
                "checkpoint": None}
        for preset in presets:
            jobs += _evaluations(spec, heuristic, heuristic, preset, meta, (),
                                 presets=(preset,))
        for scenario in spec.scenarios:
            jobs += _profile_evaluations(spec, heuristic, heuristic, scenario, meta, (),
                                         {j.key for j in jobs})
        if heuristic_has_role_weights(heuristic):
            for scenario in spec.scenarios:
                jobs += _roles_jobs(spec, heuristic, heuristic, scenario, meta, ())
    for entry in spec.entries():
        for scenario in spec.scenarios:
            for seed in spec.seeds:
                name = run_id(entry.name, scenario, seed)
                train_key = f"train/{name}"
                # A fine-tune waits for the same seed's run of its source entry.
                source = (() if entry.init_from is None else
                          (f"train/{run_id(entry.init_from, scenario, seed)}",))
                jobs.append(Job("train", train_key, training_output(name), (
                    ("algo", entry.algo), ("scenario", scenario), ("seed", seed),
                    ("episodes", entry.episodes or spec.episodes), ("run", dict(entry.run)),
                    ("hyperparameters", dict(entry.hyperparameters)),
                    *_variant_args(entry),
                    *((("init_entry", entry.init_from),) if entry.init_from else ())),
                    source))
                meta = entry.meta(scenario, seed)
                jobs += _evaluations(spec, name, name, scenario, meta, (train_key,),
                                     overrides=entry.scenario)
                jobs += _profile_evaluations(spec, name, name, scenario, meta, (train_key,),
                                             {j.key for j in jobs}, entry.scenario)
                if spec.selection is not None and spec.selection.group_of(entry.name):
                    jobs.append(_validation_job(spec, entry, scenario, seed))
                if entry.algo == "mhddpg":
                    jobs.append(Job("trace", f"trace/{name}", trace_output(name),
                                    (("run", name), ("scenario", scenario),
                                     ("steps", spec.evaluate.trace_steps),
                                     *_variant_args(entry)),
                                    (train_key,)))
                    jobs += _roles_jobs(spec, name, name, scenario, meta, (train_key,),
                                        entry.scenario)
    if spec.selection is not None:
        jobs += _confirm_jobs(spec)
    if spec.robustness is not None:
        jobs += _robustness_jobs(spec)
    if spec.transfer is not None and spec.transfer.diffdrive_episodes:
        jobs += _best_row_jobs(spec)
    if "mhddpg" in spec.algos and "grid" in spec.evaluate.backends:
        scenario = spec.scenarios[0]
        runs = [run_id("mhddpg", scenario, s) for s in spec.seeds]
        jobs.append(Job("strip", "strip", strip_output(),
                        (("candidates", runs), ("scenario", scenario)),
                        tuple(f"evaluate/{r}/{scenario}-grid" for r in runs)))
    return jobs


def _variant_args(entry: Entry) -> tuple[tuple[str, Any], ...]:
    """A variant's name and scenario fields for its jobs (none for a plain algorithm)."""
    if not entry.variant:
        return ()
    return (("variant", entry.name), ("overrides", dict(entry.scenario)))


def _evaluations(spec: SweepSpec, policy_id: str, policy: str, scenario: str,
                 meta: dict[str, Any], needs: tuple[str, ...],
                 presets: tuple[str, ...] | None = None,
                 overrides: dict[str, Any] | None = None) -> list[Job]:
    out = []
    extra = (("overrides", dict(overrides)),) if overrides else ()
    for preset in presets or spec.presets_for(scenario):
        for backend in spec.evaluate.backends:
            key = f"evaluate/{policy_id}/{preset}-{backend}"
            out.append(Job("evaluate", key, evaluation_output(policy_id, preset, backend), (
                ("policy_id", policy_id), ("policy", policy), ("preset", preset),
                ("backend", backend), ("episodes", spec.episodes_for(backend)),
                ("meta", dict(meta)), *extra), needs))
    return out


def _profile_evaluations(spec: SweepSpec, policy_id: str, policy: str, scenario: str,
                         meta: dict[str, Any], needs: tuple[str, ...], planned: set[str],
                         overrides: dict[str, Any] | None = None) -> list[Job]:
    """The arena evaluations (physics mode) of ``[evaluate]``'s ``profiles`` and
    ``profile_presets`` of a policy trained on ``scenario`` (a heuristic: of every training
    scenario). The ideal profile is the ``<preset>-mujoco`` evaluation, planned once, whether
    ``backends`` or ``profiles`` asks for it."""
    out = []
    extra = (("overrides", dict(overrides)),) if overrides else ()
    for preset, profile in spec.evaluate.conditions_for(scenario):
        suffix = f"-{profile}" if profile else ""
        key = f"evaluate/{policy_id}/{preset}-mujoco{suffix}"
        if key in planned:
            continue
        planned.add(key)
        out.append(Job("evaluate", key, evaluation_output(policy_id, preset, "mujoco", profile), (
            ("policy_id", policy_id), ("policy", policy), ("preset", preset),
            ("backend", "mujoco"), ("episodes", spec.evaluate.mujoco_episodes),
            ("meta", dict(meta)), *extra, *((("profile", profile),) if profile else ())),
            needs))
    return out


def _best_row_jobs(spec: SweepSpec) -> list[Job]:
    """Per ``[transfer]`` group and training scenario, the wheeled robots' evaluation of the
    group's best row, chosen on validation episodes that the job plays itself (so it waits
    for every training of the group)."""
    tr = spec.transfer
    jobs = []
    for scenario in spec.scenarios:
        for group, rows in tr.groups.items():
            entries = [spec.entry(r) for r in rows]
            runs = {e.name: [run_id(e.name, scenario, s) for s in spec.seeds] for e in entries}
            metas = {e.name: [e.meta(scenario, s) for s in spec.seeds] for e in entries}
            overrides = {e.name: dict(e.scenario) for e in entries}
            jobs.append(Job("best-row", f"best-row/{group}/{scenario}",
                            best_row_output(group, scenario), (
                                ("group", group), ("scenario", scenario), ("runs", runs),
                                ("metas", metas), ("overrides", overrides),
                                ("profile", tr.diffdrive_profile),
                                ("episodes", tr.diffdrive_episodes),
                                ("select_profile", tr.select_profile),
                                ("select_episodes", tr.select_episodes)),
                            tuple(f"train/{r}" for names in runs.values() for r in names)))
    return jobs


def _validation_job(spec: SweepSpec, entry: Entry, scenario: str, seed: int) -> Job:
    """A candidate's run on the validation seeds (20000+i) of its training scenario, grid,
    ``[selection]`` ``episodes``: what its group's choice is made on."""
    name = run_id(entry.name, scenario, seed)
    extra = (("overrides", dict(entry.scenario)),) if entry.scenario else ()
    return Job("evaluate", f"validate/{name}", validation_output(name, scenario), (
        ("policy_id", name), ("policy", name), ("preset", scenario), ("backend", "grid"),
        ("episodes", spec.selection.episodes), ("meta", entry.meta(scenario, seed)), *extra,
        ("seeds", "validation")), (f"train/{name}",))


def _confirm_jobs(spec: SweepSpec) -> list[Job]:
    """Per ``[selection]`` group, training scenario and confirmation seed: the training of
    the group's pick (``confirm``, waiting for every validation result of the group), then
    its evaluation on the evaluation seeds (training scenario, grid)."""
    sel = spec.selection
    jobs = []
    for scenario in spec.scenarios:
        for group, candidates in sel.groups.items():
            validation = {c: [validation_output(run_id(c, scenario, s), scenario)
                              for s in spec.seeds] for c in candidates}
            needs = tuple(f"validate/{run_id(c, scenario, s)}" for c in candidates
                          for s in spec.seeds)
            settings = {c: _settings(spec, spec.entry(c)) for c in candidates}
            for seed in sel.confirm_seeds:
                name = confirm_run_id(group, scenario, seed)
                jobs.append(Job("confirm", f"confirm/{name}", training_output(name), (
                    ("group", group), ("scenario", scenario), ("seed", seed),
                    ("validation", validation), ("settings", settings),
                    ("metric", sel.metric)), needs))
                jobs.append(Job("evaluate-confirmed", f"evaluate/{name}/{scenario}-grid",
                                evaluation_output(name, scenario, "grid"), (
                                    ("run", name), ("preset", scenario),
                                    ("episodes", spec.evaluate.episodes)),
                                (f"confirm/{name}",)))
    return jobs


def _settings(spec: SweepSpec, entry: Entry) -> dict[str, Any]:
    """What a confirmation of ``entry`` trains with: its runs' settings."""
    return {"algo": entry.algo, "episodes": entry.episodes or spec.episodes,
            "run": dict(entry.run), "hyperparameters": dict(entry.hyperparameters),
            "scenario": dict(entry.scenario)}


def _roles_jobs(spec: SweepSpec, policy_id: str, policy: str, preset: str,
                meta: dict[str, Any], needs: tuple[str, ...],
                overrides: dict[str, Any] | None = None) -> list[Job]:
    """The role weights per situation of one policy on ``preset`` (none when the SPEC's
    ``roles_episodes`` is 0): a trained run's on its training preset, under its variant's
    scenario fields."""
    episodes = spec.evaluate.roles_episodes
    if not episodes:
        return []
    extra = (("overrides", dict(overrides)),) if overrides else ()
    key = (f"roles/{policy_id}" if meta["kind"] == "trained" else
           f"roles/{policy_id}/{preset}")
    return [Job("roles", key, roles_output(policy_id, meta["kind"], preset), (
        ("policy_id", policy_id), ("policy", policy), ("preset", preset),
        ("episodes", episodes), ("meta", dict(meta)), *extra), needs)]


def _robustness_jobs(spec: SweepSpec) -> list[Job]:
    """One robustness job per policy: every trained run (after its training), then every
    heuristic, all on the ``[robustness]`` scenario (with a variant's scenario fields)."""
    rb = spec.robustness
    settings = (("scenario", rb.scenario), ("perturbations", list(rb.perturbations)),
                ("levels", rb.levels), ("episodes", rb.episodes), ("bodies", list(rb.bodies)))
    jobs = []
    for scenario in spec.scenarios:
        for entry in spec.entries():
            extra = (("overrides", dict(entry.scenario)),) if entry.scenario else ()
            for seed in spec.seeds:
                name = run_id(entry.name, scenario, seed)
                jobs.append(Job("robustness", f"robustness/{name}",
                                robustness_output(name),
                                (("policy_id", name), ("policy", name),
                                 ("meta", entry.meta(scenario, seed)), *settings, *extra),
                                (f"train/{name}",)))
    for heuristic in spec.heuristics:
        meta = {"kind": "heuristic", "algo": heuristic, "train_scenario": None, "seed": None,
                "checkpoint": None}
        jobs.append(Job("robustness", f"robustness/{heuristic}",
                        robustness_output(heuristic),
                        (("policy_id", heuristic), ("policy", heuristic), ("meta", meta),
                         *settings)))
    return jobs


def _transfer_grown(old: dict, new: dict) -> bool:
    """Whether the ``[transfer]`` table ``new`` is ``old`` with rows appended to its groups
    or groups added, every other key the same: new rows only add jobs (a group's best row
    is chosen among the rows its job found, which its result records)."""
    old_groups, new_groups = old["groups"], new["groups"]
    if any(list(new_groups.get(g, []))[:len(rows)] != list(rows)
           for g, rows in old_groups.items()):
        return False
    return ({k: v for k, v in old.items() if k != "groups"}
            == {k: v for k, v in new.items() if k != "groups"})


# SPEC keys whose lists may grow on a saved sweep: more entries only add jobs.
GROWING_KEYS = ("algos", "scenarios", "seeds", "heuristics")


def _grown(old: dict, new: dict) -> bool:
    """Whether ``new`` is ``old`` with entries added to ``GROWING_KEYS`` lists, variants
    added, a ``[robustness]``, ``[transfer]`` or ``[selection]`` section added, profiles or
    profile presets added to ``[evaluate]`` and role weights turned on, its ``reference``
    (the report's, no job's) set to any entry; nothing changed or removed (both with every
    ``[evaluate]`` key, ``_with_defaults``)."""
    old, new = dict(old), dict(new)
    old.pop("reference", None)
    new.pop("reference", None)
    for key in GROWING_KEYS:
        if not set(old.get(key, [])) <= set(new.get(key, [])):
            return False
        old.pop(key, None)
        new.pop(key, None)
    old_variants, new_variants = old.pop("variants", {}), new.pop("variants", {})
    if any(new_variants.get(name) != v for name, v in old_variants.items()):
        return False
    if "robustness" not in old:
        new.pop("robustness", None)
    for section in ("transfer", "selection"):
        if section not in old:
            new.pop(section, None)
    if "transfer" in old and "transfer" in new and _transfer_grown(old["transfer"],
                                                                   new["transfer"]):
        old["transfer"] = new["transfer"]
    ev_old, ev_new = old["evaluate"], new["evaluate"]
    presets_old, presets_new = ev_old["profile_presets"], ev_new["profile_presets"]
    if not (set(ev_old["profiles"]) <= set(ev_new["profiles"]) and all(
            set(v) <= set(presets_new.get(p, [])) for p, v in presets_old.items())):
        return False
    old["evaluate"] = {**ev_old, "profiles": ev_new["profiles"],
                       "profile_presets": presets_new}  # more profile evaluations
    if old["evaluate"]["roles_episodes"] == 0:  # role weights turned on where they were off
        old["evaluate"] = {**old["evaluate"], "roles_episodes": new["evaluate"]["roles_episodes"]}
    return old == new


def prepare(spec: SweepSpec, sweep_dir: Path) -> None:
    """Create SWEEP_DIR with its ``spec.json``, or check that it holds this same SPEC.

    A SPEC may grow on a saved sweep: more algorithms, variants, scenarios, seeds or
    heuristics, a ``[robustness]``, ``[transfer]`` or ``[selection]`` section where it had
    none, rows or groups appended to ``[transfer]``'s groups, more
    ``profiles`` or ``profile_presets`` in ``[evaluate]``, or ``roles_episodes`` where
    it was 0, and it may name another ``reference``. That only adds jobs, so the finished
    ones stay valid and ``spec.json`` takes the grown SPEC. Any other change is refused."""
    saved = sweep_dir / "spec.json"
    data = spec.to_dict()
    if saved.is_file():
        old = json.loads(saved.read_text())
        changed = spec_changes(old, data)
        if changed:
            raise ConfigError(f"SWEEP_DIR {str(sweep_dir)!r} holds a different SPEC (keys "
                              f"{changed} differ; a SPEC may only add algos, variants, "
                              f"scenarios, seeds, heuristics, [robustness], [transfer], "
                              f"[selection], profiles, profile_presets or roles_episodes, or "
                              f"change reference); choose another --out or remove it")
        if _with_defaults(old) != _with_defaults(data):  # grown
            atomic_write_json(saved, data)
    else:
        atomic_write_json(saved, data)


def spec_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The keys in which the SPEC data ``new`` differs from the saved ``old`` (both with
    every ``[evaluate]`` key); none when it is ``old`` or ``old`` grown (``prepare``)."""
    old, new = _with_defaults(old), _with_defaults(new)
    if old == new or _grown(old, new):
        return []
    return sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))


def _with_defaults(data: dict[str, Any]) -> dict[str, Any]:
    """A ``spec.json``'s data with every ``[evaluate]`` key: one saved before a key existed,
    or left out because it holds the default (``SweepSpec.to_dict``), holds the default."""
    defaults = json.loads(json.dumps(dataclasses.asdict(EvaluateSpec())))
    return {**data, "evaluate": {**defaults, **data.get("evaluate", {})}}


def timing_breakdown(spec: SweepSpec, sweep_dir: Path) -> dict[str, dict[str, float]]:
    """Worker seconds per kind of job (MuJoCo and grid evaluations apart), read from the
    ``timing`` field of every finished job's result."""
    out: dict[str, dict[str, float]] = {}
    for job in plan(spec):
        path = sweep_dir / job.output
        if not path.is_file():
            continue
        seconds = json.loads(path.read_text()).get("timing", {}).get("wall_time_s", 0.0)
        kind = job.kind
        if kind == "evaluate":
            kind = f"evaluate ({job.arguments()['backend']})"
        row = out.setdefault(kind, {"jobs": 0, "worker_s": 0.0})
        row["jobs"] += 1
        row["worker_s"] += float(seconds)
    return out


# ------------------------------------------------------------------------------ executors
class LocalExecutor:
    """A process pool; each worker runs one job at a time with one torch thread."""

    def __init__(self, workers: int):
        import multiprocessing

        # spawn: a clean interpreter per worker (no forked GL contexts or torch threads).
        self.pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_init_worker)
        self.workers = workers

    def submit(self, sweep_dir: Path, job: Job) -> Future:
        return self.pool.submit(run_job, str(sweep_dir), job)

    def wait_any(self, pending: dict[Any, Job]) -> Iterator[tuple[Job, Any]]:
        done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for future in done:
            yield pending.pop(future), future.result()

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class InProcessExecutor:
    """Every job in the calling process, one at a time (``--workers 0``): no worker to start
    and no kernels to load again, so a small sweep ends sooner, and a job runs under the
    caller's debugger or profiler. A job runs on one torch thread, as in a worker; the
    caller's count is restored after it."""

    workers = 1  # jobs at a time

    def submit(self, sweep_dir: Path, job: Job) -> Future:
        import torch

        threads = torch.get_num_threads()
        future: Future = Future()
        try:
            future.set_result(run_job(str(sweep_dir), job))
        except Exception as err:  # raised by wait_any, as a pool's future would
            future.set_exception(err)
        finally:
            torch.set_num_threads(threads)
        return future

    def wait_any(self, pending: dict[Any, Job]) -> Iterator[tuple[Job, Any]]:
        for future in list(pending):
            yield pending.pop(future), future.result()

    def close(self) -> None:
        pass


def _init_worker() -> None:
    # Before any library starts its OpenMP pool (torch's own threads are set per job).
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _die_with_parent()


def _die_with_parent() -> None:
    """On Linux, end this worker when the sweep process ends, however it was killed: a
    worker left behind would train a run that the resumed sweep trains again beside it."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the parent ended before the request took effect
        os._exit(1)


class RayExecutor:
    """Ray tasks of one CPU each, retried when a worker dies."""

    def __init__(self, workers: int | None, address: str | None):
        try:
            import ray
        except ImportError:
            raise ConfigError("--executor ray needs Ray: pip install 'pe-mujoco[ray]'") from None
        self.ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"address": address} if address else {
                "num_cpus": workers or os.cpu_count()}
            if not address:
                # A local Ray starts its workers at nice 15; the sweep's jobs are the work
                # itself, so they run at the caller's priority.
                os.environ.setdefault("RAY_worker_niceness", "0")
            ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
        self.task = ray.remote(num_cpus=1, max_retries=2)(run_job)
        self.workers = int(ray.cluster_resources().get("CPU", 1))

    def submit(self, sweep_dir: Path, job: Job) -> Any:
        return self.task.remote(str(sweep_dir), job)

    def wait_any(self, pending: dict[Any, Job]) -> Iterator[tuple[Job, Any]]:
        done, _ = self.ray.wait(list(pending), num_returns=1)
        for ref in done:
            yield pending.pop(ref), self.ray.get(ref)

    def close(self) -> None:
        pass


def make_executor(name: str, workers: int | None, ray_address: str | None = None):
    if name not in EXECUTORS:
        raise ConfigError(f"--executor must be one of {EXECUTORS}, got {name!r}")
    if name == "ray":
        if workers == 0:
            raise ConfigError("--workers 0 runs every job in this process; it goes with "
                              "--executor local")
        return RayExecutor(workers, ray_address)
    if ray_address:
        raise ConfigError("--ray-address goes with --executor ray")
    if workers == 0:
        return InProcessExecutor()
    return LocalExecutor(workers or os.cpu_count() or 1)


# ----------------------------------------------------------------------------------- run
def run_sweep(spec: SweepSpec, sweep_dir: str | Path, executor: Any,
              progress: bool = True, on_done: Callable[[Job, Any], None] | None = None
              ) -> dict[str, int]:
    """Run every unfinished job; returns counts of ``planned``, ``skipped`` and ``ran``."""
    from tqdm import tqdm

    sweep_dir = Path(sweep_dir)
    prepare(spec, sweep_dir)
    jobs = plan(spec)
    finished = {j.key for j in jobs if j.done(sweep_dir)}
    todo = [j for j in jobs if j.key not in finished]
    pending: dict[Any, Job] = {}
    bar = tqdm(total=len(jobs), initial=len(finished), unit="job", desc="sweep",
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    ran = 0
    try:
        while todo or pending:
            ready = [j for j in todo if all(n in finished for n in j.needs)]
            # No job waits in a queue: each free worker takes the first ready job in plan
            # order, so a finished training's evaluations run before the next training and a
            # sweep stopped at any time leaves at most one run per worker unevaluated.
            for job in ready[: max(0, executor.workers - len(pending))]:
                pending[executor.submit(sweep_dir, job)] = job
                todo.remove(job)
            if not pending:
                missing = sorted({n for j in todo for n in j.needs} - finished)
                raise RuntimeError(f"sweep is stuck: jobs wait for {missing[:5]}")
            for job, result in executor.wait_any(pending):
                finished.add(job.key)
                ran += 1
                bar.update(1)
                bar.set_postfix_str(job.key, refresh=False)
                if on_done is not None:
                    on_done(job, result)
    finally:
        bar.close()
        executor.close()
    return {"planned": len(jobs), "skipped": len(jobs) - ran - len(todo), "ran": ran}
