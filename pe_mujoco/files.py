"""Atomic file writes: every result, checkpoint, log, video and export goes through here.

A file is written to a temporary name in its own directory, flushed to disk, given the
permissions the umask allows (``mkstemp`` would leave 0600), then renamed over the target.
A reader, or a job resumed after a kill, sees the old file or the new one, never half of it.
A directory of many files (the report's figures) is built the same way: in a temporary
directory beside it, swapped in by rename when it is whole.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix, so writers that pick a format by
    extension still do); when the block ends without error it replaces ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp",
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_directory(path: str | Path) -> Iterator[Path]:
    """Yield an empty temporary directory beside ``path``; when the block ends without error
    it takes the place of ``path`` (whose old contents go), and on error it is removed and
    ``path`` is left as it was. A kill inside the block leaves ``path`` untouched and a
    ``.NAME.*`` directory that the next call removes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{path.name}.*"):
        if stale.is_dir():
            shutil.rmtree(stale)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        old = path.parent / f"{tmp.name}-old"
        if path.exists():
            os.replace(path, old)  # two renames: the window without ``path`` is that short
        os.replace(tmp, path)
        if old.exists():
            shutil.rmtree(old)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], Any]) -> None:
    """``write(f)`` into a binary file that atomically becomes ``path``."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write(f)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write(path, lambda f: f.write(text.encode("utf-8")))


def json_text(data: Any) -> str:
    """The text of every JSON file we write: indented, NaN refused (so every file is
    standard JSON), with a final newline."""
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def atomic_write_json(path: str | Path, data: Any) -> None:
    """``json_text(data)`` into ``path``, atomically."""
    atomic_write_text(path, json_text(data))
