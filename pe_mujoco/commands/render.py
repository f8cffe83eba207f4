"""``pe-mujoco render``: one episode of a policy to an MP4 or GIF (DESIGN §5 rendering).

``--frames-per-step N`` frames per grid step (default 5): on the MuJoCo arena they are
taken from inside the physics step, on the grid the bodies slide from cell to cell, and the
default ``--fps`` (N / T, T the grid-step duration) plays the episode in real time. The HUD
(default on) adds the step, time, captures, scenario, policy and seed above the arena, role
colours and a legend below it; ``--panel`` draws the α β γ time series beside it.
``--compare A B`` and ``--compare-backends`` play the same seed side by side, each with its
own HUD. Frames stream to ffmpeg (``video.writer``), under a temporary name moved into place.

``--seed first-success`` renders an episode the policy wins: the first evaluation seed
(10000 + i) on which it captures every evader, found by evaluating it episode by episode.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from ..config import Scenario, make_scenario
from ..envs.backends import BACKENDS
from ..files import atomic_path
from ..physics.config import CAMERAS, MAX_FRAME_SIDE, QUALITIES, PhysicsConfig
from ..physics.profiles import PHYSICS_PROFILES
from ..video.compose import side_by_side
from ..video.player import EpisodePlayer, VideoStyle
from ..video.writer import VIDEO_SUFFIXES, VideoWriter
from .arguments import (
    non_negative_int,
    parse_backend_options,
    parse_set_overrides,
    positive_int,
)

if TYPE_CHECKING:
    from ..policies import Policy

__all__ = ["VideoWriter", "add_arguments", "run"]

FIRST_SUCCESS = "first-success"
DEFAULT_SEARCH = 100
VIEWS = (*CAMERAS, "follow")
DEFAULT_SIDES = ("grid", "mujoco")


def episode_seed(text: str) -> int | str:
    """argparse type of ``--seed``: an int or ``first-success``."""
    if text == FIRST_SUCCESS:
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an int or {FIRST_SUCCESS!r}, got {text!r}"
                                         ) from None


def positive_number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {value}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", nargs="?", metavar="RUN_DIR",
                        help="a trained run directory (same as --policy RUN_DIR)")
    parser.add_argument("--policy",
                        help="pursuit-only, equal-weights, random, or a trained RUN_DIR")
    parser.add_argument("--compare", nargs="+", metavar="POLICY",
                        help="two policies side by side on the same seed, e.g. "
                             "--compare pursuit-only runs/mh-s0")
    parser.add_argument("--compare-backends", nargs="*", metavar="SIDE",
                        help="the policy on several backends side by side, same seed; each "
                             "SIDE is grid, mujoco or mujoco:PROFILE (PROFILE one of "
                             f"{', '.join(PHYSICS_PROFILES)}); no SIDE: grid mujoco. "
                             "E.g. --compare-backends grid mujoco mujoco:harsh")
    parser.add_argument("--scenario", default="paper", help="scenario preset (default paper)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE",
                        help="override a scenario field (repeatable)")
    parser.add_argument("--backend", choices=list(BACKENDS), default="mujoco")
    parser.add_argument("--backend-option", action="append", metavar="KEY=VALUE",
                        help="MuJoCo backend option, e.g. conflicts=physics (repeatable)")
    parser.add_argument("--camera", choices=list(VIEWS), default="top",
                        help="MuJoCo view: top, perspective (both fit the whole arena) or "
                             "follow (tracks the evader nearest the pursuers); the grid "
                             "raster is always top-down")
    parser.add_argument("--out", required=True, help="videos/NAME.mp4 or videos/NAME.gif")
    parser.add_argument("--seed", type=episode_seed, default=0,
                        help=f"episode seed (default 0), or {FIRST_SUCCESS}: the first "
                             "evaluation seed 10000+i on which the policy (the first of "
                             "--compare) captures every evader (printed)")
    parser.add_argument("--search", type=positive_int, default=DEFAULT_SEARCH, metavar="N",
                        help=f"with --seed {FIRST_SUCCESS}: try at most the first N "
                             f"evaluation seeds (default {DEFAULT_SEARCH})")
    parser.add_argument("--steps", type=positive_int, default=None,
                        help="at most this many grid steps (default: the scenario's max_steps)")
    parser.add_argument("--frames-per-step", type=positive_int, default=5, metavar="N",
                        help="frames per grid step (default 5), taken inside the step")
    parser.add_argument("--fps", type=positive_number, default=None,
                        help="frames per second (default: frames-per-step / T, real time; "
                             "25 for T = 0.2 s)")
    parser.add_argument("--width", type=positive_int, default=480,
                        help="arena frame width in pixels, a multiple of 16 (default 480)")
    parser.add_argument("--height", type=positive_int, default=480,
                        help="arena frame height in pixels, a multiple of 16 (default 480)")
    parser.add_argument("--quality", choices=list(QUALITIES), default="fast")
    parser.add_argument("--hud", action=argparse.BooleanOptionalAction, default=True,
                        help="step, time, captures, policy and seed, role colours, force "
                             "arrows 1.2 sqrt(|wF|) cells long (the sum at least 0.6), the "
                             "holding ring and a legend (default on)")
    parser.add_argument("--panel", action="store_true",
                        help="every head's weight (α β γ for the paper's three) of every "
                             "pursuer (or of --agent) over time beside the arena, with a "
                             "legend of the heads")
    parser.add_argument("--agent", type=non_negative_int, default=None, metavar="I",
                        help="with --panel: plot only pursuer I")
    parser.add_argument("--show-sensing", action="store_true",
                        help="a circle of radius r_s around every pursuer")
    parser.add_argument("--trails", type=non_negative_int, default=0, metavar="K",
                        help="draw each pursuer's last K cells (default 0)")
    parser.add_argument("--no-overlay", action="store_true",
                        help="do not draw the policy's weighted forces")


def check_out_path(out: str) -> Path:
    path = Path(out)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--out must end in one of {VIDEO_SUFFIXES}, got {out!r}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"--out {out!r}: directory {str(path.parent)!r} does not exist")
    return path


@dataclass(frozen=True)
class Side:
    """One video of a render: a policy on a backend with its options."""

    policy: str
    backend: str
    options: dict[str, Any]
    label: str


def parse_side(text: str, options: dict[str, Any]) -> tuple[str, dict[str, Any], str]:
    """``grid``, ``mujoco`` or ``mujoco:PROFILE`` -> backend, its options and a label."""
    backend, _, profile = text.partition(":")
    allowed = (f"grid, mujoco or mujoco:PROFILE with PROFILE one of "
               f"{list(PHYSICS_PROFILES)}")
    if backend not in BACKENDS or (profile and backend != "mujoco"):
        raise ValueError(f"--compare-backends: unknown side {text!r}; allowed: {allowed}")
    if backend == "grid":
        return "grid", {}, "grid"
    if profile:
        if profile not in PHYSICS_PROFILES:
            raise ValueError(f"--compare-backends: unknown physics profile {profile!r} in "
                             f"{text!r}; allowed: {allowed}")
        options = {**options, "physics_profile": profile}
    mode = options.get("conflicts", "reserve")
    label = "mujoco" + (f" {profile}" if profile else "") + f" ({mode})"
    return "mujoco", options, label


def plan_sides(args: argparse.Namespace) -> list[Side]:
    """The videos to play side by side (one without a comparison), from the flags."""
    options = parse_backend_options(args.backend_option)
    for key, flag in (("frame_width", "--width"), ("frame_height", "--height"),
                      ("camera", "--camera"), ("quality", "--quality")):
        if key in options:
            raise ValueError(f"--backend-option {key}: give the video's {flag} instead")
    single = [p for p in (args.run_dir, args.policy) if p is not None]
    if args.compare is not None:
        if single:
            raise ValueError("--compare names both policies; give no RUN_DIR or --policy")
        if args.compare_backends is not None:
            raise ValueError("give one of --compare and --compare-backends, not both")
        if len(args.compare) != 2:
            raise ValueError(f"--compare needs exactly two policies (POLICY_A POLICY_B), got "
                             f"{len(args.compare)}: {args.compare}")
        backend_options = options if args.backend == "mujoco" else {}
        label = args.backend if args.backend == "grid" else parse_side("mujoco", options)[2]
        return [Side(p, args.backend, backend_options, label) for p in args.compare]
    if len(single) != 1:
        raise ValueError("give exactly one of RUN_DIR or --policy "
                         "(pursuit-only, equal-weights, random, or a run directory)")
    if args.compare_backends is None:
        label = args.backend if args.backend == "grid" else parse_side("mujoco", options)[2]
        return [Side(single[0], args.backend, options if args.backend == "mujoco" else {},
                     label)]
    texts = args.compare_backends or list(DEFAULT_SIDES)
    if len(texts) < 2:
        raise ValueError(f"--compare-backends needs at least two sides, got {texts}")
    return [Side(single[0], *parse_side(t, options)) for t in texts]


def check_style(args: argparse.Namespace, scenario: Scenario, sides: list[Side]) -> VideoStyle:
    for flag, value in (("--width", args.width), ("--height", args.height)):
        if value % 16 or value > MAX_FRAME_SIDE:
            raise ValueError(f"{flag} must be a multiple of 16 up to {MAX_FRAME_SIDE}, "
                             f"got {value}")
    if args.agent is not None:
        if not args.panel:
            raise ValueError("--agent picks the pursuer of --panel; add --panel")
        if args.agent >= scenario.n_pursuers:
            raise ValueError(f"--agent must be in [0, {scenario.n_pursuers}) (the scenario's "
                             f"pursuers), got {args.agent}")
    for side in sides:
        if side.backend == "mujoco":
            substeps = PhysicsConfig.from_options(**side.options).substeps
            if args.frames_per_step > substeps:
                raise ValueError(f"--frames-per-step must be at most the arena's substeps "
                                 f"per grid step ({substeps}), got {args.frames_per_step}")
    return VideoStyle(frames_per_step=args.frames_per_step, hud=args.hud,
                      arrows=not args.no_overlay, panel=args.panel, agent=args.agent,
                      sensing=args.show_sensing, trails=args.trails, camera=args.camera,
                      width=args.width, height=args.height, quality=args.quality)


def first_success_seed(policy: Policy, scenario: Scenario, backend: str,
                       backend_options: dict, limit: int) -> int:
    """The first evaluation seed of the first ``limit`` on which ``policy`` captures every
    evader, playing one episode at a time as the renderer does.

    The grid stands in for the MuJoCo arena in reserve mode (the referee decides, so the
    two are equal step for step); physics mode, where collisions decide, is searched on the
    arena itself. Blocks of 1, 2, 4, ... episodes keep the search short when an early seed
    succeeds.
    """
    from ..evaluation.episodes import SEED_SETS, evaluate

    if backend != "mujoco" or backend_options.get("conflicts", "reserve") == "reserve":
        backend, backend_options = "grid", {}
    n = 1
    while True:
        n = min(n, limit)
        result = evaluate(policy, scenario, episodes=n, backend=backend, num_envs=1,
                          **backend_options)
        won = result.episode_success.nonzero()[0]
        if len(won):
            return SEED_SETS["evaluation"] + int(won[0])
        if n == limit:
            first = SEED_SETS["evaluation"]
            raise ValueError(f"--seed {FIRST_SUCCESS}: {policy.name} captures every evader on "
                             f"none of the first {limit} evaluation seeds ({first}.."
                             f"{first + limit - 1}); raise --search or give --seed N")
        n *= 2


def open_players(sides: list[Side], scenario: Scenario, scenario_name: str, seed: int,
                 steps: int, style: VideoStyle, policies: list[Any]) -> list[EpisodePlayer]:
    players = []
    try:
        for side, policy in zip(sides, policies, strict=True):
            title = f"{scenario_name} · {side.label} · {policy.name} · seed {seed}"
            players.append(EpisodePlayer(scenario, side.backend, side.options, policy, seed,
                                         steps, style, title))
    except Exception:
        for player in players:
            player.close()
        raise
    return players


def record(players: list[EpisodePlayer], path: Path, fps: float | None,
           progress: bool = True) -> int:
    """Play the episodes step by step into one video (side by side when several); return
    the number of frames written."""
    firsts = [p.start() for p in players]
    frame = side_by_side(firsts)
    if fps is None:
        fps = players[0].fps_step / players[0].step_seconds
    writer = VideoWriter(path, fps, frame.shape[1], frame.shape[0])
    try:
        writer.append_data(frame)
        with tqdm(total=players[0].steps, unit="step", desc="render",
                  disable=not progress) as bar:
            while not all(p.done for p in players):
                for frames in zip(*(p.step() for p in players), strict=True):
                    writer.append_data(side_by_side(frames))
                bar.update(1)
    finally:
        writer.close()
    return writer.frames


def run(args: argparse.Namespace) -> int:
    from ..algos import make_policy

    path = check_out_path(args.out)
    sides = plan_sides(args)
    scenario = make_scenario(args.scenario, **parse_set_overrides(args.set))
    style = check_style(args, scenario, sides)
    search = args.seed == FIRST_SUCCESS
    seed = 0 if search else args.seed
    policies = [make_policy(s.policy, scenario, seed=seed) for s in sides]
    steps = args.steps or scenario.max_steps
    if search:
        # Searched within the rendered steps, so the video shows the last capture.
        limited = scenario.replace(max_steps=min(steps, scenario.max_steps))
        seed = first_success_seed(policies[0], limited, sides[0].backend, sides[0].options,
                                  args.search)
        print(f"{FIRST_SUCCESS}: seed {seed}, the first evaluation seed on which "
              f"{policies[0].name} captures every evader", flush=True)
    players = open_players(sides, scenario, args.scenario, seed, steps, style, policies)
    try:
        with atomic_path(path) as tmp:
            frames = record(players, tmp, args.fps)
    finally:
        for player in players:
            player.close()
    size = path.stat().st_size
    what = ", ".join(f"{p.policy.name} on {side.label}" for p, side in
                     zip(players, sides, strict=True))
    print(f"wrote {path} ({frames} frames, {size / 1e6:.2f} MB, {what})")
    return 0
