"""What each candidate's trainings saw, from their logs (``training.json``): whether a
training episode ever succeeded, how early, and how the training return moved.

A learner that scores 0 % can fail in two ways the evaluation cannot tell apart: it never
met a success while training (an exploration failure: no reward signal to learn from), or
it met successes and did not learn to repeat them. This table says which, per candidate.
"""

from __future__ import annotations

from statistics import median
from typing import Any

import numpy as np

from .data import Study, entry_of

WINDOW = 100  # episodes at each end of a training for the return's first / last means


def run_signals(training: dict[str, Any]) -> dict[str, Any]:
    """One run: its first successful training episode (1-based, None: never), the share of
    successful training episodes, and the mean return of the first and last ``WINDOW``."""
    success = np.asarray(training["success"], bool)
    returns = np.asarray(training["return"], float)
    hits = np.flatnonzero(success)
    k = min(WINDOW, len(returns))
    return {"first_success": int(hits[0]) + 1 if hits.size else None,
            "success_share": float(success.mean()) if success.size else None,
            "return_first": float(returns[:k].mean()) if k else None,
            "return_last": float(returns[-k:].mean()) if k else None}


def training_signals(study: Study, scenario: str, entries: list[str]) -> dict[str, Any]:
    """Per entry of ``entries`` trained on ``scenario``: its seeds, the seeds with a
    successful training episode, the median first success among those, and the means over
    seeds of the success share and of the first / last returns."""
    out = {}
    for entry in entries:
        runs = sorted((t for t in study.training.values()
                       if entry_of(t) == entry and t["scenario"] == scenario),
                      key=lambda t: t["seed"])
        signals = [run_signals(t) for t in runs]
        firsts = [s["first_success"] for s in signals if s["first_success"] is not None]
        out[entry] = {"seeds": len(runs), "seeds_with_success": len(firsts),
                      "first_success_median": median(firsts) if firsts else None,
                      **{key: _mean(signals, key)
                         for key in ("success_share", "return_first", "return_last")}}
    return out


def _mean(signals: list[dict[str, Any]], key: str) -> float | None:
    values = [s[key] for s in signals if s[key] is not None]
    return float(np.mean(values)) if values else None


def training_signals_markdown(signals: dict[str, Any], names: dict[str, str]) -> list[str]:
    """The table of ``training_signals`` for a report section."""
    def num(x: float | None, fmt: str) -> str:
        return "–" if x is None else format(x, fmt)

    lines = ["| candidate | seeds | seeds with a training success | first success "
             "(median episode) | successful training episodes % | return, first / last "
             f"{WINDOW} episodes |", "|---|---|---|---|---|---|"]
    for entry, s in signals.items():
        share = None if s["success_share"] is None else 100 * s["success_share"]
        lines.append(f"| {names.get(entry, entry)} | {s['seeds']} | {s['seeds_with_success']} "
                     f"| {num(s['first_success_median'], 'g')} | {num(share, '.1f')} | "
                     f"{num(s['return_first'], '.2f')} / {num(s['return_last'], '.2f')} |")
    lines += ["", "From the training logs of the selection seeds: a candidate with no training "
                  "success never met the reward it is scored on (an exploration failure); one "
                  "with successes that still scores low met it and did not learn to repeat "
                  "it.", ""]
    return lines
