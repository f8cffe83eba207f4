"""What every ``pe-mujoco bench`` benchmark prints the same way: the header naming the
machine's cores and load, and the goal table.

A goal stated as a ratio of two figures measured in the same run (ours against PettingZoo's,
the backend against a bare ``mj_step`` loop) is judged met or missed; other processes slow
both sides alike. An absolute figure (steps/s, seconds) is only this machine's, now: on a
loaded machine it falls with the load, so it is reported as reached or not here and now,
never as a missed goal.
"""

from __future__ import annotations

import os
import sys
from typing import Any, TextIO

from ..commands.output import format_table
from ..config import make_scenario

# How a goal is judged: "ratio" goals compare two figures of the same run, "count" goals a
# machine-independent tally (warnings, shared cells) with its bound, both judged; "absolute"
# ones compare one figure with a fixed target, this machine's now.
GOAL_KINDS = ("ratio", "count", "absolute")
KIND_TEXT = {"ratio": "ratio, same run", "count": "count", "absolute": "absolute"}


def machine_now() -> dict[str, Any]:
    """Cores and load average (1, 5, 15 min) of this machine now; load None if unknown."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"cores": os.cpu_count(), "load_average": None if load is None else list(load)}


def machine_header(what: str, machine: dict[str, Any]) -> str:
    """The first lines of every benchmark: the machine's cores and load as the run starts."""
    cores, load = machine["cores"], machine["load_average"]
    if load is None:
        busy, load_text = False, "load average unknown"
    else:
        busy = cores is not None and load[0] >= cores
        load_text = f"load average {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} (1, 5, 15 min)"
    lines = [f"pe-mujoco bench {what} on this machine, now: {load_text} on {cores} cores",
             "goals that are ratios of two figures of this run are judged; absolute "
             "figures are this machine's, now"]
    if busy:
        lines.append("the cores are busy with other processes: absolute figures are lower "
                     "than on an idle machine")
    return "\n".join(lines)


def start_bench(what: str, json_to: str | None) -> tuple[dict[str, Any], TextIO]:
    """The machine now and the stream the tables go to, its header printed there first:
    stderr when the JSON goes to stdout (``--json -``), so stdout holds only the JSON."""
    out = sys.stderr if json_to == "-" else sys.stdout
    machine = machine_now()
    print(machine_header(what, machine) + "\n", file=out, flush=True)
    return machine, out


def scenario_names(text: str) -> list[str]:
    """The presets of a comma-separated ``--scenarios``; an unknown one fails here, before
    any timing."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    for name in names:
        make_scenario(name)
    return names


def goal(name: str, value: float, target: float, unit: str, kind: str,
         at_most: bool = False) -> dict[str, Any]:
    """One goal row: ``value`` against ``target`` (``<=`` when ``at_most``, else ``>=``)."""
    if kind not in GOAL_KINDS:
        raise ValueError(f"goal kind must be one of {GOAL_KINDS}, got {kind!r}")
    met = value <= target if at_most else value >= target
    return {"goal": name, "value": value, "target": target, "unit": unit, "kind": kind,
            "at_most": at_most, "met": bool(met)}


def verdict(row: dict[str, Any]) -> str:
    """``met``/``missed`` for a ratio goal; an absolute one is qualified as here and now."""
    if row["kind"] != "absolute":
        return "met" if row["met"] else "missed"
    return ("reached" if row["met"] else "not reached") + " (this machine, now)"


def with_unit(value: float, unit: str) -> str:
    if unit == "x":
        return f"{value:.2f}x" if value < 10 else f"{value:.1f}x"
    if unit in ("s", "min"):
        return f"{value:.2f} {unit}"
    if unit == "cell":
        return f"{value:.3f} cell"
    if not unit:
        return f"{value:,.0f}"
    return f"{value:,.0f} {unit}" if value >= 100 else f"{value:,.1f} {unit}"


def goal_table(rows: list[dict[str, Any]]) -> str:
    return format_table(
        ["goal", "measured", "target", "kind", "verdict"],
        [[r["goal"], with_unit(r["value"], r["unit"]),
          ("<= " if r["at_most"] else ">= ") + with_unit(r["target"], r["unit"]),
          KIND_TEXT[r["kind"]], verdict(r)]
         for r in rows])
