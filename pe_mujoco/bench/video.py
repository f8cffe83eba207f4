"""What the HUD and the weights panel cost a video, for ``pe-mujoco bench physics``.

One ``paper`` episode on the MuJoCo arena that lasts the whole ``steps`` (``equal-weights``
on the first evaluation seed it does not win: its role weights and forces give the HUD its
colours and arrows and the panel its series), ``frames_per_step`` frames per grid step
taken inside the physics step, rendered twice: plain arena frames (with the force arrows),
and the same frames with HUD and panel. The two play in lockstep, each grid step timed on
its own in alternating order, so machine load falls on both alike; the best of ``rounds``
episodes of each is kept. Frames are produced, not encoded, so the ratio is the cost of
drawing.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..config import make_scenario
from ..evaluation.episodes import SEED_SETS, evaluate
from ..policies import make_heuristic
from ..video.player import EpisodePlayer, VideoStyle

GOAL_OVERLAY_RATIO = 1.5
POLICY = "equal-weights"


def lasting_seed(steps: int, search: int = 64) -> int:
    """The first evaluation seed on which ``POLICY`` still has evaders left after ``steps``
    steps of ``paper`` (the grid stands in for the reserve-mode arena, equal step for step)."""
    sc = make_scenario("paper", max_steps=steps)
    result = evaluate(POLICY, sc, episodes=search, backend="grid", num_envs=search)
    lost = np.flatnonzero(~np.asarray(result.episode_success, bool))
    if not len(lost):
        raise RuntimeError(f"{POLICY} wins each of the first {search} evaluation seeds "
                           f"within {steps} steps; no episode lasts {steps} steps")
    return SEED_SETS["evaluation"] + int(lost[0])


def _player(style: VideoStyle, seed: int, steps: int) -> EpisodePlayer:
    sc = make_scenario("paper")
    return EpisodePlayer(sc, "mujoco", {}, make_heuristic(POLICY, sc), seed, steps, style,
                         title=f"paper · mujoco · {POLICY} · seed {seed}")


def _interleaved_seconds(styles: dict[str, VideoStyle], seed: int, steps: int
                         ) -> tuple[dict[str, float], int, dict[str, tuple]]:
    """Both videos of one episode played in lockstep, each grid step timed on its own (in
    alternating order), so that both see the same machine load; seconds per video."""
    players = {name: _player(style, seed, steps) for name, style in styles.items()}
    seconds = dict.fromkeys(players, 0.0)
    shapes: dict[str, tuple] = {}
    frames = 1
    try:
        for name, player in players.items():
            start = time.perf_counter()
            shapes[name] = player.start().shape
            seconds[name] += time.perf_counter() - start
        order = list(players)
        while not all(p.done for p in players.values()):
            for name in order:
                start = time.perf_counter()
                made = len(players[name].step())
                seconds[name] += time.perf_counter() - start
            frames += made
            order.reverse()
    finally:
        for player in players.values():
            player.close()
    return seconds, frames, shapes


def bench_video(steps: int = 100, frames_per_step: int = 5, width: int = 480,
                height: int = 480, rounds: int = 2) -> dict[str, Any]:
    """Seconds per episode video with and without HUD and panel, and their ratio."""
    seed = lasting_seed(steps)
    styles = {"plain": VideoStyle(frames_per_step=frames_per_step, hud=False, panel=False,
                                  width=width, height=height),
              "hud_panel": VideoStyle(frames_per_step=frames_per_step, hud=True, panel=True,
                                      width=width, height=height)}
    _interleaved_seconds(styles, seed, 2)  # warm-up: GL contexts, compiled rules, fonts
    best = dict.fromkeys(styles, float("inf"))
    for _ in range(rounds):
        seconds, frames, shapes = _interleaved_seconds(styles, seed, steps)
        best = {name: min(best[name], seconds[name]) for name in styles}
    return {"scenario": "paper", "policy": POLICY, "seed": seed, "steps": steps,
            "frames_per_step": frames_per_step, "frames": frames, "width": width,
            "height": height, "plain_s": best["plain"], "hud_panel_s": best["hud_panel"],
            "plain_frame": list(shapes["plain"]), "hud_panel_frame": list(shapes["hud_panel"]),
            "ratio": best["hud_panel"] / best["plain"]}
