"""The report's figures and data/: a row more rewrites only that row's figures, a rebuild
adds nothing to git, the few figures a report keeps and any other drawn on demand, the
gzipped data/ and its budget."""

from __future__ import annotations

import gzip
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import cli_error, rebuilt_without

from pe_mujoco.commands import cli
from pe_mujoco.report.catalogue import KINDS, Catalogue
from pe_mujoco.report.data import copy_data, load_study, read_episodes
from pe_mujoco.report.figures import profile_band
from pe_mujoco.report.markdown import build_report

ROOT = Path(__file__).resolve().parents[1]
VARIANT = "mhddpg-plus"
MB = 1_000_000


@pytest.fixture(scope="module")
def report(variant_sweep, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("figures-report") / "results"
    build_report(variant_sweep, out)
    return out


def tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def drawn(catalogue: Catalogue, files: set[str], tmp: Path) -> dict[str, bytes]:
    """The figures of ``files`` that the catalogue's results can give, kept or not."""
    out = {}
    for f in catalogue.figures:
        if f.file in files and catalogue.draw(f, tmp / f.file):
            out[f.file] = (tmp / f.file).read_bytes()
    return out


def test_a_row_more_rewrites_only_the_figures_of_that_row(report, tmp_path):
    """The report of a sweep that has not trained the variant yet, then of the whole sweep:
    every figure that does not show the variant, kept or drawn on demand, is the same PNG
    (one of each kind drawn from both: the figures of a kind share their drawing code); the
    variant's figures are new ones, beside the reference."""
    smaller = rebuilt_without(report, tmp_path, f"{VARIANT}-paper-s*/*")
    assert tree(smaller / "figures") == tree(report / "figures")
    first, whole = (Catalogue(load_study(d / "data")) for d in (smaller, report))
    listed = {f.file for f in first.figures}
    assert listed < {f.file for f in whole.figures}
    one_per_kind = {f.kind: f.file for f in reversed(first.figures)}
    assert set(one_per_kind) == set(KINDS)
    before = drawn(first, set(one_per_kind.values()), tmp_path / "before")
    new = {f.file for f in whole.figures} - listed
    after = drawn(whole, set(before) | new, tmp_path / "after")
    assert set(before) == set(one_per_kind.values()) and set(after) == set(before) | new
    for file, png in before.items():
        assert after[file] == png, f"{file} changed although it does not show {VARIANT}"
    assert new and all(file.endswith(f"-{VARIANT}.png") for file in new), sorted(new)
    kinds = {f.kind for f in whole.figures if f.policy == VARIANT}
    assert kinds == {"learning-curves", "profile", "role-situations", "robustness",
                     "role-weights", "weight-heatmap", "weights-vs-forces"}


def test_a_rebuild_from_unchanged_data_adds_nothing_to_git(report, tmp_path):
    """A committed report rebuilt in place from its own data/ leaves git with nothing to
    commit and no new object; so does a data/ of the older layout converted in place once
    its conversion is committed."""
    repo = tmp_path / "repo"
    shutil.copytree(report, repo / "report")

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(repo), *args], check=True,
                              capture_output=True, text=True).stdout

    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "report")
    objects = git("count-objects", "-v")
    build_report(repo / "report" / "data", repo / "report")
    assert git("status", "--porcelain") == ""
    git("add", "-A")
    assert git("count-objects", "-v") == objects


def test_an_older_data_folder_is_converted_to_the_same_report(variant_sweep, report, tmp_path):
    """A data/ written before (plain CSVs, training and roles JSONs, whole traces) rebuilds,
    in place too, into the report the sweep gives."""
    old = tmp_path / "data"
    shutil.copytree(report / "data", old)
    for run in sorted((variant_sweep / "results").iterdir()):
        if not run.is_dir():
            continue
        for path in run.glob("*.json"):
            data = json.loads(path.read_text())
            data.pop("timing", None)
            data.pop("wall_time_s", None)
            if path.name == "trace.json":
                (old / run.name / "trace.json.gz").unlink()
                (old / run.name / "trace.json").write_text(json.dumps(data))
            elif "policy_id" in data:
                target = old / run.name / path.with_suffix(".csv.gz").name
                target.with_suffix("").write_bytes(gzip.decompress(target.read_bytes()))
                target.unlink()
            else:
                (old / run.name / f"{path.name}.gz").unlink()
                (old / run.name / path.name).write_text(json.dumps(data))
    assert not list(old.glob("*/*.csv.gz")) and list(old.glob("*/*.csv"))
    build_report(old, tmp_path / "rebuilt")
    assert tree(tmp_path / "rebuilt") == tree(report)
    build_report(old, old.parent)  # in place: data/ is OUT/data
    assert tree(old) == tree(report / "data")


def test_the_data_copy_is_gzipped_without_a_timestamp(variant_sweep, report, tmp_path):
    """Every result but an evaluation's metrics is gzipped with mtime 0, so a copy made
    again is the same bytes, and the per-episode numbers read back as the sweep wrote
    them."""
    copy_data(variant_sweep, tmp_path / "again")
    assert tree(tmp_path / "again") == tree(report / "data")
    packed = sorted((report / "data").glob("*/*.gz"))
    assert {p.name.split(".")[-2] for p in packed} == {"json", "csv"}
    assert all(p.read_bytes()[4:8] == b"\0\0\0\0" for p in packed)  # gzip's MTIME field
    assert not list((report / "data").glob("*/training.json"))
    assert not list((report / "data").glob("*/*.csv"))
    sweep_eval = variant_sweep / "results" / "mhddpg-paper-s0" / "paper-grid.json"
    whole = json.loads(sweep_eval.read_text())
    episodes = read_episodes(report / "data" / "mhddpg-paper-s0" / "paper-grid.json")
    assert episodes["episode_success"] == [bool(s) for s in whole["episode_success"]]
    assert episodes["episode_steps"] == whole["episode_steps"]
    assert episodes["episode_avg_reward"] == pytest.approx(whole["episode_avg_reward"],
                                                           rel=1e-5)


def test_the_study_reads_the_same_from_the_sweep_and_from_data(variant_sweep, report):
    sweep, data = load_study(variant_sweep), load_study(report / "data")
    assert sweep.traces == data.traces and sweep.traces
    assert sweep.training == data.training and sweep.roles == data.roles
    assert sweep.robustness == data.robustness and sweep.evaluations == data.evaluations


def test_the_report_keeps_the_reference_figures_and_says_how_to_draw_the_others(report):
    text = (report / "README.md").read_text()
    kept = sorted(p.name for p in (report / "figures").glob("*.png"))
    assert kept == sorted(f.file for f in Catalogue(load_study(report / "data")).figures
                          if f.kept)
    assert not [f for f in kept if VARIANT in f]
    assert all(f"figures/{f}" in text for f in kept)
    assert "pe-mujoco report data --figure list" in text
    assert "pe-mujoco report data --figure KIND --scenario NAME --policy ENTRY" in text


def test_figure_list_names_every_figure_with_its_command(report, tmp_path, capsys):
    data = report / "data"
    assert cli.main(["report", str(data), "--figure", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    kept = [line for line in lines if line.startswith("kept ")]
    assert len(kept) == len(list((report / "figures").glob("*.png")))
    want = (f"pe-mujoco report {data} --figure role-weights --scenario paper --policy "
            f"{VARIANT} --out role-weights-paper-{VARIANT}.png")
    assert any(line.strip() == want for line in lines), lines
    out = tmp_path / "curves.png"
    assert cli.main(["report", str(data), "--figure", "learning-curves", "--policy",
                     VARIANT, "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert f"wrote {out} (Learning curves (Fig. 6)" in capsys.readouterr().out
    robustness = tmp_path / "robustness.png"
    assert cli.main(["report", str(data), "--figure", "robustness", "--body", "holonomic",
                     "--out", str(robustness)]) == 0
    assert robustness.read_bytes() == (report / "figures/robustness-paper-holonomic.png"
                                       ).read_bytes()


def test_figure_errors_name_the_flag_and_the_allowed_values(report, tmp_path, capsys):
    data = str(report / "data")
    out = str(tmp_path / "f.png")
    err = cli_error(["report", data, "--figure", "heatmap", "--out", out], capsys)
    assert "--figure 'heatmap'" in err and ", ".join(KINDS) in err
    err = cli_error(["report", data, "--figure", "role-weights", "--policy", "ppo",
                     "--out", out], capsys)
    assert "--policy 'ppo'" in err and f"mhddpg, {VARIANT}" in err
    err = cli_error(["report", data, "--figure", "profile", "--scenario", "surround-k3",
                     "--out", out], capsys)
    assert "--scenario 'surround-k3'" in err and "paper" in err
    err = cli_error(["report", data, "--figure", "robustness", "--body", "diffdrive",
                     "--out", out], capsys)
    assert "--body 'diffdrive'" in err and "holonomic" in err
    err = cli_error(["report", data, "--figure", "profile"], capsys)
    assert "--out None" in err and "--out profile-paper.png" in err
    err = cli_error(["report", data, "--policy", VARIANT, "--out", str(tmp_path / "r")],
                    capsys)
    assert "--policy only goes with --figure KIND" in err


def test_the_profile_band_is_a_bootstrap_of_that_policy_alone():
    """Score distributions above each τ with a percentile band: a policy whose runs all
    score the same has no width; another's band holds its profile."""
    same = np.full((5, 2), 0.5)
    profile, low, high = profile_band(same)
    taus = np.linspace(0.0, 1.0, len(profile))
    assert list(profile) == list((taus < 0.5).astype(float))
    assert list(low) == list(profile) and list(high) == list(profile)
    rng = np.random.default_rng(3)
    scores = rng.random((6, 3))
    profile, low, high = profile_band(scores)
    assert np.all(low <= profile + 1e-12) and np.all(profile <= high + 1e-12)
    assert np.any(high - low > 0.1)
    again = profile_band(scores)
    assert all(np.array_equal(a, b) for a, b in zip(again, (profile, low, high), strict=True))


def test_the_committed_reports_stay_within_their_budget():
    """``docs/results`` within 25 MB, no report over 8 MB, about 20 figures at most each."""
    results = ROOT / "docs" / "results"
    size = {p: sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
            for p in results.iterdir() if p.is_dir()}
    total = sum(f.stat().st_size for f in results.rglob("*") if f.is_file())
    assert total <= 25 * MB, f"docs/results holds {total / MB:.1f} MB"
    for report, n in size.items():
        assert n <= 8 * MB, f"{report.name} holds {n / MB:.1f} MB"
        figures = list((report / "figures").glob("*.png"))
        assert len(figures) <= 20, f"{report.name} keeps {len(figures)} figures"
