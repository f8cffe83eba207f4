"""Policies: heuristic references (DESIGN §6) and trained runs, behind one ``Policy`` protocol."""

from __future__ import annotations

import importlib
from pathlib import Path

from ..config import Scenario, make_scenario
from .base import Policy
from .heuristics import HEURISTICS, FixedWeightsPolicy, RandomPolicy, equal_weights, pursuit_only

__all__ = ["HEURISTICS", "FixedWeightsPolicy", "Policy", "RandomPolicy", "equal_weights",
           "make_policy", "pursuit_only"]


# Policy files of a run directory -> the ``which`` of ``load_run_policy``.
RUN_FILES = {"best.pt": "best", "final.pt": "final"}


def make_policy(spec: str | Path, scenario: str | Scenario | dict | None = "paper",
                seed: int = 0) -> Policy:
    """A heuristic by name (``pursuit-only``, ``equal-weights``, ``random``) or a trained run.

    A spec that is not a heuristic name is read as the path of a trained run directory (its
    ``best.pt``) or of one policy file in it (``RUN_DIR/final.pt``, ``RUN_DIR/best.pt``) and
    loaded by ``pe_mujoco.algos.load_run_policy``. ``seed`` seeds ``random``.
    """
    sc = make_scenario(scenario)
    if spec == "pursuit-only":
        return pursuit_only(sc.stay_norm)
    if spec == "equal-weights":
        return equal_weights(sc.stay_norm)
    if spec == "random":
        return RandomPolicy(seed)
    if not isinstance(spec, (str, Path)):
        raise ValueError(f"policy must be one of {list(HEURISTICS)} or a run directory, "
                         f"got {spec!r}")
    path = Path(spec)
    which = "best"
    if path.is_file() and path.name in RUN_FILES:
        path, which = path.parent, RUN_FILES[path.name]
    if not path.is_dir():
        raise ValueError(f"unknown policy {str(spec)!r}: not a heuristic {list(HEURISTICS)} "
                         f"and not a run directory")
    try:
        algos = importlib.import_module("pe_mujoco.algos")
        load_run_policy = algos.load_run_policy
    except (ImportError, AttributeError) as err:
        raise ValueError(f"cannot load trained run {str(path)!r}: pe_mujoco.algos."
                         f"load_run_policy is not available ({err})") from err
    return load_run_policy(path, sc, which=which)
