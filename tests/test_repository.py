"""The checkout a new user meets: ignored renders, a set-up that says what it does, tests that
fail (not skip) on a broken install."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def git_checkout() -> None:
    if shutil.which("git") is None or _git("rev-parse", "--is-inside-work-tree").returncode:
        pytest.skip("not a git checkout")


def _ignored(path: str) -> bool:
    return _git("check-ignore", "-q", "--no-index", path).returncode == 0


def test_renders_into_videos_are_ignored(git_checkout):
    for render in ("videos/quickstart_mhddpg.mp4", "videos/my_run.gif", "videos/my_run.mp4"):
        assert _ignored(render), render


def test_the_readme_videos_stay_tracked(git_checkout):
    shown = set(re.findall(r"\]\((videos/[^)\s]+)\)", (ROOT / "README.md").read_text()))
    assert shown, "the README shows no video"
    tracked = set(_git("ls-files", "videos").stdout.split())
    for video in shown:
        assert video in tracked, f"{video} is shown in the README but not committed"
        assert not _ignored(video), f"{video} is shown in the README but ignored"


def _setup_copy(tmp_path: Path, stamp: bool) -> Path:
    """The set-up script in a fresh directory with a real (pip-less) venv in .venv."""
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "setup.sh", tmp_path / "scripts")
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp_path / ".venv")],
                   check=True, timeout=120)
    if stamp:
        (tmp_path / ".venv" / ".pe-mujoco-installed").touch()
        os.utime(tmp_path / "pyproject.toml", (1, 1))  # older than the stamp
    return tmp_path


def _run_setup(root: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PIP_QUIET")}
    env["PE_MUJOCO_NO_APT"] = "1"  # a test never installs system packages
    return subprocess.run(["bash", "scripts/setup.sh"], cwd=root, capture_output=True,
                          text=True, env=env, timeout=120)


def test_setup_says_when_there_is_nothing_to_do(tmp_path):
    proc = _run_setup(_setup_copy(tmp_path, stamp=True))
    assert proc.returncode == 0, proc.stderr
    assert "== setup: .venv is up to date" in proc.stdout
    assert "installing torch" not in proc.stdout


def test_setup_names_each_step_before_it_runs(tmp_path):
    """An install announces its first step and shows pip's own output; a failed install is
    not marked done, so the next run tries again."""
    root = _setup_copy(tmp_path, stamp=False)
    proc = _run_setup(root)
    assert proc.returncode != 0  # this venv has no pip
    assert "== setup: installing torch 2.13.0 and pe-mujoco (editable)" in proc.stdout
    assert "No module named pip" in proc.stderr
    assert not (root / ".venv" / ".pe-mujoco-installed").exists()


def _hard_dependencies() -> set[str]:
    """Import names of the packages pyproject.toml requires (not the optional extras)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = {re.split(r"[\[<>=!~ ]", req, maxsplit=1)[0] for req in project["dependencies"]}
    return {name.replace("-", "_") for name in names} | {"pe_mujoco"}


def test_tests_do_not_skip_on_hard_dependencies():
    skips = re.compile(r"importorskip\(\s*[\"']([\w.]+)[\"']")
    hard = _hard_dependencies()
    assert {"numpy", "torch", "mujoco", "dm_control", "imageio"} <= hard
    for test_file in sorted((ROOT / "tests").glob("test_*.py")):
        for module in skips.findall(test_file.read_text()):
            assert module.split(".")[0] not in hard, (
                f"{test_file.name} skips when {module} is missing, but it is a hard "
                f"dependency: a broken install must fail")
