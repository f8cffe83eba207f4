"""Trained runs as policies: a run directory or any checkpoint file, loaded by its content.

A checkpoint records its kind (``policy`` for ``best.pt`` / ``final.pt``, ``training`` for the
resumable ``checkpoint.pt``) and its algorithm, so a file loads whatever its name; a training
checkpoint loads as the policy of its current weights (its replay buffer is dropped).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import Scenario, make_scenario
from ..policies import HEURISTICS, Policy, make_heuristic
from .checkpoint import POLICY_FILES, CheckpointError, load_checkpoint, policy_file
from .common.learner import EnvSpec
from .run_config import RunConfig, config_from_dict
from .trainer import env_spec, resolve_algorithm

DEFAULT_STAY_NORM = Scenario().stay_norm


def has_policy(run_dir: Path, which: str = "best") -> bool:
    """Whether the run directory holds a file the ``which`` policy loads from."""
    return any((run_dir / name).is_file() for name in POLICY_FILES[which])


def training_record(path: str | Path) -> dict[str, Any] | None:
    """The ``config.json`` of the run a directory or checkpoint file belongs to (what it was
    trained on), or None when there is none (a heuristic's name, a lone file)."""
    import json

    p = Path(path)
    config = (p if p.is_dir() else p.parent) / "config.json"
    if not p.exists() or not config.is_file():
        return None
    return json.loads(config.read_text())


def load_run_learner(path: str | Path, which: str = "best") -> tuple[Any, dict[str, Any]]:
    """Rebuild the learner of a run directory (``which`` picks its file) or of one checkpoint
    file of either kind. Returns ``(learner, content)``; the replay buffer stays empty.
    Loads only with ``torch.load(weights_only=True)``."""
    file = policy_file(Path(path), which)
    content = load_checkpoint(file, kinds=("policy", "training"))
    try:
        run = config_from_dict(RunConfig, content["run_config"], f"{file}: run_config")
        learner_cls, cfg_cls = resolve_algorithm(content["algo"])
        cfg = config_from_dict(cfg_cls, content["algo_config"], f"{file}: algo_config")
        spec = EnvSpec(**content["spec"]) if "spec" in content else env_spec(run)
        learner = learner_cls(cfg, spec, run.seed)
        state = learner.state_dict()
        state.update({k: v for k, v in content["learner"].items() if k != "buffer"})
        learner.load_state_dict(state)
    except (KeyError, ValueError, RuntimeError, TypeError) as err:
        raise CheckpointError(f"{str(file)!r} does not hold a loadable "
                              f"{content.get('algo', '?')} policy: {err}") from err
    content["path"] = str(file)
    return learner, content


def load_run_policy(path: str | Path, scenario: Scenario | None = None,
                    which: str = "best") -> Any:
    """The noise-free policy of a run directory (``best.pt`` by validation success, else
    ``final.pt``, else ``checkpoint.pt``) or of one checkpoint file (the observation layout
    does not depend on the number of agents, so a policy trained with 10 pursuers runs with
    15). Eq. 19 runs with the ``stay_norm`` the policy was trained with, unless ``scenario``
    sets one other than the default: a policy whose ``hold`` head needs a raised
    ``stay_norm`` keeps it on every preset."""
    learner, content = load_run_learner(path, which)
    policy = learner.policy()
    if scenario is not None and hasattr(policy, "stay_norm"):
        chosen = scenario.stay_norm
        if chosen != DEFAULT_STAY_NORM:
            policy.stay_norm = chosen
    file = Path(content["path"])
    policy.name = f"{content['algo']}:{file.parent.name}/{file.name}"
    return policy


def make_policy(spec: str | Path, scenario: str | Scenario | dict | None = "paper",
                seed: int = 0) -> Policy:
    """A heuristic by name (``pursuit-only``, ``equal-weights``, ``random`` or ``encircle``,
    the last two seeded by ``seed``), a trained run directory (its ``best.pt``) or any
    checkpoint file."""
    scenario = make_scenario(scenario)
    if isinstance(spec, str) and spec in HEURISTICS:
        return make_heuristic(spec, scenario, seed)
    if not isinstance(spec, (str, Path)):
        raise ValueError(f"policy must be one of {list(HEURISTICS)}, a run directory or a "
                         f"checkpoint file, got {spec!r}")
    if not Path(spec).exists():
        raise ValueError(f"unknown policy {str(spec)!r}: not a heuristic {list(HEURISTICS)}, "
                         f"a run directory or a checkpoint file")
    return load_run_policy(spec, scenario)
