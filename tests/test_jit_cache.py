"""numba's cache: in a user cache directory, and a second process compiles nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

# Every module of the package that declares compiled functions.
COMPILED_MODULES = ("pe_mujoco.grid.rng", "pe_mujoco.grid.rules", "pe_mujoco.grid.game",
                    "pe_mujoco.observe", "pe_mujoco.forces", "pe_mujoco.physics.discretise",
                    "pe_mujoco.physics.physics_mode")

# Prints, as JSON, each dispatcher of COMPILED_MODULES: its cache directory, the signatures it
# holds, and numba's own cache hits and misses; with "step", after one reset and step.
PROBE = """
import importlib, json, os, sys
import numpy as np
from numba.core.registry import CPUDispatcher
if sys.argv[1] == "step":
    from pe_mujoco.envs.gym_env import PursuitEvasionEnv
    env = PursuitEvasionEnv("paper")
    env.reset(seed=0)
    env.step(np.zeros(env.scenario.n_pursuers, np.int64))
modules = [importlib.import_module(name) for name in json.loads(sys.argv[2])]
out = {"NUMBA_CACHE_DIR": os.environ.get("NUMBA_CACHE_DIR"), "functions": {}}
for module in modules:
    name = module.__name__
    for attr, fn in vars(module).items():
        if isinstance(fn, CPUDispatcher) and fn.__module__ == name:
            stats = fn.stats
            out["functions"][f"{name}.{attr}"] = {
                "file": os.path.basename(fn.py_func.__code__.co_filename)[:-3],
                "qualname": fn.py_func.__qualname__,
                "lineno": fn.py_func.__code__.co_firstlineno,
                "cache_path": stats.cache_path, "compiled": len(fn.signatures),
                "hits": sum(stats.cache_hits.values()),
                "misses": sum(stats.cache_misses.values())}
print(json.dumps(out))
"""


def _probe(tmp_path: Path, mode: str, **env_vars: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), **env_vars)
    proc = subprocess.run([sys.executable, "-c", PROBE, mode, json.dumps(COMPILED_MODULES)],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def test_cache_goes_to_the_user_cache_directory(tmp_path):
    report = _probe(tmp_path, "import")
    ours = tmp_path / "xdg" / "pe-mujoco" / "numba"
    assert report["NUMBA_CACHE_DIR"] == str(ours)
    functions = report["functions"]
    assert {name.rsplit(".", 1)[0] for name in functions} == set(COMPILED_MODULES)
    for name, fn in functions.items():
        # None would mean a function compiled without cache=True.
        assert fn["cache_path"] is not None, f"{name} is not cached"
        assert Path(fn["cache_path"]).is_relative_to(ours), (name, fn["cache_path"])


def test_a_directory_the_user_chose_is_kept(tmp_path):
    chosen = tmp_path / "mine"
    report = _probe(tmp_path, "import", NUMBA_CACHE_DIR=str(chosen))
    assert report["NUMBA_CACHE_DIR"] == str(chosen)
    for fn in report["functions"].values():
        assert Path(fn["cache_path"]).is_relative_to(chosen)


def test_numba_loaded_first_still_caches_in_our_directory(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    proc = subprocess.run(
        [sys.executable, "-c", "import numba; from pe_mujoco.grid.rules import step_batch; "
                               "print(step_batch.stats.cache_path)"],
        capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).is_relative_to(tmp_path / "xdg" / "pe-mujoco" / "numba")


@pytest.mark.slow
def test_second_process_loads_every_compiled_function_from_the_cache(tmp_path):
    """The first process compiles and writes an index per function; the second compiles
    nothing: numba counts no miss, and a hit for every function it loads (the ones the
    referee calls come inside its own machine code)."""
    first = _probe(tmp_path, "step")["functions"]
    compiled = {name: fn for name, fn in first.items() if fn["compiled"]}
    assert {"pe_mujoco.grid.rules.step_batch", "pe_mujoco.observe._fill_local",
            "pe_mujoco.forces.forces_one"} <= set(compiled)
    for name, fn in compiled.items():
        assert fn["misses"] >= 1 and fn["hits"] == 0, (name, fn)
        tag = f"py{sys.version_info.major}{sys.version_info.minor}"
        index = Path(fn["cache_path"]) / f"{fn['file']}.{fn['qualname']}-{fn['lineno']}.{tag}.nbi"
        assert index.is_file(), f"{name}: no cache index {index}"
    second = _probe(tmp_path, "step")["functions"]
    assert all(fn["misses"] == 0 for fn in second.values()), second
    loaded = {name for name, fn in second.items() if fn["compiled"]}
    assert {"pe_mujoco.grid.rules.step_batch", "pe_mujoco.observe._fill_local"} <= loaded
    for name in loaded:
        assert second[name]["hits"] == second[name]["compiled"], (name, second[name])
