"""The report's role weights by situation: a row per Multi-Head DDPG entry under its label
in the SPEC's order, the mean over seeds of each head's weight per situation with the
dominant head in bold (recomputed here from the roles files), a sentence per row, a
figure; no such section without roles results."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import rebuilt_without

from pe_mujoco.commands import cli
from pe_mujoco.report.roles import row_finding

LABEL = "MH-DDPG + flank/search/hold"
SITUATIONS = ("none", "visible", "adjacent")


@pytest.fixture(scope="module")
def report(variant_sweep, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("roles-report") / "results"
    assert cli.main(["report", str(variant_sweep), "--out", str(out)]) == 0
    return out


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.split("|")[1:-1]]


def _section(text: str) -> list[str]:
    return text.split("### Role weights by situation", 1)[1].split("\n### ", 1)[0].splitlines()


def _expected(sweep: Path, entry: str) -> dict[str, dict]:
    """Per situation, from the roles files of ``entry``'s two seeds: the mean over seeds of
    each head's weight and of the situation's share, the head of the largest mean."""
    runs = [json.loads((sweep / f"results/{entry}-paper-s{s}/roles.json").read_text())
            for s in (0, 1)]
    out = {}
    for sit in SITUATIONS:
        seen = [r for r in runs if r["situations"][sit]["pursuer_steps"]]
        share = np.mean([r["situations"][sit]["pursuer_steps"] / r["pursuer_steps"]
                         for r in runs])
        mean = {h: np.mean([r["situations"][sit]["mean_weights"][h] for r in seen])
                for h in runs[0]["heads"]} if seen else None
        out[sit] = {"share": share, "mean": mean,
                    "dominant": None if mean is None else max(mean, key=mean.get)}
    return out


def test_the_section_shows_each_row_with_its_dominant_heads(variant_sweep, report):
    text = (report / "README.md").read_text()
    lines = _section(text)
    header = next(line for line in lines if line.startswith("| policy |"))
    heads = _cells(header)[4:]
    assert heads == ["goal", "coh", "sep", "flank", "search", "hold"]
    rows = [line for line in lines if line.startswith("| ") and line != header
            and not line.startswith("|---")]
    assert [r.split(" | ")[0] for r in rows[::3]] == [
        "| Multi-Head DDPG", f"| {LABEL}", "| pursuit-only", "| equal-weights"]
    for i, (entry, label) in enumerate((("mhddpg", "Multi-Head DDPG"),
                                        ("mhddpg-plus", LABEL))):
        expected = _expected(variant_sweep, entry)
        for j, sit in enumerate(SITUATIONS):
            cells = _cells(rows[3 * i + j])
            assert cells[2] == sit and cells[1] == ("2" if j == 0 else "")
            assert cells[3] == f"{100 * expected[sit]['share']:.1f}"
            e = expected[sit]
            for h, cell in zip(heads, cells[4:], strict=True):
                if e["mean"] is None or h not in e["mean"]:
                    assert cell == "–", (entry, sit, h)
                    continue
                value = f"{e['mean'][h]:.2f}"
                assert cell == (f"**{value}**" if h == e["dominant"] else value), (entry, sit)
        finding = next(line for line in lines if line.startswith(f"- {label}: "))
        for sit in SITUATIONS:
            if expected[sit]["dominant"] is not None:
                assert expected[sit]["dominant"] in finding
    # The fixed heuristics: pursuit-only all goal; equal-weights every head tied, all bold.
    pursuit = _cells(rows[6])
    assert pursuit[4:7] == ["**1.00**", "0.00", "0.00"] and pursuit[7:] == ["–"] * 3
    assert _cells(rows[9])[4:7] == ["**0.33**"] * 3
    assert "![Mean role weight per situation, paper](figures/role-situations-paper.png)" in text
    png = report / "figures/role-situations-paper.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((report / "summary.json").read_text())["paper"]["roles"]
    assert list(summary["rows"]) == ["mhddpg", "mhddpg-plus"]
    assert list(summary["heuristics"]) == ["pursuit-only", "equal-weights"]
    plus = summary["rows"]["mhddpg-plus"]
    assert plus["seeds"] == [0, 1] and plus["episodes"] == 200
    for sit in SITUATIONS:
        assert plus["situations"][sit]["dominant"] == _expected(
            variant_sweep, "mhddpg-plus")[sit]["dominant"]
    assert (report / "data/mhddpg-plus-paper-s0/roles.json.gz").is_file()
    assert (report / "data/pursuit-only/roles-paper.json.gz").is_file()


def test_without_roles_results_the_report_has_no_such_section(report, tmp_path):
    out = rebuilt_without(report, tmp_path, "*/roles*.json.gz")
    assert "Role weights by situation" not in (out / "README.md").read_text()
    assert "roles" not in json.loads((out / "summary.json").read_text())["paper"]
    assert not (out / "figures/role-situations-paper.png").exists()
    # Everything else is the report with them, less the section and its figure.
    with_roles = (report / "README.md").read_text()
    head, rest = with_roles.split("### Role weights by situation", 1)
    assert (out / "README.md").read_text() == head + "### " + rest.split("\n### ", 1)[1]


def _row(situations: dict[str, tuple[dict[str, float], int, int] | None]) -> dict:
    """A summary row from ``situation -> (mean weights, seeds, seeds agreeing)``."""
    out = {}
    for sit in SITUATIONS:
        given = situations.get(sit)
        if given is None:
            out[sit] = {"share": 0.0, "seeds": 0, "mean_weights": None, "dominant": None,
                        "dominant_seeds": None}
            continue
        mean, seeds, agree = given
        out[sit] = {"share": 0.3, "seeds": seeds, "mean_weights": mean,
                    "dominant": max(mean, key=mean.get), "dominant_seeds": agree}
    return {"heads": list(next(v for v in situations.values() if v)[0]), "seeds": [0, 1, 2],
            "episodes": 200, "situations": out}


def test_the_finding_names_each_situations_dominant_head():
    row = _row({"none": ({"goal": 0.1, "search": 0.6, "flank": 0.3}, 3, 3),
                "visible": ({"goal": 0.5, "search": 0.1, "flank": 0.4}, 3, 2),
                "adjacent": ({"goal": 0.2, "search": 0.35, "flank": 0.45}, 3, 1)})
    assert row_finding("MH-DDPG + x", row) == (
        "MH-DDPG + x: search dominates when no evader is visible (0.60, 3 of 3 seeds), goal "
        "when one is visible but not adjacent (0.50, 2 of 3 seeds), flank when one is "
        "adjacent (0.45, 1 of 3 seeds).")
    same = _row({s: ({"goal": 0.7, "coh": 0.2, "sep": 0.1}, 3, 3) for s in SITUATIONS})
    assert row_finding("Multi-Head DDPG", same) == (
        "Multi-Head DDPG: goal dominates in every situation: with no evader visible (0.70, 3 "
        "of 3 seeds), with one visible but not adjacent (0.70, 3 of 3 seeds), with one "
        "adjacent (0.70, 3 of 3 seeds).")
    never = _row({"none": ({"goal": 0.2, "sep": 0.8}, 2, 2),
                  "visible": ({"goal": 0.9, "sep": 0.1}, 2, 2), "adjacent": None})
    assert row_finding("Multi-Head DDPG", never) == (
        "Multi-Head DDPG: sep dominates when no evader is visible (0.80, 2 of 2 seeds), goal "
        "when one is visible but not adjacent (0.90, 2 of 2 seeds); no pursuer-step had one "
        "adjacent.")
