"""Statistics of the report: scipy for the tests, rliable for the aggregate metrics.

- ``seed_summary``: mean, sample standard deviation and the t-based 95 % interval of the
  mean over seeds;
- ``compare``: Welch's t-test (scipy) of Multi-Head DDPG's seeds against another learner's,
  or a one-sample t-test against a deterministic heuristic's single value, with Holm's
  step-down correction over the family of comparisons;
- ``aggregate``: rliable's interquartile mean with stratified-bootstrap 95 % intervals,
  probability of improvement, and score distributions (performance profiles), all with a
  fixed bootstrap seed so that a report is reproducible to the byte.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from scipy import stats

BOOTSTRAP_REPS = 2000
# The probability of improvement runs a Mann-Whitney test per task and replicate, and the
# profiles a threshold sweep: fewer replicates keep a report within seconds.
POI_REPS = 500
PROFILE_REPS = 500
BOOTSTRAP_SEED = 0
PROFILE_TAUS = np.linspace(0.0, 1.0, 21)


def seed_summary(values: Sequence[float]) -> dict[str, Any]:
    """``n``, ``mean``, ``std`` (ddof 1) and ``ci95`` (Student t) of per-seed values."""
    x = np.asarray(values, np.float64)
    n = len(x)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": None}
    mean = float(x.mean())
    if n == 1:
        return {"n": 1, "mean": mean, "std": 0.0, "ci95": (mean, mean)}
    std = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "ci95": (mean - half, mean + half)}


def clip_unit(interval: tuple[float, float]) -> tuple[float, float]:
    """An interval of a rate, clipped to [0, 1]."""
    return max(0.0, interval[0]), min(1.0, interval[1])


def welch(a: Sequence[float], b: Sequence[float]) -> float | None:
    """Two-sided p-value of Welch's t-test (unequal variances); None when undefined."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if len(a) < 2 or len(b) < 2:
        return None
    if a.std() == 0 and b.std() == 0:
        return 1.0 if a[0] == b[0] else 0.0
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def one_sample(a: Sequence[float], value: float) -> float | None:
    """Two-sided p-value of a one-sample t-test of ``a``'s mean against ``value``."""
    a = np.asarray(a, np.float64)
    if len(a) < 2:
        return None
    if a.std() == 0:
        return 1.0 if a[0] == value else 0.0
    return float(stats.ttest_1samp(a, value).pvalue)


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values (None entries stay None and do not count)."""
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    m = len(idx)
    order = sorted(idx, key=lambda i: pvalues[i])
    adjusted: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(pvalues[i])))
        adjusted[i] = running
    return adjusted


def compare(reference: Sequence[float], others: dict[str, Sequence[float] | float]
            ) -> dict[str, dict[str, float | None]]:
    """``reference`` (per-seed values) against each of ``others`` (per-seed values, or one
    number for a heuristic): raw and Holm-adjusted p-values."""
    names = list(others)
    raw = [welch(reference, others[n]) if isinstance(others[n], (list, tuple, np.ndarray))
           else one_sample(reference, float(others[n])) for n in names]
    adjusted = holm(raw)
    return {n: {"p": raw[i], "p_holm": adjusted[i]} for i, n in enumerate(names)}


def _rng() -> np.random.RandomState:
    return np.random.RandomState(BOOTSTRAP_SEED)


@contextmanager
def _seeded_global_numpy() -> Iterator[None]:
    """rliable's stratified bootstrap draws from numpy's global RNG: seed it for the call
    and give the caller's state back afterwards."""
    saved = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        yield
    finally:
        np.random.set_state(saved)


def aggregate(scores: dict[str, np.ndarray], reference: str | None = None) -> dict[str, Any]:
    """rliable on ``scores`` (name -> (runs, tasks) matrix): IQM and its interval, the
    probability that ``reference`` improves on each other name, and score distributions."""
    with _seeded_global_numpy():
        return _aggregate(scores, reference)


def _aggregate(scores: dict[str, np.ndarray], reference: str | None) -> dict[str, Any]:
    from rliable import library as rly
    from rliable import metrics

    iqm, iqm_ci = rly.get_interval_estimates(
        scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=BOOTSTRAP_REPS,
        random_state=_rng())
    out: dict[str, Any] = {
        "iqm": {k: float(v[0]) for k, v in iqm.items()},
        "iqm_ci95": {k: (float(v[0, 0]), float(v[1, 0])) for k, v in iqm_ci.items()},
    }
    profile, profile_ci = rly.get_interval_estimates(
        scores, lambda x: rly.score_distributions(x, PROFILE_TAUS), reps=PROFILE_REPS,
        random_state=_rng())
    out["taus"] = PROFILE_TAUS.tolist()
    out["profile"] = {k: np.asarray(v, np.float64).tolist() for k, v in profile.items()}
    out["profile_ci95"] = {k: np.asarray(v, np.float64).tolist() for k, v in profile_ci.items()}
    if reference is not None and reference in scores:
        pairs = {k: (scores[reference], v) for k, v in scores.items() if k != reference}
        if pairs:
            poi, poi_ci = rly.get_interval_estimates(
                pairs, metrics.probability_of_improvement, reps=POI_REPS,
                random_state=_rng())
            out["poi"] = {k: float(v) for k, v in poi.items()}
            out["poi_ci95"] = {k: tuple(float(x) for x in np.ravel(v)) for k, v in poi_ci.items()}
    return out
