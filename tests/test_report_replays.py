"""``pe-mujoco report --replays``: a replay page per learner and heuristic of the study, on
the episode of Fig. 10, linked from the report beside the figures."""

from __future__ import annotations

import json
import re

from pe_mujoco.report.data import load_study
from pe_mujoco.report.markdown import report_markdown
from pe_mujoco.report.replays import replay_policies, write_replays
from pe_mujoco.report.tables import summarise


def test_report_links_a_replay_per_learner_and_heuristic(tiny_sweep, tmp_path):
    study = load_study(tiny_sweep)
    assert study.strip and study.strip.get("run")
    chosen = replay_policies(study)
    assert [c[0] for c in chosen] == [*study.algos(), *study.heuristics()]
    # The reference plays the strip's own run, on the game its runs were evaluated on.
    assert chosen[0][1] == study.strip["run"]
    pages = write_replays(study, tiny_sweep, tmp_path, steps=6)
    assert [file for _, file in pages] == [f"replays/{c[0]}.html" for c in chosen]
    for (caption, file), (entry, _, fields) in zip(pages, chosen, strict=True):
        text = (tmp_path / file).read_text()
        data = json.loads(re.search(r'id="trace-data">(.*?)</script>', text).group(1))[0]
        meta = data["meta"]
        assert (meta["backend"], meta["seed"], meta["n_pursuers"]) == (
            "mujoco", study.strip["seed"], fields["n_pursuers"])
        assert entry in caption and meta["outcome"] in caption and meta["steps"] <= 6
    summary = summarise(study)
    plain = report_markdown(study, summary, {})
    linked = report_markdown(study, summary, {}, replays=pages)
    assert "### Replays" not in plain
    for _, file in pages:
        assert f"]({file})" in linked
