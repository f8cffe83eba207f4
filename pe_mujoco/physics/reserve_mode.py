"""``conflicts="reserve"`` (DESIGN §5): the grid referee decides, the physics executes.

The referee (``GridGame.step``) plays the whole grid step first and records what happened in
which phase; the arena then replays the phases one after another, each starting in its own
slice of the substeps: pursuers (all at once, as the referee's permutation only ever lets a
pursuer enter a cell already left), then each evader sub-move slot of
``StepOutcome.evader_trace`` / ``evader_slot``, then the dynamic obstacles. Evaders captured
after the pursuers' phase vanish before any evader moves; those captured at the end vanish
after the step.
"""

from __future__ import annotations

import numpy as np

from ..grid.game import StepOutcome
from ..grid.rules import CAPTURED_AFTER_EVADERS, CAPTURED_AFTER_PURSUERS
from .controller import phase_starts
from .diffdrive import reserve_starts


class ReserveMode:
    """Executes the referee's decisions in the arena of every active environment."""

    def __init__(self, backend) -> None:
        sc, cfg = backend.scenario, backend.config
        self.n_pursuers, self.n_evaders = sc.n_pursuers, sc.n_evaders
        self.n_slots = sc.n_evaders * sc.evader_speed
        self.has_dynamic = sc.n_dynamic_obstacles > 0
        timing = backend.timing
        if timing is None:
            starts = phase_starts(1 + self.n_slots + int(self.has_dynamic), cfg).tolist()
        else:
            starts = reserve_starts(sc, cfg.phase_gap, timing, cfg.substeps)
        self.starts = starts
        self.lengths = [b - a for a, b in zip(starts, [*starts[1:], cfg.substeps], strict=True)]
        self.glide_from = starts[-1]
        self.substeps = cfg.substeps
        # Boxes glide over the rest of the step; beside robots, once the robots leaving
        # their cells are far enough out (diffdrive.BOX_LAG).
        rest = cfg.substeps - self.glide_from
        self.glide = (0, rest) if timing is None else timing.box_glide(rest)

    def step(self, backend, actions: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        game = backend.game
        old_dynamic = game.dynamic_obstacles.copy() if self.has_dynamic else None
        alive_before = game.alive.copy()
        out = game.step(actions, active)
        envs = range(backend.num_envs) if active is None else np.flatnonzero(active)

        def step_env(b: int) -> None:
            self._execute(backend.arenas[b], game, out, b, old_dynamic)
            backend.settle_cells((b,), alive_before)

        backend.run_envs(step_env, envs)
        return out

    def _execute(self, arena, game, out: StepOutcome, b: int, old_dynamic) -> None:
        P, lengths = self.n_pursuers, self.lengths
        targets = arena.targets
        targets[:P] = game.pursuers[b]
        arena.advance(lengths[0])
        phase = out.captured_phase[b]
        captured = phase.any()
        if captured:
            for e in np.flatnonzero(phase == CAPTURED_AFTER_PURSUERS):
                arena.show_evader(int(e), False)
        trace = out.evader_trace[b]
        for s in range(self.n_slots):
            # Evaders that have not moved yet, or already have, sit at their targets in
            # the trace, so the whole row is the slot's targets.
            targets[P:] = trace[s]
            arena.advance(lengths[1 + s])
        if self.has_dynamic:
            wait, glide = self.glide
            arena.advance(wait)
            arena.glide(old_dynamic[b], game.dynamic_obstacles[b], glide)
        if captured:
            for e in np.flatnonzero(phase == CAPTURED_AFTER_EVADERS):
                arena.show_evader(int(e), False)
