"""Every figure a report can draw, the few it keeps, and drawing any one on demand.

A figure shows one comparison, never every row of the SPEC, so a report that grows by a
row (a variant, an algorithm) rewrites only the figures of that row. Per training scenario:

- the *core* comparison: the reference and every algorithm of ``algos`` that is not a
  variant (the heuristics beside them where they have numbers): learning curves,
  performance profile, role weights by situation, robustness curves per body;
- each other variant beside the reference, in the same four kinds;
- per traced entry, Figs. 7-9: role weights over time, mean weight per pursuer, weights
  against forces.

The report keeps the core figures, the reference's mean weights per pursuer on every
scenario, its role weights over time and weights against forces on the first scenario, and
the episode strip; everything else stays as data in ``data/`` and is drawn by
``pe-mujoco report DATA --figure KIND --scenario S --policy P --out FILE.png``.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..validate import ConfigError
from . import figures as fig
from .data import Study, entry_of
from .robustness import robustness_summary
from .robustness_figures import report_figure
from .roles import roles_figure, roles_summary

COMPARED = ("learning-curves", "profile", "role-situations", "robustness")
"""Kinds of figure that compare rows: the core rows, or one variant beside the reference."""
TRACED = ("role-weights", "weight-heatmap", "weights-vs-forces")
"""Kinds of figure of one traced entry of ``algos``."""
KINDS = (*COMPARED, *TRACED, "episode-strip")
CAPTIONS = {
    "learning-curves": "Learning curves (Fig. 6): mean and 95 % band over seeds",
    "profile": "Performance profile (rliable score distributions, grid)",
    "role-situations": "Mean role weight per situation",
    "robustness": "Robustness curves",
    "role-weights": "Role weights over time per pursuer (Fig. 7)",
    "weight-heatmap": "Mean role weight per pursuer (Fig. 8)",
    "weights-vs-forces": "Weights against force magnitudes (Fig. 9)",
}


@dataclass(frozen=True)
class Figure:
    """One figure of a report: what it shows, its file name, and whether the report keeps
    it. ``policy``: the variant beside the reference (compared kinds; None for the core
    rows) or the entry drawn (traced kinds); ``body``: the robustness figure's."""

    kind: str
    scenario: str
    file: str
    caption: str
    kept: bool
    policy: str | None = None
    body: str | None = None
    group: str | None = None
    """A robustness figure of one ``[transfer]`` group: its rows beside its baseline."""

    def command(self, data: str = "data") -> str:
        """The command that draws this figure from a report's ``data``."""
        parts = [f"pe-mujoco report {data} --figure {self.kind}"]
        if self.kind != "episode-strip":
            parts.append(f"--scenario {self.scenario}")
        if self.policy is not None or self.group is not None:
            parts.append(f"--policy {self.group or self.policy}")
        if self.body is not None:
            parts.append(f"--body {self.body}")
        return " ".join([*parts, f"--out {self.file}"])


def core(study: Study) -> list[str]:
    """The rows of every kept comparison: the reference and the SPEC's algorithms that are
    not variants, in the SPEC's order."""
    ref, variants = study.reference(), study.variants()
    return [a for a in study.algos() if a == ref or a not in variants]


class Catalogue:
    """The figures of one study, and how to draw each (the per-scenario summaries it
    needs are computed once, on first use)."""

    def __init__(self, study: Study) -> None:
        self.study = study
        self._roles: dict[str, Any] = {}
        self._robustness: dict[str, Any] = {}
        self.figures = self._list()

    # ------------------------------------------------------------------------- listing
    def roles(self, scenario: str) -> dict[str, Any] | None:
        if scenario not in self._roles:
            self._roles[scenario] = roles_summary(self.study, scenario)
        return self._roles[scenario]

    def robustness(self, scenario: str) -> dict[str, Any] | None:
        if scenario not in self._robustness:
            self._robustness[scenario] = robustness_summary(self.study, scenario)
        return self._robustness[scenario]

    def _rows(self, kind: str, scenario: str, body: str | None = None) -> set[str]:
        """The policies that have what a compared figure of ``kind`` draws."""
        study = self.study
        if kind == "learning-curves":
            return {entry_of(t) for t in study.training.values() if t["scenario"] == scenario}
        if kind == "profile":
            return {p for p in [*study.algos(), *study.heuristics()]
                    if fig.profile_scores(study, scenario, p) is not None}
        if kind == "role-situations":
            roles = self.roles(scenario)
            return set(roles["rows"]) if roles else set()
        robustness = self.robustness(scenario)
        if robustness is None or body not in robustness["bodies"]:
            return set()
        return {p for panel in robustness["bodies"][body].values() for p in panel["policies"]}

    def _list(self) -> list[Figure]:
        study = self.study
        ref, variants = study.reference(), study.variants()
        rows, others = core(study), [a for a in study.algos() if a not in core(study)]
        out: list[Figure] = []
        bodies = list((study.spec.get("robustness") or {}).get("bodies", []))
        for i, scenario in enumerate(study.spec["scenarios"]):
            for kind in COMPARED:
                for body in (bodies if kind == "robustness" else [None]):
                    have = self._rows(kind, scenario, body)
                    where = f"-{body}" if body else ""
                    shown = rows + (study.heuristics() if kind in ("profile", "robustness")
                                    else [])
                    if have & set(shown):
                        out.append(Figure(kind, scenario, f"{kind}-{scenario}{where}.png",
                                          self._caption(kind, scenario, None, body), True,
                                          body=body))
                    for v in (v for v in others if v in have):
                        out.append(Figure(kind, scenario, f"{kind}-{scenario}{where}-{v}.png",
                                          self._caption(kind, scenario, v, body), False,
                                          policy=v, body=body))
            out += self._group_figures(scenario, bodies)
            for entry in study.algos():
                traces = study.traces_of(entry, scenario)
                if not traces:
                    continue
                suffix = f"-{entry}" if entry in variants else ""
                forces = any(r[3] is not None for r in fig.roles(traces[0]))
                for kind in TRACED:
                    if kind == "weights-vs-forces" and not forces:
                        continue
                    kept = entry == ref and (kind == "weight-heatmap" or i == 0)
                    out.append(Figure(kind, scenario, f"{kind}-{scenario}{suffix}.png",
                                      self._caption(kind, scenario, entry), kept,
                                      policy=entry))
        strip = study.strip
        if study.strip_png is not None and strip and strip.get("run"):
            out.append(Figure("episode-strip", strip["scenario"], "episode-strip.png",
                              f"An episode on the MuJoCo arena (Fig. 10): {strip['run']}, "
                              f"seed {strip['seed']}, steps "
                              f"{', '.join(map(str, strip['steps']))}", True))
        return out

    def _group_figures(self, scenario: str, bodies: list[str]) -> list[Figure]:
        """One kept robustness figure per body and ``[transfer]`` group that has curves:
        the group's robust rows over its grid-trained baseline, the heuristics beside."""
        out = []
        for body in bodies:
            have = self._rows("robustness", scenario, body)
            for group, rows in self.study.transfer_groups().items():
                if have & set(rows):
                    names = ", ".join(fig.label(self.study, r) for r in rows)
                    out.append(Figure("robustness", scenario,
                                      f"transfer-robustness-{scenario}-{body}-{group}.png",
                                      f"{CAPTIONS['robustness']}, {body}: {names}", True,
                                      body=body, group=group))
        return out

    def _caption(self, kind: str, scenario: str, policy: str | None,
                 body: str | None = None) -> str:
        study = self.study
        text = CAPTIONS[kind]
        if kind == "role-situations":
            text = f"{text}, {scenario}"
        if kind == "robustness":
            text = f"{text}, {body}"
        if kind in COMPARED:
            if policy is not None:
                text += (f", {fig.label(study, policy)} beside "
                         f"{fig.label(study, study.reference())}")
            return text
        traces = study.traces_of(policy, scenario)
        if kind == "weights-vs-forces":
            return text + (f", {study.labels()[policy]}: all its traced runs"
                           if policy in study.variants() else ", all traced runs")
        who = f"{study.labels()[policy]}: " if policy in study.variants() else ""
        return f"{text}, {who}{_shown_trace(study, scenario, policy, traces)['run']}"

    # ------------------------------------------------------------------------- drawing
    def find(self, kind: str, scenario: str | None = None, policy: str | None = None,
             body: str | None = None) -> Figure:
        """The figure the flags name; a ConfigError names the flag that does not fit and
        the values it could take."""
        if kind not in KINDS:
            raise ConfigError(f"--figure {kind!r}: not a figure; choose one of "
                              f"{', '.join(KINDS)} (or 'list')")
        of_kind = [f for f in self.figures if f.kind == kind]
        if not of_kind:
            raise ConfigError(f"--figure {kind}: this study has no such figure (it has "
                              f"{', '.join(sorted({f.kind for f in self.figures}))})")
        if kind == "episode-strip":
            return of_kind[0]
        scenarios = list(dict.fromkeys(f.scenario for f in of_kind))
        scenario = scenario or scenarios[0]
        _check("--scenario", scenario, scenarios, kind)
        of_kind = [f for f in of_kind if f.scenario == scenario]
        if kind == "robustness":
            bodies = list(dict.fromkeys(f.body for f in of_kind))
            body = body or bodies[0]
            _check("--body", body, bodies, kind)
            of_kind = [f for f in of_kind if f.body == body]
        elif body is not None:
            raise ConfigError(f"--body: only --figure robustness has a body (not {kind})")
        if kind == "robustness" and policy in self.study.transfer_groups():
            return next(f for f in of_kind if f.group == policy)
        of_kind = [f for f in of_kind if f.group is None]
        if kind in COMPARED and policy in core(self.study):
            policy = None  # a core row: the core figure
        if kind in TRACED and policy is None:
            policy = self.study.reference()
        policies = [f.policy for f in of_kind]
        allowed = [p or "(none: the reference and the algorithms)" for p in policies]
        if policy not in policies:
            raise ConfigError(f"--policy {policy!r}: no --figure {kind} of it on "
                              f"{scenario}; choose one of {', '.join(allowed)}")
        return next(f for f in of_kind if f.policy == policy)

    def draw(self, figure: Figure, path: Path) -> bool:
        """Draw ``figure`` into ``path``; False when it holds nothing to draw."""
        return _DRAW[figure.kind](self, figure, path)

    def draw_learning_curves(self, f: Figure, path: Path) -> bool:
        return fig.learning_curves(self.study, f.scenario, self._compared(f), path)

    def draw_profile(self, f: Figure, path: Path) -> bool:
        return fig.performance_profile(self.study, f.scenario,
                                   [*self._compared(f), *self.study.heuristics()], path)

    def draw_role_situations(self, f: Figure, path: Path) -> bool:
        roles = self.roles(f.scenario)
        chosen = {p: roles["rows"][p] for p in self._compared(f) if p in roles["rows"]}
        roles_figure({**roles, "rows": chosen}, f.scenario, path, self.study.labels())
        return True

    def draw_robustness(self, f: Figure, path: Path) -> bool:
        if f.group is not None:
            return report_figure(self.robustness(f.scenario), f.body,
                                 [*self.study.transfer_groups()[f.group],
                                  *self.study.heuristics()], path, self.study.labels(),
                                 fig.colours(self.study))
        return report_figure(self.robustness(f.scenario), f.body,
                             [*self._compared(f), *self.study.heuristics()], path,
                             self.study.labels(), fig.colours(self.study))

    def draw_traced(self, f: Figure, path: Path) -> bool:
        traces = self.study.traces_of(f.policy, f.scenario)
        if f.kind == "weights-vs-forces":
            return fig.weights_vs_forces(traces, path)
        trace = _shown_trace(self.study, f.scenario, f.policy, traces)
        (fig.role_weights if f.kind == "role-weights" else fig.weight_heatmap)(trace, path)
        return True

    def draw_strip(self, f: Figure, path: Path) -> bool:
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(self.study.strip_png, path)
        return True

    def _compared(self, f: Figure) -> list[str]:
        """The rows of a compared figure: the core rows, or the reference and the
        variant."""
        if f.policy is None:
            return core(self.study)
        return [self.study.reference(), f.policy]


_DRAW: dict[str, Callable[[Catalogue, Figure, Path], bool]] = {
    "learning-curves": Catalogue.draw_learning_curves,
    "profile": Catalogue.draw_profile,
    "role-situations": Catalogue.draw_role_situations,
    "robustness": Catalogue.draw_robustness,
    **dict.fromkeys(TRACED, Catalogue.draw_traced),
    "episode-strip": Catalogue.draw_strip,
}


def _check(flag: str, value: str, allowed: list[str], kind: str) -> None:
    if value not in allowed:
        raise ConfigError(f"{flag} {value!r}: no --figure {kind} there; choose one of "
                          f"{', '.join(allowed)}")


def _shown_trace(study: Study, scenario: str, entry: str,
                 traces: list[dict[str, Any]]) -> dict[str, Any]:
    """The trace Figs. 7 and 8 show: the seed of ``entry`` with the highest grid success
    on ``scenario`` (the lowest seed on a tie), else the first traced run."""
    rows = [e for e in study.evaluations if e["kind"] == "trained" and entry_of(e) == entry
            and e["train_scenario"] == scenario and e["preset"] == scenario
            and e["backend"] == "grid"]
    best = max(rows, key=lambda e: (e["success_rate"], -e["seed"]))["policy_id"] if rows else ""
    return study.traces.get(best, traces[0])
