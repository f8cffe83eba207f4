"""Fine-tuning (DESIGN §6, ``RunConfig.init_from``): a training that starts from another
run's networks.

What is taken over: every network of the learner (Multi-Head DDPG and DDPG: actor, critic
and both targets; PPO: actor and critic; DQN: the Q-network and its target), from the
source run's ``best.pt`` (or the checkpoint file given). What starts afresh: the optimiser
states, the replay buffer or rollout, the exploration noise and every random stream (all
seeded by the new run's seed), and the update counters. No learner keeps an observation
normaliser, so there is none to take over. The init happens once, before the first
episode; a resumed run loads its own checkpoint instead.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from torch import nn

from ..config import ConfigError
from .checkpoint import load_checkpoint, policy_file
from .common.config import AlgoConfig
from .common.learner import EnvSpec

# What sizes or shapes the networks: the fields of the EnvSpec and of the algorithm config
# that must match between the source and the new run.
SPEC_FIELDS = ("obs_dim", "state_dim", "n_pursuers", "n_actions", "memory", "extra_forces")
CONFIG_FIELDS = ("hidden", "heads")


def read_source(path: str) -> tuple[Path, dict[str, Any]]:
    """The checkpoint file ``--init-from`` names (a run directory: its ``best.pt``, else
    ``final.pt``, else ``checkpoint.pt``) and its content."""
    try:
        file = policy_file(Path(path))
    except FileNotFoundError as err:
        raise ConfigError(f"--init-from {path}: {err}") from None
    return file, load_checkpoint(file, kinds=("policy", "training"))


def lineage(path: str, file: Path, content: dict[str, Any]) -> dict[str, Any]:
    """What a fine-tuned run records of its source: the path as given, the file read, its
    run's algorithm, backend and options, scenario, and the episode of its weights."""
    run = content["run_config"]
    episode = content.get("episode", content.get("counters", {}).get("episodes"))
    return {"path": path, "file": str(file), "algo": content["algo"],
            "backend": run.get("backend", "grid"),
            "backend_options": dict(run.get("backend_options", {})),
            "scenario": run["scenario"],
            "scenario_overrides": dict(run.get("scenario_overrides", {})),
            "episode": int(episode), "init_from": content.get("init_from")}


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def architecture_differences(content: dict[str, Any], algo: str, spec: EnvSpec,
                             algo_cfg: AlgoConfig) -> list[str]:
    """How the source's networks differ from the new run's (``"obs_dim 37 vs 45"``: the
    source's value first); empty when they match."""
    if content["algo"] != algo:
        return [f"algo {content['algo']} vs {algo}"]
    diffs = []
    saved_spec, fresh_spec = content.get("spec", {}), asdict(spec)
    for name in SPEC_FIELDS:
        if name in saved_spec and _plain(saved_spec[name]) != _plain(fresh_spec[name]):
            diffs.append(f"{name} {_plain(saved_spec[name])!r} vs {_plain(fresh_spec[name])!r}")
    fresh_cfg = asdict(algo_cfg)
    for name in CONFIG_FIELDS:
        theirs, ours = _plain(content["algo_config"].get(name)), _plain(fresh_cfg.get(name))
        if name in fresh_cfg and theirs != ours:
            diffs.append(f"{name} {theirs!r} vs {ours!r}")
    return diffs


def networks(learner: Any) -> list[str]:
    """The parts of ``learner`` that are networks (the rest is optimisers, buffer, RNGs)."""
    return [p for p in learner.persistent if isinstance(getattr(learner, p), nn.Module)]


def init_from(learner: Any, path: str, algo: str, spec: EnvSpec, algo_cfg: AlgoConfig
              ) -> dict[str, Any]:
    """Load the networks of the run ``path`` into ``learner``; return the lineage. Any
    difference of architecture is a ConfigError that names it."""
    file, content = read_source(path)
    diffs = architecture_differences(content, algo, spec, algo_cfg)
    if diffs:
        raise ConfigError(f"--init-from {path}: its networks do not fit this run "
                          f"({'; '.join(diffs)}; source first); the algorithm, observation "
                          f"layout, agents and network sizes must match")
    saved = content["learner"]
    for part in networks(learner):
        net = getattr(learner, part)
        fresh = net.state_dict()
        theirs = saved.get(part, {})
        shapes = [f"{part}.{k} {tuple(theirs[k].shape) if k in theirs else 'missing'} vs "
                  f"{tuple(v.shape)}" for k, v in fresh.items()
                  if k not in theirs or tuple(theirs[k].shape) != tuple(v.shape)]
        if shapes:
            raise ConfigError(f"--init-from {path}: its networks do not fit this run "
                              f"({'; '.join(shapes)}; source first)")
        net.load_state_dict(theirs)
    return lineage(path, file, content)
