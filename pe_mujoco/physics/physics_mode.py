"""``conflicts="physics"`` (DESIGN §5): every requested move goes to the controllers at once
and real collisions decide; the discretisation layer reports the resulting cells.

The referee's own rule functions still make every decision that is not a collision:
the evaders' choice of sub-move (``rules.evader_submove``, from the cells at the start of
each sub-move slice), the obstacles' heading (``rules.move_dynamic_obstacles``), the capture
check and its rewards (``rules.capture_check``) and the step count (``end_of_step``).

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
from ..grid.game import GameStateError, StepOutcome, end_of_step, validate_actions
from ..grid.rules import CAPTURED_AFTER_EVADERS, DYNAMIC, MOVES, PURSUER, STAY


@njit(cache=True, nogil=True)
def aim_pursuers(pursuers_b, acts_b, target_p, targets):
    """Every pursuer's requested cell (``target_p``) and its controller target."""
    for p in range(acts_b.shape[0]):
        for k in range(2):
            target_p[p, k] = pursuers_b[p, k] + MOVES[acts_b[p], k]
            targets[p, k] = target_p[p, k]


@njit(cache=True, nogil=True)
def plan_evaders(b, occ, pursuers, evaders, alive, rng, r_s2, blocked, plan_occ, plan,
                 targets, first):
    """One sub-move of each live evader of env ``b`` by ``rules.evader_submove`` (live
    evaders in a random order) on a copy of the board with ``blocked`` cells added; the
    chosen cells go to ``plan[0]`` and to the controller ``targets[first + e]``."""
    rules.copy_board(plan_occ[0], occ[b])
    for i in range(blocked.shape[0]):
        plan_occ[0, blocked[i, 0], blocked[i, 1]] = DYNAMIC
    rules.copy_cells(plan[0], evaders[b])
    order = np.flatnonzero(alive[b])
    state = rng[b:b + 1]
    rules.shuffle(order, len(order), state, 0)  # as the referee orders evaders
    for e in order:
        rules.evader_submove(0, e, plan_occ, pursuers[b:b + 1], plan, state, r_s2)
        targets[first + e, 0] = plan[0, e, 0]
        targets[first + e, 1] = plan[0, e, 1]


@njit(cache=True, nogil=True)
def plan_obstacles(b, occ, dynamic, headings, rng, target_p, target_e, plan_occ, plan):
    """``plan[0]``: env ``b``'s dynamic obstacles after ``rules.move_dynamic_obstacles`` on
    a copy of the board where every agent's target cell also counts as occupied."""
    rules.copy_board(plan_occ[0], occ[b])
    W, H = plan_occ.shape[1], plan_occ.shape[2]
    for cells in (target_p, target_e):
        for i in range(cells.shape[0]):
            x, y = cells[i, 0], cells[i, 1]
            if 0 <= x < W and 0 <= y < H:
                plan_occ[0, x, y] = PURSUER
    rules.copy_cells(plan[0], dynamic[b])
    rules.move_dynamic_obstacles(0, plan_occ, plan, headings[b:b + 1], rng[b:b + 1])


@njit(cache=True, nogil=True)
def judge(b, acts, target_p, occ, pursuers, evaders, alive, surround, k, walls_count,
          capture_reward, penalty, rewards64, invalid, captured_phase, trace) -> bool:
    """After the collisions: invalid moves (-r_m, Eq. 6) and the referee's capture check
    on the resulting cells; return whether an evader was captured."""
    for p in range(acts.shape[1]):
        if acts[b, p] != STAY and (pursuers[b, p, 0] != target_p[p, 0]
                                   or pursuers[b, p, 1] != target_p[p, 1]):
            invalid[b, p] = True
            rewards64[b, p] -= penalty
    rules.capture_check(b, occ, pursuers, evaders, alive, surround, k, walls_count,
                         capture_reward, rewards64, captured_phase, CAPTURED_AFTER_EVADERS)
    for s in range(trace.shape[1]):
        rules.copy_cells(trace[b, s], evaders[b])
    captured = False
    for e in range(captured_phase.shape[1]):
        captured |= captured_phase[b, e] != 0
    return captured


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
        self.timing = backend.timing  # robots: boxes glide late in the first slice
        self.bounds = [j * cfg.substeps // sc.evader_speed for j in range(sc.evader_speed + 1)]
        self.r_s2 = sc.r_s * sc.r_s
        self.rewards64 = np.zeros((B, P), np.float64)
        # Planning scratch, one slot per env (envs may run on any thread).
        self._occ = np.zeros((B, 1, sc.width, sc.height), np.int8)
        self._evaders = np.zeros((B, 1, E, 2), np.int64)
        self._dynamic = np.zeros((B, 1, sc.n_dynamic_obstacles, 2), np.int64)
        self._no_cells = np.zeros((0, 2), np.int64)
        self._target_p = np.zeros((B, P, 2), np.int64)
        self.has_dynamic = sc.n_dynamic_obstacles > 0
        self.surround = sc.capture == "surround"
        slots = E * sc.evader_speed
        self.out = StepOutcome(
            rewards=np.zeros((B, P), np.float32), invalid=np.zeros((B, P), np.bool_),
            captured_phase=np.zeros((B, E), np.int8),
            evader_trace=np.zeros((B, slots, E, 2), np.int64),
            evader_slot=np.full((B, slots), -1, np.int64),
            terminated=np.zeros(B, np.bool_), truncated=np.zeros(B, np.bool_))

    def step(self, backend, actions: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        game, sc = backend.game, self.sc
        if not game.started.all():
            b = int(np.flatnonzero(~game.started)[0])
            raise GameStateError(f"env {b}: step() called before reset()")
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
        if not active.all():
            out.evader_trace[~active] = game.evaders[~active][:, None]
        alive_before = game.alive.copy()
        backend.run_envs(lambda b: self._execute(backend, b, acts, alive_before),
                         np.flatnonzero(active))
        end_of_step(game.alive, game.t, active, sc.max_steps, self.rewards64, out.rewards,
                     out.terminated, out.truncated, game.ended)
        return out

    def _execute(self, backend, b: int, acts: np.ndarray, alive_before: np.ndarray) -> None:
        game, sc, out = backend.game, self.sc, self.out
        arena, P = backend.arenas[b], sc.n_pursuers
        target_p, plan_occ, plan_e = self._target_p[b], self._occ[b], self._evaders[b]
        aim_pursuers(game.pursuers[b], acts[b], target_p, arena.targets)
        plan_evaders(b, game.occ, game.pursuers, game.evaders, game.alive, game.rng_state,
                     self.r_s2, self._no_cells, plan_occ, plan_e, arena.targets, P)
        if self.has_dynamic:
            old_dyn = game.dynamic_obstacles[b].copy()
            plan_d = self._dynamic[b]
            plan_obstacles(b, game.occ, game.dynamic_obstacles, game.headings, game.rng_state,
                           target_p, plan_e[0], plan_occ, plan_d)
            new_dyn = plan_d[0].copy()
        for j in range(sc.evader_speed):
            if j > 0:  # the next sub-move is chosen from the cells the bodies hold now
                backend.settle_cells((b,), alive_before, referee=False)
                plan_evaders(b, game.occ, game.pursuers, game.evaders, game.alive,
                             game.rng_state, self.r_s2,
                             new_dyn if self.has_dynamic else self._no_cells,
                             plan_occ, plan_e, arena.targets, P)
            n = self.bounds[j + 1] - self.bounds[j]
            if self.has_dynamic and self.timing is None:
                arena.glide(old_dyn, new_dyn, n, done=self.bounds[j], total=self.substeps)
            elif self.has_dynamic and j == 0:
                wait, glide = self.timing.box_glide(n)
                arena.advance(wait)
                arena.glide(old_dyn, new_dyn, glide)
            else:
                arena.advance(n)
        if self.has_dynamic:
            game.dynamic_obstacles[b] = new_dyn
        backend.settle_cells((b,), alive_before, referee=False)
        if judge(b, acts, target_p, game.occ, game.pursuers, game.evaders, game.alive,
                 self.surround, sc.k, sc.walls_count, sc.capture_reward,
                 sc.invalid_move_penalty, self.rewards64, out.invalid, out.captured_phase,
                 out.evader_trace):
            for e in np.flatnonzero(out.captured_phase[b]):
                arena.show_evader(int(e), False)
