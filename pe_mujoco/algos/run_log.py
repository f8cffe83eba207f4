"""Per-episode and per-evaluation logs of a training run: CSV always, TensorBoard optionally.

Stable names so runs compare across algorithms (CSV column -> TensorBoard tag):
``return`` -> ``charts/episodic_return`` (team sum), ``avg_reward`` -> ``charts/avg_reward``
(mean over pursuers), ``success``, ``steps``, ``invalid_moves``, ``sps``; every loss the
algorithm reports -> ``losses/<name>`` (episode mean); Multi-Head role weights ``alpha``,
``beta``, ``gamma`` (all pursuer-steps) and ``alpha_in_range`` ... (steps with an evader
within r_s, i.e. F_goal != 0) -> ``roles/<name>``, or ``w_<head>`` ... for other heads;
``in_range_fraction``; with the learning aids (DESIGN §6) ``shaping`` (the episode's sum of
the shaping terms over pursuers) and ``curriculum`` (1 on the stage). Validation
evaluations -> ``eval.csv`` and ``eval/<metric>``.

On resume the CSV files are cut back to the checkpoint's episode, so a resumed run's logs
equal an uninterrupted run's (wall-clock columns aside).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ..files import atomic_write_text

EPISODE_COLUMNS = ("episode", "env_steps", "updates", "return", "avg_reward", "success", "steps",
                   "invalid_moves", "sps", "wall_time_s")
ROLE_COLUMNS = ("alpha", "beta", "gamma", "alpha_in_range", "beta_in_range", "gamma_in_range",
                "in_range_fraction")
EVAL_COLUMNS = ("episode", "seeds", "episodes", "success_rate", "steps_to_capture",
                "avg_reward", "invalid_move_rate", "best")
TB_NAMES = {"return": "charts/episodic_return", "avg_reward": "charts/avg_reward",
            "success": "charts/success", "steps": "charts/episode_steps",
            "invalid_moves": "charts/invalid_moves", "sps": "charts/SPS",
            "shaping": "charts/shaping", "curriculum": "charts/curriculum"}


def _read_rows(path: Path, upto: int) -> tuple[list[str], list[dict[str, str]]]:
    if not path.is_file():
        return [], []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        rows = [r for r in reader if r.get("episode") and int(r["episode"]) <= upto]
        return list(reader.fieldnames or []), rows


class CsvTable:
    """An append-only CSV whose header grows when a new column appears (rewritten once)."""

    def __init__(self, path: Path, columns: tuple[str, ...], keep_upto: int | None):
        self.path = path
        self.columns = list(columns)
        self.rows: list[dict[str, Any]] = []
        if keep_upto is not None:
            header, self.rows = _read_rows(path, keep_upto)
            self.columns += [c for c in header if c not in self.columns]
        self._rewrite()

    def _rewrite(self) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, self.columns, restval="", lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        atomic_write_text(self.path, buf.getvalue())

    def append(self, row: dict[str, Any]) -> None:
        row = {k: _fmt(v) for k, v in row.items()}
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
            return
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.columns, restval="", lineterminator="\n").writerow(row)


def _fmt(v: Any) -> Any:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return v


class RunLog:
    """``episodes.csv``, ``eval.csv`` and (optionally) TensorBoard under the run directory."""

    def __init__(self, out_dir: Path, resume_from: int | None, tensorboard: bool):
        self.episodes = CsvTable(out_dir / "episodes.csv", EPISODE_COLUMNS, resume_from)
        self.evals = CsvTable(out_dir / "eval.csv", EVAL_COLUMNS, resume_from)
        self.writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            # purge_step drops events a killed run wrote after its last checkpoint.
            self.writer = SummaryWriter(str(out_dir / "tb"),
                                        purge_step=(resume_from or 0) + 1)

    def episode(self, row: dict[str, Any]) -> None:
        self.episodes.append(row)
        if self.writer is not None:
            step = int(row["episode"])
            for key, value in row.items():
                if key in ("episode", "wall_time_s") or value is None:
                    continue
                if isinstance(value, float) and math.isnan(value):
                    continue
                tag = TB_NAMES.get(key)
                if tag is None:
                    prefix = "roles" if key in ROLE_COLUMNS or key.startswith("w_") else (
                        "losses" if key not in EPISODE_COLUMNS else "charts")
                    tag = f"{prefix}/{key}"
                self.writer.add_scalar(tag, float(value), step)

    def evaluation(self, row: dict[str, Any]) -> None:
        self.evals.append(row)
        if self.writer is not None:
            for key in ("success_rate", "steps_to_capture", "avg_reward", "invalid_move_rate"):
                value = row.get(key)
                if value is not None and not (isinstance(value, float) and math.isnan(value)):
                    self.writer.add_scalar(f"eval/{key}", float(value), int(row["episode"]))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
