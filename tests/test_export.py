"""``pe-mujoco export-policy`` and the numpy runtime beside the graph.

The exported graph (ONNX through onnxruntime, TorchScript through ``torch.jit.load``) picks the
torch policy's move on recorded observations of both backends (the grid and the arena in
physics mode), for every learner; the runtime builds the observation ``Observer`` builds
from the same cells and maps controls to moves as ``forces.angular_action`` does; it imports
numpy alone.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pe_mujoco.algos.ddpg import DDPGConfig
from pe_mujoco.algos.dqn import DQNConfig
from pe_mujoco.algos.mhddpg import MHDDPGConfig
from pe_mujoco.algos.ppo import PPOConfig
from pe_mujoco.algos.run_config import RunConfig
from pe_mujoco.algos.runs import load_run_policy
from pe_mujoco.algos.trainer import train
from pe_mujoco.commands.cli import main
from pe_mujoco.config import make_scenario
from pe_mujoco.envs.vector_env import PursuitEvasionVectorEnv
from pe_mujoco.export.graph import RUNTIME_FILE, export_policy, sidecar_path
from pe_mujoco.export.runtime import PolicyRuntime, control_moves
from pe_mujoco.forces import angular_action
from pe_mujoco.grid.rules import DYNAMIC, STATIC

# Reading TorchScript back is part of what is tested; torch 2.13 marks it deprecated.
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.load` is deprecated")
ort = pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

TINY = {"width": 8, "height": 8, "n_pursuers": 3, "n_evaders": 2, "max_steps": 30,
        "n_static_obstacles": 3, "n_dynamic_obstacles": 1}
# The observation with every opt-in part: the memory and the four extra forces.
PLUS = {**TINY, "memory": True, "extra_forces": ("flank", "search", "sep_p", "herd"),
        "stay_norm": 0.05}
SMALL = {"batch_size": 16}
RUNS = {
    "mhddpg": ("mhddpg", TINY, MHDDPGConfig(buffer_size=1000, **SMALL)),
    "mhddpg-plus": ("mhddpg", PLUS, MHDDPGConfig(
        buffer_size=1000, heads=("goal", "coh", "sep", "flank", "search", "hold", "sep_p",
                                 "herd"), **SMALL)),
    "ddpg": ("ddpg", TINY, DDPGConfig(buffer_size=1000, **SMALL)),
    "ppo": ("ppo", TINY, PPOConfig(rollout_steps=16, **SMALL)),
    "dqn": ("dqn", TINY, DQNConfig(buffer_size=1000, learning_starts=16, **SMALL)),
}
BACKENDS = {"grid": {}, "mujoco": {"conflicts": "physics"}}


class _Runs(dict):
    """Run directories by name, each trained (a few episodes on a small game) when first
    asked for, so the fast tier trains only the learners it exports."""

    def __init__(self, root: Path):
        super().__init__()
        self.root = root

    def __missing__(self, name: str) -> Path:
        algo, fields, cfg = RUNS[name]
        run = RunConfig(algo=algo, scenario_overrides=fields, episodes=2, eval_every=0,
                        checkpoint_every=2, progress=False, tensorboard=False)
        train(run, cfg, self.root / name)
        self[name] = self.root / name
        return self[name]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A run directory per learner (``_Runs``)."""
    return _Runs(tmp_path_factory.mktemp("runs"))


@pytest.fixture(scope="module")
def exported(runs, tmp_path_factory):
    """``exported(name, fmt)``: the graph of a run, written once per format."""
    root = tmp_path_factory.mktemp("graphs")
    done = {}

    def get(name: str, fmt: str):
        if (name, fmt) not in done:
            suffix = "onnx" if fmt == "onnx" else "pt"
            done[name, fmt] = export_policy(runs[name], fmt, root / name / f"policy.{suffix}")
        return done[name, fmt]
    return get


def record(fields: dict, backend: str, n_obs: int, policy=None, seed: int = 0):
    """``n_obs`` observations of 16 envs on ``backend`` and the cells behind each step:
    (obs (n_obs, D), [(pursuers, evaders, alive, obstacles, t) per env and step]).

    Half the moves are the policy's and half random, so the states are both the policy's
    own and spread over the game."""
    env = PursuitEvasionVectorEnv(16, make_scenario("paper", **fields), backend=backend,
                                  autoreset_mode="SameStep", **BACKENDS[backend])
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows, cells = [], []
    b = env.backend
    while sum(len(r) for r in rows) < n_obs:
        rows.append(obs.reshape(-1, obs.shape[-1]).copy())
        for e in range(env.num_envs):
            blocked = np.argwhere((b.occ[e] == STATIC) | (b.occ[e] == DYNAMIC))
            cells.append((b.pursuers[e].copy(), b.evaders[e].copy(), b.alive[e].copy(),
                          blocked, int(b.t[e]), obs[e].copy()))
        moves = rng.integers(0, 5, obs.shape[:2])
        if policy is not None:
            mine = policy.act(obs.reshape(-1, obs.shape[-1])).reshape(obs.shape[:2])
            moves = np.where(rng.random(moves.shape) < 0.5, mine, moves)
        obs, *_ = env.step(moves)
    env.close()
    return np.concatenate(rows)[:n_obs], cells


def _outputs(graph, fmt: str, obs: np.ndarray) -> list[np.ndarray]:
    if fmt == "onnx":
        session = ort.InferenceSession(str(graph))
        return session.run(None, {"obs": obs})
    import torch

    module = torch.jit.load(str(graph))
    with torch.inference_mode():
        result = module(torch.from_numpy(obs))
    return [r.numpy() for r in (result if isinstance(result, tuple) else (result,))]


def _check_parity(runs, exported, name: str, fmt: str, n_obs: int) -> None:
    done = exported(name, fmt)
    policy = load_run_policy(runs[name])
    runtime = PolicyRuntime.load(done.sidecar)
    for backend in BACKENDS:
        obs, _ = record(RUNS[name][1], backend, n_obs, policy, seed=3)
        assert obs.shape == (n_obs, done.meta["obs_dim"])
        outputs = _outputs(done.graph, fmt, obs)
        assert [o.shape[0] for o in outputs] == [n_obs] * len(outputs)
        moves = runtime.move(outputs[0])
        expected = policy.act(obs)
        assert (moves == expected).all(), (backend, np.flatnonzero(moves != expected)[:5])
        if done.meta["action"] == "eq19":
            np.testing.assert_allclose(outputs[0], policy.control(obs), atol=1e-6)
        if done.meta["heads"]:
            weights = policy.explain(obs)["weights"]
            assert outputs[1].shape == (n_obs, len(done.meta["heads"]))
            np.testing.assert_allclose(outputs[1], weights, atol=1e-6)
        # A policy that plays only one move would prove little.
        assert len(np.unique(expected)) >= 2


# The fast tier: each output kind (Eq. 19 with head weights, Eq. 19 alone, move scores)
# and each format once; the slow tier runs every learner in both formats.
@pytest.mark.parametrize(("name", "fmt"), [("mhddpg-plus", "onnx"), ("ddpg", "torchscript"),
                                           ("ppo", "onnx")])
def test_exported_policy_picks_the_torch_move(runs, exported, name, fmt):
    _check_parity(runs, exported, name, fmt, 1000)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.parametrize("name", sorted(RUNS))
def test_exported_policy_picks_the_torch_move_on_10000_observations(runs, exported, name, fmt):
    _check_parity(runs, exported, name, fmt, 10_000)


def test_graph_inputs_outputs_and_sidecar(runs, exported):
    import onnx

    done = exported("mhddpg-plus", "onnx")
    model = onnx.load(str(done.graph))
    (inp,) = model.graph.input
    dims = inp.type.tensor_type.shape.dim
    assert inp.name == "obs" and not dims[0].dim_value and dims[1].dim_value == 65
    assert inp.type.tensor_type.elem_type == onnx.TensorProto.FLOAT
    assert [o.name for o in model.graph.output] == ["control", "weights"]
    meta = json.loads(sidecar_path(done.graph).read_text())
    props = {p.key: p.value for p in model.metadata_props}
    assert json.loads(props["pe_mujoco"]) == meta
    assert meta["algo"] == "mhddpg" and meta["obs_dim"] == 65 and meta["action"] == "eq19"
    assert meta["heads"] == list(RUNS["mhddpg-plus"][2].heads)
    assert meta["stay_norm"] == 0.05
    assert meta["scenario"] == {"width": 8, "height": 8, "r_s": 5.0, "r_rep": 1.5,
                                "memory": True,
                                "extra_forces": ["flank", "search", "sep_p", "herd"],
                                "history": 0, "dead_reckoning": False,
                                "stay_norm": 0.05}
    assert meta["layout"]["memory"] == [53, 57] and meta["layout"]["f_herd"] == [63, 65]
    discrete = exported("ppo", "onnx").meta
    assert discrete["outputs"] == ["scores"] and discrete["action"] == "argmax"
    assert discrete["heads"] is None
    assert (done.graph.parent / RUNTIME_FILE).is_file()


@pytest.mark.parametrize(("backend", "history"), [("grid", 0), ("mujoco", 0), ("grid", 2)])
def test_runtime_observation_is_the_observers(runs, exported, backend, history):
    """The runtime's observation from cells equals the env's (``Observer``'s, stacked by
    the front's history ring), float for float, with the memory and every extra force on,
    through episode starts."""
    meta = exported("mhddpg-plus", "onnx").meta
    meta = {**meta, "obs_dim": meta["obs_dim"] * (1 + history),
            "scenario": {**meta["scenario"], "history": history}}
    _, cells = record({**PLUS, "history": history}, backend, 3 * 16 * 60, seed=5)
    per_env = [PolicyRuntime(meta) for _ in range(16)]
    starts = 0
    for i, (pursuers, evaders, alive, blocked, t, obs) in enumerate(cells):
        mine = per_env[i % 16].observe(pursuers, evaders, alive, blocked, t=t)
        np.testing.assert_array_equal(mine, obs, err_msg=f"state {i}, t={t}")
        starts += t == 0
    assert starts > 16  # episodes ended and restarted while recording
    seen_memory = np.array([c[5][:, 56] for c in cells])
    flank = np.array([c[5][:, 57:59] for c in cells])
    assert seen_memory.any() and not seen_memory.all() and np.abs(flank).sum() > 0


def test_runtime_moves_are_eq19():
    rng = np.random.default_rng(0)
    control = np.concatenate([rng.normal(size=(5000, 2)),
                              # the sector edges and the stay threshold
                              [[1, 1], [-1, 1], [-1, -1], [1, -1], [0, 0], [1e-9, 0],
                               [0.049, 0], [0.05, 0]]])
    for stay_norm in (1e-8, 0.05):
        np.testing.assert_array_equal(control_moves(control, stay_norm),
                                      angular_action(control, stay_norm))


def test_runtime_needs_numpy_alone(exported, tmp_path):
    """The copied runtime loads in an interpreter where torch, numba and pe_mujoco cannot
    be imported, and reads its sidecar there."""
    done = exported("mhddpg-plus", "onnx")
    code = (
        "import sys\n"
        "for name in ('torch', 'numba', 'pe_mujoco', 'gymnasium', 'mujoco'):\n"
        "    sys.modules[name] = None\n"
        "import numpy as np\n"
        "from pe_policy_runtime import PolicyRuntime\n"
        f"rt = PolicyRuntime.load({str(done.sidecar)!r})\n"
        "obs = rt.observe([[1, 1], [2, 1], [6, 6]], [[3, 1], [7, 7]], [True, True],\n"
        "                 [[0, 5]])\n"
        "print(obs.shape, obs.dtype, rt.move(np.array([[1.0, 0.1], [0.0, 0.0]])).tolist())\n")
    result = subprocess.run([sys.executable, "-c", code], cwd=done.graph.parent,
                            capture_output=True, text=True, env={"PATH": "/usr/bin"})
    assert result.returncode == 0, result.stderr
    assert result.stdout == "(3, 65) float32 [3, 4]\n"


def test_runtime_refuses_a_sidecar_it_cannot_serve(exported):
    meta = exported("mhddpg-plus", "onnx").meta
    with pytest.raises(ValueError, match="obs_dim"):
        PolicyRuntime({**meta, "obs_dim": 60})
    with pytest.raises(ValueError, match="extra_forces"):
        PolicyRuntime({**meta, "scenario": {**meta["scenario"], "extra_forces": ["wings"]}})
    with pytest.raises(ValueError, match="runtime_version"):
        PolicyRuntime({**meta, "runtime_version": 99})
    runtime = PolicyRuntime(meta)
    with pytest.raises(ValueError, match="alive"):
        runtime.observe([[0, 0]], [[1, 1], [2, 2]], [True])
    with pytest.raises(ValueError, match="obstacles: cells must lie in the 8 x 8 grid"):
        runtime.observe([[0, 0]], [[1, 1]], obstacles=[[8, 0]])


def test_the_command_writes_both_formats(runs, tmp_path, capsys):
    for fmt, name in (("onnx", "p.onnx"), ("torchscript", "p.pt")):
        out = tmp_path / fmt / name
        assert main(["export-policy", str(runs["ddpg"] / "final.pt"), "--format", fmt,
                     "--out", str(out)]) == 0
        text = capsys.readouterr().out
        assert "ddpg policy of" in text and "output control (N, 2)" in text
        assert out.is_file() and sidecar_path(out).is_file()
        assert (out.parent / RUNTIME_FILE).is_file()


def test_the_command_refuses_bad_input(runs, tmp_path, capsys):
    assert main(["export-policy", str(tmp_path / "nothing"), "--out",
                 str(tmp_path / "p.onnx")]) == 2
    assert "holds no trained policy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export-policy", str(runs["ddpg"]), "--format", "tflite", "--out", "p"])
    assert "--format" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--format must be one of"):
        export_policy(runs["ddpg"], "tflite", tmp_path / "p")
