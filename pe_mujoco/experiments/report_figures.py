"""The report's figures (matplotlib, Agg): learning curves, role weights, forces, profiles.

Every figure is a pure function of the ``Study`` and is saved without a timestamp or
software tag, so the same results give the same PNG bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_path
from .report_data import Study
from .report_stats import seed_summary

COLOURS = {"mhddpg": "tab:blue", "ddpg": "tab:orange", "ppo": "tab:green", "dqn": "tab:red",
           "pursuit-only": "0.25", "equal-weights": "0.6", "random": "0.8"}
ROLE_COLOURS = {"alpha": "tab:orange", "beta": "tab:green", "gamma": "tab:purple"}
ROLE_LABELS = {"alpha": "α (pursuit)", "beta": "β (cohesion)", "gamma": "γ (separation)"}
FORCE_OF = {"alpha": "f_goal", "beta": "f_coh", "gamma": "f_sep"}
NAMES = {"mhddpg": "Multi-Head DDPG", "ddpg": "DDPG", "ppo": "PPO", "dqn": "DQN"}
SMOOTH = 20  # episodes in the moving average of training returns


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


def learning_curves(study: Study, scenario: str, path: Path) -> bool:
    """Fig. 6: validation success and smoothed training return against episodes."""
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6))
    drawn = False
    for algo in study.algos():
        runs = [t for t in study.training.values()
                if t["algo"] == algo and t["scenario"] == scenario]
        runs.sort(key=lambda t: t["seed"])
        if not runs:
            continue
        drawn = True
        n_eval = min(len(t["eval_episode"]) for t in runs)
        if n_eval:
            x = np.asarray(runs[0]["eval_episode"][:n_eval])
            _band(left, x, [np.asarray(t["eval_success"][:n_eval]) for t in runs],
                  COLOURS[algo], NAMES[algo])
        n = min(len(t["return"]) for t in runs)
        k = min(SMOOTH, n)
        kernel = np.ones(k) / k
        smooth = [np.convolve(np.asarray(t["return"][:n]), kernel, mode="valid") for t in runs]
        _band(right, np.arange(k, n + 1), smooth, COLOURS[algo], NAMES[algo])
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


def role_weights(trace: dict[str, Any], path: Path, steps: int = 300) -> None:
    """Fig. 7: α, β, γ of every pursuer over the first ``steps`` traced steps."""
    plt = pyplot()
    alpha = np.asarray(trace["alpha"])[:steps]
    T, P = alpha.shape
    fig, axes = plt.subplots(P, 1, figsize=(9, 0.75 * P + 0.8), sharex=True, squeeze=False)
    episode = np.asarray(trace["episode"])[:steps]
    starts = np.flatnonzero(np.diff(episode)) + 1
    for a in range(P):
        ax = axes[a, 0]
        for k in ("alpha", "beta", "gamma"):
            ax.plot(np.arange(T), np.asarray(trace[k])[:steps, a], lw=0.8,
                    color=ROLE_COLOURS[k], label=ROLE_LABELS[k])
        for s in starts:
            ax.axvline(s, color="0.8", lw=0.5, zorder=0)
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel(f"{a}", rotation=0, labelpad=8)
        ax.tick_params(labelsize=6)
    axes[0, 0].legend(fontsize=6, ncol=3, loc="upper right")
    axes[0, 0].set_title(f"role weights per pursuer, {trace['run']} (grey: new episode)")
    axes[-1, 0].set_xlabel("step")
    fig.tight_layout(h_pad=0.2)
    save(fig, path)


def weight_heatmap(trace: dict[str, Any], path: Path) -> None:
    """Fig. 8: mean α β γ per pursuer, over all steps and over steps with an evader sensed."""
    plt = pyplot()
    w = np.stack([np.asarray(trace[k]) for k in ("alpha", "beta", "gamma")], axis=-1)
    in_range = np.asarray(trace["f_goal"]) > 0
    fig, axes = plt.subplots(1, 2, figsize=(7, 0.35 * w.shape[1] + 1.5))
    for ax, (title, mask) in zip(axes, (("all steps", np.ones_like(in_range)),
                                        ("evader within r_s", in_range)), strict=True):
        counts = mask.sum(axis=0)[:, None]
        mean = np.where(counts > 0, (w * mask[..., None]).sum(axis=0) / np.maximum(counts, 1),
                        np.nan)
        im = ax.imshow(mean, vmin=0, vmax=1, cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(mean):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if v < 0.6 else "black")
        ax.set_xticks(range(3), ["α", "β", "γ"])
        ax.set_yticks(range(mean.shape[0]))
        ax.set_ylabel("pursuer")
        ax.set_title(title)
    fig.colorbar(im, ax=axes, shrink=0.8)
    fig.suptitle(f"mean role weight per pursuer, {trace['run']}")
    save(fig, path)


def weights_vs_forces(traces: list[dict[str, Any]], path: Path) -> None:
    """Fig. 9: each weight against the magnitude of its force, pooled over the traced runs;
    top row all steps, bottom row steps with an evader within r_s."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.6), sharey=True)
    in_range = np.concatenate([np.asarray(t["f_goal"]).ravel() > 0 for t in traces])
    for col, k in enumerate(("alpha", "beta", "gamma")):
        weight = np.concatenate([np.asarray(t[k]).ravel() for t in traces])
        force = np.concatenate([np.asarray(t[FORCE_OF[k]]).ravel() for t in traces])
        for row, mask in enumerate((np.ones_like(in_range), in_range)):
            ax = axes[row, col]
            ax.scatter(force[mask], weight[mask], s=2, alpha=0.15, color=ROLE_COLOURS[k],
                       rasterized=True)
            ax.set(xlabel=f"‖{FORCE_OF[k].replace('f_', 'F_')}‖", ylim=(-0.05, 1.05))
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(("all steps" if row == 0 else "evader within r_s")
                              + "\nweight")
        axes[0, col].set_title(ROLE_LABELS[k])
    fig.suptitle(f"role weights against force magnitudes, {len(traces)} traced runs")
    fig.tight_layout()
    save(fig, path)


def performance_profile(aggregate: dict[str, Any], path: Path, title: str) -> None:
    """rliable's score distributions: fraction of (run, preset) scores above τ."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    taus = np.asarray(aggregate["taus"])
    for name, profile in aggregate["profile"].items():
        ci = np.asarray(aggregate["profile_ci95"][name])
        colour = COLOURS.get(name, "0.5")
        ax.plot(taus, profile, color=colour, lw=1.2, label=NAMES.get(name, name))
        ax.fill_between(taus, ci[0], ci[1], color=colour, alpha=0.15, lw=0)
    ax.set(xlabel="success rate τ", ylabel="fraction of runs × presets with success > τ",
           title=title, ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
