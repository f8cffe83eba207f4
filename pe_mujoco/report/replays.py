"""Replays of a study (``pe-mujoco report --replays``): one interactive page
(``replay.page``) per learner and heuristic, on the scenario and seed of the episode strip
(Fig. 10), played on the MuJoCo arena.

Each learner plays the run the strip's rule picks among its own runs: the highest grid
success on the scenario (ties: the first listed), so the strip's Multi-Head DDPG run is the
reference's. The pages need the runs' checkpoints: a SWEEP_DIR, not a report's ``data/``
(which keeps none); without them, or without a strip, there is nothing to replay.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..files import atomic_write_text
from .data import entry_of

FOLDER = "replays"


def replay_policies(study: Any) -> list[tuple[str, str, dict[str, Any]]]:
    """(entry, policy, scenario fields) to replay: each ``algos`` entry's best run on the
    strip's scenario (its name), then each heuristic, on the game those runs were
    evaluated on (the SPEC's overrides included)."""
    strip = study.strip
    if not strip or not strip.get("run"):
        return []
    name = strip["scenario"]
    out = []
    for entry in study.algos():
        best, success = None, -1.0
        for e in study.evaluations:
            if (e["kind"] == "trained" and entry_of(e) == entry
                    and e["train_scenario"] == name and e["preset"] == name
                    and e["backend"] == "grid" and not e.get("backend_options")
                    and (e["success_rate"] or 0.0) > success):
                best, success = e, e["success_rate"] or 0.0
        if best is not None:
            out.append((entry, best["policy_id"], best["scenario"]))
    for h in study.heuristics():
        e = study.heuristic(h, name, "grid")
        if e is not None:
            out.append((h, h, e["scenario"]))
    return out


def write_replays(study: Any, sweep_dir: Path, out: Path, steps: int | None = None
                  ) -> list[tuple[str, str]]:
    """The pages into ``out/replays``; (caption, file relative to ``out``) of each; at most
    ``steps`` grid steps an episode (default: the whole episode)."""
    from ..algos import make_policy
    from ..algos.runs import has_policy
    from ..config import make_scenario
    from ..replay.page import replay_html
    from ..replay.trace import record_replay

    strip = study.strip
    written = []
    for entry, spec, fields in replay_policies(study):
        heuristic = spec in study.heuristics()
        if not heuristic and not has_policy(sweep_dir / spec):
            continue
        scenario = make_scenario(fields)
        policy = make_policy(spec if heuristic else str(sweep_dir / spec), scenario,
                             seed=strip["seed"])
        trace = record_replay(policy, scenario, strip["scenario"], strip["seed"], steps,
                              backend="mujoco", label=f"mujoco ({entry})")
        name = f"{FOLDER}/{entry}.html"
        (out / FOLDER).mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / name, replay_html([trace]))
        m = trace["meta"]
        who = entry if heuristic else f"{entry}: {spec}"
        written.append((f"{who}, {m['outcome']} in {m['steps']} steps", name))
    return written


def replays_markdown(replays: list[tuple[str, str]], scenario: str, seed: int) -> list[str]:
    """The report's section linking the pages."""
    lines = ["### Replays", "",
             f"The episode of Fig. 10 ({scenario}, seed {seed}, MuJoCo arena) played by every "
             "learner and heuristic, as interactive pages (one HTML file each, opens from "
             "disk): scrub, click a pursuer to see what it saw and why it moved.", ""]
    return lines + [f"- [{caption}]({file})" for caption, file in replays] + [""]
