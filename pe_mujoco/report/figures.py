"""The report's figures (matplotlib, Agg): learning curves, role weights, forces, profiles.

Every figure is a pure function of the ``Study`` and is saved without a timestamp or
software tag, so the same results give the same PNG bytes. A variant of the SPEC is drawn
like an algorithm, in a colour of its own and with its label. The role-weight figures read a
trace's paper weights ``alpha`` ``beta`` ``gamma`` or, for other heads, one ``w_<head>``
series per head (its force norm ``f_<head>`` where the trace has it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_path
from .data import Study, entry_of, weight_series
from .stats import (
    BOOTSTRAP_SEED,
    PROFILE_REPS,
    PROFILE_TAUS,
    score_distributions,
    seed_summary,
)

COLOURS = {"mhddpg": "tab:blue", "ddpg": "tab:orange", "ppo": "tab:green", "dqn": "tab:red",
           "pursuit-only": "0.25", "equal-weights": "0.6", "random": "0.8"}
# The variants' colours, in the SPEC's order: none of the algorithms' or heuristics'.
VARIANT_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "navy",
                   "darkgoldenrod", "teal", "crimson", "darkseagreen")
ROLE_COLOURS = {"alpha": "tab:orange", "beta": "tab:green", "gamma": "tab:purple"}
ROLE_LABELS = {"alpha": "α (pursuit)", "beta": "β (cohesion)", "gamma": "γ (separation)"}
ROLE_TICKS = {"alpha": "α", "beta": "β", "gamma": "γ"}
# Heads beyond the paper's keep the paper's colours for goal, coh and sep.
HEAD_COLOURS = {"goal": "tab:orange", "coh": "tab:green", "sep": "tab:purple",
                "flank": "tab:blue", "search": "tab:red", "hold": "0.4", "sep_p": "tab:brown",
                "herd": "tab:olive"}
NAMES = {"mhddpg": "Multi-Head DDPG", "ddpg": "DDPG", "ppo": "PPO", "dqn": "DQN"}
SMOOTH = 20  # episodes in the moving average of training returns


def colours(study: Study) -> dict[str, str]:
    """Line colour of every policy: the fixed ones, then one per variant."""
    out = dict(COLOURS)
    for i, v in enumerate(v for v in study.algos() if v in study.variants()):
        out[v] = VARIANT_COLOURS[i % len(VARIANT_COLOURS)]
    return out


def label(study: Study, policy: str) -> str:
    return study.labels().get(policy) or NAMES.get(policy, policy)


def roles(trace: dict[str, Any]) -> list[tuple[str, str, str, str | None, str]]:
    """``(key, legend, colour, force key or None, tick)`` of every weight series of a
    trace (whole or reduced): one per head (``w_<head>``), or the paper's α β γ when its
    heads are the paper's three (or it names none)."""
    out = []
    for key, force in weight_series(trace):
        if key in ROLE_LABELS:
            out.append((key, ROLE_LABELS[key], ROLE_COLOURS[key], force, ROLE_TICKS[key]))
        else:
            head = key[2:]
            out.append((key, head, HEAD_COLOURS.get(head, "0.5"), force, head))
    return out


def pyplot():
    """matplotlib's pyplot on the Agg backend, with the report's font size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 8, "svg.hashsalt": "pe-mujoco"})
    return plt


def save(fig: Any, path: Path) -> None:
    plt = pyplot()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None})
    plt.close(fig)


def _band(ax: Any, x: np.ndarray, rows: list[np.ndarray], colour: str, label: str) -> None:
    """Mean over seeds with its t-based 95 % band."""
    stack = np.vstack(rows)
    summary = [seed_summary(stack[:, i]) for i in range(stack.shape[1])]
    mean = np.array([s["mean"] for s in summary])
    low = np.array([s["ci95"][0] for s in summary])
    high = np.array([s["ci95"][1] for s in summary])
    ax.plot(x, mean, color=colour, lw=1.2, label=f"{label} (n={len(rows)})")
    ax.fill_between(x, low, high, color=colour, alpha=0.2, lw=0)


def learning_curves(study: Study, scenario: str, entries: list[str], path: Path) -> bool:
    """Fig. 6: validation success and smoothed training return against episodes, of the
    ``entries`` of ``algos`` (False, no figure, when none has trained on ``scenario``)."""
    runs_of = {a: [t for t in study.training.values()
                   if entry_of(t) == a and t["scenario"] == scenario] for a in entries}
    if not any(runs_of.values()):
        return False
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6))
    drawn = False
    colour = colours(study)
    for algo in entries:
        runs = sorted(runs_of[algo], key=lambda t: t["seed"])
        if not runs:
            continue
        drawn = True
        n_eval = min(len(t["eval_episode"]) for t in runs)
        if n_eval:
            x = np.asarray(runs[0]["eval_episode"][:n_eval])
            _band(left, x, [np.asarray(t["eval_success"][:n_eval]) for t in runs],
                  colour[algo], label(study, algo))
        n = min(len(t["return"]) for t in runs)
        k = min(SMOOTH, n)
        kernel = np.ones(k) / k
        smooth = [np.convolve(np.asarray(t["return"][:n]), kernel, mode="valid") for t in runs]
        _band(right, np.arange(k, n + 1), smooth, colour[algo], label(study, algo))
    left.set(xlabel="training episode", ylabel="validation success (100 episodes)",
             ylim=(-0.02, 1.02), title=f"validation success, {scenario}")
    right.set(xlabel="training episode", ylabel=f"team return ({SMOOTH}-episode mean)",
              title=f"training return, {scenario}")
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
    return drawn


def role_weights(trace: dict[str, Any], path: Path) -> None:
    """Fig. 7: every role weight of every pursuer over the first traced steps (a reduced
    trace's ``SHOWN_STEPS``)."""
    plt = pyplot()
    series = roles(trace)
    weights = trace["weights"]
    T, P = np.asarray(weights[series[0][0]]).shape
    fig, axes = plt.subplots(P, 1, figsize=(9, 0.75 * P + 0.8), sharex=True, squeeze=False)
    episode = np.asarray(trace["episode"])[:T]
    starts = np.flatnonzero(np.diff(episode)) + 1
    for a in range(P):
        ax = axes[a, 0]
        for key, legend, colour, _, _ in series:
            ax.plot(np.arange(T), np.asarray(weights[key])[:, a], lw=0.8,
                    color=colour, label=legend)
        for s in starts:
            ax.axvline(s, color="0.8", lw=0.5, zorder=0)
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel(f"{a}", rotation=0, labelpad=8)
        ax.tick_params(labelsize=6)
    axes[0, 0].legend(fontsize=6, ncol=min(len(series), 4), loc="upper right")
    axes[0, 0].set_title(f"role weights per pursuer, {trace['run']} (grey: new episode)")
    axes[-1, 0].set_xlabel("step")
    fig.tight_layout(h_pad=0.2)
    save(fig, path)


def weight_heatmap(trace: dict[str, Any], path: Path) -> None:
    """Fig. 8: mean role weights per pursuer, over all steps and over steps with an evader
    sensed."""
    plt = pyplot()
    series = roles(trace)
    means = trace["means"]
    panels = [("all steps", "all")]
    if trace.get("in_range_steps") is not None:
        panels.append(("evader within r_s", "in_range"))
    K = len(series)
    P = len(means[series[0][0]]["all"])
    fig, axes = plt.subplots(1, len(panels), figsize=(max(7, 2.3 * K), 0.35 * P + 1.5),
                             squeeze=False)
    for ax, (title, which) in zip(axes[0], panels, strict=True):
        mean = np.array([[np.nan if v is None else v for v in means[key][which]]
                         for key, *_ in series], np.float64).T
        im = ax.imshow(mean, vmin=0, vmax=1, cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(mean):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if v < 0.6 else "black")
        ax.set_xticks(range(K), [tick for *_, tick in series])
        ax.set_yticks(range(P))
        ax.set_ylabel("pursuer")
        ax.set_title(title)
    fig.colorbar(im, ax=axes, shrink=0.8)
    fig.suptitle(f"mean role weight per pursuer, {trace['run']}")
    save(fig, path)


def weights_vs_forces(traces: list[dict[str, Any]], path: Path) -> bool:
    """Fig. 9: how often each weight meets each magnitude of its force, pooled over the
    traced runs (the heads whose force the traces hold), as a density on a log scale; top
    row all steps, bottom row steps with an evader within r_s. False (no figure) when the
    traces hold no head's force."""
    from matplotlib.colors import LogNorm

    plt = pyplot()
    series = [r for r in roles(traces[0]) if r[3] is not None]
    if not series:
        return False
    masks = ["all"] + (["in_range"] if all(t.get("in_range_steps") is not None
                                           for t in traces) else [])
    fig, axes = plt.subplots(len(masks), len(series),
                             figsize=(10 * len(series) / 3, 2.8 * len(masks)),
                             sharey=True, squeeze=False)
    force_max = traces[0]["force_max"]
    for col, (key, legend, _, force_key, _) in enumerate(series):
        for row, which in enumerate(masks):
            counts = sum(np.asarray(t["vs_force"][key][which], np.float64) for t in traces)
            ax = axes[row, col]
            ax.imshow(np.where(counts > 0, counts, np.nan).T, origin="lower", aspect="auto",
                      extent=(0.0, force_max, 0.0, 1.0), cmap="viridis",
                      norm=LogNorm(vmin=1, vmax=max(counts.max(), 1)))
            ax.set(xlabel=f"‖{force_key.replace('f_', 'F_')}‖", ylim=(-0.05, 1.05))
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(("all steps" if row == 0 else "evader within r_s")
                              + "\nweight")
        axes[0, col].set_title(legend)
    fig.suptitle(f"role weights against force magnitudes, {len(traces)} traced runs "
                 f"(pursuer-steps per bin, log scale)")
    fig.tight_layout()
    save(fig, path)
    return True


def profile_scores(study: Study, scenario: str, policy: str) -> np.ndarray | None:
    """The (runs, presets) grid success of ``policy`` on ``scenario`` and its OOD presets
    (a heuristic: one run), or None unless every preset has the same number of runs."""
    cols = []
    for preset in study.presets_for(scenario):
        if policy in study.algos():
            cols.append(study.seeds_of(policy, scenario, preset, "grid"))
        else:
            row = study.heuristic(policy, preset, "grid")
            cols.append([] if row is None or row["success_rate"] is None
                        else [row["success_rate"]])
    if not all(cols) or len({len(c) for c in cols}) != 1:
        return None
    return np.asarray(cols, np.float64).T


def profile_band(scores: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rliable's score distribution of one policy (fraction of scores above each τ) with
    a stratified-bootstrap 95 % percentile band (runs resampled within each preset). The
    bootstrap draws from its own seeded generator for each policy, so adding a row to a
    study does not move another row's band."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    taus = np.asarray(PROFILE_TAUS)
    runs, tasks = scores.shape
    picks = rng.integers(0, runs, size=(PROFILE_REPS, runs, tasks))
    reps = score_distributions(np.take_along_axis(scores[None], picks, axis=1), taus)
    profile = score_distributions(scores, taus)
    return profile, np.percentile(reps, 2.5, axis=0), np.percentile(reps, 97.5, axis=0)


def performance_profile(study: Study, scenario: str, policies: list[str], path: Path) -> bool:
    """Score distributions (rliable's performance profile) of ``policies`` on ``scenario``
    and its OOD presets, grid: the fraction of (run, preset) scores above τ, with each
    policy's bootstrap band. False (no figure) when no policy has a score on every preset."""
    scores = {p: m for p in policies if (m := profile_scores(study, scenario, p)) is not None}
    if not scores:
        return False
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    colour_of = colours(study)
    for name, matrix in scores.items():
        profile, low, high = profile_band(matrix)
        colour = colour_of.get(name, "0.5")
        ax.plot(PROFILE_TAUS, profile, color=colour, lw=1.2, label=label(study, name))
        ax.fill_between(PROFILE_TAUS, low, high, color=colour, alpha=0.15, lw=0)
    ax.set(xlabel="success rate τ", ylabel="fraction of runs × presets with success > τ",
           title=f"performance profile, grid, {scenario} + OOD presets", ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
    return True
