"""DQN (DESIGN §6): learning, TD target, ε schedule, target network, checkpoints, config."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from pe_mujoco.algos import load_run_learner, load_run_policy
from pe_mujoco.algos.common.learner import EnvSpec, Transition
from pe_mujoco.algos.dqn import DQN, DQNConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.observe import OBS_DIM, state_dim

TINY_FIELDS = {"width": 8, "height": 8, "n_pursuers": 3, "n_evaders": 1, "max_steps": 30}
TINY = make_scenario("paper", **TINY_FIELDS)
SPEC = EnvSpec(OBS_DIM, state_dim(TINY.n_pursuers, TINY.n_evaders), TINY.n_pursuers)
P = TINY.n_pursuers


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def train_tiny(out, cfg: DQNConfig, episodes: int, seed: int = 0,
               checkpoint_every: int | None = None, resume: bool = False) -> None:
    run = RunConfig(algo="dqn", scenario="paper", scenario_overrides=TINY_FIELDS, seed=seed,
                    episodes=episodes, num_envs=1, eval_every=0,
                    checkpoint_every=checkpoint_every or episodes, progress=False,
                    tensorboard=False)
    train(run, cfg, out, resume=resume)


def synthetic(learner: DQN, steps: int, seed: int, num_envs: int = 2) -> list[dict]:
    """Feed random transitions (the learner needs no env to be exercised)."""
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(steps):
        obs = rng.random((num_envs, P, OBS_DIM), np.float32)
        state = rng.random((num_envs, SPEC.state_dim), np.float32)
        out = learner.act(obs, state, explore=True)
        term = rng.random(num_envs) < 0.1
        tr = Transition(obs, state, out, rng.random((num_envs, P), np.float32),
                        rng.random((num_envs, P, OBS_DIM), np.float32), state, term, ~term)
        step_losses = learner.record(tr)
        if step_losses:
            losses.append(step_losses)
    return losses


def q_weights(learner: DQN) -> list[torch.Tensor]:
    return [p.detach().clone() for p in learner.q_net.parameters()]


def test_learns_tiny_preset(tmp_path):
    cfg = DQNConfig(epsilon_decay_steps=1000)
    before = evaluate(DQN(cfg, SPEC, seed=0).policy(), TINY, 200).success_rate
    train_tiny(tmp_path, cfg, episodes=160)  # about 1,700 env steps and gradient steps
    after = evaluate(load_run_policy(tmp_path, TINY, which="final"), TINY, 200).success_rate
    assert after >= before + 0.20, (before, after)


def test_same_seed_same_weights_other_seed_differs(tmp_path):
    cfg = DQNConfig(epsilon_decay_steps=500, target_update_period=50)

    def trained(seed: int, name: str) -> list[torch.Tensor]:
        train_tiny(tmp_path / name, cfg, episodes=8, seed=seed)
        learner, _ = load_run_learner(tmp_path / name, which="final")
        assert learner.updates > 50
        return q_weights(learner) + [p.detach() for p in learner.target_net.parameters()]

    a, b, c = trained(3, "a"), trained(3, "b"), trained(4, "c")
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_trainer_resume_equals_uninterrupted_run(tmp_path):
    cfg = DQNConfig(epsilon_decay_steps=300, target_update_period=40)
    train_tiny(tmp_path / "straight", cfg, episodes=10, checkpoint_every=5)
    train_tiny(tmp_path / "killed", cfg, episodes=5, checkpoint_every=5)
    train_tiny(tmp_path / "killed", cfg, episodes=10, checkpoint_every=5, resume=True)
    a, _ = load_run_learner(tmp_path / "straight", which="final")
    b, _ = load_run_learner(tmp_path / "killed", which="final")
    assert a.updates == b.updates > 40 and a.env_steps == b.env_steps
    for x, y in ((a.q_net, b.q_net), (a.target_net, b.target_net)):
        assert all(torch.equal(u, v) for u, v in zip(x.parameters(), y.parameters(),
                                                      strict=True))


def test_epsilon_anneals_linearly_over_env_steps_summed_over_envs():
    learner = DQN(DQNConfig(epsilon_start=1.0, epsilon_end=0.1, epsilon_decay_steps=100,
                            learning_starts=10_000), SPEC, seed=0)
    seen = []
    for _ in range(60):  # 4 envs: 4 env steps per record
        seen.append(learner.epsilon())
        synthetic(learner, 1, seed=len(seen), num_envs=4)
    assert seen[0] == 1.0
    assert seen[10] == pytest.approx(1.0 - 0.9 * 40 / 100)
    assert seen[25] == pytest.approx(0.1) and seen[-1] == pytest.approx(0.1)
    assert np.all(np.diff(seen) <= 0)


def test_exploration_is_uniform_at_epsilon_one_and_greedy_at_zero():
    obs = np.random.default_rng(0).random((5000, P, OBS_DIM), np.float32)
    explorer = DQN(DQNConfig(epsilon_start=1.0), SPEC, seed=0)
    moves = explorer.act(obs, None, explore=True).moves
    np.testing.assert_allclose(np.bincount(moves.ravel(), minlength=5) / moves.size,
                               np.full(5, 0.2), atol=0.015)
    greedy = DQN(DQNConfig(epsilon_start=0.0, epsilon_end=0.0), SPEC, seed=0)
    with torch.no_grad():
        argmax = greedy.q_net(torch.as_tensor(obs)).argmax(-1).numpy()
    np.testing.assert_array_equal(greedy.act(obs, None, explore=True).moves, argmax)
    np.testing.assert_array_equal(explorer.act(obs, None, explore=False).moves, argmax)
    np.testing.assert_array_equal(greedy.policy().act(obs.reshape(-1, OBS_DIM)),
                                  argmax.ravel())
    assert greedy.policy().explain(obs[0]) is None


def test_no_update_before_learning_starts_then_one_per_env_step():
    learner = DQN(DQNConfig(learning_starts=150), SPEC, seed=0)
    start = q_weights(learner)
    assert synthetic(learner, 24, seed=0) == []  # 24 steps x 2 envs x 3 pursuers = 144
    assert learner.updates == 0
    assert all(torch.equal(x, y) for x, y in zip(start, q_weights(learner), strict=True))
    losses = synthetic(learner, 5, seed=1)
    assert learner.updates == 5 and len(losses) == 5
    assert set(losses[0]) == {"td_loss", "q_values"}
    assert not all(torch.equal(x, y) for x, y in zip(start, q_weights(learner), strict=True))


def test_target_network_is_a_hard_copy_every_period():
    learner = DQN(DQNConfig(target_update_period=10), SPEC, seed=0)
    initial = [p.detach().clone() for p in learner.target_net.parameters()]
    synthetic(learner, 21 + 9, seed=0)  # 21 steps hold 126 < 128 samples, then 9 updates
    assert learner.updates == 9
    assert all(torch.equal(x, y) for x, y in zip(initial, learner.target_net.parameters(),
                                                  strict=True))
    synthetic(learner, 1, seed=1)
    assert all(torch.equal(x, y) for x, y in zip(learner.q_net.parameters(),
                                                  learner.target_net.parameters(),
                                                  strict=True))


@pytest.mark.parametrize("terminated", [True, False])
def test_td_target_bootstraps_truncation_not_termination(terminated):
    """On one repeated sample Q(o, a) converges to its TD target: r when the episode
    terminated, r + γ max_a' Q'(o', a') when it was truncated (Q' fixed: no copy yet)."""
    learner = DQN(DQNConfig(lr=1e-2, learning_starts=128, target_update_period=10**6),
                  SPEC, seed=0)
    rng = np.random.default_rng(0)
    obs = np.repeat(rng.random((1, 1, OBS_DIM), np.float32), P, 1)
    next_obs = np.repeat(rng.random((1, 1, OBS_DIM), np.float32), P, 1)
    moves = np.full((1, P), 2)
    out = learner.act(obs, None, explore=False)
    out.moves[:] = moves
    tr = Transition(obs, np.zeros((1, SPEC.state_dim), np.float32), out,
                    np.full((1, P), 1.0, np.float32), next_obs,
                    np.zeros((1, SPEC.state_dim), np.float32),
                    np.array([terminated]), np.array([not terminated]))
    for _ in range(400):
        learner.record(tr)
    with torch.no_grad():
        q = learner.q_net(torch.as_tensor(obs[0, :1]))[0, 2].item()
        bootstrap = learner.target_net(torch.as_tensor(next_obs[0, :1])).max().item()
    expected = 1.0 if terminated else 1.0 + 0.95 * bootstrap
    assert abs(bootstrap) > 0.02  # the two cases differ measurably
    assert q == pytest.approx(expected, abs=0.01)


def test_state_dict_round_trip_resumes_exactly():
    cfg = DQNConfig(target_update_period=7, epsilon_decay_steps=200)
    straight = DQN(cfg, SPEC, seed=5)
    synthetic(straight, 40, seed=0)
    buf = io.BytesIO()
    torch.save(straight.state_dict(), buf)
    buf.seek(0)
    resumed = DQN(cfg, SPEC, seed=99)
    resumed.load_state_dict(torch.load(buf, weights_only=True))
    assert (resumed.env_steps, resumed.updates, len(resumed.buffer)) == (80, 19, 240)
    assert resumed.epsilon() == straight.epsilon()
    # Same ε draws, same minibatches, same target copies: identical from here on.
    assert synthetic(straight, 15, seed=1) == synthetic(resumed, 15, seed=1)
    for a, b in ((straight.q_net, resumed.q_net), (straight.target_net, resumed.target_net)):
        assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters(),
                                                      strict=True))


def test_mismatched_checkpoint_is_refused_without_partial_load():
    source = DQN(DQNConfig(), SPEC, seed=0)
    synthetic(source, 30, seed=0)
    state = source.state_dict()
    target = DQN(DQNConfig(), SPEC, seed=1)
    before = q_weights(target)
    bad_buffer = dict(state, buffer={**state["buffer"], "data": {
        **state["buffer"]["data"], "obs": state["buffer"]["data"]["obs"][:, :10]}})
    bad_target = dict(state, target_net={k: v[:2] for k, v in state["target_net"].items()})
    for bad in (bad_buffer, bad_target):
        with pytest.raises((ValueError, RuntimeError)):
            target.load_state_dict(bad)
        assert all(torch.equal(x, y) for x, y in zip(before, q_weights(target), strict=True))
        assert (target.updates, len(target.buffer)) == (0, 0)
    with pytest.raises(KeyError, match="buffer"):
        target.load_state_dict({k: v for k, v in state.items() if k != "buffer"})
    with pytest.raises(ValueError, match="capacity"):
        DQN(DQNConfig(buffer_size=1000), SPEC, seed=1).load_state_dict(state)


@pytest.mark.parametrize(("fields", "flag"), [
    ({"lr": 0.0}, "--lr"), ({"buffer_size": 0}, "--buffer-size"),
    ({"learning_starts": 64}, "--learning-starts"),
    ({"buffer_size": 200, "learning_starts": 300}, "--buffer-size"),
    ({"epsilon_start": 1.5}, "--epsilon-start"),
    ({"epsilon_start": 0.1, "epsilon_end": 0.2}, "--epsilon-end"),
    ({"epsilon_decay_steps": 0}, "--epsilon-decay-steps"),
    ({"target_update_period": 1.5}, "--target-update-period"),
    ({"updates_per_step": 0}, "--updates-per-step"), ({"gamma": -0.1}, "--gamma"),
    ({"hidden": ()}, "--hidden"), ({"hidden": (128, 0)}, "--hidden"),
])
def test_bad_hyperparameter_names_the_flag(fields, flag):
    with pytest.raises(ConfigError, match=flag):
        DQNConfig(**fields)
