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
from .report_data import Study, entry_of
from .report_stats import seed_summary

COLOURS = {"mhddpg": "tab:blue", "ddpg": "tab:orange", "ppo": "tab:green", "dqn": "tab:red",
           "pursuit-only": "0.25", "equal-weights": "0.6", "random": "0.8"}
# The variants' colours, in the SPEC's order: none of the algorithms' or heuristics'.
VARIANT_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "navy",
                   "darkgoldenrod", "teal", "crimson", "darkseagreen")
ROLE_COLOURS = {"alpha": "tab:orange", "beta": "tab:green", "gamma": "tab:purple"}
ROLE_LABELS = {"alpha": "α (pursuit)", "beta": "β (cohesion)", "gamma": "γ (separation)"}
FORCE_OF = {"alpha": "f_goal", "beta": "f_coh", "gamma": "f_sep"}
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
    trace: one per head (``w_<head>``), or the paper's α β γ when its heads are the paper's
    three (or it names none)."""
    heads = [k[2:] for k in trace if k.startswith("w_")]
    if not heads or heads == ["goal", "coh", "sep"]:
        return [(k, ROLE_LABELS[k], ROLE_COLOURS[k], FORCE_OF[k], ROLE_TICKS[k])
                for k in ROLE_LABELS]
    return [(f"w_{h}", h, HEAD_COLOURS.get(h, "0.5"),
             f"f_{h}" if f"f_{h}" in trace else None, h) for h in heads]


def _in_range(trace: dict[str, Any]) -> np.ndarray | None:
    """Pursuer-steps with an evader within r_s (F_goal != 0), where the trace says."""
    return np.asarray(trace["f_goal"]) > 0 if "f_goal" in trace else None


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
    colour = colours(study)
    for algo in study.algos():
        runs = [t for t in study.training.values()
                if entry_of(t) == algo and t["scenario"] == scenario]
        runs.sort(key=lambda t: t["seed"])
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


def role_weights(trace: dict[str, Any], path: Path, steps: int = 300) -> None:
    """Fig. 7: every role weight of every pursuer over the first ``steps`` traced steps."""
    plt = pyplot()
    series = roles(trace)
    T, P = np.asarray(trace[series[0][0]])[:steps].shape
    fig, axes = plt.subplots(P, 1, figsize=(9, 0.75 * P + 0.8), sharex=True, squeeze=False)
    episode = np.asarray(trace["episode"])[:steps]
    starts = np.flatnonzero(np.diff(episode)) + 1
    for a in range(P):
        ax = axes[a, 0]
        for key, legend, colour, _, _ in series:
            ax.plot(np.arange(T), np.asarray(trace[key])[:steps, a], lw=0.8,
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
    w = np.stack([np.asarray(trace[key]) for key, *_ in series], axis=-1)
    in_range = _in_range(trace)
    panels = [("all steps", np.ones(w.shape[:2], bool))]
    if in_range is not None:
        panels.append(("evader within r_s", in_range))
    K = len(series)
    fig, axes = plt.subplots(1, len(panels), figsize=(max(7, 2.3 * K), 0.35 * w.shape[1] + 1.5),
                             squeeze=False)
    for ax, (title, mask) in zip(axes[0], panels, strict=True):
        counts = mask.sum(axis=0)[:, None]
        mean = np.where(counts > 0, (w * mask[..., None]).sum(axis=0) / np.maximum(counts, 1),
                        np.nan)
        im = ax.imshow(mean, vmin=0, vmax=1, cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(mean):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if v < 0.6 else "black")
        ax.set_xticks(range(K), [tick for *_, tick in series])
        ax.set_yticks(range(mean.shape[0]))
        ax.set_ylabel("pursuer")
        ax.set_title(title)
    fig.colorbar(im, ax=axes, shrink=0.8)
    fig.suptitle(f"mean role weight per pursuer, {trace['run']}")
    save(fig, path)


def weights_vs_forces(traces: list[dict[str, Any]], path: Path) -> bool:
    """Fig. 9: each weight against the magnitude of its force, pooled over the traced runs
    (the heads whose force the traces hold); top row all steps, bottom row steps with an
    evader within r_s. False (no figure) when the traces hold no head's force."""
    plt = pyplot()
    series = [r for r in roles(traces[0]) if r[3] is not None]
    if not series:
        return False
    ranges = [_in_range(t) for t in traces]
    in_range = (np.concatenate([r.ravel() for r in ranges])
                if all(r is not None for r in ranges) else None)
    rows = 1 if in_range is None else 2
    fig, axes = plt.subplots(rows, len(series), figsize=(10 * len(series) / 3, 2.8 * rows),
                             sharey=True, squeeze=False)
    for col, (key, legend, colour, force_key, _) in enumerate(series):
        weight = np.concatenate([np.asarray(t[key]).ravel() for t in traces])
        force = np.concatenate([np.asarray(t[force_key]).ravel() for t in traces])
        masks = [np.ones(weight.shape, bool)] + ([] if in_range is None else [in_range])
        for row, mask in enumerate(masks):
            ax = axes[row, col]
            ax.scatter(force[mask], weight[mask], s=2, alpha=0.15, color=colour,
                       rasterized=True)
            ax.set(xlabel=f"‖{force_key.replace('f_', 'F_')}‖", ylim=(-0.05, 1.05))
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(("all steps" if row == 0 else "evader within r_s")
                              + "\nweight")
        axes[0, col].set_title(legend)
    fig.suptitle(f"role weights against force magnitudes, {len(traces)} traced runs")
    fig.tight_layout()
    save(fig, path)
    return True


def performance_profile(aggregate: dict[str, Any], path: Path, title: str,
                        labels: dict[str, str] | None = None,
                        colour_of: dict[str, str] | None = None) -> None:
    """rliable's score distributions: fraction of (run, preset) scores above τ
    (``labels`` and ``colour_of``: the variants' labels and every policy's colour)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    taus = np.asarray(aggregate["taus"])
    labels, colour_of = labels or {}, colour_of or COLOURS
    for name, profile in aggregate["profile"].items():
        ci = np.asarray(aggregate["profile_ci95"][name])
        colour = colour_of.get(name, "0.5")
        ax.plot(taus, profile, color=colour, lw=1.2,
                label=labels.get(name) or NAMES.get(name, name))
        ax.fill_between(taus, ci[0], ci[1], color=colour, alpha=0.15, lw=0)
    ax.set(xlabel="success rate τ", ylabel="fraction of runs × presets with success > τ",
           title=title, ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
