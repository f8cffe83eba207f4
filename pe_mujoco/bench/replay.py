"""``pe-mujoco bench replay``: the replay page of one arena episode in headless Chromium:
its size, the time until it is interactive and the time to draw one frame.

The goals: a 100-step ``paper`` episode on the MuJoCo arena at 5 frames per step is at
most 1.5 MB of HTML, interactive within 1 s of loading, and draws a frame (every arena, the
weights cursor, the side panel) within 16 ms, measured in the page with
``performance.now()`` over every frame of the episode, a pursuer selected, sensing discs and
trails on.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from .goals import goal, goal_table, start_bench


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="random",
                        help="the policy played (default random: it rarely ends an episode "
                             "early, so the page holds every step)")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--frames-per-step", type=int, default=5)
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="also write the figures as JSON (- for stdout)")


def measure(html: Path) -> dict[str, Any]:
    """Open time (s) and per-frame draw times (ms) of the page ``html``."""
    from ..replay.browser import close_browser, open_browser, open_page

    driver = open_browser()
    try:
        opened = open_page(driver, html)
        times = driver.execute_script("""
            const r = window.replay, out = [];
            r.select(0, 0);
            document.getElementById('sensing').click();
            document.getElementById('trails').click();
            for (let f = 0; f < r.frames; f++) { r.seek(f); out.push(r.drawTime()); }
            return out;""")
    finally:
        close_browser(driver)
    times = sorted(times)
    return {"open_s": opened, "draw_ms_mean": sum(times) / len(times),
            "draw_ms_p95": times[int(0.95 * (len(times) - 1))], "draw_ms_max": times[-1],
            "frames": len(times)}


def run(args: argparse.Namespace) -> int:
    from ..algos import make_policy
    from ..config import make_scenario
    from ..files import atomic_write_text
    from ..replay.page import replay_html
    from ..replay.trace import record_replay

    machine, out = start_bench("replay", args.json)
    scenario = make_scenario(args.scenario, max_steps=max(args.steps, 1))
    policy = make_policy(args.policy, scenario, seed=args.seed)
    trace = record_replay(policy, scenario, args.scenario, args.seed, args.steps, "mujoco",
                          {}, args.frames_per_step)
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(tmp) / "episode.html"
        atomic_write_text(html, replay_html([trace]))
        size = html.stat().st_size
        figures = measure(html)
    m = trace["meta"]
    print(f"{m['policy']} on {args.scenario}, mujoco, seed {args.seed}: {m['steps']} steps x "
          f"{args.frames_per_step} frames ({figures['frames']} frames), {m['outcome']}",
          file=out)
    print(f"HTML {size / 1e6:.3f} MB; interactive after {figures['open_s']:.3f} s; draw one "
          f"frame: mean {figures['draw_ms_mean']:.2f} ms, p95 {figures['draw_ms_p95']:.2f} ms, "
          f"max {figures['draw_ms_max']:.2f} ms", file=out)
    goals = [goal("HTML size", size / 1e3, 1500.0, "kB", "count", at_most=True),
             goal("interactive after loading", figures["open_s"], 1.0, "s", "absolute",
                  at_most=True),
             goal("draw one frame (p95)", figures["draw_ms_p95"], 16.0, "ms", "absolute",
                  at_most=True)]
    print("\n" + goal_table(goals), file=out)
    if args.json:
        data = json.dumps({"machine": machine, "size_bytes": size, "steps": m["steps"],
                           **figures, "goals": goals}, indent=2)
        if args.json == "-":
            print(data)
        else:
            atomic_write_text(Path(args.json), data + "\n")
    return 0
