"""``pe-mujoco trace``: the command; the work is done in ``pe_mujoco.evaluation.trace``."""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

import numpy as np

from ..config import PRESETS, make_scenario
from ..evaluation.trace import FIELDS, head_fields, record_trace
from ..policies import DEFAULT_HEADS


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


def trace_heads(trace: dict[str, np.ndarray]) -> tuple[str, ...]:
    """The head names of a trace (α β γ's heads for a trace written before ``heads``)."""
    heads = trace.get("heads")
    return tuple(str(h) for h in heads) if heads is not None else DEFAULT_HEADS


def csv_fields(trace: dict[str, np.ndarray]) -> list[str]:
    """The float columns of the CSV: ``FIELDS``, then each head's ``w_`` and its ``f_``
    unless ``FIELDS`` holds it already."""
    return [*FIELDS, *(k for k in head_fields(trace_heads(trace)) if k not in FIELDS)]


def write_csv(path: Path, trace: dict[str, np.ndarray]) -> None:
    from ..evaluation.roles import SITUATIONS
    from ..files import atomic_write_text

    fields = csv_fields(trace)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["step", "episode", "t", "agent", *fields, "situation", "action", "x", "y",
                "reward"])
    T, P = trace["alpha"].shape
    for i in range(T):
        for a in range(P):
            w.writerow([i, trace["episode"][i], trace["t"][i], a,
                        *(f"{trace[k][i, a]:.6g}" for k in fields),
                        SITUATIONS[trace["situation"][i, a]], trace["action"][i, a],
                        *trace["position"][i, a], f"{trace['reward'][i, a]:.6g}"])
    atomic_write_text(path, buf.getvalue())


def plot(path: Path, trace: dict[str, np.ndarray], title: str) -> None:
    """Figures 7 and 9 side by side: every head's weight and force magnitude per pursuer."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..video.palette import ROLE_COLOURS

    heads = trace_heads(trace)
    T, P = trace["alpha"].shape
    fig, axes = plt.subplots(P, 2, figsize=(14, 1.6 * P + 1), sharex=True, squeeze=False)
    steps = np.arange(T)
    starts = steps[1:][np.diff(trace["episode"]) != 0]
    for a in range(P):
        left, right = axes[a]
        for h in heads:
            label, rgb = ROLE_COLOURS[h]
            colour = tuple(c / 255 for c in rgb)
            left.plot(steps, trace[f"w_{h}"][:, a], lw=0.8, color=colour,
                      label=label if label == h else f"{label} ({h})")
            if h != "hold":  # F_hold is the zero vector
                right.plot(steps, trace[f"f_{h}"][:, a], lw=0.8, color=colour,
                           label=f"‖F_{h}‖")
        right.plot(steps, trace["f_total"][:, a], lw=1.1, color="black", label="‖F_total‖")
        left.set_ylim(-0.05, 1.05)
        left.set_ylabel(f"pursuer {a}", fontsize=8)
        for ax in (left, right):
            for s in starts:
                ax.axvline(s, color="0.8", lw=0.5, zorder=0)
            ax.tick_params(labelsize=7)
    axes[0, 0].set_title("role weights (Figure 7)", fontsize=9)
    axes[0, 1].set_title("force magnitudes (Figure 9)", fontsize=9)
    axes[0, 0].legend(fontsize=7, ncol=min(len(heads), 4), loc="upper right")
    axes[0, 1].legend(fontsize=7, ncol=min(len(heads) + 1, 4), loc="upper right")
    axes[-1, 0].set_xlabel("step (grey lines: new episode)", fontsize=8)
    axes[-1, 1].set_xlabel("step", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    from ..files import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def situation_table(trace: dict[str, np.ndarray]) -> str | None:
    """Mean weight of every head per situation (and over all pursuer-steps), the dominant
    head starred; None for a policy without weights."""
    from ..evaluation.roles import SITUATIONS
    from .output import format_table

    heads = trace_heads(trace)
    w = np.stack([trace[f"w_{h}"] for h in heads], axis=-1)  # (T, P, K)
    if np.isnan(w).all():
        return None
    rows = []
    for name, mask in [*((n, trace["situation"] == s) for s, n in enumerate(SITUATIONS)),
                       ("all", np.ones(trace["situation"].shape, bool))]:
        if not mask.any():
            rows.append([name, "0.0%", *("-" for _ in heads)])
            continue
        mean = w[mask].mean(axis=0)
        top = int(np.argmax(mean))
        rows.append([name, f"{100 * mask.mean():.1f}%",
                     *(f"{v:.3f}" + ("*" if k == top else " ") for k, v in enumerate(mean))])
    return format_table(["situation", "pursuer-steps", *heads], rows)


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
    print(f"{policy.name}: {args.steps} steps, {int(trace['episode'][-1]) + 1} episodes",
          file=sys.stderr)
    table = situation_table(trace)
    if table is not None:
        print("mean role weight per situation (* the dominant head):")
        print(table)
    print(f"wrote {', '.join(str(out / n) for n in written)}")
    return 0
