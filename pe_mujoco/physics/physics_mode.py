"""``conflicts="physics"`` (DESIGN §5): every requested move goes to the controllers at once
and real collisions decide; the discretisation layer reports the resulting cells.

The referee's own rule functions still make every decision that is not a collision:
the evaders' choice of sub-move (``rules._evader_submove``, from the cells at the start of
each sub-move slice), the obstacles' heading (``rules._move_dynamic_obstacles``), the capture
check and its rewards (``rules._capture_check``) and the step count (``_end_of_step``).

**Invalid move** here: a pursuer asked for a move (not ``stay``) and, at the end of the grid
step, its cell is not the requested neighbour cell: a wall, an obstacle or another body
stopped it or it is still short of ``snap_margin`` of the new centre. It costs r_m (Eq. 6).
Captures are checked once per step, on the cells at its end (phase code
``CAPTURED_AFTER_EVADERS``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..config import ConfigError
from ..grid import rules
from ..grid.game import GameStateError, StepOutcome, _end_of_step, validate_actions
from ..grid.rng import randbelow
from ..grid.rules import CAPTURED_AFTER_EVADERS, DYNAMIC, MOVES, PURSUER, STAY


@njit(cache=True)
def plan_evaders(b, occ, pursuers, evaders, alive, rng, r_s2, blocked, plan_occ, plan):
    """``plan[0]``: env ``b``'s evaders after one sub-move each (``rules._evader_submove``),
    live evaders in a random order, on a copy of the board with ``blocked`` cells added."""
    plan_occ[0] = occ[b]
    for i in range(blocked.shape[0]):
        plan_occ[0, blocked[i, 0], blocked[i, 1]] = DYNAMIC
    plan[0] = evaders[b]
    order = np.flatnonzero(alive[b])
    state = rng[b:b + 1]
    for i in range(len(order) - 1, 0, -1):  # Fisher-Yates, as the referee orders evaders
        j = randbelow(state, 0, i + 1)
        order[i], order[j] = order[j], order[i]
    for e in order:
        rules._evader_submove(0, e, plan_occ, pursuers[b:b + 1], plan, state, r_s2)


@njit(cache=True)
def plan_obstacles(b, occ, dynamic, headings, rng, targets, plan_occ, plan):
    """``plan[0]``: env ``b``'s dynamic obstacles after ``rules._move_dynamic_obstacles`` on
    a copy of the board where every agent's target cell also counts as occupied."""
    plan_occ[0] = occ[b]
    W, H = plan_occ.shape[1], plan_occ.shape[2]
    for i in range(targets.shape[0]):
        x, y = targets[i, 0], targets[i, 1]
        if 0 <= x < W and 0 <= y < H:
            plan_occ[0, x, y] = PURSUER
    plan[0] = dynamic[b]
    rules._move_dynamic_obstacles(0, plan_occ, plan, headings[b:b + 1], rng[b:b + 1])


class PhysicsMode:
    """Sends the pursuers' moves and the evaders' choices to the arena and lets it collide."""

    def __init__(self, backend) -> None:
        sc, cfg = backend.scenario, backend.config
        B, P, E = backend.num_envs, sc.n_pursuers, sc.n_evaders
        if cfg.substeps < sc.evader_speed:
            raise ConfigError(f"substeps must be >= evader_speed ({sc.evader_speed}) in "
                             f"physics mode (one slice per sub-move), got {cfg.substeps}")
        self.sc = sc
        self.substeps = cfg.substeps
        self.bounds = [j * cfg.substeps // sc.evader_speed for j in range(sc.evader_speed + 1)]
        self.r_s2 = sc.r_s * sc.r_s
        self.rewards64 = np.zeros((B, P), np.float64)
        self._occ = np.zeros((1, sc.width, sc.height), np.int8)
        self._evaders = np.zeros((1, E, 2), np.int64)
        self._dynamic = np.zeros((1, sc.n_dynamic_obstacles, 2), np.int64)
        self._no_cells = np.zeros((0, 2), np.int64)
        slots = E * sc.evader_speed
        self.out = StepOutcome(
            rewards=np.zeros((B, P), np.float32), invalid=np.zeros((B, P), np.bool_),
            captured_phase=np.zeros((B, E), np.int8),
            evader_trace=np.zeros((B, slots, E, 2), np.int64),
            evader_slot=np.full((B, slots), -1, np.int64),
            terminated=np.zeros(B, np.bool_), truncated=np.zeros(B, np.bool_))

    def step(self, backend, actions: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        game, sc = backend.game, self.sc
        acts = validate_actions(actions, (backend.num_envs, sc.n_pursuers))
        active = np.ones(backend.num_envs, np.bool_) if active is None else active
        if (game.ended & active).any():
            b = int(np.flatnonzero(game.ended & active)[0])
            raise GameStateError(f"env {b}: step() called after the episode ended; "
                                 f"call reset() first")
        out = self.out
        self.rewards64[:] = 0.0
        out.invalid[:] = False
        out.captured_phase[:] = 0
        out.evader_trace[:] = game.evaders[:, None]
        for b in np.flatnonzero(active):
            self._execute(backend, int(b), acts[b])
        _end_of_step(game.alive, game.t, active, sc.max_steps, self.rewards64, out.rewards,
                     out.terminated, out.truncated, game.ended)
        return out

    def _choose_evaders(self, game, b: int, blocked: np.ndarray) -> np.ndarray:
        """Each live evader's next cell by the referee's rule, in a random order."""
        plan_evaders(b, game.occ, game.pursuers, game.evaders, game.alive, game.rng_state,
                     self.r_s2, blocked, self._occ, self._evaders)
        return self._evaders[0]

    def _choose_obstacles(self, game, b: int, targets: np.ndarray) -> np.ndarray:
        """Dynamic obstacles' next cells by the referee's rule, avoiding every target cell."""
        plan_obstacles(b, game.occ, game.dynamic_obstacles, game.headings, game.rng_state,
                       targets, self._occ, self._dynamic)
        return self._dynamic[0].copy()

    def _execute(self, backend, b: int, acts: np.ndarray) -> None:
        game, sc, out = backend.game, self.sc, self.out
        arena, P = backend.arenas[b], sc.n_pursuers
        alive_before = game.alive.copy()
        target_p = game.pursuers[b] + MOVES[acts]
        arena.targets[:P] = target_p
        chosen = self._choose_evaders(game, b, self._no_cells)
        live = game.alive[b]
        arena.targets[P:][live] = chosen[live]
        has_dynamic = sc.n_dynamic_obstacles > 0
        if has_dynamic:
            old_dyn = game.dynamic_obstacles[b].copy()
            new_dyn = self._choose_obstacles(game, b, np.concatenate([target_p, chosen]))
        for j in range(sc.evader_speed):
            if j > 0:
                backend.settle_cells([b], alive_before, referee=False)
                chosen = self._choose_evaders(game, b, new_dyn if has_dynamic
                                              else self._no_cells)
                arena.targets[P:][live] = chosen[live]
            n = self.bounds[j + 1] - self.bounds[j]
            if has_dynamic:
                arena.glide(old_dyn, new_dyn, n, done=self.bounds[j], total=self.substeps)
            else:
                arena.advance(n)
        if has_dynamic:
            game.dynamic_obstacles[b] = new_dyn
        backend.settle_cells([b], alive_before, referee=False)
        invalid = (acts != STAY) & (game.pursuers[b] != target_p).any(axis=1)
        out.invalid[b] = invalid
        self.rewards64[b] -= sc.invalid_move_penalty * invalid
        rules._capture_check(b, game.occ, game.pursuers, game.evaders, game.alive,
                             sc.capture == "surround", sc.k, sc.walls_count, sc.capture_reward,
                             self.rewards64, out.captured_phase, CAPTURED_AFTER_EVADERS)
        for e in np.flatnonzero(out.captured_phase[b]):
            arena.show_evader(int(e), False)
        out.evader_trace[b] = game.evaders[b]
