"""Checkpoint files: atomic writes, ``weights_only`` loads, integrity and format checks.

A checkpoint is one ``torch.save`` file holding only tensors, numbers, strings, lists and
dicts. It is read with ``torch.load(weights_only=True)``, so a file carrying pickled code is
refused instead of run. The content carries a SHA-256 digest over every tensor's bytes and
every plain value: a flipped byte inside a tensor (which the zip container does not catch)
is reported instead of silently loaded.
"""

from __future__ import annotations

import hashlib
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from ..files import atomic_write

# Which file of a run directory a policy is loaded from, in order of preference.
POLICY_FILES = {"best": ("best.pt", "final.pt", "checkpoint.pt"),
                "final": ("final.pt", "checkpoint.pt")}
FORMAT = "pe-mujoco-checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: unreadable, corrupted, unsafe or mismatched."""


def _feed(h: Any, obj: Any) -> None:
    """Canonical traversal of a checkpoint payload into the hash ``h``."""
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
        h.update(memoryview(t.reshape(-1).view(torch.uint8).numpy()))
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}".encode())
        for key in sorted(obj, key=repr):
            h.update(f"K{key!r}".encode())
            _feed(h, obj[key])
    elif isinstance(obj, (list, tuple)):
        h.update(f"{'L' if isinstance(obj, list) else 'U'}{len(obj)}".encode())
        for item in obj:
            _feed(h, item)
    elif obj is None or isinstance(obj, (bool, int, float, str)):
        h.update(f"S{type(obj).__name__}{obj!r}".encode())
    else:
        raise CheckpointError(f"checkpoint content may hold only tensors, numbers, strings, "
                              f"lists and dicts, got {type(obj).__name__}")


def digest(content: Any) -> str:
    h = hashlib.sha256()
    _feed(h, content)
    return h.hexdigest()


def save_checkpoint(path: str | Path, kind: str, content: dict[str, Any]) -> None:
    """Atomically write ``content`` (plain values and tensors) as a checkpoint of ``kind``."""
    payload = {"format": FORMAT, "version": VERSION, "kind": kind, "digest": digest(content),
               "content": content}
    atomic_write(path, lambda f: torch.save(payload, f))


def load_checkpoint(path: str | Path, kinds: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Read and verify a checkpoint; return its ``content``. Any problem -> ``CheckpointError``.

    ``kinds`` restricts which checkpoint kinds are accepted (``"training"``, ``"policy"``).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{str(path)!r} is truncated or corrupted, or not a pe-mujoco "
                              f"checkpoint at all (it is not a torch.save zip archive)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(
            f"refusing to load {str(path)!r}: it holds pickled objects other than tensors and "
            f"plain containers (only weights_only=True loads are allowed; {first})") from err
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError) as err:
        raise CheckpointError(f"checkpoint {str(path)!r} is truncated or corrupted and cannot "
                              f"be read ({type(err).__name__}: {str(err)[:160]})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{str(path)!r} is not a pe-mujoco checkpoint (no "
                              f"'format': {FORMAT!r} header)")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"checkpoint {str(path)!r} has format version "
                              f"{payload.get('version')!r}; this code reads version {VERSION}")
    kind = payload.get("kind")
    if kinds is not None and kind not in kinds:
        raise CheckpointError(f"checkpoint {str(path)!r} is a {kind!r} checkpoint; expected "
                              f"one of {kinds}")
    content = payload.get("content")
    if not isinstance(content, dict) or digest(content) != payload.get("digest"):
        raise CheckpointError(f"checkpoint {str(path)!r} is corrupted: its content does not "
                              f"match the stored SHA-256 digest")
    return content


def policy_file(path: str | Path, which: str = "best") -> Path:
    """The checkpoint file ``path`` names: itself, or the first of ``POLICY_FILES[which]``
    a run directory holds."""
    path = Path(path)
    if which not in POLICY_FILES:
        raise ValueError(f"which must be one of {list(POLICY_FILES)}, got {which!r}")
    if path.is_file():
        return path
    for name in POLICY_FILES[which]:
        if (path / name).is_file():
            return path / name
    raise FileNotFoundError(f"{str(path)!r} holds no trained policy (looked for "
                            f"{', '.join(POLICY_FILES[which])})")
