"""The atomic writers: a directory swapped in whole, or not at all."""

from __future__ import annotations

import pytest

from pe_mujoco.files import atomic_directory


def _tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_atomic_directory_replaces_the_old_contents_whole(tmp_path):
    target = tmp_path / "figures"
    target.mkdir()
    (target / "stale.png").write_text("old")
    with atomic_directory(target) as tmp:
        assert tmp != target and tmp.parent == tmp_path and not any(tmp.iterdir())
        (tmp / "new.png").write_text("new")
        assert (target / "stale.png").read_text() == "old"  # unchanged until the block ends
    assert _tree(tmp_path) == ["figures", "figures/new.png"]


def test_atomic_directory_keeps_the_old_one_when_the_block_fails(tmp_path):
    target = tmp_path / "figures"
    target.mkdir()
    (target / "kept.png").write_text("old")
    with pytest.raises(RuntimeError, match="half-way"), atomic_directory(target) as tmp:
        (tmp / "half.png").write_text("new")
        raise RuntimeError("half-way")
    assert _tree(tmp_path) == ["figures", "figures/kept.png"]


def test_atomic_directory_creates_a_new_one_and_clears_a_killed_runs_leftover(tmp_path):
    leftover = tmp_path / ".figures.abc123"  # what a kill inside the block leaves
    leftover.mkdir()
    (leftover / "half.png").write_text("partial")
    with atomic_directory(tmp_path / "figures") as tmp:
        (tmp / "a.png").write_text("a")
    assert _tree(tmp_path) == ["figures", "figures/a.png"]
