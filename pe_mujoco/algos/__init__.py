"""Learning algorithms (DESIGN §6): one module each, one registry, trained by ``trainer``.

``ALGORITHMS`` maps a name to ``(module, learner class, config class)``; modules are imported
only when used (torch loads slowly). ``load_run_policy`` turns a run directory into a
noise-free ``Policy`` for ``pe-mujoco evaluate`` / ``render`` / ``trace``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import Scenario, make_scenario

ALGORITHMS: dict[str, tuple[str, str, str]] = {
    "mhddpg": ("pe_mujoco.algos.mhddpg", "MultiHeadDDPG", "MHDDPGConfig"),
    "ddpg": ("pe_mujoco.algos.ddpg", "DDPG", "DDPGConfig"),
    "ppo": ("pe_mujoco.algos.ppo", "PPO", "PPOConfig"),
    "dqn": ("pe_mujoco.algos.dqn", "DQN", "DQNConfig"),
}

# Which file of a run directory a policy is loaded from, in order of preference.
POLICY_FILES = {"best": ("best.pt", "final.pt", "checkpoint.pt"),
                "final": ("final.pt", "checkpoint.pt")}

__all__ = ["ALGORITHMS", "POLICY_FILES", "load_run_learner", "load_run_policy"]


def _policy_file(run_dir: Path, which: str) -> Path:
    if which not in POLICY_FILES:
        raise ValueError(f"which must be one of {list(POLICY_FILES)}, got {which!r}")
    for name in POLICY_FILES[which]:
        if (run_dir / name).is_file():
            return run_dir / name
    raise FileNotFoundError(f"{str(run_dir)!r} holds no trained policy (looked for "
                            f"{', '.join(POLICY_FILES[which])})")


def load_run_learner(run_dir: str | Path, which: str = "best") -> tuple[Any, dict[str, Any]]:
    """Rebuild the learner of a run from its ``best.pt`` (default) or ``final.pt``.

    Returns ``(learner, content)``; the learner's replay buffer is empty (policy files do
    not keep it). Loads only with ``torch.load(weights_only=True)``.
    """
    from .checkpoint import CheckpointError, load_checkpoint
    from .common.learner import EnvSpec
    from .run_config import RunConfig, config_from_dict
    from .trainer import resolve_algorithm

    path = _policy_file(Path(run_dir), which)
    content = load_checkpoint(path)
    try:
        run = config_from_dict(RunConfig, content["run_config"], f"{path}: run_config")
        learner_cls, cfg_cls = resolve_algorithm(content["algo"])
        cfg = config_from_dict(cfg_cls, content["algo_config"], f"{path}: algo_config")
        learner = learner_cls(cfg, EnvSpec(**content["spec"]) if "spec" in content
                              else _spec_of(run), run.seed)
        state = learner.state_dict()
        state.update({k: v for k, v in content["learner"].items() if k != "buffer"})
        learner.load_state_dict(state)
    except (KeyError, ValueError, RuntimeError, TypeError) as err:
        raise CheckpointError(f"{str(path)!r} does not hold a loadable "
                              f"{content.get('algo', '?')} policy: {err}") from err
    content["path"] = str(path)
    return learner, content


def _spec_of(run: Any) -> Any:
    from .trainer import env_spec

    return env_spec(run)


def load_run_policy(run_dir: str | Path, scenario: str | Scenario | dict | None = None,
                    which: str = "best") -> Any:
    """The noise-free policy of a trained run (``best.pt`` by validation success, else
    ``final.pt``), executed with ``scenario``'s ``stay_norm`` (the observation layout does not
    depend on the scenario, so a policy trained with 10 pursuers runs with 15).
    """
    learner, content = load_run_learner(run_dir, which)
    policy = learner.policy()
    if scenario is not None and hasattr(policy, "stay_norm"):
        policy.stay_norm = make_scenario(scenario).stay_norm
    policy.name = f"{content['algo']}:{Path(run_dir).name}/{Path(content['path']).name}"
    return policy
