"""``pe-mujoco render``: one episode of a policy to an MP4 or GIF (DESIGN §5 rendering).

Frames go to ffmpeg one at a time through imageio-ffmpeg (never the whole episode in
memory): MP4 with libx264, GIF with a palette per frame. A policy with ``explain()`` (the
heuristics, trained Multi-Head actors) hands the renderer its weights and forces, drawn as
arrows per pursuer. The file is written under a temporary name and moved into place.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from tqdm import tqdm

from ..config import make_scenario
from ..envs.backends import BACKENDS
from ..envs.gym_env import PursuitEvasionEnv
from ..files import atomic_path
from ..physics.config import CAMERAS, QUALITIES
from .arguments import parse_backend_options, parse_set_overrides, positive_int

VIDEO_SUFFIXES = (".mp4", ".gif")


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
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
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


def run(args: argparse.Namespace) -> int:
    from ..algos import make_policy

    if (args.policy is None) == (args.run_dir is None):
        raise ValueError("give exactly one of RUN_DIR or --policy "
                         "(pursuit-only, equal-weights, random, or a run directory)")
    args.policy = args.policy or args.run_dir
    path = check_out_path(args.out)
    env = make_env(args)
    policy = make_policy(args.policy, env.scenario, seed=args.seed)
    steps = args.steps or env.scenario.max_steps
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
