"""The package as users get it: a built wheel and an editable install, run from elsewhere.

Each install goes into a new venv made without pip and without dependencies; a ``.pth`` line
names this interpreter's site-packages, so numpy, gymnasium, MuJoCo and torch come from there
while ``pe_mujoco`` comes only from the install under test. (A plain path line in a ``.pth``
runs none of that folder's own ``.pth`` files, so this checkout's editable install stays
out.) Builds use this environment's setuptools (``--no-build-isolation``) and no index.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# What the build reads: pyproject.toml names the readme, the licence and the two folders.
BUILD_INPUTS = ("pyproject.toml", "README.md", "LICENSE", "pe_mujoco", "assets")
PIECES = sorted(p.name for p in (ROOT / "assets").glob("*.xml"))


def _run(cmd: list[str | Path], **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300,
                          **kwargs)
    assert done.returncode == 0, f"{cmd}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def project_copy(tmp_path_factory) -> Path:
    """The build inputs copied out, so that building leaves the checkout as it is."""
    copy = tmp_path_factory.mktemp("source") / "pe-mujoco"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in BUILD_INPUTS:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, copy / name, ignore=ignore)
        else:
            copy.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, copy / name)
    return copy


@pytest.fixture(scope="module")
def wheel(project_copy, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
          "--no-index", "-w", out, project_copy])
    (built,) = out.glob("pe_mujoco-*.whl")
    return built


def make_venv(where: Path) -> Path:
    """A venv whose only own package will be the one installed next; its python."""
    _run([sys.executable, "-m", "venv", "--without-pip", where])
    python = where / "bin" / "python"
    purelib = _run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
    ours = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    (Path(purelib.stdout.strip()) / "dependencies.pth").write_text("\n".join(sorted(ours)) + "\n")
    return python


def pip_install(python: Path, *args: str | Path) -> None:
    _run([sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps",
          "--no-index", *args])


def run_outside(python: Path, code: str, cwd: Path, pythonpath: Path | None = None) -> str:
    """``code`` run by ``python`` in ``cwd``, PYTHONPATH unset unless given; its stdout."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.setdefault("MUJOCO_GL", "egl")
    # A fresh install has no compiled cache of the game, and compiling it all costs more than
    # the rest of this file; every other test runs the compiled game, these check the install.
    env["NUMBA_DISABLE_JIT"] = "1"
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    done = _run([python, "-W", "ignore::RuntimeWarning", "-c", textwrap.dedent(code)],
                cwd=cwd, env=env)
    return done.stdout


def test_the_source_tree_loads_its_own_assets():
    import pe_mujoco
    from pe_mujoco.physics.arena import ASSET_DIR

    checkout = Path(pe_mujoco.__file__).resolve().parents[1]
    assert checkout / "assets" == ASSET_DIR


def test_wheel_holds_every_module_the_assets_and_the_type_marker(wheel):
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        entry_points = next(archive.read(n).decode() for n in names
                            if n.endswith(".dist-info/entry_points.txt"))
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "pe_mujoco").rglob("*.py")
               if "__pycache__" not in p.parts}
    assert modules - names == set()
    shipped = {"pe_mujoco/assets/__init__.py", "pe_mujoco/py.typed",
               *(f"pe_mujoco/assets/{piece}" for piece in PIECES)}
    assert shipped - names == set()
    assert "[console_scripts]\npe-mujoco = pe_mujoco.commands.cli:main" in entry_points
    assert "gymnasium.envs" not in entry_points  # gymnasium >= 1.0 reads no such plugins


def test_installed_wheel_plays_both_backends_outside_the_checkout(wheel, tmp_path):
    python = make_venv(tmp_path / "venv")
    pip_install(python, wheel)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = run_outside(python, """
        import sys
        from importlib import resources
        from pathlib import Path
        import gymnasium as gym
        import numpy as np
        import pe_mujoco
        from pe_mujoco.physics.arena import ASSET_DIR

        venv = Path(sys.prefix).resolve()
        assert Path(pe_mujoco.__file__).resolve().is_relative_to(venv), pe_mujoco.__file__
        assert ASSET_DIR == Path(pe_mujoco.__file__).resolve().parent / "assets", ASSET_DIR
        assert resources.files("pe_mujoco.assets").joinpath("arena.xml").is_file()
        for backend in ("grid", "mujoco"):
            env = gym.make(pe_mujoco.ENV_ID, backend=backend, render_mode="rgb_array")
            obs, info = env.reset(seed=0)
            for _ in range(3):
                obs, reward, term, trunc, info = env.step(env.action_space.sample())
            print(backend, obs.shape, int(info["step"]))
        frame = env.render()
        print(frame.shape, frame.dtype, bool(frame.std() > 0))
    """, cwd=elsewhere)
    assert out.splitlines() == ["grid (10, 53) 3", "mujoco (10, 53) 3",
                                "(480, 480, 3) uint8 True"]


def test_editable_install_maps_the_assets_to_the_checkout(project_copy, tmp_path):
    python = make_venv(tmp_path / "venv")
    pip_install(python, "--no-build-isolation", "-e", project_copy)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = """
        from importlib import resources
        import pe_mujoco
        from pe_mujoco.config import make_scenario
        from pe_mujoco.physics.arena import ASSET_DIR, build_arena, compile_arena
        from pe_mujoco.physics.config import PhysicsConfig

        print(pe_mujoco.__file__)
        print(resources.files("pe_mujoco.assets"))
        print(ASSET_DIR)
        model = compile_arena(build_arena(make_scenario("paper"), PhysicsConfig()))
        print(model.nbody)
    """
    package, mapped, assets, nbody = run_outside(python, code, cwd=elsewhere).splitlines()
    assert Path(package) == project_copy / "pe_mujoco" / "__init__.py"
    assert Path(mapped) == Path(assets) == project_copy / "assets"
    assert int(nbody) > 12  # world, 10 pursuers, 2 evaders
    # Another checkout on PYTHONPATH in front of that install keeps its own assets, although
    # the install still maps the name pe_mujoco.assets to the copy's folder.
    package, mapped, assets, _ = run_outside(python, code, cwd=elsewhere,
                                             pythonpath=ROOT).splitlines()
    assert Path(package) == ROOT / "pe_mujoco" / "__init__.py"
    assert Path(mapped) == project_copy / "assets"
    assert Path(assets) == ROOT / "assets"
