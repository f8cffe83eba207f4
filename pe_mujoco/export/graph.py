"""The actor of a trained run as a graph a robot runs: ONNX or TorchScript, with a sidecar.

The graph's first input ``obs`` is the observation (N, obs_dim) float32, N dynamic. Its
outputs, by algorithm:

- ``mhddpg``: ``control`` (N, 2), the force sum ``a = Σ_k w_k F_k`` of Eq. 18/20 before
  Eq. 19, and ``weights`` (N, heads), the softmax role weights of Eq. 15-17;
- ``ddpg``: ``control`` (N, 2), the tanh action vector before Eq. 19;
- ``ppo``, ``dqn``: ``scores`` (N, 5), one per move in Table 1 order (PPO's logits, DQN's
  Q-values); the move is the highest, the first on ties, as their noise-free policies play.

Beside the graph go ``<graph>.json``, the sidecar (``sidecar``: algo, obs_dim, layout,
stay_norm, heads, outputs and the scenario fields the observation depends on), and
``runtime.RUNTIME_FILE``, a copy of the numpy-only ``runtime`` module that reads it.
"""

from __future__ import annotations

import shutil
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from ..algos.common.nets import MultiHeadActor
from ..algos.run_config import RunConfig, config_from_dict
from ..algos.runs import load_run_learner
from ..files import atomic_path, atomic_write_json, json_text
from ..observe import observation_layout
from . import runtime

FORMATS = ("onnx", "torchscript")
RUNTIME_FILE = "pe_policy_runtime.py"
"""The name the numpy-only runtime module is copied under, beside the exported graph."""
ONNX_OPSET = 18


class _MultiHeadGraph(nn.Module):
    """Multi-Head DDPG's actor with its role weights as a second output."""

    def __init__(self, actor: MultiHeadActor):
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        weights = self.actor.role_weights(obs)
        # The sum of MultiHeadActor.forward, term for term, so Eq. 19 sees the same floats.
        control = (weights.unsqueeze(-1) * self.actor.head_forces(obs)).sum(dim=-2)
        return control, weights


@dataclass(frozen=True)
class Exported:
    """What ``export_policy`` wrote: the graph, its sidecar and the runtime module."""

    graph: Path
    sidecar: Path
    runtime: Path
    meta: dict[str, Any]


def sidecar_path(graph: str | Path) -> Path:
    """The JSON sidecar of an exported graph: ``<graph>.json``."""
    graph = Path(graph)
    return graph.with_name(graph.name + ".json")


def policy_graph(run: str | Path, which: str = "best") -> tuple[nn.Module, dict[str, Any]]:
    """The module to export of a run directory or checkpoint, and its sidecar data."""
    learner, content = load_run_learner(run, which)
    policy = learner.policy()
    spec = learner.spec
    algo = content["algo"]
    heads: list[str] | None = None
    if algo == "mhddpg":
        module: nn.Module = _MultiHeadGraph(policy.actor)
        heads = list(policy.actor.head_names)
        outputs, action = ["control", "weights"], "eq19"
    elif algo == "ddpg":
        module, outputs, action = policy.actor, ["control"], "eq19"
    elif algo in ("ppo", "dqn"):
        module, outputs, action = policy.net, ["scores"], "argmax"
    else:
        raise ValueError(f"algo: export supports mhddpg, ddpg, ppo and dqn, the run "
                         f"{content['path']!r} is {algo!r}")
    scenario = learner_scenario(content)
    layout = observation_layout(spec.memory, spec.extra_forces, spec.history)
    meta = {
        "runtime_version": runtime.RUNTIME_VERSION,
        "algo": algo,
        "source": content["path"],
        "obs_dim": spec.obs_dim,
        "layout": {name: [s.start, s.stop] for name, s in layout.items()},
        "inputs": ["obs"],
        "outputs": outputs,
        "action": action,
        "heads": heads,
        "stay_norm": spec.stay_norm,
        "scenario": {"width": scenario["width"], "height": scenario["height"],
                     "r_s": scenario["r_s"], "r_rep": scenario["r_rep"],
                     "memory": spec.memory, "extra_forces": list(spec.extra_forces),
                     "history": spec.history, "dead_reckoning": spec.dead_reckoning,
                     "stay_norm": spec.stay_norm},
    }
    return module.eval(), meta


def learner_scenario(content: dict[str, Any]) -> dict[str, Any]:
    """The fields of the scenario a checkpoint's run trained on."""
    run = config_from_dict(RunConfig, content["run_config"], "run_config")
    sc = run.scenario_value()
    return {"width": sc.width, "height": sc.height, "r_s": sc.r_s, "r_rep": sc.r_rep}


def _write_onnx(module: nn.Module, example: torch.Tensor, meta: dict[str, Any], path: Path
                ) -> None:
    try:
        import onnx
    except ImportError as err:
        raise ValueError("--format onnx needs the onnx package: pip install "
                         "'pe-mujoco[export]'") from err
    outputs = meta["outputs"]
    # The TorchScript-based exporter: these actors are plain MLPs and slices, which it
    # writes in a tenth of a second where the dynamo exporter takes seconds.
    dynamic = {name: {0: "n"} for name in ("obs", *outputs)}
    with atomic_path(path) as tmp:
        torch.onnx.export(module, (example,), str(tmp), input_names=["obs"],
                          output_names=outputs, dynamic_axes=dynamic,
                          opset_version=ONNX_OPSET, dynamo=False)
        model = onnx.load(str(tmp))
        # The sidecar travels inside the graph too, for tools that see only the file.
        onnx.helper.set_model_props(model, {"pe_mujoco": json_text(meta)})
        onnx.checker.check_model(model)
        onnx.save(model, str(tmp))


def _write_torchscript(module: nn.Module, example: torch.Tensor, path: Path) -> None:
    with atomic_path(path) as tmp:
        torch.jit.save(torch.jit.trace(module, example, check_trace=False), str(tmp))


def export_policy(run: str | Path, fmt: str, out: str | Path, which: str = "best"
                  ) -> Exported:
    """Write the actor of ``run`` (a run directory, its ``best.pt`` or any checkpoint) as
    ``fmt`` (``onnx`` or ``torchscript``) to ``out``, its sidecar beside it and the runtime
    module into the same folder."""
    if fmt not in FORMATS:
        raise ValueError(f"--format must be one of {list(FORMATS)}, got {fmt!r}")
    out = Path(out)
    module, meta = policy_graph(run, which)
    meta["format"] = fmt
    # Two rows, so no exporter can fold N into a constant of 1.
    example = torch.zeros((2, meta["obs_dim"]), dtype=torch.float32)
    # torch 2.13 marks the TorchScript-based ONNX exporter and torch.jit deprecated; the
    # torch pin of pyproject.toml (< 2.14) keeps both, and a user of the command cannot act
    # on the warnings.
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        if fmt == "onnx":
            _write_onnx(module, example, meta, out)
        else:
            _write_torchscript(module, example, out)
    sidecar = sidecar_path(out)
    atomic_write_json(sidecar, meta)
    target = out.parent / RUNTIME_FILE
    with atomic_path(target) as tmp:
        shutil.copyfile(runtime.__file__, tmp)
    return Exported(out, sidecar, target, meta)
