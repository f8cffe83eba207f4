"""``pe-mujoco render --seed first-success``: the video shows an episode the policy wins."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pe_mujoco.algos import make_policy
from pe_mujoco.commands.cli import main
from pe_mujoco.config import Scenario, make_scenario
from pe_mujoco.envs.gym_env import PursuitEvasionEnv
from pe_mujoco.policies import start_episodes


def _wins(policy: str, seed: int, steps: int, backend: str = "grid",
          scenario: Scenario | str = "paper") -> bool:
    """Play one episode on the gymnasium front: every evader captured within ``steps``?"""
    env = PursuitEvasionEnv(scenario, backend=backend)
    actor = make_policy(policy, env.scenario)
    obs, _ = env.reset(seed=seed)
    start_episodes(actor, [seed], env.scenario.n_pursuers)  # as the evaluator does
    try:
        for _ in range(steps):
            obs, _, terminated, truncated, _ = env.step(np.asarray(actor.act(obs), np.int64))
            if terminated:
                return True
            if truncated:
                return False
        return False
    finally:
        env.close()


def _first_success_printed(text: str) -> int:
    found = re.search(r"first-success: seed (\d+)", text)
    assert found, text
    return int(found.group(1))


@pytest.mark.parametrize("policy,steps,overrides", [
    ("equal-weights", 20, {}),
    ("random", 100, {"n_evaders": 1}),  # its moves come from each episode's seed
])
def test_renders_the_first_evaluation_seed_the_policy_wins(policy, steps, overrides, tmp_path,
                                                           capsys):
    out = tmp_path / "won.gif"
    sets = [a for k, v in overrides.items() for a in ("--set", f"{k}={v}")]
    assert main(["render", "--policy", policy, "--backend", "grid", "--steps", str(steps),
                 *sets, "--seed", "first-success", "--width", "64", "--height", "64",
                 "--out", str(out)]) == 0
    seed = _first_success_printed(capsys.readouterr().out)
    scenario = make_scenario("paper", **overrides)
    expected = next(s for s in range(10_000, 10_100) if _wins(policy, s, steps, "grid", scenario))
    assert seed == expected and seed > 10_000  # the seeds before it were lost
    assert out.stat().st_size > 0


def test_first_success_on_the_arena_is_a_won_arena_episode(tmp_path, capsys):
    """The grid search stands in for the reserve-mode arena: that seed is won there too."""
    out = tmp_path / "won.mp4"
    assert main(["render", "--policy", "pursuit-only", "--backend", "mujoco", "--steps", "10",
                 "--seed", "first-success", "--width", "64", "--height", "64",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    seed = _first_success_printed(text)
    assert seed > 10_000 and f"wrote {out}" in text
    assert _wins("pursuit-only", seed, 10, backend="mujoco")
    assert not any(_wins("pursuit-only", s, 10, backend="mujoco") for s in range(10_000, seed))


def test_no_success_within_the_search_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "none.gif"
    rc = main(["render", "--policy", "pursuit-only", "--backend", "grid", "--steps", "1",
               "--seed", "first-success", "--search", "3", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "--seed first-success" in err and "none of the first 3 evaluation seeds" in err
    assert "10000..10002" in err and "--search" in err
    assert not out.exists()


@pytest.mark.parametrize("argv,message", [
    (["--policy", "pursuit-only", "--seed", "first"], "--seed: must be an int or"),
    (["--policy", "pursuit-only", "--seed", "first-success", "--search", "0"], "--search"),
])
def test_bad_seed_choices_name_the_flag(argv, message, tmp_path, capsys):
    try:
        rc = main(["render", *argv, "--backend", "grid", "--out", str(tmp_path / "x.gif")])
    except SystemExit as exit_info:
        rc = exit_info.code
    assert rc == 2
    assert message in capsys.readouterr().err
