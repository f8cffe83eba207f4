"""``pe-mujoco bench train``: training throughput of every registered algorithm.

For each algorithm whose module exists, one learner trains on the paper game (one env, the
paper protocol) for a short fixed budget of env steps after a warm-up that fills one batch.
Reported: env steps/s of the whole training loop (act + env step + learning), gradient
updates/s, and the projected wall time of one paper-protocol seed (1,000 episodes) against
the 5-minute goal, for the worst case (every episode runs its 100 steps) and for
``--mean-episode-steps`` (what trained policies on ``paper`` take, measured in the logs).

``--arena`` also trains each algorithm on the MuJoCo arena (default: physics mode, the
``harsh`` profile; ``--arena-option`` changes it), alternating grid and arena rounds in one
run, and reports the arena's cost per training step as a ratio to the grid's against the
1.3x goal: the training loop is the learner's update plus one env step, so the ratio says
what the arena adds to a seed's training.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

GOAL_S = 300.0
ARENA_GOAL = 1.3  # arena / grid wall time of the same training steps
DEFAULT_ARENA = ("conflicts=physics", "physics_profile=harsh")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..algos import ALGORITHMS
    from ..commands.arguments import positive_int

    parser.add_argument("--algo", action="append", choices=sorted(ALGORITHMS), default=None,
                        help="algorithm to measure (repeatable; default: every available one)")
    parser.add_argument("--steps", type=positive_int, default=1500,
                        help="measured env steps per algorithm (default: 1500)")
    parser.add_argument("--scenario", default="paper", help="scenario preset (default: paper)")
    parser.add_argument("--threads", type=positive_int, default=1,
                        help="torch threads (default: 1)")
    parser.add_argument("--mean-episode-steps", type=float, default=25.0,
                        help="typical episode length for the second projection (default: 25, "
                             "the mean of mhddpg training episodes on paper)")
    parser.add_argument("--arena", action="store_true",
                        help="also train on the MuJoCo arena, alternating with the grid, and "
                             "report the arena / grid cost ratio per training step")
    parser.add_argument("--arena-option", action="append", metavar="KEY=VALUE", default=None,
                        help="a backend option of the arena (repeatable; default: "
                             + " ".join(DEFAULT_ARENA) + ")")
    parser.add_argument("--rounds", type=positive_int, default=2,
                        help="alternated grid/arena rounds with --arena; the median counts "
                             "(default: 2)")


def measure(algo: str, steps: int, scenario: str = "paper", seed: int = 0,
            backend: str = "grid", **backend_options: Any) -> dict[str, Any]:
    """Env steps/s and updates/s of ``steps`` training steps of ``algo`` (after warm-up) on
    ``backend`` with ``backend_options``."""
    from ..algos.common.learner import Transition
    from ..algos.run_config import RunConfig
    from ..algos.trainer import env_spec, resolve_algorithm, segment_seeds
    from ..envs.vector_env import PursuitEvasionVectorEnv

    run = RunConfig(algo=algo, scenario=scenario, seed=seed)
    learner_cls, cfg_cls = resolve_algorithm(algo)
    cfg = cfg_cls()
    learner = learner_cls(cfg, env_spec(run), seed)
    env = PursuitEvasionVectorEnv(1, run.scenario_value(), autoreset_mode="SameStep",
                                  backend=backend, **backend_options)
    obs, infos = env.reset(seed=segment_seeds(seed, 0, 1))
    state = infos["state"]
    warmup = max(1, -(-cfg.batch_size // run.scenario_value().n_pursuers)) + 20
    updates0 = 0
    t_env = 0.0
    start = 0.0
    for i in range(warmup + steps):
        if i == warmup:
            start, updates0, t_env = time.perf_counter(), learner.updates, 0.0
        out = learner.act(obs, state, True)
        t0 = time.perf_counter()
        next_obs, _, term, trunc, infos = env.step(out.moves)
        t_env += time.perf_counter() - t0
        learner.record(Transition.from_vector_step(obs, state, out, next_obs, term, trunc,
                                                   infos))
        obs, state = next_obs, infos["state"]
    wall = time.perf_counter() - start
    env.close()
    return {"algo": algo, "steps": steps, "wall_s": wall, "env_steps_per_s": steps / wall,
            "updates_per_s": (learner.updates - updates0) / wall,
            "env_only_steps_per_s": steps / max(t_env, 1e-9)}


def run(args: argparse.Namespace) -> int:
    import importlib.util

    import torch

    from ..algos import ALGORITHMS
    from ..commands.output import format_table
    from .goals import goal, goal_table, machine_header, machine_now

    torch.set_num_threads(args.threads)
    algos = args.algo or [a for a, (module, _, _) in ALGORITHMS.items()
                          if importlib.util.find_spec(module) is not None]
    print(machine_header("train", machine_now()))
    print(f"training throughput on {args.scenario}, 1 env, torch threads {args.threads}, "
          f"{args.steps} measured steps each\n", flush=True)
    rows, goals = [], []
    for algo in algos:
        r = measure(algo, args.steps, args.scenario)
        worst = 1000 * 100 / r["env_steps_per_s"]
        typical = 1000 * args.mean_episode_steps / r["env_steps_per_s"]
        rows.append([algo, f"{r['env_steps_per_s']:.0f}", f"{r['updates_per_s']:.0f}",
                     f"{r['env_only_steps_per_s']:.0f}", f"{worst / 60:.1f} min",
                     f"{typical / 60:.1f} min"])
        goals.append(goal(f"{algo}: 1,000 episodes x {args.mean_episode_steps:g} steps",
                          typical / 60, GOAL_S / 60, "min", "absolute", at_most=True))
    print(format_table(["algo", "train steps/s", "updates/s", "env-only steps/s",
                        "1000 eps x 100 steps", f"1000 eps x {args.mean_episode_steps:g}"],
                       rows))
    if args.arena:
        goals += _arena_ratios(algos, args)
    print("\n" + goal_table(goals))
    return 0


def _arena_ratios(algos: list[str], args: argparse.Namespace) -> list[dict[str, Any]]:
    """Grid and arena rounds alternated per algorithm; the table and one ratio goal each."""
    from statistics import median

    from ..commands.arguments import parse_backend_options
    from ..commands.output import format_table
    from .goals import goal

    options = parse_backend_options(args.arena_option or list(DEFAULT_ARENA))
    shown = " ".join(f"{k}={v}" for k, v in options.items())
    print(f"\narena ({shown}) against the grid, {args.rounds} alternated rounds of "
          f"{args.steps} steps each, median\n", flush=True)
    rows, goals = [], []
    for algo in algos:
        walls: dict[str, list[float]] = {"grid": [], "mujoco": []}
        for _ in range(args.rounds):
            walls["grid"].append(measure(algo, args.steps, args.scenario)["wall_s"])
            walls["mujoco"].append(measure(algo, args.steps, args.scenario,
                                           backend="mujoco", **options)["wall_s"])
        grid, arena = median(walls["grid"]), median(walls["mujoco"])
        rows.append([algo, f"{args.steps / grid:.0f}", f"{args.steps / arena:.0f}",
                     f"{arena / grid:.2f}x"])
        goals.append(goal(f"{algo}: arena / grid wall per training step", arena / grid,
                          ARENA_GOAL, "x", "ratio", at_most=True))
    print(format_table(["algo", "grid steps/s", "arena steps/s", "arena / grid"], rows))
    return goals
