"""Shared helpers: exact game states built through ``reset(options=...)`` (DESIGN §2).

A test names the cells of every body; the scenario's counts follow from those lists, so a
hand-built state is one call and nothing in it is drawn at random except the referee's own
choices (permutation order, evader ties, dynamic-obstacle turns).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from pe_mujoco.config import Scenario
from pe_mujoco.grid.game import GridGame
from pe_mujoco.grid.rules import STAY

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3

Cells = Sequence[Sequence[int]]


def scenario_for(pursuers: Cells, evaders: Cells, obstacles: Cells = (),
                 dynamic: Cells = (), **fields: Any) -> Scenario:
    """A scenario whose body counts match the given cell lists (other fields overridable)."""
    return Scenario(n_pursuers=len(pursuers), n_evaders=len(evaders),
                    n_static_obstacles=len(obstacles), n_dynamic_obstacles=len(dynamic),
                    **fields)


def state_options(pursuers: Cells, evaders: Cells, obstacles: Cells = (),
                  dynamic: Cells = (), headings: Sequence[int] | None = None) -> dict:
    """The ``options`` dict of ``reset`` that fixes every body of a hand-built state."""
    opt: dict[str, Any] = {"pursuers": [list(c) for c in pursuers],
                           "evaders": [list(c) for c in evaders],
                           "obstacles": [list(c) for c in obstacles],
                           "dynamic_obstacles": [list(c) for c in dynamic]}
    if headings is not None:
        opt["headings"] = list(headings)
    return opt


def build_game(pursuers: Cells, evaders: Cells, obstacles: Cells = (), dynamic: Cells = (),
               headings: Sequence[int] | None = None, seeds: Sequence[int] = (0,),
               **fields: Any) -> GridGame:
    """A ``GridGame`` of ``len(seeds)`` envs, each reset to the same hand-built state.

    Batching one state over many seeds lets a test see every outcome of the referee's
    random choices in a single step.
    """
    sc = scenario_for(pursuers, evaders, obstacles, dynamic, **fields)
    game = GridGame(sc, len(seeds))
    opt = state_options(pursuers, evaders, obstacles, dynamic, headings)
    game.reset(seeds=list(seeds), options=[opt] * len(seeds))
    return game


@dataclass
class Step:
    """A copy of one batched step's outcome (the game reuses its buffers)."""

    rewards: np.ndarray
    invalid: np.ndarray
    captured_phase: np.ndarray
    evader_trace: np.ndarray
    evader_slot: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def step(game: GridGame, actions: Sequence[int] | np.ndarray) -> Step:
    """Step every env of ``game`` with the same per-pursuer ``actions``; copy the outcome."""
    acts = np.asarray(actions, np.int64)
    if acts.ndim == 1:
        acts = np.broadcast_to(acts, (game.num_envs, len(acts)))
    out = game.step(np.ascontiguousarray(acts))
    return Step(**{k: np.array(getattr(out, k)) for k in Step.__dataclass_fields__})


def stay(game: GridGame) -> list[int]:
    return [STAY] * game.scenario.n_pursuers


def assert_delayed(late: Any, exact: Any, seed: int, delay: int, steps: int,
                   moves_seed: int = 0) -> None:
    """Two fronts (``GameFront``) played with the same random moves from ``seed``: each
    observation of ``late`` at step t is ``exact``'s of step max(0, t - ``delay``); ``delay``
    may be a function of ``late``, read after the reset (a randomised episode's level)."""
    rng = np.random.default_rng(moves_seed)
    late.backend.reset(seeds=[seed])
    exact.backend.reset(seeds=[seed])
    d = delay(late) if callable(delay) else delay
    history = [exact.observe().copy()]
    for t in range(1, steps):
        acts = rng.integers(0, 5, size=(1, exact.scenario.n_pursuers))
        exact.backend.step(acts)
        late.backend.step(acts)
        history.append(exact.observe().copy())
        assert np.array_equal(late.observe(), history[max(0, t - d)]), f"seed {seed} t={t}"


def cells(arr: np.ndarray) -> list[tuple[int, int]]:
    """(N, 2) cells as a list of tuples, for readable equality asserts."""
    return [tuple(int(v) for v in c) for c in np.asarray(arr)]


def assert_consistent(game: GridGame) -> None:
    """Occupancy grid agrees with the body arrays; no two bodies share a cell; all inside."""
    from pe_mujoco.grid.rules import DYNAMIC, EVADER, FREE, PURSUER, STATIC

    sc = game.scenario
    for b in range(game.num_envs):
        expect = np.full((sc.width, sc.height), FREE, np.int8)
        bodies = [(game.static_obstacles[b], STATIC), (game.dynamic_obstacles[b], DYNAMIC),
                  (game.pursuers[b], PURSUER), (game.evaders[b][game.alive[b]], EVADER)]
        seen: set[tuple[int, int]] = set()
        for arr, code in bodies:
            for x, y in cells(arr):
                assert 0 <= x < sc.width and 0 <= y < sc.height, (b, code, x, y)
                assert (x, y) not in seen, f"env {b}: two bodies on cell {(x, y)}"
                seen.add((x, y))
                expect[x, y] = code
        np.testing.assert_array_equal(game.occ[b], expect, err_msg=f"env {b}")


# The session fixtures that build a sweep or train a run: under pytest-xdist's
# `--dist loadgroup` (scripts/test.sh), every test that uses one runs on one worker, so each
# is built once per session rather than once per worker.
SHARED_BUILDS = ("tiny_sweep", "variant_sweep", "six_head_run")


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        used = [name for name in SHARED_BUILDS if name in getattr(item, "fixturenames", ())]
        if used:
            item.add_marker(pytest.mark.xdist_group("+".join(used)))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def one_torch_thread():
    """Learning tests run on one torch thread (deterministic timing on shared cores)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


# One tiny real sweep shared by the sweep and report tests: Multi-Head DDPG on a small game,
# two seeds, the training preset and one OOD preset, both backends.
_TINY_GAME = """scenarios = ["paper"]
seeds = [0, 1]
episodes = 4
[hyperparameters]
batch_size = 32
[run]
eval_every = 2
eval_episodes = 4
checkpoint_every = 2
tensorboard = false
scenario_overrides = {width = 8, height = 8, n_pursuers = 4, n_evaders = 1, max_steps = 20}
"""
TINY_SWEEP_SPEC = '\nalgos = ["mhddpg"]\n' + _TINY_GAME + """[evaluate]
presets = ["fast-evaders"]
backends = ["grid", "mujoco"]
episodes = 12
mujoco_episodes = 2
trace_steps = 60
"""


def write_tiny_spec(folder, text: str = TINY_SWEEP_SPEC):
    path = folder / "tiny.toml"
    path.write_text(text)
    return path


def sweep_refused(tmp_path, capsys, text: str, message: str) -> None:
    """``pe-mujoco sweep`` of the SPEC ``text`` exits 2 with ``message`` (a regular
    expression) on stderr before any run writes its output folder."""
    from pe_mujoco.commands import cli

    spec = write_tiny_spec(tmp_path, text)
    rc = cli.main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


def _finished_sweep(tmp_path_factory, name: str, text: str):
    """The SWEEP_DIR of a finished local sweep of the SPEC ``text``."""
    from pe_mujoco.study.plan import InProcessExecutor, run_sweep
    from pe_mujoco.study.spec import load_spec

    tmp = tmp_path_factory.mktemp(name)
    # In the test's own process: the suite's workers already fill both cores, and a pool
    # process would import torch and compile the kernels once more. The killed-sweep and
    # Ray tests compare these results with those of worker processes.
    run_sweep(load_spec(write_tiny_spec(tmp, text)), tmp / "sweep", InProcessExecutor(),
              progress=False)
    return tmp / "sweep"


@pytest.fixture(scope="session")
def tiny_sweep(tmp_path_factory):
    """A finished local sweep of ``TINY_SWEEP_SPEC`` (its SWEEP_DIR)."""
    return _finished_sweep(tmp_path_factory, "tiny-sweep", TINY_SWEEP_SPEC)


SIX_HEADS = ("goal", "coh", "sep", "flank", "search", "hold")


@pytest.fixture(scope="session")
def six_head_run(tmp_path_factory):
    """A run directory of Multi-Head DDPG briefly trained with six heads on ``paper`` cut to
    20 steps an episode (``pe-mujoco train --heads ...``)."""
    from pe_mujoco.commands import cli

    out = tmp_path_factory.mktemp("six-heads") / "run"
    rc = cli.main(["train", "--algo", "mhddpg", "--scenario", "paper", "--set", "max_steps=20",
                   "--episodes", "4", "--eval-every", "2", "--eval-episodes", "4",
                   "--heads", ",".join(SIX_HEADS), "--out", str(out), "--no-progress",
                   "--no-tensorboard"])
    assert rc == 0
    return out


# The same tiny game with a variant beside Multi-Head DDPG (an ablation table of two rows):
# more heads, a scenario its policies train and are executed under, and its own run setting.
VARIANT_TABLE = """[variants.mhddpg-plus]
algo = "mhddpg"
label = "MH-DDPG + flank/search/hold"
hyperparameters = {heads = ["goal", "coh", "sep", "flank", "search", "hold"]}
run = {eval_every = 4}
scenario = {memory = true, stay_norm = 0.5}
"""
VARIANT_SWEEP_SPEC = ('\nalgos = ["mhddpg", "mhddpg-plus"]\n' + _TINY_GAME + VARIANT_TABLE
                      + """[evaluate]
presets = ["fast-evaders"]
backends = ["grid"]
episodes = 12
trace_steps = 60
[robustness]
perturbations = ["obs_noise"]
levels = 2
episodes = 2
bodies = ["holonomic"]
""")


@pytest.fixture(scope="session")
def variant_sweep(tmp_path_factory):
    """A finished local sweep of ``VARIANT_SWEEP_SPEC`` (its SWEEP_DIR)."""
    return _finished_sweep(tmp_path_factory, "variant-sweep", VARIANT_SWEEP_SPEC)


def cli_error(argv: list[str], capsys) -> str:
    """What ``pe-mujoco ARGV`` prints on stderr, asserting that it fails with exit code 2
    (an error of ours or argparse's)."""
    from pe_mujoco.commands.cli import main

    try:
        rc = main(argv)
    except SystemExit as exit_info:
        rc = exit_info.code
    assert rc == 2
    return capsys.readouterr().err


def built_report(sweep_dir, tmp_path_factory, name: str):
    """The results/ folder ``pe-mujoco report`` writes of ``sweep_dir`` into a new folder."""
    from pe_mujoco.commands import cli

    out = tmp_path_factory.mktemp(name) / "results"
    assert cli.main(["report", str(sweep_dir), "--out", str(out)]) == 0
    return out


def tree(root) -> dict[str, bytes]:
    """Every file below ``root`` by its relative path: two reports compared byte for byte."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def episode_rows(run_dir) -> list[dict[str, str]]:
    """The rows of a run's episodes.csv less its wall-clock columns, the only ones two
    equal trainings may differ in."""
    import csv

    with (run_dir / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("sps"), r.pop("wall_time_s")
    return rows


# Bad input every command that plays a POLICY refuses alike.
POLICY_ARGV_ERRORS = [
    (["no-such-policy"], "POLICY no-such-policy: unknown policy"),
    (["pursuit-only", "--episodes", "0"], "--episodes: must be an int >= 1"),
    ([], "POLICY"),
]


def policy_command_error(command: str, argv: list[str], capsys) -> str:
    """What ``pe-mujoco COMMAND ARGV`` (two episodes unless ARGV sets them) prints on
    stderr, asserting that it fails with exit code 2."""
    extra = [] if "--episodes" in argv else ["--episodes", "2"]
    return cli_error([command, *argv, *extra], capsys)


def rebuilt_without(report, tmp_path, pattern: str):
    """The report rebuilt from a copy of ``report``'s data less the files matching
    ``pattern``: a sweep that has not written them (yet)."""
    import shutil

    from pe_mujoco.report.markdown import build_report

    data = tmp_path / "data"
    shutil.copytree(report / "data", data)
    for path in data.glob(pattern):
        path.unlink()
    out = tmp_path / "rebuilt"
    build_report(data, out)
    return out


# Eight pursuers on a 20 x 20 grid, spread so that their dominant heads differ.
ROLE_STATE = {"pursuers": [[3, 3], [4, 3], [9, 9], [10, 10], [15, 4], [15, 6], [2, 16],
                           [12, 15]],
              "evaders": [[5, 5], [16, 5]]}


def role_state_colours(backend: str, policy_for) -> tuple[np.ndarray, np.ndarray, Any]:
    """The pixel under each pursuer of the first 480 x 480 frame ``backend`` films of
    ``ROLE_STATE`` (P, 3), the pursuers' observation there (P, D) and the policy
    ``policy_for(scenario)`` that played it."""
    from pe_mujoco.physics.render import project_to_pixels
    from pe_mujoco.video.player import EpisodePlayer, VideoStyle

    sc = scenario_for(ROLE_STATE["pursuers"], ROLE_STATE["evaders"], width=20, height=20)
    start = state_options(ROLE_STATE["pursuers"], ROLE_STATE["evaders"])
    policy = policy_for(sc)
    player = EpisodePlayer(sc, backend, {}, policy, 0, 1,
                           VideoStyle(frames_per_step=1, arrows=False, width=480,
                                      height=480), start_state=start)
    try:
        frame = player.start()
        obs = player.front.observe()[0].copy()
        if backend == "mujoco":
            arena = player.backend.arenas[0]
            points = np.c_[arena.positions[: sc.n_pursuers], np.full(sc.n_pursuers, 0.55)]
            pixels = project_to_pixels(arena.model, arena.data, "top", points, 480, 480)
    finally:
        player.close()
    top = player.hud.header_height
    arena_px = frame[top: top + 480]
    if backend == "grid":
        cell = 480 // 21
        off = (480 - 20 * cell) // 2
        pixels = np.array([(off + (x + 0.5) * cell, off + (19.5 - y) * cell)
                           for x, y in ROLE_STATE["pursuers"]])
    colours = np.array([arena_px[row, col] for col, row in np.rint(pixels).astype(int)])
    return colours, obs, policy


def kill_after_first_checkpoint(args: list[str], out, timeout: float = 120) -> int:
    """Start ``pe-mujoco ARGS`` in a process of its own, SIGKILL it once ``out`` holds a
    checkpoint, and return the episodes that checkpoint had reached."""
    import signal
    import subprocess
    import sys
    import time

    from pe_mujoco.algos.checkpoint import load_checkpoint

    proc = subprocess.Popen([sys.executable, "-m", "pe_mujoco.commands.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + timeout
    while not (out / "checkpoint.pt").exists() and proc.poll() is None:
        assert time.time() < deadline, "no checkpoint appeared"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL, "the run ended before it could be killed"
    return load_checkpoint(out / "checkpoint.pt")["counters"]["episodes"]
