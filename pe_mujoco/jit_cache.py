"""Where numba keeps the compiled referee, observation and forces between processes.

Every compiled function is declared with ``cache=True``, so only the first process on a
machine pays for compiling them; later ones load the machine code from the cache. Numba's own
default writes the cache next to the sources, which fails in a read-only install, so unless the
user chose a directory in ``NUMBA_CACHE_DIR`` (an empty value keeps numba's default), the
cache goes to ``$XDG_CACHE_HOME/pe-mujoco/numba`` (``~/.cache/pe-mujoco/numba``).

``pe_mujoco/__init__.py`` imports this module first, before any module of the package
imports numba, because numba reads ``NUMBA_CACHE_DIR`` when a function is declared. If numba
is already loaded, its configuration is read again. Should the directory not be writable,
numba falls back to its own default.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ENV_VAR = "NUMBA_CACHE_DIR"


def default_cache_dir() -> Path | None:
    """``$XDG_CACHE_HOME/pe-mujoco/numba``, else ``~/.cache/pe-mujoco/numba``; None without
    a home directory."""
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = str(Path.home() / ".cache")
        except RuntimeError:  # no HOME and no entry in the password database
            return None
    return Path(base) / "pe-mujoco" / "numba"


def use_cache_dir() -> str | None:
    """Point numba's cache at ``default_cache_dir()`` unless ``NUMBA_CACHE_DIR`` is set.

    Returns the directory numba will use (None: numba's default, next to the sources).
    """
    if ENV_VAR in os.environ:
        return os.environ[ENV_VAR] or None
    path = default_cache_dir()
    if path is None:
        return None
    os.environ[ENV_VAR] = str(path)
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()
    return str(path)


use_cache_dir()
