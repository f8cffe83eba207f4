"""PPO (DESIGN §6): learning, GAE bootstrapping, sampling, determinism, checkpoints, config."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from pe_mujoco.algos import load_run_learner, load_run_policy
from pe_mujoco.algos.common.learner import EnvSpec, Transition
from pe_mujoco.algos.ppo import PPO, PPOConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.trainer import train
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.vector_env import PursuitEvasionVectorEnv
from pe_mujoco.evaluation.episodes import evaluate
from pe_mujoco.observe import OBS_DIM, state_dim

TINY_FIELDS = {"width": 8, "height": 8, "n_pursuers": 3, "n_evaders": 1, "max_steps": 30}
TINY = make_scenario("paper", **TINY_FIELDS)
SPEC = EnvSpec(OBS_DIM, state_dim(TINY.n_pursuers, TINY.n_evaders), TINY.n_pursuers)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class Driver:
    """The trainer's loop in miniature: the Learner protocol over a SameStep vector env."""

    def __init__(self, num_envs: int, seed: int):
        self.env = PursuitEvasionVectorEnv(num_envs, TINY, autoreset_mode="SameStep")
        self.obs, info = self.env.reset(seed=seed)
        self.state = info["state"]

    def run(self, learner, env_steps: int) -> list[dict[str, float]]:
        """``env_steps`` vector steps; the non-empty loss dicts ``record`` returned."""
        losses = []
        for _ in range(env_steps):
            out = learner.act(self.obs, self.state, explore=True)
            obs, _, term, trunc, info = self.env.step(out.moves)
            step_losses = learner.record(Transition.from_vector_step(
                self.obs, self.state, out, obs, term, trunc, info))
            if step_losses:
                losses.append(step_losses)
            self.obs, self.state = obs, info["state"]
        return losses


def weights(learner: PPO) -> list[torch.Tensor]:
    return [p.detach().clone() for p in (*learner.actor.parameters(),
                                         *learner.critic.parameters())]


def train_tiny(out, cfg: PPOConfig, episodes: int, num_envs: int, seed: int = 0,
               checkpoint_every: int | None = None, resume: bool = False) -> None:
    run = RunConfig(algo="ppo", scenario="paper", scenario_overrides=TINY_FIELDS, seed=seed,
                    episodes=episodes, num_envs=num_envs, eval_every=0,
                    checkpoint_every=checkpoint_every or episodes, progress=False,
                    tensorboard=False)
    train(run, cfg, out, resume=resume)


def test_learns_tiny_preset(tmp_path):
    cfg = PPOConfig(rollout_steps=32)
    before = evaluate(PPO(cfg, SPEC, seed=0).policy(), TINY, 200).success_rate
    train_tiny(tmp_path, cfg, episodes=400, num_envs=8)  # about 6,000 env steps
    learner, _ = load_run_learner(tmp_path, which="final")
    assert learner.updates >= 20
    after = evaluate(load_run_policy(tmp_path, TINY, which="final"), TINY, 200).success_rate
    assert after >= before + 0.20, (before, after)


def test_same_seed_same_weights_other_seed_differs(tmp_path):
    def trained(seed: int, name: str) -> list[torch.Tensor]:
        train_tiny(tmp_path / name, PPOConfig(rollout_steps=16), episodes=6, num_envs=2,
                   seed=seed)
        learner, _ = load_run_learner(tmp_path / name, which="final")
        assert learner.updates >= 2
        return weights(learner)

    a, b, c = trained(3, "a"), trained(3, "b"), trained(4, "c")
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_trainer_resume_equals_uninterrupted_run(tmp_path):
    """The checkpoint lands in the middle of a rollout; resuming must replay it exactly."""
    cfg = PPOConfig(rollout_steps=16)
    train_tiny(tmp_path / "straight", cfg, episodes=12, num_envs=2, checkpoint_every=6)
    train_tiny(tmp_path / "killed", cfg, episodes=6, num_envs=2, checkpoint_every=6)
    half, _ = load_run_learner(tmp_path / "killed", which="final")
    assert half.rollout.pos != 0
    train_tiny(tmp_path / "killed", cfg, episodes=12, num_envs=2, checkpoint_every=6,
               resume=True)
    a, _ = load_run_learner(tmp_path / "straight", which="final")
    b, _ = load_run_learner(tmp_path / "killed", which="final")
    assert a.updates == b.updates >= 2 and a.env_steps == b.env_steps
    assert all(torch.equal(x, y) for x, y in zip(weights(a), weights(b), strict=True))


def test_update_when_rollout_full_changes_both_networks():
    learner = PPO(PPOConfig(rollout_steps=8), SPEC, seed=0)
    start = weights(learner)
    driver = Driver(2, seed=0)
    assert driver.run(learner, 7) == [] and learner.updates == 0
    assert all(torch.equal(x, y) for x, y in zip(start, weights(learner), strict=True))
    [losses] = driver.run(learner, 1)
    assert learner.updates == 1 and learner.rollout.pos == 0
    assert set(losses) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clipfrac"}
    assert all(np.isfinite(v) for v in losses.values())
    assert 0.0 < losses["entropy"] <= np.log(5) + 1e-6
    n_actor = len(list(learner.actor.parameters()))
    moved = [not torch.equal(x, y) for x, y in zip(start, weights(learner), strict=True)]
    assert any(moved[:n_actor]) and any(moved[n_actor:])


def _one_step_returns(learner: PPO, obs, state, next_obs, terminated: bool,
                      truncated: bool) -> torch.Tensor:
    """GAE returns R of a one-step rollout with reward 1 for every pursuer."""
    learner.rollout.data = learner.rollout._allocate(1)
    row = {"obs": obs, "state": state, "action": np.zeros((1, SPEC.n_pursuers)),
           "reward": np.ones((1, SPEC.n_pursuers)), "next_obs": next_obs,
           "next_state": state, "terminated": [terminated], "done": [terminated or truncated]}
    for k, v in row.items():
        learner.rollout.data[k][0] = torch.as_tensor(np.asarray(v, np.float32))
    _, returns, _ = learner._advantages()
    return returns[0, 0]


def test_gae_bootstraps_truncation_not_termination():
    learner = PPO(PPOConfig(rollout_steps=1), SPEC, seed=0)
    rng = np.random.default_rng(0)
    obs = rng.random((1, SPEC.n_pursuers, OBS_DIM), np.float32)
    state = rng.random((1, SPEC.state_dim), np.float32)
    near, far = np.zeros_like(obs), np.ones_like(obs)
    # Termination: the return is the reward alone, whatever the successor.
    for succ in (near, far):
        ret = _one_step_returns(learner, obs, state, succ, terminated=True, truncated=False)
        assert ret.tolist() == pytest.approx([1.0] * SPEC.n_pursuers)
    # Truncation: R = r + γ V(s_final, o_final), so the successor matters.
    ret_near = _one_step_returns(learner, obs, state, near, terminated=False, truncated=True)
    ret_far = _one_step_returns(learner, obs, state, far, terminated=False, truncated=True)
    with torch.no_grad():
        v_far = learner._value(torch.as_tensor(state), torch.as_tensor(far))[0]
    torch.testing.assert_close(ret_far, 1.0 + 0.95 * v_far)
    assert not torch.allclose(ret_near, ret_far)


def test_gae_chains_consecutive_steps_and_stops_at_a_reset():
    """A_0 = δ_0 + γλ A_1 when step 1 continues step 0; A_0 = δ_0 when the envs were reset
    in between (the trainer's segment boundary: next_state[0] != state[1], no done flag)."""
    learner = PPO(PPOConfig(rollout_steps=2), SPEC, seed=0)
    rng = np.random.default_rng(1)
    obs = rng.random((3, 1, SPEC.n_pursuers, OBS_DIM), np.float32)
    states = rng.random((3, 1, SPEC.state_dim), np.float32)

    def advantages(reset_between: bool) -> torch.Tensor:
        learner.rollout.data = learner.rollout._allocate(1)
        r = learner.rollout.data
        r["obs"][:] = torch.as_tensor(obs[:2])
        r["state"][:] = torch.as_tensor(states[:2])
        r["next_obs"][:] = torch.as_tensor(obs[1:])
        r["next_state"][:] = torch.as_tensor(states[1:])
        r["reward"][:] = 1.0
        if reset_between:
            r["state"][1] += 0.5
        return learner._advantages()[0]

    with torch.no_grad():
        v = learner._value(torch.as_tensor(states), torch.as_tensor(obs))
    delta0 = 1.0 + 0.95 * v[1] - v[0]
    chained, cut = advantages(False), advantages(True)
    torch.testing.assert_close(chained[0], delta0 + 0.95 * 0.95 * chained[1])
    torch.testing.assert_close(cut[0], delta0)


def test_explore_samples_the_categorical_and_policy_is_its_mode():
    learner = PPO(PPOConfig(), SPEC, seed=0)
    obs = np.random.default_rng(1).random((1, 1, OBS_DIM), np.float32)
    with torch.no_grad():
        probs = torch.softmax(learner.actor(torch.as_tensor(obs[0])), -1)[0].numpy()
    draws = np.concatenate([learner.act(np.repeat(obs, 4000, 0), None, True).moves[:, 0]
                            for _ in range(5)])
    freq = np.bincount(draws, minlength=5) / len(draws)
    np.testing.assert_allclose(freq, probs, atol=0.015)
    policy = learner.policy()
    assert policy.act(obs[0]).tolist() == [int(probs.argmax())]
    assert learner.act(obs, None, explore=False).moves.tolist() == [[int(probs.argmax())]]
    assert policy.explain(obs[0]) is None
    with pytest.raises(ValueError, match=r"\(N, 53\)"):
        policy.act(obs)


def test_state_dict_round_trip_resumes_exactly():
    cfg = PPOConfig(rollout_steps=16)
    straight = PPO(cfg, SPEC, seed=5)
    Driver(2, seed=5).run(straight, 24)  # one update, then 8 steps of the next rollout
    buf = io.BytesIO()
    torch.save(straight.state_dict(), buf)
    buf.seek(0)
    resumed = PPO(cfg, SPEC, seed=99)
    resumed.load_state_dict(torch.load(buf, weights_only=True))
    assert (resumed.rollout.pos, resumed.updates, resumed.env_steps) == (8, 1, 48)
    # Continued through the same env stream, both sample the same moves and end equal.
    losses_a = Driver(2, seed=7).run(straight, 12)
    losses_b = Driver(2, seed=7).run(resumed, 12)
    assert losses_a == losses_b and len(losses_a) == 1
    assert all(torch.equal(x, y) for x, y in zip(weights(straight), weights(resumed),
                                                  strict=True))
    obs = np.random.default_rng(2).random((4, OBS_DIM), np.float32)
    np.testing.assert_array_equal(straight.policy().act(obs), resumed.policy().act(obs))


def test_mismatched_checkpoint_is_refused_without_partial_load():
    learner = PPO(PPOConfig(rollout_steps=16), SPEC, seed=0)
    Driver(2, seed=0).run(learner, 5)
    state = learner.state_dict()
    other = PPO(PPOConfig(rollout_steps=4), SPEC, seed=1)
    before = weights(other)
    with pytest.raises(ValueError, match="--rollout-steps"):
        other.load_state_dict(state)
    with pytest.raises(KeyError, match="optimizer"):
        other.load_state_dict({k: v for k, v in state.items() if k != "optimizer"})
    target = PPO(PPOConfig(rollout_steps=16), SPEC, seed=1)
    before = weights(target)
    bad_critic = dict(state, critic={k: v[..., :3] for k, v in state["critic"].items()})
    bad_rollout = dict(state, rollout={**state["rollout"], "data": {
        **state["rollout"]["data"], "obs": state["rollout"]["data"]["obs"][:2]}})
    for bad in (bad_critic, bad_rollout):
        with pytest.raises((RuntimeError, ValueError)):
            target.load_state_dict(bad)
        assert all(torch.equal(x, y) for x, y in zip(before, weights(target), strict=True))
        assert target.rollout.pos == 0 and target.updates == 0


@pytest.mark.parametrize(("field", "value", "flag"), [
    ("actor_lr", 0.0, "--actor-lr"), ("critic_lr", -1e-3, "--critic-lr"),
    ("gae_lambda", 1.5, "--gae-lambda"), ("clip_coef", 0.0, "--clip-coef"),
    ("ent_coef", -0.1, "--ent-coef"), ("vf_coef", float("nan"), "--vf-coef"),
    ("rollout_steps", 0, "--rollout-steps"), ("update_epochs", 2.5, "--update-epochs"),
    ("max_grad_norm", -1.0, "--max-grad-norm"), ("gamma", 1.2, "--gamma"),
    ("batch_size", 0, "--batch-size"), ("hidden", (64, -1), "--hidden"),
    ("normalize_advantages", "yes", "--normalize-advantages"),
])
def test_bad_hyperparameter_names_the_flag(field, value, flag):
    with pytest.raises(ConfigError, match=flag):
        PPOConfig(**{field: value})
