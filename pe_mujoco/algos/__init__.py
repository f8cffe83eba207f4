"""Learning algorithms (DESIGN §6): one module each, one registry, trained by ``trainer``.

``ALGORITHMS`` maps a name to ``(module, learner class, config class)``; modules are imported
only when used (torch loads slowly). ``make_policy`` (module ``runs``) turns a heuristic name,
a run directory or any checkpoint file into a noise-free ``Policy`` for ``pe-mujoco
evaluate`` / ``render`` / ``trace``.
"""

from __future__ import annotations

from typing import Any

from .registry import ALGORITHMS

__all__ = ["ALGORITHMS", "load_run_learner", "load_run_policy", "make_policy"]


def __getattr__(name: str) -> Any:
    # Run loading imports torch; keep ``import pe_mujoco.algos`` light.
    if name in ("load_run_learner", "load_run_policy", "make_policy", "POLICY_FILES"):
        from . import runs

        return getattr(runs, name)
    raise AttributeError(f"module 'pe_mujoco.algos' has no attribute {name!r}")
