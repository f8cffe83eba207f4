"""The README and the docs pages: every example runs as written and prints what its text says
(values, shapes, the keys of the files it writes), every link resolves, and the README stays
short enough to read in five minutes.

Each Python example is checked by the function registered for it in ``CHECKS``; an example
without a check, or a check without its example, fails. Shell examples are looked up by the
start of their command, so a command edited in the page is the command tested.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.commands.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
README_LINES = 250
BLOCK_LINES = 30  # what the report may write between one block's markers


def _fenced(page: Path, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", page.read_text(), re.S)


EXAMPLES = {f"{page.relative_to(ROOT).as_posix()}:{i}": code
            for page in PAGES for i, code in enumerate(_fenced(page, "python"))}


def _run_example(name: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
                 ) -> tuple[dict, str]:
    """Run example ``name`` in a fresh namespace inside ``tmp_path``: its globals, its stdout."""
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(EXAMPLES[name], name, "exec"), namespace)
    return namespace, out.getvalue()


def _play(backend: str, seed: int) -> tuple[int, np.ndarray]:
    """The README's episode loop on ``backend``: steps played and which evaders were caught."""
    import gymnasium as gym

    from pe_mujoco.policies import make_heuristic

    env = gym.make("pe_mujoco/PursuitEvasion-v0", scenario="paper", backend=backend)
    policy = make_heuristic("pursuit-only")
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    env.close()
    return int(info["step"]), info["captured"]


def check_readme_episode(ns: dict, out: str) -> None:
    info = ns["info"]
    step, captured = int(info["step"]), info["captured"]
    assert out == f"{info['step']} {captured}\n"
    assert ns["obs"].shape == (10, 53)
    assert captured.shape == (2,) and captured.dtype == bool
    assert 1 <= step <= 100
    # The episode ends on a full capture, else at max_steps.
    assert bool(ns["terminated"]) == bool(captured.all())
    assert bool(ns["truncated"]) == (not captured.all() and step == 100)
    # In the default conflict mode the grid referee decides: the same seed plays the same
    # episode on the grid.
    grid_step, grid_captured = _play("grid", 10003)
    assert (grid_step, grid_captured.tolist()) == (step, captured.tolist())


def check_realism(ns: dict, out: str) -> None:
    from pe_mujoco.physics.profiles import PROFILES

    cfg, invalid = ns["cfg"], ns["info"]["invalid_moves"]
    assert out.split() == [str(cfg.mass_spread), str(cfg.obs_delay), str(invalid.sum())]
    realistic = PROFILES["realistic"]
    # The profile fills every field the call leaves out; the fields it names win.
    for field in ("mass_spread", "gain_spread", "floor_friction", "obs_noise",
                  "command_latency"):
        assert getattr(cfg, field) == realistic[field], field
    assert realistic["obs_delay"] != 2 and cfg.obs_delay == 2
    assert cfg.dead_actuator_prob == 0.1
    assert invalid.shape == (10,) and 0 <= invalid.sum() <= 10


def check_randomised_sensing(ns: dict, out: str) -> None:
    import gymnasium as gym

    from pe_mujoco.physics.profiles import PROFILES

    harsh = PROFILES["harsh"]
    arena = gym.make("pe_mujoco/PursuitEvasion-v0", backend="mujoco",
                     physics_profile="harsh", randomise="uniform")
    rows = [line.split() for line in out.splitlines()]
    assert [int(row[0]) for row in rows] == [0, 1, 2]
    for seed, delay, noise in rows:
        assert 0 <= int(delay) <= harsh["obs_delay"]
        assert 0 <= float(noise) <= harsh["obs_noise"]
        # The arena draws the same sensing levels for the same seed.
        _, info = arena.reset(seed=int(seed))
        assert (delay, noise) == (str(info["level_obs_delay"]),
                                  str(round(float(info["level_obs_noise"]), 3)))
    arena.close()
    assert len({row[2] for row in rows}) == 3  # every episode at levels of its own


def check_environments(ns: dict, out: str) -> None:
    from pe_mujoco.grid.rules import MOVES
    from pe_mujoco.observe import global_state

    # The first step of the 12-pursuer game: 12 rewards, 2 evaders, (12, heads, 2) forces.
    rewards, captured, shape = re.fullmatch(r"\[(.*)\] \[(.*)\] \((.*)\)\n", out, re.S).groups()
    assert len(rewards.split()) == 12
    assert captured.split() in (["False", "False"], ["True", "False"], ["False", "True"],
                                ["True", "True"])
    assert tuple(int(n) for n in shape.split(",")) == (12, 3, 2)
    # The exact start state is the one asked for.
    pursuers = np.array([[[x, 0] for x in range(12)]])
    evaders = np.array([[[5, 5], [15, 15]]])
    expected = global_state(pursuers, evaders, np.ones((1, 2), bool), np.zeros(1), 20, 20, 100)
    np.testing.assert_array_equal(ns["info"]["state"], expected[0])
    # The vector env: 64 games of 10 pursuers.
    assert ns["obs"].shape == (64, 10, 53) and ns["rewards"].shape == (64,)
    # (1.0, 0.2) lies in the sector of "right", +x.
    moves = ns["aenv"].action(np.tile([1.0, 0.2], (10, 1)))
    assert all(MOVES[m].tolist() == [1, 0] for m in moves)
    assert ns["env"].unwrapped.backend.model.nbody > 12  # the MuJoCo arena, loaded by id
    assert sorted(ns["observations"]) == sorted(ns["par"].agents)
    assert all(o.shape == (53,) for o in ns["observations"].values())
    assert ns["timestep"].first() and ns["timestep"].observation["pursuers"].shape == (10, 53)


def check_dm_control(ns: dict, out: str) -> None:
    assert out == ""
    frame = ns["frame"]
    assert frame.shape == (240, 240, 3) and frame.dtype == np.uint8 and frame.std() > 0
    timestep = ns["timestep"]
    assert timestep.first()
    moves = ns["policy"](timestep)
    assert moves.shape == (10,) and set(moves.tolist()) <= set(range(5))
    assert ns["env"].physics.named.data.xpos["pursuer_0/agent"].shape == (3,)


def _export_for_readme(folder: Path) -> None:
    """What the README's exported-policy example reads: a Multi-Head DDPG run of ``paper``
    (one short training episode), exported by the README's own command."""
    from pe_mujoco.algos.mhddpg import MHDDPGConfig
    from pe_mujoco.algos.run_config import RunConfig
    from pe_mujoco.algos.trainer import train

    argv = _command("README.md", "pe-mujoco export-policy")
    run = RunConfig(algo="mhddpg", episodes=1, eval_every=0, eval_episodes=1,
                    checkpoint_every=1, progress=False, tensorboard=False)
    train(run, MHDDPGConfig(batch_size=16), folder / argv[1])
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(argv) == 0


def check_exported_policy(ns: dict, out: str) -> None:
    import gymnasium as gym

    from pe_mujoco.algos.runs import load_run_policy

    if ns["modules"] is not None:  # a fresh interpreter drove the exported policy
        assert "torch" not in ns["modules"] and "onnxruntime" in ns["modules"]
    step, captured = ns["step"], ns["captured"]
    assert out == f"{step} {np.array(captured)}\n"
    # The torch policy, on the env's own observations, plays the same episode.
    run_dir = Path(ns["cwd"]) / _command("README.md", "pe-mujoco export-policy")[1]
    policy = load_run_policy(run_dir)
    options = {"conflicts": "physics"} if ns["backend"] == "mujoco" else {}
    env = gym.make("pe_mujoco/PursuitEvasion-v0", backend=ns["backend"], **options)
    obs, info = env.reset(seed=10_000)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    env.close()
    assert (int(info["step"]), info["captured"].tolist()) == (step, captured)


# Examples run in a fresh interpreter, to see what they import: the setup that writes what
# they read into their folder, and the text replaced in their smaller run of the fast tier,
# which runs in this process (an interpreter's start costs more than the example; what the
# example's own modules import is checked in the fast tier by their tests). Their namespace
# is what the epilogue reports (``modules`` None in the smaller run).
FRESH: dict[str, tuple[Callable[[Path], None], dict[str, str]]] = {
    "README.md:1": (_export_for_readme,
                    {'backend="mujoco", conflicts="physics"': 'backend="grid"'}),
}
_REPORT = ("{'cwd': _os.getcwd(), 'backend': env.unwrapped.front.backend_name, "
           "'step': int(info['step']), 'captured': info['captured'].tolist()}")
_EPILOGUE = ("\nimport json as _json, os as _os, sys as _sys\n"
             f"print('\\n' + _json.dumps({{'modules': sorted(_sys.modules), **{_REPORT}}}))\n")


def _run_fresh(name: str, size: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
               ) -> tuple[dict, str]:
    """Run example ``name`` inside ``tmp_path`` after its setup: as written in a new
    interpreter, smaller in this one."""
    monkeypatch.chdir(tmp_path)
    setup, smaller = FRESH[name]
    setup(tmp_path)
    code = EXAMPLES[name]
    if size == "small":
        for old, new in smaller.items():
            assert old in code, f"{name} no longer holds {old!r}"
            code = code.replace(old, new)
        monkeypatch.syspath_prepend(str(tmp_path))
        namespace: dict = {}
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(code + "\nimport os as _os\n_report = " + _REPORT, name, "exec"),
                 namespace)
        return {"modules": None, **namespace["_report"]}, out.getvalue()
    result = subprocess.run([sys.executable, "-c", code + _EPILOGUE], cwd=tmp_path,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    out, _, report = result.stdout.rpartition("\n\n")
    return json.loads(report), out + "\n"


CHECKS: dict[str, Callable[[dict, str], None]] = {
    "README.md:0": check_readme_episode,
    "README.md:1": check_exported_policy,
    "docs/realism.md:0": check_realism,
    "docs/realism.md:1": check_randomised_sensing,
    "docs/usage.md:0": check_environments,
    "docs/usage.md:1": check_dm_control,
}


def test_every_python_example_has_its_check():
    assert "README.md:0" in EXAMPLES
    assert sorted(EXAMPLES) == sorted(CHECKS)


@pytest.mark.parametrize("name", sorted(set(CHECKS) - set(FRESH)))
def test_python_example_runs_and_prints_what_it_says(name, monkeypatch, tmp_path):
    if name not in EXAMPLES:
        pytest.fail(f"{name} is checked but is not an example any more")
    namespace, out = _run_example(name, monkeypatch, tmp_path)
    CHECKS[name](namespace, out)


@pytest.mark.parametrize("size", ["small", pytest.param("as written", marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", sorted(FRESH))
def test_fresh_example_runs_and_prints_what_it_says(name, size, monkeypatch, tmp_path):
    """An example a fresh interpreter runs, as written in the slow tier and smaller in the
    fast one."""
    if name not in EXAMPLES:
        pytest.fail(f"{name} is checked but is not an example any more")
    namespace, out = _run_fresh(name, size, monkeypatch, tmp_path)
    CHECKS[name](namespace, out)


def _shell_lines() -> list[tuple[str, list[str]]]:
    """Every command of every ``bash`` block of the pages: (page, argv)."""
    lines = []
    for page in PAGES:
        for block in _fenced(page, "bash"):
            for line in block.replace("\\\n", " ").splitlines():
                argv = shlex.split(line, comments=True)
                if argv:
                    lines.append((page.relative_to(ROOT).as_posix(), argv))
    return lines


def _command(page: str, start: str) -> list[str]:
    """The arguments after ``pe-mujoco`` of the command of ``page`` that starts with
    ``start``."""
    for name, argv in _shell_lines():
        if name == page and shlex.join(argv).startswith(start):
            return argv[1:]
    raise AssertionError(f"{page} has no command that starts with {start!r}")


def _with(argv: list[str], **options: str) -> list[str]:
    """``argv`` with the value of each ``--option`` replaced (``episodes="2"``)."""
    argv = list(argv)
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        argv[argv.index(flag) + 1] = value
    return argv


def _cli(argv: list[str], capsys: pytest.CaptureFixture) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


ROBUSTNESS = ("docs/robustness.md", "pe-mujoco robustness pursuit-only")


def _check_robustness(argv: list[str], out: str) -> None:
    policies = argv[1:argv.index("--scenario")]
    episodes = int(argv[argv.index("--episodes") + 1])
    levels = int(argv[argv.index("--levels") + 1])
    perturbations = argv[argv.index("--perturbations") + 1].split(",")
    folder = Path(argv[argv.index("--out") + 1])
    data = json.loads((folder / "robustness.json").read_text())
    assert (folder / "robustness.png").stat().st_size > 0
    assert set(data) >= {"scenario", "conflicts", "seeds", "first_seed", "episodes",
                         "policies", "perturbations", "results"}
    assert (data["scenario"], data["conflicts"], data["seeds"]) == ("paper", "physics",
                                                                    "evaluation")
    assert data["policies"] == policies and data["episodes"] == episodes
    assert sorted(data["perturbations"]) == sorted([*perturbations, "profile"])
    rows = data["results"]
    assert {row["body"] for row in rows} == {"holonomic"}
    for name in perturbations:
        table = data["perturbations"][name]["levels"]
        kept = sorted({row["level"] for row in rows if row["perturbation"] == name})
        # K levels, the ideal arena and the strongest included.
        assert len(kept) == levels and kept[0] == 0 and kept[-1] == max(table)
    for row in rows:
        assert row["policy"] in policies and row["episodes"] == episodes
        low, high = row["success_ci95"]
        assert 0 <= low <= row["success_rate"] <= high <= 1
        assert set(row) >= {"level", "steps_mean", "avg_reward_mean", "invalid_move_rate"}
    for policy in policies:
        assert policy in out
    assert "ideal arena" in out and "profile = harsh" in out


EVALUATE = ("docs/cli.md", "pe-mujoco evaluate --policy pursuit-only")


def _check_evaluation(argv: list[str], out: str) -> None:
    from pe_mujoco.evaluation.episodes import evaluate, wilson_interval

    episodes = int(argv[argv.index("--episodes") + 1])
    data = json.loads(Path(argv[argv.index("--json") + 1]).read_text())
    assert {k: v for k, v in data.items() if k != "results"} == {
        "scenario_preset": "paper", "overrides": {}, "backend": "grid", "seeds": "evaluation",
        "episodes": episodes}
    assert [r["policy"] for r in data["results"]] == ["pursuit-only", "equal-weights"]
    for result in data["results"]:
        assert set(result) >= {"scenario", "first_seed", "success_rate", "success_ci95",
                               "avg_reward_mean", "steps_to_capture_mean",
                               "invalid_move_rate"}
        assert result["first_seed"] == 10_000 and result["episodes"] == episodes
        wins = round(result["success_rate"] * episodes)
        assert result["success_ci95"] == pytest.approx(wilson_interval(wins, episodes))
        # The table prints what the file holds.
        row = next(line for line in out.splitlines() if line.startswith(result["policy"] + " "))
        assert f"{100 * result['success_rate']:.1f}%" in row
    assert f"evaluation seeds 10000..{10_000 + episodes - 1}" in out
    # The command reports what the library's evaluation gives on the same seeds.
    direct = evaluate("pursuit-only", "paper", episodes=episodes)
    assert data["results"][0]["success_rate"] == direct.success_rate
    assert data["results"][0]["avg_reward_mean"] == pytest.approx(direct.avg_reward_mean)


# A shell example, its check, and the options of its smaller run in the fast tier.
SHELL_EXAMPLES = {
    "robustness": (ROBUSTNESS, _check_robustness,
                   {"episodes": "2", "levels": "2", "perturbations": "obs_noise"}),
    "evaluate": (EVALUATE, _check_evaluation, {"episodes": "100"}),
}


@pytest.mark.parametrize("size", ["small", pytest.param("as written", marks=pytest.mark.slow)])
@pytest.mark.parametrize("example", sorted(SHELL_EXAMPLES))
def test_shell_example_runs_and_writes_what_it_says(example, size, monkeypatch, tmp_path,
                                                    capsys):
    """The documented command, as written in the slow tier and smaller in the fast one."""
    (page, start), check, smaller = SHELL_EXAMPLES[example]
    monkeypatch.chdir(tmp_path)
    argv = _command(page, start)
    if size == "small":
        argv = _with(argv, **smaller)
    check(argv, _cli([*argv, "--no-progress"], capsys))


def test_the_export_xml_example(monkeypatch, tmp_path, capsys):
    import mujoco

    from pe_mujoco import make_scenario

    monkeypatch.chdir(tmp_path)
    argv = _command("docs/cli.md", "pe-mujoco export-xml")
    _cli(argv, capsys)
    model = mujoco.MjModel.from_xml_path(argv[argv.index("--out") + 1])
    scenario = make_scenario("static-obstacles")
    assert scenario.n_static_obstacles > 0
    names = {model.body(i).name for i in range(model.nbody)}
    for i in range(scenario.n_pursuers):
        assert f"pursuer_{i}/agent" in names


def test_every_documented_command_parses(capsys):
    """Each ``pe-mujoco`` line of the pages is accepted by the command's own parser, and each
    script a page runs exists."""
    from pe_mujoco.commands.cli import build_parser

    commands = _shell_lines()
    pages = {page for page, argv in commands if argv[0] == "pe-mujoco"}
    assert pages >= {"docs/cli.md", "docs/robustness.md"}
    for page, argv in commands:
        if argv[0] == "bash":
            assert (ROOT / argv[1]).is_file(), f"{page}: {argv[1]} does not exist"
            continue
        assert argv[0] == "pe-mujoco", f"{page}: {shlex.join(argv)}"
        try:
            build_parser(argv[1:]).parse_args(argv[1:])
        except SystemExit:
            pytest.fail(f"{page}: {shlex.join(argv)} is refused: {capsys.readouterr().err}")


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return re.findall(r"\]\(([^)\s]+)\)", text)


def _anchors(page: Path) -> set[str]:
    """GitHub's anchors of the headings of ``page``."""
    headings = re.findall(r"^#+ (.*)$", page.read_text(), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_link_resolves(page):
    for link in _links(page):
        if re.match(r"[a-z]+:", link):
            continue  # a web address
        path, _, anchor = link.partition("#")
        target = (page.parent / path).resolve() if path else page
        assert target.exists(), f"{page.name} links to {link}, which does not exist"
        if anchor and target.suffix == ".md":
            assert anchor in _anchors(target), f"{page.name} links to {link}: no such heading"


def test_the_readme_reads_in_five_minutes():
    """Hand-written lines and a full budget for every generated block stay within the goal,
    and the README keeps its quick start with both test commands."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"<!-- results:(.*?):start -->.*?<!-- results:\1:end -->", text, re.S)
    assert blocks, "the README shows no results"
    hand = re.sub(r"(<!-- results:(.*?):start -->).*?(<!-- results:\2:end -->)", r"\1\n\3",
                  text, flags=re.S)
    assert len(hand.splitlines()) + BLOCK_LINES * len(blocks) <= README_LINES
    assert "\n## Quick start\n" in text
    for command in ("bash scripts/quickstart.sh", "bash scripts/test.sh ",
                    "bash scripts/test.sh --all"):
        assert command in text
