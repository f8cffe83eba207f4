"""Where a sweep's results live, named once: ``plan()`` gives each job its output from here,
the job writes exactly that path, and the report recognises the files by these names.

Paths are relative to SWEEP_DIR; a report's ``data/`` copy keeps the part below
``results/``.
"""

from __future__ import annotations

from pathlib import Path

RESULTS = "results"
TRAINING = "training.json"
TRACE = "trace.json"
ROBUSTNESS = "robustness.json"
STRIP = "strip.json"
STRIP_PNG = "strip.png"
BEST_ROW = "best-row"
BEST_ROW_FOLDER = "transfer-"
VALIDATION = "validation"
CONFIRM_PREFIX = "confirm-"  # a [selection] group's confirmation runs: confirm-<group>-...


def training_output(run: str) -> str:
    return f"{RESULTS}/{run}/{TRAINING}"


def evaluation_output(policy_id: str, preset: str, backend: str,
                      profile: str | None = None) -> str:
    """``<preset>-<backend>.json``; an arena evaluation under a physics profile other than
    the ideal one is ``<preset>-mujoco-<profile>.json``."""
    suffix = f"-{profile}" if profile else ""
    return f"{RESULTS}/{policy_id}/{preset}-{backend}{suffix}.json"


def validation_output(run: str, preset: str) -> str:
    """A ``[selection]`` candidate's run on the validation seeds (grid)."""
    return f"{RESULTS}/{run}/{VALIDATION}-{preset}-grid.json"


def best_row_output(group: str, scenario: str) -> str:
    """The wheeled robots' evaluation of a ``[transfer]`` group's best row."""
    return f"{RESULTS}/{BEST_ROW_FOLDER}{group}/{BEST_ROW}-{scenario}.json"


def trace_output(run: str) -> str:
    return f"{RESULTS}/{run}/{TRACE}"


def roles_output(policy_id: str, kind: str, preset: str) -> str:
    """A run plays its training preset only (``roles.json``); a heuristic plays every
    training preset of the SPEC (``roles-<preset>.json``)."""
    name = "roles.json" if kind == "trained" else f"roles-{preset}.json"
    return f"{RESULTS}/{policy_id}/{name}"


def robustness_output(policy_id: str) -> str:
    return f"{RESULTS}/{policy_id}/{ROBUSTNESS}"


def strip_output() -> str:
    return f"{RESULTS}/{STRIP}"


def is_roles_file(path: Path) -> bool:
    """A run's ``roles.json`` or a heuristic's ``roles-<preset>.json``."""
    return path.name == "roles.json" or (path.name.startswith("roles-")
                                         and path.suffix == ".json")
