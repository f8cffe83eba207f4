"""Shared learning machinery: replay buffer, noise, Polyak (Eq. 25), checkpoints, run config,
episode statistics."""

from __future__ import annotations

import io
import os
import pickle

import numpy as np
import pytest
import torch
from torch import nn

from pe_mujoco.algos.checkpoint import CheckpointError, digest, load_checkpoint, save_checkpoint
from pe_mujoco.algos.common import GaussianNoise, OrnsteinUhlenbeckNoise, ReplayBuffer
from pe_mujoco.algos.common.nets import polyak_update
from pe_mujoco.algos.run_config import RunConfig, config_from_dict
from pe_mujoco.algos.trainer import TRAIN_SEED_OFFSET, segment_seeds
from pe_mujoco.algos.trainer_stats import EpisodeStats
from pe_mujoco.config import ConfigError

torch.set_num_threads(1)


def _buffer(capacity=5, seed=0):
    return ReplayBuffer(capacity, {"x": ((2,), np.float32), "r": ((), np.float32)}, seed=seed)


def test_buffer_ring_overwrites_oldest_and_counts_samples():
    buf = _buffer(5)
    buf.add(x=np.arange(6, dtype=np.float32).reshape(3, 2), r=np.array([0, 1, 2], np.float32))
    buf.add(x=np.full((4, 2), 9, np.float32), r=np.array([3, 4, 5, 6], np.float32))
    assert len(buf) == 5 and buf.pos == 2
    # Samples 0 and 1 were overwritten by 5 and 6; the ring holds 2..6.
    assert sorted(buf.data["r"].tolist()) == [2, 3, 4, 5, 6]


def test_buffer_state_round_trip_continues_the_same_draws():
    a = _buffer(50, seed=3)
    a.add(x=np.random.default_rng(0).random((30, 2), np.float32),
          r=np.arange(30, dtype=np.float32))
    a.sample(8)
    b = _buffer(50, seed=99)
    b.load_state_dict(a.state_dict())
    for _ in range(3):
        sa, sb = a.sample(16), b.sample(16)
        assert torch.equal(sa["r"], sb["r"]) and torch.equal(sa["x"], sb["x"])


def test_buffer_refuses_a_state_of_another_capacity():
    a = _buffer(5)
    a.add(x=np.zeros((1, 2), np.float32), r=np.zeros(1, np.float32))
    with pytest.raises(ValueError, match="capacity"):
        _buffer(6).load_state_dict(a.state_dict())


def test_gaussian_noise_has_sigma_and_resumes_exactly():
    n = GaussianNoise(0.3, seed=1)
    x = n((20000, 2))
    assert abs(x.std() - 0.3) < 0.01 and abs(x.mean()) < 0.01
    m = GaussianNoise(0.3, seed=7)
    m.load_state_dict(n.state_dict())
    np.testing.assert_array_equal(n((20000, 2)), m((20000, 2)))


def test_ou_noise_is_correlated_and_resets_per_env():
    n = OrnsteinUhlenbeckNoise(0.2, seed=0, theta=0.15)
    xs = np.stack([n((2, 3, 2)) for _ in range(2000)])
    lag1 = np.corrcoef(xs[:-1, 0, 0, 0], xs[1:, 0, 0, 0])[0, 1]
    assert lag1 > 0.7  # exp(-θ) ≈ 0.86 for θ = 0.15
    n.reset(np.array([True, False]))
    assert np.all(n.x[0] == 0) and np.any(n.x[1] != 0)
    m = OrnsteinUhlenbeckNoise(0.2, seed=5)
    m.load_state_dict(n.state_dict())
    np.testing.assert_array_equal(n((2, 3, 2)), m((2, 3, 2)))


def test_polyak_update_is_eq25():
    torch.manual_seed(0)
    src, tgt = nn.Linear(3, 2), nn.Linear(3, 2)
    pairs = zip(src.parameters(), tgt.parameters(), strict=True)
    expect = [0.1 * s.detach() + 0.9 * t.detach() for s, t in pairs]
    polyak_update(tgt, src, 0.1)
    for t, e in zip(tgt.parameters(), expect, strict=True):
        torch.testing.assert_close(t.detach(), e)


# --------------------------------------------------------------------- checkpoints
def _content():
    return {"w": torch.arange(12.0).reshape(3, 4), "step": torch.tensor(5.0),
            "meta": {"name": "x", "big": 2**100, "f": 0.1, "l": [1, 2, (3, 4)], "none": None}}


def test_checkpoint_round_trip(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, "training", _content())
    back = load_checkpoint(path, kinds=("training",))
    assert torch.equal(back["w"], _content()["w"]) and back["meta"]["big"] == 2**100
    assert digest(back) == digest(_content())
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_checkpoint_of_wrong_kind_is_refused(tmp_path):
    save_checkpoint(tmp_path / "c.pt", "policy", _content())
    with pytest.raises(CheckpointError, match="'policy' checkpoint"):
        load_checkpoint(tmp_path / "c.pt", kinds=("training",))


def test_flipped_byte_inside_a_tensor_is_detected(tmp_path):
    path = tmp_path / "c.pt"
    content = {"w": torch.zeros(4096)}
    save_checkpoint(path, "training", content)
    raw = bytearray(path.read_bytes())
    # Tensor storages are stored uncompressed: find the zero run and corrupt inside it.
    at = raw.find(bytes(4096)) + 100
    raw[at] ^= 0x40
    path.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="corrupted"):
        load_checkpoint(path)


def test_truncated_checkpoint_is_a_clear_error(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, "training", _content())
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupted"):
        load_checkpoint(path)


class _Payload:
    def __reduce__(self):
        return (os.makedirs, (os.environ["PE_TEST_MARKER"],))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_pickled_code_is_refused_and_never_run(tmp_path, monkeypatch):
    marker = tmp_path / "pwned"
    monkeypatch.setenv("PE_TEST_MARKER", str(marker))
    path = tmp_path / "evil.pt"
    buf = io.BytesIO()
    torch.save({"format": "pe-mujoco-checkpoint", "version": 1, "content": _Payload()}, buf)
    path.write_bytes(buf.getvalue())
    with pytest.raises(CheckpointError, match="refusing to load"):
        load_checkpoint(path)
    path.write_bytes(pickle.dumps(_Payload()))  # a bare pickle, not even a zip
    with pytest.raises(CheckpointError):
        load_checkpoint(path)
    assert not marker.exists()


def test_foreign_file_is_not_a_checkpoint(tmp_path):
    torch.save({"state_dict": {"w": torch.zeros(2)}}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not a pe-mujoco checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")


def test_non_plain_content_cannot_be_saved(tmp_path):
    with pytest.raises(CheckpointError, match="only tensors"):
        save_checkpoint(tmp_path / "c.pt", "training", {"gen": np.random.default_rng(0)})
    assert not (tmp_path / "c.pt").exists()


# ---------------------------------------------------------------------- run config
@pytest.mark.parametrize("field,value,flag", [
    ("episodes", 0, "--episodes"), ("num_envs", 1.5, "--num-envs"),
    ("backend", "unity", "--backend"), ("scenario", "nope", "--scenario"),
    ("eval_every", -1, "--eval-every"), ("seed", -3, "--seed"),
    ("scenario_overrides", {"n_pursuer": 3}, "--set"),
])
def test_run_config_errors_name_the_flag(field, value, flag):
    with pytest.raises(ConfigError, match=flag):
        RunConfig(**{field: value})


def test_config_from_dict_names_unknown_keys():
    with pytest.raises(ConfigError, match="--episode-count"):
        config_from_dict(RunConfig, {"episode_count": 3}, "train/x.toml")
    assert config_from_dict(RunConfig, {"episodes": 3}, "x").episodes == 3


def test_segment_seeds_are_pure_and_far_from_evaluation_seeds():
    assert segment_seeds(0, 4, 3) == segment_seeds(0, 4, 3)
    assert segment_seeds(0, 4, 3) != segment_seeds(0, 5, 3) != segment_seeds(1, 4, 3)
    assert min(segment_seeds(2, 0, 100)) >= TRAIN_SEED_OFFSET


def test_episode_stats_split_role_weights_by_evader_in_range():
    st = EpisodeStats(num_envs=1, n_pursuers=2)
    w = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    st.step(np.array([[1.0, 0.0]]), np.array([[False, True]]), {"critic_loss": 2.0}, w,
            np.array([[True, False]]))
    st.step(np.array([[0.0, 0.0]]), np.array([[False, False]]), {"critic_loss": 4.0}, w,
            np.array([[False, False]]))
    row = st.finish(0, True, 2)
    assert row["alpha"] == 0.5 and row["beta"] == 0.5
    assert row["alpha_in_range"] == 1.0 and row["beta_in_range"] == 0.0
    assert row["in_range_fraction"] == 0.25 and row["critic_loss"] == 3.0
    assert row["return"] == 1.0 and row["avg_reward"] == 0.5 and row["invalid_moves"] == 1
    st.step(np.zeros((1, 2)), np.zeros((1, 2), bool), {"critic_loss": 10.0}, w,
            np.zeros((1, 2), bool))
    row2 = st.finish(0, False, 1)
    assert row2["critic_loss"] == 10.0 and np.isnan(row2["alpha_in_range"])
