"""``pe-mujoco bench physics``: grid steps/s of the MuJoCo backend against bare ``mj_step``.

For each scenario and conflict mode, chunks of backend grid steps (random actions, resets
included) alternate with chunks of a bare ``mujoco.mj_step(model, data, nstep=substeps)``
loop on the backend's own compiled model and data (state saved and restored around it), so
both see the same machine load; the best chunk of each is kept. The same is done for a batch
of ``--batch`` arenas stepped on all cores (option ``threads``) and on one thread, against
the single-thread bare loop: env grid steps summed over the batch per second. Then frames/s
of the renderer at the configured size, fast and high quality. Goals: backend <= 1.3x the
bare loop per grid step and a batch of 16 on ``paper`` >= 1.5x its grid steps/s (ratios,
judged), >= 1,500 grid steps/s on ``paper`` and >= 100 frames/s at 480x480 fast (absolute:
this machine's, now). The batch's ratio needs free cores: other processes on them lower it,
which the header's load average shows. Last, what the video HUD and weights panel cost a
100-step episode video (``bench_video``): at most 1.5x the time of the same frames without
them (a ratio, judged).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from ..commands.output import format_table, write_json
from ..config import make_scenario
from ..physics.backend import MujocoBackend
from ..physics.config import CONFLICT_MODES
from .goals import goal, goal_table, scenario_names, start_bench
from .video import GOAL_OVERLAY_RATIO, bench_video

GOAL_RATIO, GOAL_PAPER_SPS, GOAL_FPS = 1.3, 1500.0, 100.0
GOAL_BATCH_RATIO, GOAL_BATCH = 1.5, 16


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenarios", default="paper,dense-15",
                        help="comma-separated presets (default: paper,dense-15)")
    parser.add_argument("--steps", type=int, default=200, help="grid steps per chunk")
    parser.add_argument("--rounds", type=int, default=5, help="alternating chunks per side")
    parser.add_argument("--batch", type=int, default=GOAL_BATCH,
                        help=f"arenas of the batched timing (default {GOAL_BATCH}; 0: skip it)")
    parser.add_argument("--threads", type=int, default=0,
                        help="threads of the batched backend (default 0: one per core)")
    parser.add_argument("--batch-steps", type=int, default=40,
                        help="grid steps of the whole batch per batched chunk")
    parser.add_argument("--frames", type=int, default=30, help="frames per render timing")
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--no-render", action="store_true",
                        help="skip the render and video timings")
    parser.add_argument("--video-steps", type=int, default=100,
                        help="grid steps of the HUD and panel timing (default 100)")
    parser.add_argument("--no-video", action="store_true",
                        help="skip the HUD and panel timing")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="also write the report as JSON ('-': stdout)")


def time_grid_steps(backend: MujocoBackend, actions: np.ndarray,
                    after_step: Callable[[], Any] | None = None) -> float:
    """Time the grid steps of ``actions`` (steps, B, P), calling ``after_step()`` after
    each (e.g. a front's observation); finished envs start again."""
    start = time.perf_counter()
    for a in actions:
        out = backend.step(a)
        if after_step is not None:
            after_step()
        done = out.terminated | out.truncated
        if done.any():
            backend.reset(envs=np.flatnonzero(done))
    return time.perf_counter() - start


def _bare_chunk(model: mujoco.MjModel, data: mujoco.MjData, steps: int, substeps: int
                ) -> float:
    """Time ``steps`` x ``mj_step(nstep=substeps)`` on the backend's own model and data,
    then put the simulation state back as it was."""
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    saved = np.empty(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, saved, kind)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data, nstep=substeps)
    elapsed = time.perf_counter() - start
    mujoco.mj_setState(model, data, saved, kind)
    mujoco.mj_forward(model, data)
    return elapsed


def bench_stepping(scenario: str, conflicts: str, steps: int, rounds: int, seed: int
                   ) -> dict[str, Any]:
    """Best-chunk grid steps/s of the backend and of the bare loop, and their ratio."""
    sc = make_scenario(scenario)
    backend = MujocoBackend(sc, 1, conflicts=conflicts)
    backend.reset(seeds=[seed])
    rng = np.random.default_rng(seed)
    time_grid_steps(backend, rng.integers(0, 5, size=(20, 1, sc.n_pursuers)))  # warm-up, JIT
    model, data = backend.model, backend.data
    substeps = backend.config.substeps
    best_backend = best_bare = float("inf")
    for r in range(rounds):
        acts = rng.integers(0, 5, size=(steps, 1, sc.n_pursuers))
        # Alternate which side goes first, so a burst of load does not favour one.
        for side in ((0, 1) if r % 2 == 0 else (1, 0)):
            if side == 0:
                best_backend = min(best_backend, time_grid_steps(backend, acts) / steps)
            else:
                best_bare = min(best_bare, _bare_chunk(model, data, steps, substeps) / steps)
    backend.close()
    return {"scenario": scenario, "conflicts": conflicts, "substeps": substeps,
            "backend_steps_per_s": 1.0 / best_backend, "bare_steps_per_s": 1.0 / best_bare,
            "bare_physics_steps_per_s": substeps / best_bare,
            "ratio": best_backend / best_bare}


def bench_batched(scenario: str, conflicts: str, batch: int, threads: int, steps: int,
                  rounds: int, seed: int) -> dict[str, Any]:
    """Best-chunk env grid steps/s (summed over ``batch`` arenas) of the backend on
    ``threads`` threads and on one, and grid steps/s of the single-thread bare loop."""
    sc = make_scenario(scenario)
    seeds = [seed + b for b in range(batch)]
    threaded = MujocoBackend(sc, batch, conflicts=conflicts, threads=threads)
    serial = MujocoBackend(sc, batch, conflicts=conflicts, threads=1)
    rng = np.random.default_rng(seed)
    warm_up = rng.integers(0, 5, size=(10, batch, sc.n_pursuers))
    for backend in (threaded, serial):
        backend.reset(seeds=seeds)
        time_grid_steps(backend, warm_up)
    model, data = threaded.arenas[0].model, threaded.arenas[0].data
    substeps = threaded.config.substeps
    best = {"threaded": float("inf"), "serial": float("inf"), "bare": float("inf")}
    sides = list(best)
    for r in range(rounds):
        acts = rng.integers(0, 5, size=(steps, batch, sc.n_pursuers))
        # Rotate which side goes first, so a burst of load does not favour one.
        for side in sides[r % 3:] + sides[:r % 3]:
            if side == "bare":
                # As many grid steps as the whole batch makes in a chunk, so that both
                # chunks last about as long and meet the same bursts of load.
                elapsed = _bare_chunk(model, data, steps * batch, substeps) / (steps * batch)
            else:
                backend = threaded if side == "threaded" else serial
                elapsed = time_grid_steps(backend, acts) / (steps * batch)
            best[side] = min(best[side], elapsed)
    n_threads = threaded.threads
    threaded.close()
    serial.close()
    return {"scenario": scenario, "conflicts": conflicts, "batch": batch,
            "threads": n_threads, "substeps": substeps,
            "batched_steps_per_s": 1.0 / best["threaded"],
            "serial_batched_steps_per_s": 1.0 / best["serial"],
            "bare_steps_per_s": 1.0 / best["bare"],
            "ratio": best["bare"] / best["threaded"],
            "thread_speedup": best["serial"] / best["threaded"]}


def bench_render(quality: str, frames: int, width: int, height: int, seed: int
                 ) -> dict[str, Any]:
    """Frames/s of ``backend.render`` (top camera) on ``paper`` at one quality."""
    sc = make_scenario("paper")
    backend = MujocoBackend(sc, 1, frame_width=width, frame_height=height,
                            quality=quality)
    backend.reset(seeds=[seed])
    for _ in range(3):
        backend.render(0)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(max(1, frames // 3)):
            backend.render(0)
        best = min(best, (time.perf_counter() - start) / max(1, frames // 3))
    backend.close()
    return {"quality": quality, "width": width, "height": height, "frames_per_s": 1.0 / best}


def goals(report: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for r in report["stepping"]:
        rows.append(goal(f"{r['scenario']} {r['conflicts']}: backend / bare mj_step time",
                         r["ratio"], GOAL_RATIO, "x", "ratio", at_most=True))
        if r["scenario"] == "paper":
            rows.append(goal(f"paper {r['conflicts']} grid steps/s", r["backend_steps_per_s"],
                             GOAL_PAPER_SPS, "steps/s", "absolute"))
    for r in report.get("batched", []):
        if r["scenario"] == "paper" and r["batch"] == GOAL_BATCH:
            rows.append(goal(f"paper {r['conflicts']}: batch of {r['batch']} / bare mj_step "
                             f"grid steps/s", r["ratio"], GOAL_BATCH_RATIO, "x", "ratio"))
    for r in report.get("render", []):
        if r["quality"] == "fast":
            rows.append(goal(f"render fast {r['width']}x{r['height']}", r["frames_per_s"],
                             GOAL_FPS, "frames/s", "absolute"))
    for r in report.get("video", []):
        rows.append(goal(f"paper video {r['steps']} steps x {r['frames_per_step']} frames "
                         f"{r['width']}x{r['height']}: HUD + panel / plain time", r["ratio"],
                         GOAL_OVERLAY_RATIO, "x", "ratio", at_most=True))
    return rows


def run(args: argparse.Namespace) -> int:
    if min(args.steps, args.rounds, args.frames, args.batch_steps, args.video_steps) < 1:
        raise ValueError("--steps, --rounds, --batch-steps, --frames and --video-steps must "
                         "be >= 1")
    if args.batch < 0 or args.threads < 0:
        raise ValueError(f"--batch and --threads must be >= 0, got {args.batch} and "
                         f"{args.threads}")
    scenarios = scenario_names(args.scenarios)
    machine, out = start_bench("physics", args.json)
    report: dict[str, Any] = {"machine": machine, "stepping": [], "batched": [],
                              "render": [], "video": []}
    for name in scenarios:
        for mode in CONFLICT_MODES:
            report["stepping"].append(bench_stepping(name, mode, args.steps, args.rounds,
                                                     args.seed))
            if args.batch:
                report["batched"].append(bench_batched(
                    name, mode, args.batch, args.threads, args.batch_steps, args.rounds,
                    args.seed))
    if not args.no_render:
        for quality in ("fast", "high"):
            report["render"].append(bench_render(quality, args.frames, args.width,
                                                 args.height, args.seed))
        if not args.no_video:
            report["video"].append(bench_video(args.video_steps, 5, args.width, args.height,
                                               rounds=min(args.rounds, 2)))
    report["goals"] = goals(report)
    print(format_table(
        ["scenario", "conflicts", "backend steps/s", "bare steps/s", "bare mj_step/s", "ratio"],
        [[r["scenario"], r["conflicts"], f"{r['backend_steps_per_s']:.0f}",
          f"{r['bare_steps_per_s']:.0f}", f"{r['bare_physics_steps_per_s']:.0f}",
          f"{r['ratio']:.2f}"] for r in report["stepping"]]), file=out)
    if report["batched"]:
        print("\n" + format_table(
            ["scenario", "conflicts", "batch", "threads", "batched steps/s",
             "1 thread steps/s", "bare steps/s", "batched / bare", "thread speed-up"],
            [[r["scenario"], r["conflicts"], str(r["batch"]), str(r["threads"]),
              f"{r['batched_steps_per_s']:.0f}", f"{r['serial_batched_steps_per_s']:.0f}",
              f"{r['bare_steps_per_s']:.0f}", f"{r['ratio']:.2f}",
              f"{r['thread_speedup']:.2f}"] for r in report["batched"]]), file=out)
    if report["render"]:
        print("\n" + format_table(["render", "size", "frames/s"],
                                  [[r["quality"], f"{r['width']}x{r['height']}",
                                    f"{r['frames_per_s']:.1f}"] for r in report["render"]]),
              file=out)
    if report["video"]:
        print("\n" + format_table(
            ["video", "frames", "frame size", "seconds", "frames/s"],
            [row for r in report["video"] for row in (
                ["plain", r["frames"], "x".join(map(str, r["plain_frame"][1::-1])),
                 f"{r['plain_s']:.2f}", f"{r['frames'] / r['plain_s']:.1f}"],
                ["HUD + panel", r["frames"], "x".join(map(str, r["hud_panel_frame"][1::-1])),
                 f"{r['hud_panel_s']:.2f}", f"{r['frames'] / r['hud_panel_s']:.1f}"])]),
            file=out)
    print("\n" + goal_table(report["goals"]), file=out)
    if args.json:
        write_json(args.json, report)
    return 0
