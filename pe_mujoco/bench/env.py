"""``pe-mujoco bench env``: throughput of the grid fronts against their goals.

Measures, with random moves on ``paper``: joint steps/s of the single gymnasium env,
env-steps/s and pursuer-steps/s of the native vector env at several B, the wall time of
1,000 evaluation episodes of ``pursuit-only``, and in the same run PettingZoo's pursuit
(``pettingzoo.sisl.pursuit_v6``, or ``pursuit_v5`` on an older PettingZoo) at the same size
(20x20, 10 pursuers, 2 evaders).
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import importlib.util
import io
import platform
import pstats
import sys
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ..commands.arguments import positive_int
from ..commands.output import format_table, write_json
from .goals import goal, goal_table, machine_header, machine_now

GOAL_SINGLE_VS_PURSUIT = 50.0
GOAL_BATCHED_PURSUER_STEPS = 1_000_000.0
GOAL_BATCHED_B = 1024
GOAL_EVAL_SECONDS = 10.0
PURSUIT_SIZE = {"x_size": 20, "y_size": 20, "n_pursuers": 10, "n_evaders": 2}
# Newest first: PettingZoo 1.28 replaced pursuit_v5 by pursuit_v6 and left v5 a stub that
# raises on use.
PURSUIT_MODULES = ("pursuit_v6", "pursuit_v5")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=3.0, metavar="SEC",
                        help="seconds of stepping per measurement (default: 3)")
    parser.add_argument("--sizes", type=_sizes, default=(1, 64, 1024), metavar="B,B,...",
                        help="vector env batch sizes (default: 1,64,1024)")
    parser.add_argument("--episodes", type=positive_int, default=1000,
                        help="evaluation episodes of pursuit-only to time (default: 1000)")
    parser.add_argument("--quick", action="store_true",
                        help="a short smoke run: at most 0.3 s per measurement, B = 1,64, "
                             "at most 100 episodes")
    parser.add_argument("--no-pettingzoo", action="store_true",
                        help="skip PettingZoo's pursuit (otherwise needs pettingzoo[sisl])")
    parser.add_argument("--profile", action="store_true",
                        help="print a cProfile of the single env (top functions by own time)")
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="also write the figures as JSON to PATH ('-' = stdout)")


def _sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated ints >= 1, got {text!r}"
                                         ) from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"must be comma-separated ints >= 1, got {text!r}")
    return sizes


def _timed(step: Callable[[int], None], duration: float, warmup: int = 20
           ) -> tuple[int, float, float]:
    """Call ``step(i)`` for ``duration`` s after a warm-up: (calls, wall s, CPU share).

    The CPU share (process time / wall time) shows how much of a core the run got: on a
    shared machine wall-clock rates fall with it.
    """
    for i in range(warmup):
        step(i)
    n, start, cpu_start = 0, time.perf_counter(), time.process_time()
    deadline = start + duration
    while True:
        for _ in range(16):  # read the clock every 16 steps
            step(n)
            n += 1
        now = time.perf_counter()
        if now >= deadline:
            return n, now - start, (time.process_time() - cpu_start) / (now - start)


def bench_single(duration: float, seed: int = 0) -> dict[str, float]:
    """Joint steps/s of ``PursuitEvasionEnv`` on ``paper`` with random moves."""
    from ..envs.gym_env import PursuitEvasionEnv

    env = PursuitEvasionEnv("paper")
    P = env.scenario.n_pursuers
    actions = np.random.default_rng(seed).integers(0, 5, size=(4096, P))
    env.reset(seed=seed)

    def step(i: int) -> None:
        _, _, terminated, truncated, _ = env.step(actions[i % 4096])
        if terminated or truncated:
            env.reset()

    n, dt, cpu = _timed(step, duration)
    env.close()
    return {"steps_per_s": n / dt, "pursuer_steps_per_s": n * P / dt, "cpu_share": cpu}


def bench_vector(num_envs: int, duration: float, seed: int = 0) -> dict[str, float]:
    """Env-steps/s and pursuer-steps/s of the native vector env (NextStep autoreset)."""
    from ..envs.vector_env import PursuitEvasionVectorEnv

    env = PursuitEvasionVectorEnv(num_envs, "paper")
    P = env.scenario.n_pursuers
    actions = np.random.default_rng(seed).integers(0, 5, size=(64, num_envs, P))
    env.reset(seed=seed)
    n, dt, cpu = _timed(lambda i: env.step(actions[i % 64]), duration, warmup=5)
    env.close()
    return {"num_envs": num_envs, "env_steps_per_s": n * num_envs / dt,
            "pursuer_steps_per_s": n * num_envs * P / dt, "cpu_share": cpu}


def bench_evaluation(episodes: int) -> dict[str, float]:
    """Wall time of ``evaluate(pursuit-only, paper, episodes)`` (after a warm-up run)."""
    from ..evaluation.episodes import evaluate

    evaluate("pursuit-only", "paper", episodes=4)
    result = evaluate("pursuit-only", "paper", episodes=episodes)
    return {"episodes": episodes, "seconds": result.wall_time_s,
            "success_rate": result.success_rate}


def pursuit_module() -> tuple[str, Any]:
    """The newest of ``PURSUIT_MODULES`` the installed PettingZoo has: (name, module)."""
    hint = "pip install 'pettingzoo[sisl]'"
    try:
        found = [name for name in PURSUIT_MODULES
                 if importlib.util.find_spec(f"pettingzoo.sisl.{name}") is not None]
    except ImportError as err:
        raise ImportError(f"PettingZoo's pursuit needs the optional bench dependency: {hint} "
                          f"({err})") from err
    if not found:
        raise ImportError(f"the installed PettingZoo has none of {list(PURSUIT_MODULES)} "
                          f"in pettingzoo.sisl: {hint}")
    with warnings.catch_warnings():
        # 1.28 warns on import that a registry will replace the module API one day.
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            module = importlib.import_module(f"pettingzoo.sisl.{found[0]}")
        except ImportError as err:
            raise ImportError(f"{found[0]} needs the optional bench dependency: {hint} "
                              f"({err})") from err
    return found[0], module


def bench_pursuit(duration: float, seed: int = 0) -> dict[str, Any]:
    """Joint steps/s of PettingZoo's pursuit (parallel API, newest version) with random moves."""
    name, module = pursuit_module()
    env = module.parallel_env(**PURSUIT_SIZE)
    env.reset(seed=seed)
    agents = list(env.possible_agents)
    n_actions = env.action_space(agents[0]).n
    actions = np.random.default_rng(seed).integers(0, n_actions, size=(4096, len(agents)))

    def step(i: int) -> None:
        row = actions[i % 4096]
        env.step({a: int(row[j]) for j, a in enumerate(agents) if a in env.agents})
        if not env.agents:
            env.reset()

    n, dt, cpu = _timed(step, duration, warmup=5)
    env.close()
    return {"env": name, "steps_per_s": n / dt, "pursuer_steps_per_s": n * len(agents) / dt,
            "cpu_share": cpu, **PURSUIT_SIZE}


def profile_single(steps: int = 20_000, top: int = 15) -> str:
    """cProfile of the single env's step loop, sorted by own time."""
    from ..envs.gym_env import PursuitEvasionEnv

    env = PursuitEvasionEnv("paper")
    actions = np.random.default_rng(0).integers(0, 5, size=(steps, env.scenario.n_pursuers))
    env.reset(seed=0)
    profiler = cProfile.Profile()
    profiler.enable()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def goals(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Each goal with its measured value; only the PettingZoo comparison is a ratio."""
    rows = []
    pursuit = report.get("pettingzoo")
    if pursuit:
        ratio = report["single"]["steps_per_s"] / pursuit["steps_per_s"]
        rows.append(goal(f"single env vs {pursuit['env']} joint steps/s", ratio,
                         GOAL_SINGLE_VS_PURSUIT, "x", "ratio"))
    big = [v for v in report["vector"] if v["num_envs"] == GOAL_BATCHED_B]
    if big:
        rows.append(goal(f"batched B={GOAL_BATCHED_B} pursuer-steps/s",
                         big[0]["pursuer_steps_per_s"], GOAL_BATCHED_PURSUER_STEPS,
                         "pursuer-steps/s", "absolute"))
    ev = report["evaluation"]
    # The goal is for 1,000 episodes; a shorter run is scaled to 1,000 for the comparison.
    rows.append(goal("1,000 evaluation episodes (pursuit-only)",
                     ev["seconds"] * 1000.0 / ev["episodes"], GOAL_EVAL_SECONDS, "s",
                     "absolute", at_most=True))
    return rows


def _num(value: float) -> str:
    return f"{value:,.0f}" if value >= 100 else f"{value:,.2f}"


def report_table(report: dict[str, Any]) -> str:
    single = report["single"]
    rows = [["single gymnasium env", "1", _num(single["steps_per_s"]),
             _num(single["pursuer_steps_per_s"]), f"{100 * single['cpu_share']:.0f}%"]]
    for v in report["vector"]:
        rows.append(["vector env", str(v["num_envs"]), _num(v["env_steps_per_s"]),
                     _num(v["pursuer_steps_per_s"]), f"{100 * v['cpu_share']:.0f}%"])
    pursuit = report.get("pettingzoo")
    if pursuit:
        rows.append([f"pettingzoo {pursuit['env']}", "1", _num(pursuit["steps_per_s"]),
                     _num(pursuit["pursuer_steps_per_s"]),
                     f"{100 * pursuit['cpu_share']:.0f}%"])
    ev = report["evaluation"]
    text = format_table(["front (paper, random moves)", "B", "env-steps/s", "pursuer-steps/s",
                         "cpu"], rows)
    text += (f"\n\n{ev['episodes']} evaluation episodes of pursuit-only: {ev['seconds']:.2f} s "
             f"(success {100 * ev['success_rate']:.1f}%)\n\n")
    return text + goal_table(report["goals"])


def run(args: argparse.Namespace) -> int:
    duration, sizes, episodes = args.duration, args.sizes, args.episodes
    if duration <= 0:
        raise ValueError(f"--duration must be > 0 seconds, got {duration}")
    if args.quick:
        duration, sizes, episodes = min(duration, 0.3), (1, 64), min(episodes, 100)
    out = sys.stderr if args.json == "-" else sys.stdout
    machine = {**machine_now(), "python": platform.python_version(), "numpy": np.__version__,
               "platform": platform.platform()}
    print(machine_header("env", machine) + "\n", file=out, flush=True)
    report: dict[str, Any] = {
        "machine": machine,
        "duration_s": duration,
        "single": bench_single(duration),
        "vector": [bench_vector(b, duration) for b in sizes],
        "evaluation": bench_evaluation(episodes),
    }
    if not args.no_pettingzoo:
        try:
            report["pettingzoo"] = bench_pursuit(duration)
        except ImportError as err:
            report["pettingzoo"] = None
            report["pettingzoo_error"] = str(err)
    report["goals"] = goals(report)
    print(report_table(report), file=out)
    if report.get("pettingzoo_error"):
        print(f"\nPettingZoo's pursuit skipped: {report['pettingzoo_error']}", file=out)
    # A missed goal comes with the profile that says where the time goes.
    missed = not args.quick and not all(g["met"] for g in report["goals"])
    if args.profile or missed:
        print("\nprofile of the single env (20,000 steps):\n" + profile_single(), file=out)
    if args.json:
        write_json(args.json, report)
    return 0
