"""Batched grid game: numpy state of B environments, reset, step (DESIGN §2).

``GridGame`` holds the state as arrays with a leading batch axis B (B = 1 is the single
environment) and delegates each step to the compiled referee in ``rules``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from ..config import Scenario
from . import rules
from .rules import DYNAMIC, EVADER, FREE, PURSUER, STATIC

N_ACTIONS = 5
OPTION_KEYS = ("pursuers", "evaders", "obstacles", "dynamic_obstacles", "headings")


class GameStateError(RuntimeError):
    """A call made in the wrong state (step before reset, step after the episode ended)."""


class ActionError(ValueError):
    """Actions of the wrong shape, dtype or range; the message names the agent."""


@dataclass
class StepOutcome:
    """What one batched step produced (arrays have a leading batch axis)."""

    rewards: np.ndarray  # (B, P) float32, Eq. 6 per pursuer
    invalid: np.ndarray  # (B, P) bool, move into a blocked cell
    captured_phase: np.ndarray  # (B, E) int8, rules.NOT_CAPTURED / ..._AFTER_PURSUERS / ...
    evader_trace: np.ndarray  # (B, E*speed, E, 2) evader cells after each sub-move slot
    evader_slot: np.ndarray  # (B, E*speed) evader moved in the slot, -1 none
    terminated: np.ndarray  # (B,) bool, every evader captured
    truncated: np.ndarray  # (B,) bool, t reached max_steps first


def validate_actions(actions: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Check discrete moves: integer dtype, ``shape``, each in {0..4}; return int64 array."""
    arr = np.asarray(actions)
    # Fast path for plain int arrays: np.issubdtype alone costs a third of a compiled step.
    if arr.dtype.kind not in "iu" and (
            arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer)):
        raise ActionError(
            f"actions must be integers in {{0, 1, 2, 3, 4}} (up, down, left, right, stay), "
            f"got dtype {arr.dtype}"
        )
    if arr.shape != shape:
        raise ActionError(f"actions must have shape {shape}, got {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() >= N_ACTIONS):
        bad = np.argwhere((arr < 0) | (arr >= N_ACTIONS))
        where = tuple(int(i) for i in bad[0])
        agent = f"pursuer_{where[-1]}" + (f" of env {where[0]}" if len(where) > 1 else "")
        raise ActionError(
            f"action {int(arr[where])} of {agent} is out of range; allowed: 0 up, 1 down, "
            f"2 left, 3 right, 4 stay"
        )
    return arr.astype(np.int64, copy=False)


@njit(cache=True)
def end_of_step(alive, t, active, max_steps, rewards64, rewards, terminated, truncated, ended):
    """Count the step of active envs and flag termination before truncation (DESIGN §2).

    One compiled pass: the eight numpy calls it replaces took three times the referee's step.
    """
    for b in range(alive.shape[0]):
        for a in range(rewards.shape[1]):
            rewards[b, a] = rewards64[b, a]
        if not active[b]:
            terminated[b] = False
            truncated[b] = False
            continue
        t[b] += 1
        every_captured = True
        for e in range(alive.shape[1]):
            if alive[b, e]:
                every_captured = False
        terminated[b] = every_captured
        truncated[b] = t[b] >= max_steps and not every_captured
        if terminated[b] or truncated[b]:
            ended[b] = True


class GridGame:
    """B independent grid games stepped together.

    Arrays (leading axis B): ``pursuers`` (B, P, 2), ``evaders`` (B, E, 2), ``alive`` (B, E),
    ``static_obstacles`` (B, S, 2), ``dynamic_obstacles`` (B, D, 2), ``headings`` (B, D),
    ``t`` (B,), ``occ`` (B, W, H) occupancy codes of ``rules``.
    """

    def __init__(self, scenario: Scenario, num_envs: int = 1):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self.scenario = sc = scenario
        self.num_envs = B = num_envs
        P, E = sc.n_pursuers, sc.n_evaders
        S, D = sc.n_static_obstacles, sc.n_dynamic_obstacles
        self.pursuers = np.zeros((B, P, 2), np.int64)
        self.evaders = np.zeros((B, E, 2), np.int64)
        self.alive = np.zeros((B, E), np.bool_)
        self.static_obstacles = np.zeros((B, S, 2), np.int64)
        self.dynamic_obstacles = np.zeros((B, D, 2), np.int64)
        self.headings = np.zeros((B, D), np.int64)
        self.t = np.zeros(B, np.int64)
        self.occ = np.zeros((B, sc.width, sc.height), np.int8)
        self.rng_state = np.zeros(B, np.uint64)
        self.started = np.zeros(B, np.bool_)
        self.ended = np.zeros(B, np.bool_)
        self._generators: list[np.random.Generator | None] = [None] * B
        slots = E * sc.evader_speed
        self._out = StepOutcome(
            rewards=np.zeros((B, P), np.float32),
            invalid=np.zeros((B, P), np.bool_),
            captured_phase=np.zeros((B, E), np.int8),
            evader_trace=np.zeros((B, slots, E, 2), np.int64),
            evader_slot=np.zeros((B, slots), np.int64),
            terminated=np.zeros(B, np.bool_),
            truncated=np.zeros(B, np.bool_),
        )
        self._rewards64 = np.zeros((B, P), np.float64)
        self._all_active = np.ones(B, np.bool_)  # read-only default of step(active=None)

    def spawn_episode_seed(self, b: int) -> np.random.SeedSequence:
        """A child of env ``b``'s seed for what else an episode draws (physics realism).

        Spawning does not advance the game's own stream, so the game plays the same with
        or without it; the k-th child after a seeded reset is the same for any batch size.
        """
        gen = self._generators[b]
        if gen is None:
            raise GameStateError(f"env {b}: spawn_episode_seed() called before reset()")
        return gen.bit_generator.seed_seq.spawn(1)[0]

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        seeds: Sequence[int | None] | None = None,
        envs: Sequence[int] | np.ndarray | None = None,
        options: Sequence[dict | None] | None = None,
    ) -> None:
        """Start new episodes in ``envs`` (default: all).

        ``seeds[i]`` reseeds env ``envs[i]``'s generator (None keeps its stream going);
        ``options[i]`` may fix its ``pursuers``, ``evaders``, ``obstacles`` (static),
        ``dynamic_obstacles`` and ``headings``; whatever is not fixed is drawn at random.
        """
        idx = np.arange(self.num_envs) if envs is None else np.asarray(envs, dtype=np.int64)
        n = len(idx)
        seeds = [None] * n if seeds is None else list(seeds)
        options = [None] * n if options is None else list(options)
        if len(seeds) != n or len(options) != n:
            raise ValueError(f"reset got {len(seeds)} seeds and {len(options)} options "
                             f"for {n} environments")
        for b, seed, opt in zip(idx, seeds, options, strict=True):
            self._reset_one(int(b), seed, opt)

    def _reset_one(self, b: int, seed: int | None, opt: dict | None) -> None:
        sc = self.scenario
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
            self._generators[b] = np.random.default_rng(int(seed))
        elif self._generators[b] is None:
            self._generators[b] = np.random.default_rng()
        gen = self._generators[b]
        fixed = _parse_options(opt, sc)
        # Order of DESIGN §2: static obstacles, pursuers, evaders (then dynamic obstacles),
        # each on a distinct free cell drawn uniformly.
        taken = np.zeros(sc.width * sc.height, np.bool_)
        for cells in fixed.values():
            if cells is not None and cells.ndim == 2:
                taken[cells[:, 0] * sc.height + cells[:, 1]] = True
        placed = {}
        for key, count in (("obstacles", sc.n_static_obstacles), ("pursuers", sc.n_pursuers),
                           ("evaders", sc.n_evaders),
                           ("dynamic_obstacles", sc.n_dynamic_obstacles)):
            if fixed.get(key) is not None:
                placed[key] = fixed[key]
                continue
            if not count:  # draws nothing, so skipping it leaves the random stream as is
                placed[key] = np.zeros((0, 2), np.int64)
                continue
            free = np.flatnonzero(~taken)
            flat = gen.choice(free, size=count, replace=False)
            taken[flat] = True
            cells = np.empty((count, 2), np.int64)
            np.divmod(flat, sc.height, out=(cells[:, 0], cells[:, 1]))
            placed[key] = cells
        heads = fixed.get("headings")
        if heads is None:
            heads = gen.integers(0, 4, size=sc.n_dynamic_obstacles)
        self.static_obstacles[b] = placed["obstacles"]
        self.pursuers[b] = placed["pursuers"]
        self.evaders[b] = placed["evaders"]
        self.dynamic_obstacles[b] = placed["dynamic_obstacles"]
        self.headings[b] = heads
        self.alive[b] = True
        self.t[b] = 0
        occ = self.occ[b]
        occ[:] = FREE
        for key, code in (("obstacles", STATIC), ("dynamic_obstacles", DYNAMIC),
                          ("pursuers", PURSUER), ("evaders", EVADER)):
            c = placed[key]
            occ[c[:, 0], c[:, 1]] = code
        self.rng_state[b] = np.uint64(gen.integers(0, 2**63, dtype=np.int64))
        self.started[b] = True
        self.ended[b] = False

    # ------------------------------------------------------------------- step
    def step(self, actions: Any, active: np.ndarray | None = None) -> StepOutcome:
        """One step of every environment; ``actions`` (B, P) moves in Table 1 order.

        ``active`` (B,) bool, optional: envs left out neither move nor count a step; their
        outcome rows are zero (the vector front uses it for envs it has just reset).
        """
        if not self.started.all():
            b = int(np.flatnonzero(~self.started)[0])
            raise GameStateError(f"env {b}: step() called before reset()")
        if active is None:
            active = self._all_active
        else:
            active = np.asarray(active, np.bool_)
            # The compiled loops index it per env without bounds checks.
            if active.shape != (self.num_envs,):
                raise ValueError(f"active must be a bool array of shape ({self.num_envs},) "
                                 f"(one flag per env), got shape {active.shape}")
        if self.ended.any() and (self.ended & active).any():
            b = int(np.flatnonzero(self.ended & active)[0])
            raise GameStateError(f"env {b}: step() called after the episode ended; "
                                 f"call reset() first")
        sc = self.scenario
        acts = validate_actions(actions, (self.num_envs, sc.n_pursuers))
        out = self._out
        rules.step_batch(
            self.occ, self.pursuers, self.evaders, self.alive, self.dynamic_obstacles,
            self.headings, self.rng_state, acts, active, sc.evader_speed, sc.capture == "surround",
            sc.k, sc.walls_count, sc.r_s * sc.r_s, sc.capture_reward,
            sc.invalid_move_penalty, self._rewards64, out.invalid, out.captured_phase,
            out.evader_trace, out.evader_slot,
        )
        end_of_step(self.alive, self.t, active, sc.max_steps, self._rewards64, out.rewards,
                     out.terminated, out.truncated, self.ended)
        return out

    # --------------------------------------------------------------- helpers
    def blocked(self) -> np.ndarray:
        """(B, W, H) bool: cells holding a static or dynamic obstacle."""
        return (self.occ == STATIC) | (self.occ == DYNAMIC)


def _parse_options(opt: dict | None, sc: Scenario) -> dict[str, np.ndarray | None]:
    """Validate a reset ``options`` state: counts, bounds, overlaps, headings."""
    if opt is None:
        return {}
    if not isinstance(opt, dict):
        raise ValueError(f"options must be a dict with keys {OPTION_KEYS}, got {type(opt)}")
    unknown = sorted(set(opt) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"unknown options key(s) {unknown}; allowed: {list(OPTION_KEYS)}")
    counts = {"pursuers": sc.n_pursuers, "evaders": sc.n_evaders,
              "obstacles": sc.n_static_obstacles,
              "dynamic_obstacles": sc.n_dynamic_obstacles}
    fixed: dict[str, np.ndarray | None] = {}
    owner: dict[tuple[int, int], str] = {}
    for key, count in counts.items():
        if opt.get(key) is None:
            continue
        cells = np.asarray(opt[key])
        if cells.size == 0:
            cells = cells.reshape(0, 2)
        if cells.ndim != 2 or cells.shape[1] != 2 or not (
                np.issubdtype(cells.dtype, np.integer)
                or np.all(np.mod(cells.astype(float), 1) == 0)):
            raise ValueError(f"options[{key!r}] must be a list of integer [x, y] cells, "
                             f"got {opt[key]!r}")
        if len(cells) != count:
            raise ValueError(f"options[{key!r}] must hold {count} cells (the scenario's "
                             f"count), got {len(cells)}")
        cells = cells.astype(np.int64)
        for i, (x, y) in enumerate(cells.tolist()):
            if not (0 <= x < sc.width and 0 <= y < sc.height):
                raise ValueError(f"options[{key!r}][{i}] = [{x}, {y}] is outside the "
                                 f"{sc.width}x{sc.height} grid (0 <= x < {sc.width}, "
                                 f"0 <= y < {sc.height})")
            if (x, y) in owner:
                raise ValueError(f"options[{key!r}][{i}] = [{x}, {y}] overlaps "
                                 f"{owner[(x, y)]}; every body needs its own cell")
            owner[(x, y)] = f"options[{key!r}][{i}]"
        fixed[key] = cells
    if opt.get("headings") is not None:
        heads = np.asarray(opt["headings"])
        if (heads.shape != (sc.n_dynamic_obstacles,) or not np.issubdtype(heads.dtype, np.integer)
                or np.any((heads < 0) | (heads > 3))):
            raise ValueError(f"options['headings'] must be {sc.n_dynamic_obstacles} ints in "
                             f"{{0 up, 1 down, 2 left, 3 right}}, got {opt['headings']!r}")
        fixed["headings"] = heads.astype(np.int64)
    return fixed
