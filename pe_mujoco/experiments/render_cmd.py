"""``pe-mujoco render``: one episode of a policy to an MP4 or GIF (DESIGN §5 rendering).

Frames go to ffmpeg one at a time through imageio-ffmpeg (never the whole episode in
memory): MP4 with libx264, GIF with a palette per frame. A policy with ``explain()`` (the
heuristics, trained Multi-Head actors) hands the renderer its weights and forces, drawn as
arrows per pursuer. The file is written under a temporary name and moved into place.

``--seed first-success`` renders an episode the policy wins: the first evaluation seed
(10000 + i) on which it captures every evader, found by evaluating it episode by episode.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import imageio_ffmpeg
import numpy as np
from tqdm import tqdm

from ..config import Scenario, make_scenario
from ..envs.backends import BACKENDS
from ..envs.gym_env import PursuitEvasionEnv
from ..files import atomic_path
from ..physics.config import CAMERAS, QUALITIES
from .arguments import parse_backend_options, parse_set_overrides, positive_int

if TYPE_CHECKING:
    from ..policies import Policy

VIDEO_SUFFIXES = (".mp4", ".gif")
FIRST_SUCCESS = "first-success"
DEFAULT_SEARCH = 100


def episode_seed(text: str) -> int | str:
    """argparse type of ``--seed``: an int or ``first-success``."""
    if text == FIRST_SUCCESS:
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an int or {FIRST_SUCCESS!r}, got {text!r}"
                                         ) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", nargs="?", metavar="RUN_DIR",
                        help="a trained run directory (same as --policy RUN_DIR)")
    parser.add_argument("--policy",
                        help="pursuit-only, equal-weights, random, or a trained RUN_DIR")
    parser.add_argument("--scenario", default="paper", help="scenario preset (default paper)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE",
                        help="override a scenario field (repeatable)")
    parser.add_argument("--backend", choices=list(BACKENDS), default="mujoco")
    parser.add_argument("--backend-option", action="append", metavar="KEY=VALUE",
                        help="backend option, e.g. conflicts=physics (repeatable)")
    parser.add_argument("--camera", choices=list(CAMERAS), default="top",
                        help="MuJoCo camera (the grid raster is always top-down)")
    parser.add_argument("--out", required=True, help="videos/NAME.mp4 or videos/NAME.gif")
    parser.add_argument("--seed", type=episode_seed, default=0,
                        help=f"episode seed (default 0), or {FIRST_SUCCESS}: the first "
                             "evaluation seed 10000+i on which the policy captures every "
                             "evader (printed)")
    parser.add_argument("--search", type=positive_int, default=DEFAULT_SEARCH, metavar="N",
                        help=f"with --seed {FIRST_SUCCESS}: try at most the first N "
                             f"evaluation seeds (default {DEFAULT_SEARCH})")
    parser.add_argument("--steps", type=positive_int, default=None,
                        help="at most this many grid steps (default: the scenario's max_steps)")
    parser.add_argument("--fps", type=positive_int, default=5,
                        help="frames per second (default 5: one grid step lasts 0.2 s)")
    parser.add_argument("--width", type=positive_int, default=480)
    parser.add_argument("--height", type=positive_int, default=480)
    parser.add_argument("--quality", choices=list(QUALITIES), default="fast")
    parser.add_argument("--no-overlay", action="store_true",
                        help="do not draw the policy's weighted forces")


class VideoWriter:
    """Streams RGB frames to ffmpeg through imageio-ffmpeg: libx264 MP4 or a GIF.

    The GIF gets a palette per frame (``palettegen stats_mode=single``), so frames are
    encoded as they come instead of after a whole-episode palette pass.
    """

    def __init__(self, path: Path, fps: int, width: int, height: int):
        if path.suffix.lower() == ".mp4":
            kwargs = {"codec": "libx264", "pix_fmt_out": "yuv420p", "quality": 7}
        else:
            kwargs = {"codec": "gif", "pix_fmt_out": "pal8", "output_params": [
                "-filter_complex", "split[a][b];[a]palettegen=stats_mode=single:"
                "max_colors=64[p];[b][p]paletteuse=new=1:dither=none", "-loop", "0"]}
        self.size = (width, height)
        self._gen = imageio_ffmpeg.write_frames(str(path), self.size, fps=fps,
                                                macro_block_size=16, **kwargs)
        self._gen.send(None)

    def append_data(self, frame: np.ndarray) -> None:
        if frame.shape != (self.size[1], self.size[0], 3) or frame.dtype != np.uint8:
            raise ValueError(f"frames must be ({self.size[1]}, {self.size[0]}, 3) uint8, "
                             f"got {frame.shape} {frame.dtype}")
        self._gen.send(np.ascontiguousarray(frame))

    def close(self) -> None:
        self._gen.close()


def check_out_path(out: str) -> Path:
    path = Path(out)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--out must end in one of {VIDEO_SUFFIXES}, got {out!r}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"--out {out!r}: directory {str(path.parent)!r} does not exist")
    return path


def make_env(args: argparse.Namespace) -> PursuitEvasionEnv:
    overrides = parse_set_overrides(args.set)
    options = parse_backend_options(args.backend_option)
    sc = make_scenario(args.scenario, **overrides)
    if args.backend == "mujoco":
        options = {"camera": args.camera, "frame_width": args.width,
                   "frame_height": args.height, "quality": args.quality, **options}
    return PursuitEvasionEnv(scenario=sc, backend=args.backend, render_mode="rgb_array",
                             **options)


def record(env: PursuitEvasionEnv, policy, writer, seed: int, steps: int,
           overlay: bool = True, progress: bool = True) -> int:
    """Play one episode, appending a frame before every step and after the last one."""
    obs, _ = env.reset(seed=seed)
    frames = 0
    with tqdm(total=steps, unit="step", desc="render", disable=not progress) as bar:
        for _ in range(steps):
            moves = policy.act(obs)
            env.set_overlay(policy.explain(obs) if overlay else None)
            writer.append_data(env.render())
            frames += 1
            obs, _, terminated, truncated, _ = env.step(np.asarray(moves, np.int64))
            bar.update(1)
            if terminated or truncated:
                break
    env.set_overlay(None)
    writer.append_data(env.render())
    return frames + 1


def first_success_seed(policy: Policy, scenario: Scenario, backend: str,
                       backend_options: dict, limit: int) -> int:
    """The first evaluation seed of the first ``limit`` on which ``policy`` captures every
    evader, playing one episode at a time as the renderer does.

    The grid stands in for the MuJoCo arena in reserve mode (the referee decides, so the
    two are equal step for step); physics mode, where collisions decide, is searched on the
    arena itself. Blocks of 1, 2, 4, ... episodes keep the search short when an early seed
    succeeds.
    """
    from ..evaluation import SEED_SETS, evaluate

    if backend != "mujoco" or backend_options.get("conflicts", "reserve") == "reserve":
        backend, backend_options = "grid", {}
    n = 1
    while True:
        n = min(n, limit)
        result = evaluate(policy, scenario, episodes=n, backend=backend, num_envs=1,
                          **backend_options)
        won = np.flatnonzero(result.episode_success)
        if len(won):
            return SEED_SETS["evaluation"] + int(won[0])
        if n == limit:
            first = SEED_SETS["evaluation"]
            raise ValueError(f"--seed {FIRST_SUCCESS}: {policy.name} captures every evader on "
                             f"none of the first {limit} evaluation seeds ({first}.."
                             f"{first + limit - 1}); raise --search or give --seed N")
        n *= 2


def run(args: argparse.Namespace) -> int:
    from ..algos import make_policy

    if (args.policy is None) == (args.run_dir is None):
        raise ValueError("give exactly one of RUN_DIR or --policy "
                         "(pursuit-only, equal-weights, random, or a run directory)")
    args.policy = args.policy or args.run_dir
    path = check_out_path(args.out)
    search = args.seed == FIRST_SUCCESS
    if search and args.policy == "random":
        raise ValueError(f"--seed {FIRST_SUCCESS} needs a deterministic policy: 'random' "
                         "plays other moves every time; give --seed N")
    env = make_env(args)
    policy = make_policy(args.policy, env.scenario, seed=0 if search else args.seed)
    steps = args.steps or env.scenario.max_steps
    if search:
        # Searched within the rendered steps, so the video shows the last capture.
        scenario = make_scenario(env.scenario, max_steps=min(steps, env.scenario.max_steps))
        args.seed = first_success_seed(policy, scenario, args.backend,
                                       parse_backend_options(args.backend_option), args.search)
        print(f"{FIRST_SUCCESS}: seed {args.seed}, the first evaluation seed on which "
              f"{policy.name} captures every evader", flush=True)
    try:
        with atomic_path(path) as tmp:
            first = env.reset(seed=args.seed) and env.render()
            writer = VideoWriter(tmp, args.fps, first.shape[1], first.shape[0])
            try:
                frames = record(env, policy, writer, args.seed, steps,
                                overlay=not args.no_overlay)
            finally:
                writer.close()
    finally:
        env.close()
    size = path.stat().st_size
    print(f"wrote {path} ({frames} frames, {size / 1e6:.2f} MB, {args.backend} backend, "
          f"policy {policy.name})")
    return 0
