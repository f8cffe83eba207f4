"""Statistics of the report: scipy for the tests, rliable's metrics for the aggregates.

- ``seed_summary``: mean, sample standard deviation and the t-based 95 % interval of the
  mean over seeds; ``wilson``: the binomial 95 % interval of a heuristic's episodes;
- ``compare``: Welch's t-test (scipy) of the reference's seeds against another learner's
  seeds, or against a heuristic's per-episode 0/1 outcomes, with Holm's step-down
  correction over the family of comparisons;
- ``select``: a choice made on the validation seeds, reported on the evaluation seeds;
- ``bootstrap_mean``: the bootstrap 95 % interval of a mean over seeds (the aggregates'
  resampling and percentile interval, one task);
- ``aggregate``: rliable's interquartile mean with stratified-bootstrap 95 % intervals,
  probability of improvement, and score distributions (performance profiles), with a
  fixed bootstrap seed so that a report is reproducible to the byte. The bootstrap is
  rliable's (its draws from numpy's global RNG, arch's percentile intervals) vectorised
  over the replicates; ``tests/test_report.py`` holds it equal to rliable's, float for
  float.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from ..evaluation.episodes import wilson_interval

BOOTSTRAP_REPS = 2000
# Fewer replicates for the probability of improvement and the profiles than for the IQM:
# the counts every committed report was built with, so a rebuild gives its numbers.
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


@dataclass(frozen=True)
class Episodes:
    """A heuristic's outcome: ``successes`` of ``episodes`` independent episodes."""

    successes: int
    episodes: int

    @classmethod
    def of(cls, rate: float, episodes: int) -> Episodes:
        return cls(round(rate * episodes), episodes)


def wilson(e: Episodes) -> tuple[float, float]:
    """Wilson's 95 % score interval of a success rate over independent episodes (the
    evaluator's own, so a report and ``pe-mujoco evaluate`` print the same interval)."""
    return wilson_interval(e.successes, e.episodes)


def welch_episodes(a: Sequence[float], e: Episodes) -> float | None:
    """Two-sided p-value of Welch's t-test of per-seed rates ``a`` against a heuristic's
    per-episode 0/1 outcomes: the heuristic's rate carries its binomial uncertainty instead
    of being taken as exact."""
    a = np.asarray(a, np.float64)
    if len(a) < 2 or e.episodes < 2:
        return None
    p = e.successes / e.episodes
    sd = math.sqrt(p * (1 - p) * e.episodes / (e.episodes - 1))
    if a.std() == 0 and sd == 0:
        return 1.0 if a[0] == p else 0.0
    return float(stats.ttest_ind_from_stats(a.mean(), a.std(ddof=1), len(a), p, sd,
                                            e.episodes, equal_var=False).pvalue)


def select(validation: dict[str, Sequence[float]], evaluation: dict[str, Sequence[float]]
           ) -> dict[str, Any]:
    """Choose on validation, report on evaluation: the configuration with the highest mean
    over its validation seeds (20000+i; the first listed on a tie), and its statistics on
    both seed sets. The evaluation seeds (10000+i) never enter the choice, so the reported
    number is not the winner of a search over them."""
    chosen = max(validation, key=lambda k: float(np.mean(validation[k])))
    return {"chosen": chosen, "validation": seed_summary(validation[chosen]),
            "evaluation": seed_summary(evaluation[chosen])}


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


def compare(reference: Sequence[float], others: dict[str, Sequence[float] | Episodes]
            ) -> dict[str, dict[str, float | None]]:
    """``reference`` (per-seed values) against each of ``others`` (per-seed values, or a
    heuristic's episodes): raw and Holm-adjusted p-values."""
    names = list(others)
    raw = [welch_episodes(reference, others[n]) if isinstance(others[n], Episodes)
           else welch(reference, others[n]) for n in names]
    adjusted = holm(raw)
    return {n: {"p": raw[i], "p_holm": adjusted[i]} for i, n in enumerate(names)}


@contextmanager
def _seeded_global_numpy() -> Iterator[None]:
    """rliable's stratified bootstrap draws from numpy's global RNG, and so does ours (the
    same draws in the same order): seed it for the call and give the caller's state back."""
    saved = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        yield
    finally:
        np.random.set_state(saved)


def _percentile_interval(results: np.ndarray) -> np.ndarray:
    """(2, k) lower and upper bounds of ``results`` (reps, k), as arch's percentile
    ``conf_int`` computes them (the same alpha arithmetic, one column at a time)."""
    alpha = (1.0 - 0.95) / 2
    q = [100 * alpha, 100 * (1.0 - alpha)]
    return np.array([np.percentile(results[:, i], q) for i in range(results.shape[1])]).T


def _resample(scores: np.ndarray, reps: int) -> np.ndarray:
    """(reps, runs, tasks) stratified resamples: runs drawn with replacement within each
    task. One draw of every replicate's indices consumes the global RNG exactly as rliable's
    draw per replicate does (a bounded integer draw is a plain stream of the generator)."""
    runs, tasks = scores.shape
    return scores[np.random.choice(runs, (reps, runs, tasks)), np.arange(tasks)]


def iqm(samples: np.ndarray) -> np.ndarray:
    """Interquartile mean of each (runs, tasks) matrix of ``samples`` (..., runs, tasks):
    scipy's ``trim_mean(x, 0.25, axis=None)``, the same partition and the same sum."""
    flat = samples.reshape(*samples.shape[:-2], -1)
    n = flat.shape[-1]
    low = int(0.25 * n)
    part = np.partition(flat, (low, n - low - 1), axis=-1)[..., low:n - low]
    return part.mean(axis=-1)


def score_distributions(samples: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Share of scores above each tau, per (runs, tasks) matrix of ``samples``
    (..., len(taus))."""
    above = samples[..., None, :, :] > taus[:, None, None]
    return above.mean(axis=(-2, -1))


def improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) averaged over tasks, per pair of matrices of ``x`` (..., runs_x, tasks) and
    ``y`` (..., runs_y, tasks): the Mann-Whitney U of X over Y (ties count one half) over
    runs_x * runs_y, as rliable's ``probability_of_improvement``. U is a sum of halves, so
    it is exact, and so is every sum that leads to it."""
    xi, yj = x[..., :, None, :], y[..., None, :, :]
    u = (xi > yj).sum(axis=(-3, -2)) + 0.5 * (xi == yj).sum(axis=(-3, -2))
    per_task = u / (x.shape[-2] * y.shape[-2])
    return per_task.mean(axis=-1)


def _paired_resamples(x: np.ndarray, y: np.ndarray, reps: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Independent stratified resamples of ``x`` and ``y``, drawn in rliable's order: per
    replicate x's indices, then y's."""
    (nx, tasks), ny = x.shape, y.shape[0]
    cols = np.arange(tasks)
    if nx == ny:  # one bound: every replicate's two draws in one call
        idx = np.random.choice(nx, (reps, 2, nx, tasks))
        return x[idx[:, 0], cols], y[idx[:, 1], cols]
    ix, iy = zip(*[(np.random.choice(nx, (nx, tasks)), np.random.choice(ny, (ny, tasks)))
                   for _ in range(reps)], strict=True)
    return x[np.array(ix), cols], y[np.array(iy), cols]


def bootstrap_mean(values: Sequence[float]) -> tuple[float, float] | None:
    """The 95 % percentile interval of the mean of per-seed ``values`` over
    ``BOOTSTRAP_REPS`` resamples of the seeds (with replacement), drawn as ``aggregate``
    draws them with its fixed seed; None with fewer than two values."""
    x = np.asarray(values, np.float64)
    if len(x) < 2:
        return None
    with _seeded_global_numpy():
        means = _resample(x[:, None], BOOTSTRAP_REPS).mean(axis=(1, 2))
    lo, hi = _percentile_interval(means[:, None])[:, 0]
    return float(lo), float(hi)


def aggregate(scores: dict[str, np.ndarray], reference: str | None = None) -> dict[str, Any]:
    """IQM and its interval, the probability that ``reference`` improves on each other name,
    and score distributions of ``scores`` (name -> (runs, tasks) matrix): rliable's
    stratified bootstrap with percentile intervals, vectorised over the replicates, with
    rliable's draws and rliable's numbers."""
    with _seeded_global_numpy():
        return _aggregate(scores, reference)


def _aggregate(scores: dict[str, np.ndarray], reference: str | None) -> dict[str, Any]:
    scores = {k: np.asarray(v, np.float64) for k, v in scores.items()}
    out: dict[str, Any] = {"iqm": {}, "iqm_ci95": {}}
    for k, v in scores.items():
        out["iqm"][k] = float(iqm(v))
        lo, hi = _percentile_interval(iqm(_resample(v, BOOTSTRAP_REPS))[:, None])[:, 0]
        out["iqm_ci95"][k] = (float(lo), float(hi))
    out["taus"] = PROFILE_TAUS.tolist()
    out["profile"] = {k: score_distributions(v, PROFILE_TAUS).tolist()
                      for k, v in scores.items()}
    out["profile_ci95"] = {
        k: _percentile_interval(score_distributions(_resample(v, PROFILE_REPS),
                                                    PROFILE_TAUS)).tolist()
        for k, v in scores.items()}
    if reference is not None and reference in scores:
        others = [k for k in scores if k != reference]
        if others:
            ref = scores[reference]
            out["poi"], out["poi_ci95"] = {}, {}
            for k in others:
                out["poi"][k] = float(improvement(ref, scores[k]))
                x, y = _paired_resamples(ref, scores[k], POI_REPS)
                lo, hi = _percentile_interval(improvement(x, y)[:, None])[:, 0]
                out["poi_ci95"][k] = (float(lo), float(hi))
    return out
