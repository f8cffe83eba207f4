"""The training loop shared by every algorithm (DESIGN §6; the ``Learner`` contract).

The trainer owns the env loop: a ``PursuitEvasionVectorEnv`` with SameStep autoreset, whose
``final_obs``/``final_info`` give the true successors of ending steps. It feeds transitions
to the learner, logs every episode, evaluates the noise-free policy on the *validation*
seeds, and writes checkpoints:

- ``checkpoint.pt``: everything needed to resume (learner state with networks, optimisers,
  buffer, noise and RNG states; counters; configs), every ``checkpoint_every`` episodes
  and at the end, atomically;
- ``best.pt``: the policy with the best validation success so far; ``final.pt``: the last.

Determinism: training episodes are split into segments of ``checkpoint_every`` episodes and
every segment starts by resetting all envs with seeds drawn from ``(seed, segment)``, so a
run resumed from a checkpoint replays exactly what the uninterrupted run did (with more than
one env, the episodes still running at a checkpoint are dropped from the logs).

The opt-in learning aids (DESIGN §6) act here, for every algorithm: ``LearnerReward`` turns the
env's transition into the one the learner records (shaping, penalty warm-up), and
``CurriculumEnvs`` plays the curriculum stage's scenario in the first segments.

The training envs and the validation evaluations run on ``run.backend`` with
``run.backend_options`` (the arena with realism, say); ``run.init_from`` starts the learner
from another run's networks (``fine_tune``), once, before the first episode.
"""

from __future__ import annotations

import importlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import EXTRA_FORCES, ConfigError
from ..files import atomic_write_text
from ..observe import OBS_LAYOUT, observation_dim, state_dim
from .checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .common.config import AlgoConfig
from .common.learner import EnvSpec, Transition
from .curriculum import CurriculumEnvs
from .fine_tune import init_from
from .learner_reward import LearnerReward
from .registry import ALGORITHMS
from .run_config import RESUMABLE_BACKEND_OPTIONS, RESUMABLE_CHANGES, RunConfig
from .run_log import RunLog
from .trainer_stats import EpisodeStats

CHECKPOINT = "checkpoint.pt"
BEST, FINAL = "best.pt", "final.pt"
# Training env seeds live above 2**32, far from the evaluation (10_000 + i) and validation
# (20_000 + i) blocks.
TRAIN_SEED_OFFSET = 2**32


class TrainingDivergedError(RuntimeError):
    """A loss became NaN or infinite; the last good checkpoint is left in place."""


@dataclass
class TrainResult:
    out_dir: Path
    episodes: int
    env_steps: int
    updates: int
    best_validation_success: float | None
    final_validation: dict[str, Any] | None
    wall_time_s: float


def segment_seeds(seed: int, segment: int, num_envs: int) -> list[int]:
    """Env seeds of one training segment, a pure function of ``(seed, segment)``."""
    state = np.random.SeedSequence([seed, segment]).generate_state(num_envs, np.uint32)
    return [TRAIN_SEED_OFFSET + int(s) for s in state]


def resolve_algorithm(name: str) -> tuple[type, type]:
    """``(LearnerClass, ConfigClass)`` of a registered algorithm; errors name ``--algo``."""
    if name not in ALGORITHMS:
        raise ConfigError(f"--algo must be one of {sorted(ALGORITHMS)}, got {name!r}")
    module_name, cls_name, cfg_name = ALGORITHMS[name]
    module = importlib.import_module(module_name)
    return getattr(module, cls_name), getattr(module, cfg_name)


def env_spec(run: RunConfig) -> EnvSpec:
    sc = run.scenario_value()
    return EnvSpec(obs_dim=observation_dim(sc.memory, sc.extra_forces, sc.history),
                   state_dim=state_dim(sc.n_pursuers, sc.n_evaders),
                   n_pursuers=sc.n_pursuers, n_actions=5, stay_norm=sc.stay_norm,
                   memory=sc.memory, extra_forces=sc.extra_forces, history=sc.history,
                   dead_reckoning=sc.dead_reckoning)


def with_observation_needs(run: RunConfig, algo_cfg: AlgoConfig) -> RunConfig:
    """``run`` with the extra observation forces its algorithm's config reads added to the
    scenario overrides (Multi-Head ``--heads``); unchanged when none are missing."""
    needs = getattr(algo_cfg, "observation_fields", None)
    if needs is None:
        return run
    have = run.scenario_value().extra_forces
    wanted = needs()["extra_forces"]
    if all(f in have for f in wanted):
        return run
    merged = [f for f in EXTRA_FORCES if f in have or f in wanted]
    return run.replace(scenario_overrides={**run.scenario_overrides, "extra_forces": merged})


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    """JSON round trip: tuples become lists, so saved and fresh configs compare equal."""
    return json.loads(json.dumps(d))


def policy_content(run: RunConfig, algo_cfg: AlgoConfig, learner: Any, episode: int,
                   validation: dict[str, Any] | None,
                   lineage: dict[str, Any] | None = None) -> dict[str, Any]:
    """A policy checkpoint: the learner state without its replay buffer, plus configs (and
    a fine-tuned run's ``init_from`` lineage)."""
    state = {k: v for k, v in learner.state_dict().items() if k != "buffer"}
    return {"algo": run.algo, "run_config": _plain(run.to_dict()),
            "algo_config": _plain(asdict(algo_cfg)), "spec": asdict(env_spec(run)),
            "scenario": run.scenario_value().to_dict(), "episode": episode,
            "validation": validation or {}, "learner": state, **_lineage_field(lineage)}


def _lineage_field(lineage: dict[str, Any] | None) -> dict[str, Any]:
    """The ``init_from`` entry of a fine-tuned run's files (none for a run from scratch)."""
    return {"init_from": _plain(lineage)} if lineage else {}


def _check_resume(saved: dict[str, Any], run: RunConfig, algo_cfg: AlgoConfig) -> None:
    if saved.get("algo") != run.algo:
        raise CheckpointError(f"--resume: the run in this directory trains "
                              f"{saved.get('algo')!r}, not --algo {run.algo}")
    diffs = []
    fresh_run = _plain(run.to_dict())
    for key, old in saved["run_config"].items():
        if key == "backend_options":
            diffs += _option_changes(old, fresh_run.get(key, {}))
        elif key not in RESUMABLE_CHANGES and fresh_run.get(key) != old:
            diffs.append(f"--{key.replace('_', '-')} was {old!r}, now {fresh_run.get(key)!r}")
    if "backend_options" not in saved["run_config"]:  # saved before the field existed
        diffs += _option_changes({}, fresh_run.get("backend_options", {}))
    fresh_algo = _plain(asdict(algo_cfg))
    # A field the checkpoint lacks came after it was written: the run trained with its default.
    was = {**_plain(asdict(type(algo_cfg)())), **saved["algo_config"]}
    for key in sorted(set(saved["algo_config"]) | set(fresh_algo)):
        if was.get(key) != fresh_algo.get(key):
            diffs.append(f"--{key.replace('_', '-')} was {was.get(key)!r}, "
                         f"now {fresh_algo.get(key)!r}")
    if diffs:
        raise CheckpointError("--resume with different settings than the checkpoint: "
                              + "; ".join(diffs))


def _option_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The backend options that differ, each named as its flag (threads may change)."""
    missing = object()
    out = []
    for name in sorted(set(old) | set(new)):
        was, now = old.get(name, missing), new.get(name, missing)
        if name not in RESUMABLE_BACKEND_OPTIONS and was != now:
            out.append(f"--backend-option {name} was "
                       f"{'not given' if was is missing else repr(was)}, now "
                       f"{'not given' if now is missing else repr(now)}")
    return out


def _evaluate(learner: Any, run: RunConfig) -> dict[str, Any]:
    from ..evaluation.episodes import evaluate

    res = evaluate(learner.policy(), scenario=run.scenario_value(), backend=run.backend,
                   episodes=run.eval_episodes, seeds="validation", **run.backend_options)
    return {"seeds": res.seeds, "episodes": res.episodes, "success_rate": res.success_rate,
            "steps_to_capture": res.steps_to_capture_mean, "avg_reward": res.avg_reward_mean,
            "invalid_move_rate": res.invalid_move_rate}


def _better(new: dict[str, Any], best: dict[str, Any] | None) -> bool:
    if best is None:
        return True
    return (new["success_rate"], new["avg_reward"]) > (best["success_rate"], best["avg_reward"])


def train(run_config: RunConfig, algo_config: AlgoConfig | None, out_dir: str | Path,
          resume: bool = False) -> TrainResult:
    """Train ``run_config.algo`` and write the run directory ``out_dir`` (see module doc)."""
    run = run_config
    out = Path(out_dir)
    learner_cls, cfg_cls = resolve_algorithm(run.algo)
    algo_cfg = cfg_cls() if algo_config is None else algo_config
    if type(algo_cfg) is not cfg_cls:
        raise ConfigError(f"--algo {run.algo} takes a {cfg_cls.__name__}, "
                          f"got {type(algo_cfg).__name__}")
    ckpt_path = out / CHECKPOINT
    if resume and not ckpt_path.is_file():
        raise FileNotFoundError(f"--resume: no {CHECKPOINT} in {str(out)!r} to resume from")
    if not resume and ckpt_path.is_file():
        raise ConfigError(f"{str(out)!r} already holds a run ({CHECKPOINT}); pass --resume to "
                          f"continue it or choose another --out")
    run = with_observation_needs(run, algo_cfg)
    torch.set_num_threads(run.torch_threads)
    spec = env_spec(run)
    learner = learner_cls(algo_cfg, spec, run.seed)
    counters = {"episodes": 0, "env_steps": 0, "segment": 0}
    best: dict[str, Any] | None = None
    lineage = None
    if run.init_from and not resume:
        lineage = init_from(learner, run.init_from, run.algo, spec, algo_cfg)
    if resume:
        saved = load_checkpoint(ckpt_path, kinds=("training",))
        _check_resume(saved, run, algo_cfg)
        try:
            learner.load_state_dict(saved["learner"])
        except (KeyError, ValueError, RuntimeError, TypeError) as err:
            raise CheckpointError(f"{str(ckpt_path)!r} does not match this {run.algo} learner: "
                                  f"{err}") from err
        counters = {k: int(v) for k, v in saved["counters"].items()}
        best = saved["best_validation"] or None
        torch.set_rng_state(saved["torch_rng"])
        lineage = saved.get("init_from")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.json", json.dumps(
        {"run": run.to_dict(), "algo_config": _plain(asdict(algo_cfg)),
         "scenario": run.scenario_value().to_dict(), **_lineage_field(lineage)},
        indent=2) + "\n")
    log = RunLog(out, counters["episodes"] if resume else None, run.tensorboard)
    envs = CurriculumEnvs(run)
    start = time.perf_counter()
    try:
        best, final_validation = _loop(run, algo_cfg, learner, envs, log, out, counters, best,
                                       lineage)
    finally:
        envs.close()
        log.close()
    summary = {"episodes": counters["episodes"], "env_steps": counters["env_steps"],
               "best_validation": best, "final_validation": final_validation}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return TrainResult(out, counters["episodes"], counters["env_steps"],
                       int(getattr(learner, "updates", 0)),
                       best["success_rate"] if best else None, final_validation,
                       time.perf_counter() - start)


def _record(learner: Any, out: Path, counters: dict[str, int], transition: Transition,
            algo: str) -> dict[str, float]:
    """``learner.record`` with the divergence check: a non-finite loss stops the run."""
    try:
        losses = learner.record(transition)
        bad = [f"{k}={v}" for k, v in losses.items() if not np.isfinite(v)]
        if bad:
            raise FloatingPointError(f"loss {', '.join(bad)} is not finite")
    except FloatingPointError as err:
        raise TrainingDivergedError(
            f"{algo} diverged at episode {counters['episodes'] + 1}, env step "
            f"{counters['env_steps'] + 1}: {err}. Training stopped; the last good checkpoint "
            f"({_last_good(out)}) is kept. Try lower learning rates (--actor-lr/--critic-lr) "
            f"or a smaller reward scale.") from err
    return losses


def _validate(run: RunConfig, algo_cfg: AlgoConfig, learner: Any, log: RunLog, out: Path,
              episode: int, best: dict[str, Any] | None, lineage: dict[str, Any] | None
              ) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Noise-free validation; a new best writes ``best.pt``. Returns (result, best)."""
    result = _evaluate(learner, run)
    is_best = _better(result, best)
    log.evaluation({"episode": episode, **result, "best": is_best})
    if is_best:
        best = dict(result, episode=episode)
        save_checkpoint(out / BEST, "policy", policy_content(run, algo_cfg, learner, episode,
                                                             best, lineage))
    return result, best


def _last_good(out: Path) -> str:
    path = out / CHECKPOINT
    if not path.is_file():
        return f"none yet: no {CHECKPOINT} in {str(out)!r}"
    return str(path)


def _save_training(path: Path, run: RunConfig, algo_cfg: AlgoConfig, learner: Any,
                   counters: dict[str, int], best: dict[str, Any] | None,
                   lineage: dict[str, Any] | None) -> None:
    content = {"algo": run.algo, "run_config": _plain(run.to_dict()),
               "algo_config": _plain(asdict(algo_cfg)), "learner": learner.state_dict(),
               "counters": dict(counters), "best_validation": best or {},
               "torch_rng": torch.get_rng_state(), **_lineage_field(lineage)}
    save_checkpoint(path, "training", content)


def _loop(run: RunConfig, algo_cfg: AlgoConfig, learner: Any, envs: CurriculumEnvs,
          log: RunLog, out: Path, counters: dict[str, int], best: dict[str, Any] | None,
          lineage: dict[str, Any] | None
          ) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """Run segments until ``run.episodes``; return (best, last) validation results."""
    from tqdm import tqdm

    B = run.num_envs
    total = run.episodes
    reward_aids = LearnerReward(run.shaping, run.penalty_warmup, algo_cfg.gamma,
                                run.shaping_target)
    stats = EpisodeStats(B, run.scenario_value().n_pursuers,
                         heads=getattr(algo_cfg, "heads", None), shaping=reward_aids.shaped)
    goal = OBS_LAYOUT["f_goal"]
    bar = tqdm(total=total, initial=min(counters["episodes"], total), disable=not run.progress,
               unit="ep", desc=run.algo, dynamic_ncols=True)
    t0, steps0 = time.perf_counter(), counters["env_steps"]
    last_validation = None
    try:
        while counters["episodes"] < total:
            env = envs.for_segment(counters["segment"])
            obs, infos = env.reset(seed=segment_seeds(run.seed, counters["segment"], B))
            state = infos["state"]
            stats.restart()
            segment_end = (counters["episodes"] // run.checkpoint_every + 1) \
                * run.checkpoint_every
            while counters["episodes"] < min(segment_end, total):
                out_act = learner.act(obs, state, True)
                next_obs, _, terminated, truncated, infos = env.step(out_act.moves)
                done = terminated | truncated
                transition, shaping = reward_aids(Transition.from_vector_step(
                    obs, state, out_act, next_obs, terminated, truncated, infos),
                    infos["invalid_moves"], env.scenario, counters["episodes"])
                losses = _record(learner, out, counters, transition, run.algo)
                counters["env_steps"] += B
                in_range = np.any(obs[..., goal] != 0, axis=-1)
                stats.step(infos["agent_rewards"], infos["invalid_moves"], losses,
                           out_act.extras.get("weights"), in_range, shaping)
                obs, state = next_obs, infos["state"]
                for b in np.flatnonzero(done):
                    if counters["episodes"] >= min(segment_end, total):
                        break
                    counters["episodes"] += 1
                    ep = counters["episodes"]
                    elapsed = time.perf_counter() - t0
                    sps = (counters["env_steps"] - steps0) / max(elapsed, 1e-9)
                    stage = {"curriculum": envs.on_stage} if run.curriculum else {}
                    log.episode({"episode": ep, "env_steps": counters["env_steps"],
                                 "updates": int(getattr(learner, "updates", 0)),
                                 **stats.finish(int(b), bool(terminated[b]),
                                                int(infos["final_info"]["step"][b])),
                                 **stage, "sps": sps, "wall_time_s": elapsed})
                    bar.update(1)
                    bar.set_postfix(success=f"{stats.recent_success():.2f}",
                                    ret=f"{stats.recent_return():.1f}", sps=f"{sps:.0f}",
                                    refresh=False)
                    if run.eval_every and (ep % run.eval_every == 0 or ep == total):
                        last_validation, best = _validate(run, algo_cfg, learner, log, out,
                                                          ep, best, lineage)
            counters["segment"] += 1
            _save_training(out / CHECKPOINT, run, algo_cfg, learner, counters, best, lineage)
        save_checkpoint(out / FINAL, "policy", policy_content(
            run, algo_cfg, learner, counters["episodes"], last_validation, lineage))
    finally:
        bar.close()
    return best, last_validation
