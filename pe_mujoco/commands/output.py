"""Writing command results: atomic JSON files (or stdout) and plain-text tables."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..files import atomic_write_text, json_text


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` atomically (temp file + os.replace); ``-`` = stdout."""
    text = json_text(data)
    if str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"--json {str(path)!r} is a directory; give a file path or '-'")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"--json {str(path)!r}: directory {str(parent)!r} does not exist")
    atomic_write_text(target, text)


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Left-aligned first column, right-aligned others, a rule under the header."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        parts = [str(c).ljust(w) if i == 0 else str(c).rjust(w)
                 for i, (c, w) in enumerate(zip(cells, widths, strict=True))]
        return "  ".join(parts).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([line(header), rule, *(line(r) for r in rows)])


def print_per_policy(args: Any, overrides: dict[str, Any], what: str, table: str,
                     results: list[dict[str, Any]]) -> None:
    """The table of a command that plays each POLICY's episodes (``roles``, ``evaders``)
    under a line naming the scenario, backend, episodes and ``what`` the table shows; with
    ``--json``, the same results as JSON (``-``: stdout, the table then goes to stderr)."""
    out = sys.stderr if args.json == "-" else sys.stdout
    print(f"scenario {args.scenario}" + (f" {overrides}" if overrides else "")
          + f", backend {args.backend}, {args.episodes} {args.seeds} episodes per policy; "
          + what, file=out)
    print(table, file=out)
    if args.json:
        write_json(args.json, {"scenario_preset": args.scenario, "overrides": overrides,
                               "backend": args.backend, "seeds": args.seeds,
                               "episodes": args.episodes, "results": results})
