"""``pe-mujoco trace RUN_DIR``: a trained policy's role weights, forces and moves per step.

Runs the noise-free policy for ``--steps`` steps of one game (episodes follow each other,
seeds ``--seed``, ``--seed + 1``, ...) and records per pursuer and step α, β, γ, ‖F_goal‖,
‖F_coh‖, ‖F_sep‖, ‖F_total‖ (the control vector ``a`` of Eq. 18/20), the move and the cell:
the data of the paper's Figures 7-9. Writes ``trace.npz``, ``trace.csv`` and ``trace.png``
(weights and force magnitudes over time, one row of panels per pursuer).
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..config import PRESETS, make_scenario

FIELDS = ("alpha", "beta", "gamma", "f_goal", "f_coh", "f_sep", "f_total")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..envs.backends import BACKENDS
    from .arguments import positive_int

    parser.add_argument("run_dir", metavar="RUN_DIR", help="a trained run directory")
    parser.add_argument("--steps", type=positive_int, default=1000,
                        help="steps to record (default: 1000, as in Figure 7)")
    parser.add_argument("--scenario", default=None, choices=sorted(PRESETS), metavar="PRESET",
                        help="scenario preset (default: the run's training scenario)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE", dest="overrides",
                        help="override a scenario field (repeatable)")
    parser.add_argument("--backend", default="grid", choices=list(BACKENDS),
                        help="game backend (default: grid)")
    parser.add_argument("--seed", type=int, default=10_000,
                        help="seed of the first episode (default: 10000, the first "
                             "evaluation seed)")
    parser.add_argument("--which", default="best", choices=("best", "final"),
                        help="policy file: best.pt by validation success or final.pt "
                             "(default: best)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default: RUN_DIR/trace)")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG figure")


def record_trace(policy: Any, scenario: Any, steps: int, seed: int, backend: str = "grid"
                 ) -> dict[str, np.ndarray]:
    """Arrays (T, P, ...) of one noise-free rollout of ``steps`` steps."""
    from ..envs.core import GameFront
    from ..forces import angular_action
    from ..observe import observation_forces
    from ..policies import observed_scenario

    scenario = observed_scenario(scenario, policy)
    front = GameFront(scenario, backend, 1, {})
    P = scenario.n_pursuers
    out = {k: np.zeros((steps, P)) for k in FIELDS}
    out.update(action=np.zeros((steps, P), np.int64), position=np.zeros((steps, P, 2), np.int64),
               control=np.zeros((steps, P, 2)), episode=np.zeros(steps, np.int64),
               t=np.zeros(steps, np.int64), reward=np.zeros((steps, P)))
    episode = 0
    try:
        front.backend.reset(seeds=[seed])
        for i in range(steps):
            obs = front.observe()[0].copy()
            forces = observation_forces(obs).astype(np.float64)
            info = policy.explain(obs)
            if info is not None:
                weights, control = info["weights"], info.get("action")
                if control is None:
                    control = np.einsum("nk,nkd->nd", weights, forces)
            else:
                weights = np.full((P, 3), np.nan)
                control = (policy.control(obs) if hasattr(policy, "control")
                           else np.full((P, 2), np.nan))
            moves = np.asarray(policy.act(obs))
            if info is not None and not np.array_equal(moves, angular_action(
                    control, getattr(policy, "stay_norm", scenario.stay_norm))):
                raise RuntimeError(f"policy {policy.name!r}: explain() does not match act()")
            out["position"][i] = front.backend.pursuers[0]
            out["episode"][i], out["t"][i] = episode, front.backend.t[0]
            for k, name in enumerate(("alpha", "beta", "gamma")):
                out[name][i] = weights[:, k]
            for k, name in enumerate(("f_goal", "f_coh", "f_sep")):
                out[name][i] = np.linalg.norm(forces[:, k], axis=-1)
            out["f_total"][i] = np.linalg.norm(control, axis=-1)
            out["control"][i], out["action"][i] = control, moves
            outcome = front.backend.step(moves[None].astype(np.int64))
            out["reward"][i] = outcome.rewards[0]
            if outcome.terminated[0] or outcome.truncated[0]:
                episode += 1
                front.backend.reset(seeds=[seed + episode])
    finally:
        front.close()
    return out


def write_csv(path: Path, trace: dict[str, np.ndarray]) -> None:
    from ..files import atomic_write_text

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["step", "episode", "t", "agent", *FIELDS, "action", "x", "y", "reward"])
    T, P = trace["alpha"].shape
    for i in range(T):
        for a in range(P):
            w.writerow([i, trace["episode"][i], trace["t"][i], a,
                        *(f"{trace[k][i, a]:.6g}" for k in FIELDS), trace["action"][i, a],
                        *trace["position"][i, a], f"{trace['reward'][i, a]:.6g}"])
    atomic_write_text(path, buf.getvalue())


def plot(path: Path, trace: dict[str, np.ndarray], title: str) -> None:
    """Figures 7 and 9 side by side: role weights and force magnitudes per pursuer."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    T, P = trace["alpha"].shape
    fig, axes = plt.subplots(P, 2, figsize=(14, 1.6 * P + 1), sharex=True, squeeze=False)
    steps = np.arange(T)
    colours = {"alpha": "tab:orange", "beta": "tab:green", "gamma": "tab:purple",
               "f_goal": "tab:orange", "f_coh": "tab:green", "f_sep": "tab:purple",
               "f_total": "black"}
    labels = {"alpha": "α (pursuit)", "beta": "β (cohesion)", "gamma": "γ (separation)",
              "f_goal": "‖F_goal‖", "f_coh": "‖F_coh‖", "f_sep": "‖F_sep‖", "f_total": "‖F_total‖"}
    starts = steps[1:][np.diff(trace["episode"]) != 0]
    for a in range(P):
        left, right = axes[a]
        for k in ("alpha", "beta", "gamma"):
            left.plot(steps, trace[k][:, a], lw=0.8, color=colours[k], label=labels[k])
        for k in ("f_goal", "f_coh", "f_sep", "f_total"):
            right.plot(steps, trace[k][:, a], lw=0.8 if k != "f_total" else 1.1,
                       color=colours[k], label=labels[k])
        left.set_ylim(-0.05, 1.05)
        left.set_ylabel(f"pursuer {a}", fontsize=8)
        for ax in (left, right):
            for s in starts:
                ax.axvline(s, color="0.8", lw=0.5, zorder=0)
            ax.tick_params(labelsize=7)
    axes[0, 0].set_title("role weights (Figure 7)", fontsize=9)
    axes[0, 1].set_title("force magnitudes (Figure 9)", fontsize=9)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[0, 1].legend(fontsize=7, ncol=4, loc="upper right")
    axes[-1, 0].set_xlabel("step (grey lines: new episode)", fontsize=8)
    axes[-1, 1].set_xlabel("step", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    from ..files import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    import json

    from ..algos import load_run_policy
    from ..files import atomic_write
    from .arguments import parse_set_overrides

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"RUN_DIR {str(run_dir)!r} is not a directory")
    preset, overrides = args.scenario, parse_set_overrides(args.overrides)
    if preset is None:
        saved = json.loads((run_dir / "config.json").read_text())["run"]
        preset = saved["scenario"]
        overrides = {**saved.get("scenario_overrides", {}), **overrides}
    scenario = make_scenario(preset, **overrides)
    policy = load_run_policy(run_dir, scenario, which=args.which)
    trace = record_trace(policy, scenario, args.steps, args.seed, args.backend)
    out = Path(args.out) if args.out else run_dir / "trace"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "trace.npz", lambda f: np.savez_compressed(f, **trace))
    write_csv(out / "trace.csv", trace)
    written = ["trace.npz", "trace.csv"]
    if not args.no_plot:
        plot(out / "trace.png", trace, f"{policy.name} on {preset}, {args.steps} steps, "
                                       f"seeds {args.seed}+")
        written.append("trace.png")
    w = np.stack([trace[k] for k in ("alpha", "beta", "gamma")], axis=-1)
    in_range = trace["f_goal"] > 0
    print(f"{policy.name}: {args.steps} steps, {int(trace['episode'][-1]) + 1} episodes",
          file=sys.stderr)
    if not np.isnan(w).all():
        mean_all = np.nanmean(w.reshape(-1, 3), axis=0)
        print("mean α β γ over all pursuer-steps:      " + " ".join(f"{v:.3f}" for v in mean_all))
        if in_range.any():
            mean_in = w[in_range].mean(axis=0)
            print("mean α β γ with an evader within r_s: "
                  + " ".join(f"{v:.3f}" for v in mean_in)
                  + f"  ({100 * in_range.mean():.1f}% of pursuer-steps)")
    print(f"wrote {', '.join(str(out / n) for n in written)}")
    return 0
