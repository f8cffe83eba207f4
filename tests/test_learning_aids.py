"""The trainer's opt-in learning aids (DESIGN §6): potential-based shaping from the flank
distance, the curriculum stage and the invalid-move penalty warm-up. Each is checked on real
training runs of the tiny preset: what the learner records, what is logged, exact resume,
and that a run without it is the plain run."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import episode_rows

from pe_mujoco.algos.checkpoint import CheckpointError, load_checkpoint
from pe_mujoco.algos.common.learner import ActOutput, Transition
from pe_mujoco.algos.ddpg import DDPGConfig
from pe_mujoco.algos.dqn import DQNConfig
from pe_mujoco.algos.learner_reward import LearnerReward, flank_potential, no_evader_distance
from pe_mujoco.algos.mhddpg import MHDDPGConfig
from pe_mujoco.algos.ppo import PPOConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.commands import cli
from pe_mujoco.commands.train import resolve_configs
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.observe import OBS_DIM, OBS_LAYOUT, PATCH_RADIUS, observation_dim

torch.set_num_threads(1)
TINY = {"width": 10, "height": 10, "n_pursuers": 3, "n_evaders": 1, "max_steps": 30}
TINY_FLAGS = [f"--set={k}={v}" for k, v in TINY.items()]
R_S = 5.0
# No gradient step within these runs: the shaped and the plain run then play the very same
# episodes, and their buffers differ by the learner's reward alone. The untrained Multi-Head
# actor captures (terminal steps); DQN's random moves run into walls (invalid moves).
NO_UPDATES = MHDDPGConfig(batch_size=100_000, gamma=0.9)
NO_UPDATES_DQN = DQNConfig(learning_starts=100_000)


def _run(episodes=4, **kw) -> RunConfig:
    base = {"scenario_overrides": TINY, "episodes": episodes, "eval_every": 0,
            "checkpoint_every": 2, "progress": False, "tensorboard": False}
    return RunConfig(**{**base, **kw})


def _buffer(run_dir: Path) -> dict[str, np.ndarray]:
    data = load_checkpoint(run_dir / "checkpoint.pt")["learner"]["buffer"]["data"]
    return {k: v.numpy() for k, v in data.items()}


def _assert_same_training(a: Path, b: Path) -> None:
    sa, sb = load_checkpoint(a / "checkpoint.pt"), load_checkpoint(b / "checkpoint.pt")
    assert sa["counters"] == sb["counters"]
    for net in ("actor", "critic", "actor_target", "critic_target"):
        for k, v in sa["learner"][net].items():
            assert torch.equal(v, sb["learner"][net][k]), f"{net}.{k}"
    ba, bb = sa["learner"]["buffer"]["data"], sb["learner"]["buffer"]["data"]
    assert all(torch.equal(ba[k], bb[k]) for k in ba)
    assert episode_rows(a) == episode_rows(b)


# --- Φ on hand-built observations -----------------------------------------------------------

def _row(evader=None, teammates=(), blocked=(), walls=(5, 5, 5, 5)) -> np.ndarray:
    """One observation row (r_s = 5): an evader and teammates at cell offsets, patch cells
    blocked at the given offsets, the wall distances up, down, left, right (5: unknown)."""
    row = np.zeros(OBS_DIM, np.float32)
    row[OBS_LAYOUT["walls"]] = np.minimum(walls, R_S) / R_S
    p0, e0, patch0 = (OBS_LAYOUT[k].start for k in ("pursuers", "evaders", "patch"))
    if evader is not None:
        row[e0:e0 + 3] = evader[0] / R_S, evader[1] / R_S, 1.0
    for s, (dx, dy) in enumerate(teammates):
        row[p0 + 3 * s:p0 + 3 * s + 3] = dx / R_S, dy / R_S, 1.0
    side = 2 * PATCH_RADIUS + 1
    for dx, dy in blocked:
        row[patch0 + side * (PATCH_RADIUS - dy) + dx + PATCH_RADIUS] = 1.0
    return row


# (row, flank distance in cells)
HAND_BUILT = {
    # Alone, evader at (3, 0): its left side (2, 0) is 2 cells away, every other side 4.
    "free sides": (_row(evader=(3, 0)), 2.0),
    # Tie between the down (2, 0) and left (1, 1) sides of (2, 1), both 2 away: either way 2.
    "tie": (_row(evader=(2, 1)), 2.0),
    # The teammate at (1, 0) is nearer the left side (1 cell): this pursuer gets the next
    # free side in Table 1 order, up (3, 1), 4 cells away.
    "side taken by a nearer teammate": (_row(evader=(3, 0), teammates=[(1, 0)]), 4.0),
    # Standing on a side: distance 0, the highest potential.
    "on a side": (_row(evader=(1, 0)), 0.0),
    # Teammates hold up, down and right, an obstacle the left side: chase the evader itself.
    "every side held": (_row(evader=(3, 0), teammates=[(3, 1), (3, -1), (4, 0)],
                             blocked=[(2, 0)]), 3.0),
    # Nothing visible: √2 r_s + 1, more than any evader within r_s can give.
    "no evader": (_row(teammates=[(1, 1)]), math.sqrt(2) * 5 + 1),
}


# (row, herd distance in cells): the beater measures to its beater cell b, every other
# pursuer to its flank target.
HERD_HAND_BUILT = {
    # Evader at (2, 0), the right wall 3 cells away: 1 cell from the evader, so b = (3, 0)
    # and this lone pursuer is its beater, 3 cells from b (its flank target is 1 away).
    "the beater": (_row(evader=(2, 0), walls=(5, 5, 5, 3)), 3.0),
    # A teammate at (3, 1) is 1 cell from b: it is the beater; this one flanks, 1 cell away.
    "a nearer beater": (_row(evader=(2, 0), teammates=[(3, 1)], walls=(5, 5, 5, 3)), 1.0),
    # Every wall unknown (capped at r_s): no beater, the flank target.
    "no known wall": (_row(evader=(2, 0)), 1.0),
    "no evader": (_row(walls=(1, 5, 5, 3)), math.sqrt(2) * 5 + 1),
}


@pytest.mark.parametrize("case", list(HERD_HAND_BUILT))
def test_herd_potential_on_hand_built_observations(case):
    row, distance = HERD_HAND_BUILT[case]
    phi = flank_potential(row[None], R_S, 0.5, target="herd")
    np.testing.assert_allclose(phi, [-0.5 * distance / R_S], rtol=1e-12)
    assert flank_potential(row[None], R_S, 0.5)[0] >= -0.5 * (math.sqrt(2) * 5 + 1) / R_S


def test_an_unknown_shaping_target_is_an_error():
    with pytest.raises(ValueError, match="target must be one of"):
        flank_potential(HAND_BUILT["tie"][0][None], R_S, 1.0, target="wall")
    with pytest.raises(ConfigError, match=r"--shaping-target must be one of \('flank', 'herd'\)"):
        _run(shaping=1.0, shaping_target="wall")


@pytest.mark.parametrize("case", list(HAND_BUILT))
def test_potential_on_hand_built_observations(case):
    row, distance = HAND_BUILT[case]
    phi = flank_potential(row[None], R_S, 0.5)
    np.testing.assert_allclose(phi, [-0.5 * distance / R_S], rtol=1e-12)


def test_potential_reads_batches_and_every_layout():
    rows = np.stack([HAND_BUILT[c][0] for c in HAND_BUILT])
    expected = -2.0 * np.array([HAND_BUILT[c][1] for c in HAND_BUILT]) / R_S
    batch = rows.reshape(2, 3, OBS_DIM)
    np.testing.assert_allclose(flank_potential(batch, R_S, 2.0), expected.reshape(2, 3))
    # The memory and extra forces follow the 53 floats; Φ reads the same slots.
    wide = np.zeros((len(rows), observation_dim(True, ("flank", "search"))), np.float32)
    wide[:, :OBS_DIM] = rows
    wide[:, OBS_DIM:] = 0.7
    np.testing.assert_allclose(flank_potential(wide, R_S, 2.0), expected)
    # The no-evader distance bounds every integer offset within r_s, plus one side.
    assert all(abs(x) + abs(y) + 1 <= no_evader_distance(R_S)
               for x in range(-5, 6) for y in range(-5, 6) if x * x + y * y <= 25)


def test_every_aid_off_passes_the_env_transition_through():
    B, P = 2, 3
    obs = np.zeros((B, P, OBS_DIM), np.float32)
    tr = Transition(obs, np.zeros((B, 4)), ActOutput(np.zeros((B, P), int), np.zeros((B, P))),
                    -0.1 * np.ones((B, P), np.float32), obs, np.zeros((B, 4)),
                    np.zeros(B, bool), np.zeros(B, bool))
    aids = LearnerReward(shaping=0.0, penalty_warmup=3, gamma=0.95)
    out, shaping = aids(tr, np.ones((B, P), bool), make_scenario("paper"), episodes_done=3)
    assert out is tr and shaping is None


# --- shaping on real training -----------------------------------------------------------------

@pytest.mark.parametrize("target", ["flank", "herd"])
def test_learner_records_the_shaped_reward_and_no_potential_after_termination(tmp_path,
                                                                               target):
    coef = 0.5
    train(_run(episodes=8), NO_UPDATES, tmp_path / "plain")
    train(_run(episodes=8, shaping=coef, shaping_target=target), NO_UPDATES,
          tmp_path / "shaped")
    plain, shaped = _buffer(tmp_path / "plain"), _buffer(tmp_path / "shaped")
    for key in ("obs", "next_obs", "action", "terminated"):
        np.testing.assert_array_equal(plain[key], shaped[key])
    phi = flank_potential(shaped["obs"], R_S, coef, target)
    phi_next = flank_potential(shaped["next_obs"], R_S, coef, target)
    if target == "herd":  # some pursuer-steps are a beater's: the two potentials differ
        assert (phi != flank_potential(shaped["obs"], R_S, coef)).any()
    terminated = shaped["terminated"] > 0.5
    gamma = NO_UPDATES.gamma
    expected = plain["reward"] + gamma * phi_next * ~terminated - phi
    np.testing.assert_allclose(shaped["reward"], expected, atol=1e-5)
    # Terminal steps drop Φ(o') (it is not zero there: no evader is left to see).
    assert terminated.any() and (~terminated).any()
    assert np.all(phi_next[terminated] < 0)
    np.testing.assert_allclose(shaped["reward"][terminated],
                               plain["reward"][terminated] - phi[terminated], atol=1e-5)
    # The logs keep the env's return and add the episode's shaping sum.
    rows_plain, rows_shaped = episode_rows(tmp_path / "plain"), episode_rows(tmp_path / "shaped")
    assert [r["return"] for r in rows_plain] == [r["return"] for r in rows_shaped]
    assert "shaping" not in rows_plain[0]
    logged = sum(float(r["shaping"]) for r in rows_shaped)
    assert logged == pytest.approx(float(np.sum(expected - plain["reward"])), rel=1e-4)


@pytest.mark.parametrize("algo,cfg", [("mhddpg", MHDDPGConfig()), ("ddpg", DDPGConfig()),
                                      ("ppo", PPOConfig(rollout_steps=16)),
                                      ("dqn", DQNConfig()),
                                      # the stage gets the forces the heads add to the run
                                      ("mhddpg", MHDDPGConfig(heads=("goal", "flank", "hold")))])
def test_every_algorithm_trains_with_every_aid(tmp_path, algo, cfg):
    run = _run(episodes=4, algo=algo, shaping=1.0, penalty_warmup=1,
               curriculum={"width": 8, "height": 8}, curriculum_episodes=1)
    result = train(run, cfg, tmp_path / algo)
    rows = episode_rows(tmp_path / algo)
    assert result.episodes == 4 and [r["curriculum"] for r in rows] == ["1", "1", "0", "0"]
    assert all(r["shaping"] for r in rows)


# --- penalty warm-up ----------------------------------------------------------------------------

def test_warmup_removes_the_penalty_from_the_learner_reward_only_during_warmup(tmp_path):
    warmup = 3
    train(_run(episodes=6, algo="dqn"), NO_UPDATES_DQN, tmp_path / "plain")
    train(_run(episodes=6, algo="dqn", penalty_warmup=warmup), NO_UPDATES_DQN,
          tmp_path / "warm")
    plain, warm = _buffer(tmp_path / "plain"), _buffer(tmp_path / "warm")
    np.testing.assert_array_equal(plain["obs"], warm["obs"])
    rows = episode_rows(tmp_path / "warm")
    assert [r["return"] for r in rows] == [r["return"] for r in episode_rows(tmp_path / "plain")]
    # One env: the warm-up's samples are the first episodes' steps, one per pursuer.
    n_warm = TINY["n_pursuers"] * sum(int(r["steps"]) for r in rows[:warmup])
    penalty = make_scenario("paper", **TINY).invalid_move_penalty
    # Each pursuer makes one move a step: the warm-up adds r_m or nothing to its reward.
    added = (warm["reward"] - plain["reward"])[:n_warm]
    assert np.all(np.isclose(added, 0.0, atol=1e-6) | np.isclose(added, penalty, atol=1e-6))
    charged = plain["reward"][:n_warm] < 0
    assert charged.any() and (plain["reward"][n_warm:] < 0).any()
    assert np.all(warm["reward"][:n_warm] >= 0)
    np.testing.assert_allclose(added[charged], penalty, atol=1e-6)
    np.testing.assert_array_equal(warm["reward"][n_warm:], plain["reward"][n_warm:])


def test_warmup_without_a_penalty_is_the_plain_run(tmp_path):
    no_penalty = {**TINY, "invalid_move_penalty": 0.0}
    train(_run(episodes=4, scenario_overrides=no_penalty), MHDDPGConfig(), tmp_path / "plain")
    train(_run(episodes=4, scenario_overrides=no_penalty, penalty_warmup=4), MHDDPGConfig(),
          tmp_path / "warm")
    _assert_same_training(tmp_path / "plain", tmp_path / "warm")


# --- curriculum ---------------------------------------------------------------------------------

STAGE = {"curriculum": {"max_steps": 3}, "curriculum_episodes": 3}


def test_curriculum_stage_plays_first_and_validation_plays_the_run_scenario(tmp_path):
    # 3 stage episodes, rounded up to the segment of 2: episodes 1-4 play 3-step games.
    train(_run(episodes=8, eval_every=2, eval_episodes=20, **STAGE), MHDDPGConfig(),
          tmp_path / "c")
    rows = episode_rows(tmp_path / "c")
    assert [r["curriculum"] for r in rows] == ["1"] * 4 + ["0"] * 4
    assert all(int(r["steps"]) <= 3 for r in rows[:4])
    assert any(int(r["steps"]) > 3 for r in rows[4:])
    with (tmp_path / "c" / "eval.csv").open() as f:
        evals = list(csv.DictReader(f))
    # Validation during the stage already plays the 30-step game.
    assert float(evals[0]["steps_to_capture"]) > 3
    assert load_checkpoint(tmp_path / "c" / "final.pt")["scenario"]["max_steps"] == 30


@pytest.mark.parametrize("split_at", [2, 4, 6])
def test_resume_across_the_curriculum_switch_equals_the_straight_run(tmp_path, split_at):
    # 2: resumed inside the stage; 4: resumed exactly at the switch; 6: after it.
    train(_run(episodes=8, **STAGE), MHDDPGConfig(), tmp_path / "straight")
    train(_run(episodes=split_at, **STAGE), MHDDPGConfig(), tmp_path / "split")
    train(_run(episodes=8, **STAGE), MHDDPGConfig(), tmp_path / "split", resume=True)
    _assert_same_training(tmp_path / "straight", tmp_path / "split")


def test_a_run_without_aids_logs_what_it_always_logged(tmp_path):
    train(_run(episodes=2), MHDDPGConfig(), tmp_path / "a")
    assert not {"shaping", "curriculum"} & set(episode_rows(tmp_path / "a")[0])


def test_resume_with_another_aid_is_refused(tmp_path):
    train(_run(episodes=2, shaping=0.5), MHDDPGConfig(), tmp_path / "a")
    with pytest.raises(CheckpointError, match="--shaping was 0.5, now 0.0"):
        train(_run(episodes=4), MHDDPGConfig(), tmp_path / "a", resume=True)
    with pytest.raises(CheckpointError, match="--penalty-warmup was 0, now 2"):
        train(_run(episodes=4, shaping=0.5, penalty_warmup=2), MHDDPGConfig(), tmp_path / "a",
              resume=True)


# --- settings: errors, CLI, files -------------------------------------------------------------

@pytest.mark.parametrize("kw,message", [
    ({"shaping": -0.1}, r"--shaping must be >= 0.0, got -0.1"),
    ({"shaping": "big"}, r"--shaping must be a number"),
    ({"shaping": math.inf}, r"--shaping must be finite"),
    ({"penalty_warmup": -1}, r"--penalty-warmup must be >= 0, got -1"),
    ({"penalty_warmup": 2.5}, r"--penalty-warmup must be an int"),
    ({"curriculum_episodes": -1}, r"--curriculum-episodes must be >= 0, got -1"),
    ({"curriculum_episodes": 5}, r"--curriculum-episodes 5 needs --curriculum"),
    ({"curriculum": {"k": 2}}, r"--curriculum-episodes must be >= 1 with --curriculum"),
    ({"curriculum": "k=2", "curriculum_episodes": 5}, r"--curriculum must be a table"),
    ({"curriculum": {"kk": 2}, "curriculum_episodes": 5},
     r"unknown --curriculum scenario field\(s\) \['kk'\]"),
    ({"curriculum": {"k": 9}, "curriculum_episodes": 5}, r"--curriculum: k must be in \[1, 4\]"),
    ({"curriculum": {"n_pursuers": 4}, "curriculum_episodes": 5},
     r"--curriculum may not change n_pursuers 4 \(the run has 3\)"),
    ({"curriculum": {"n_evaders": 2}, "curriculum_episodes": 5},
     r"--curriculum may not change n_evaders"),
    ({"curriculum": {"memory": True}, "curriculum_episodes": 5},
     r"--curriculum may not change memory"),
    ({"curriculum": {"extra_forces": ["flank"]}, "curriculum_episodes": 5},
     r"--curriculum may not change extra_forces"),
    ({"curriculum": {"width": 10}, "curriculum_episodes": 5},
     r"--curriculum \{'width': 10\}: the stage equals the run's scenario"),
])
def test_bad_values_name_the_flag(kw, message):
    with pytest.raises(ConfigError, match=message):
        _run(**kw)


def _resolve(*argv: str):
    parser = cli.build_parser(["train"])
    return resolve_configs(parser.parse_args(["train", *argv]))


def test_cli_flags_and_files_give_the_aids(tmp_path):
    run, _ = _resolve("--out", "o", "--scenario", "surround-k3", "--curriculum", "k=2",
                      "--curriculum", "width=10", "--curriculum-episodes", "100",
                      "--shaping", "0.5", "--penalty-warmup", "50")
    assert run.curriculum == {"k": 2, "width": 10} and run.curriculum_episodes == 100
    assert (run.shaping, run.penalty_warmup) == (0.5, 50)
    assert run.curriculum_scenario().k == 2 and run.scenario_value().k == 3
    cfg = tmp_path / "c.toml"
    cfg.write_text('scenario = "surround-k3"\ncurriculum_episodes = 50\nshaping = 1\n'
                   '[curriculum]\nk = 2\nheight = 10\n')
    run, _ = _resolve("--out", "o", "--config", str(cfg), "--curriculum", "height=12")
    assert run.curriculum == {"k": 2, "height": 12} and run.shaping == 1.0
    # A sweep SPEC's [run] table takes the same keys.
    from pe_mujoco.study.spec import run_configs

    run, _ = run_configs("mhddpg", "surround-k3", 0, 10, {"curriculum": {"k": 2},
                                                         "curriculum_episodes": 5}, {})
    assert run.curriculum_scenario().k == 2


def test_train_help_documents_the_aids(capsys):
    with pytest.raises(SystemExit):
        cli.main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for option in ("--shaping FLOAT", "--curriculum FIELD=VALUE", "--curriculum-episodes INT",
                   "--penalty-warmup INT"):
        assert option in text, option
    assert "rounded up to a multiple of --checkpoint-every" in text


def test_cli_run_with_the_aids_resumes_from_its_own_config(tmp_path):
    out = tmp_path / "run"
    args = ["train", "--out", str(out), "--episodes", "4", "--checkpoint-every", "2",
            "--eval-every", "0", "--no-progress", "--no-tensorboard", *TINY_FLAGS,
            "--curriculum", "max_steps=3", "--curriculum-episodes", "2", "--shaping", "0.5",
            "--penalty-warmup", "1"]
    assert cli.main(args) == 0
    assert cli.main(["train", "--out", str(out), "--episodes", "6", "--resume",
                     "--no-progress"]) == 0
    rows = episode_rows(out)
    assert [r["curriculum"] for r in rows] == ["1", "1", "0", "0", "0", "0"]
