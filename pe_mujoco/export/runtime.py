"""Run an exported pe-mujoco policy on a robot: cells in, observation out, control to a move.

This file needs numpy and nothing else (no torch, no numba, no other module of pe-mujoco):
``pe-mujoco export-policy`` copies it beside the exported graph, so a robot runs the policy
with numpy and onnxruntime (or torch for TorchScript) alone. It is configured by the JSON
sidecar written beside the graph (``PolicyRuntime.load``).

- ``PolicyRuntime.observe`` turns the cells a robot's localisation gives (pursuers, evaders,
  which evaders are still free, obstacle cells; the arena's walls come from the sidecar)
  into the observation of DESIGN §3, float for float what ``pe_mujoco.observe.Observer``
  builds from the same cells: neighbour slots, wall distances, the 5x5 patch, F_goal, F_coh,
  F_sep (Eq. 9-14), the opt-in memory and the extra forces F_flank, F_search, F_sep^P, F_herd
  (DESIGN §3.1). Its arithmetic follows the compiled code step for step, so that the same
  float64 operations give the same float32 values. With ``dead_reckoning`` in the sidecar
  (DESIGN §5.1) cells ``age`` steps old are read from where the moves this runtime returned
  since then have taken each pursuer.
- ``PolicyRuntime.move`` turns the graph's first output into moves (Table 1: 0 up, 1 down,
  2 left, 3 right, 4 stay): Eq. 19, the angular mapping with ``stay_norm``, for a control
  vector (Multi-Head DDPG, DDPG), the highest of the five move scores (first on ties) for
  PPO and DQN.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

RUNTIME_VERSION = 1
"""Version of the sidecar format this module reads."""

# Table 1 order: up, down, left, right, stay (DESIGN §2).
MOVES = np.array([[0, 1], [0, -1], [-1, 0], [1, 0], [0, 0]], dtype=np.int64)
STAY = 4
N_OBS_PURSUERS, N_OBS_EVADERS = 4, 2
PATCH_RADIUS = 2
PATCH_SIDE = 2 * PATCH_RADIUS + 1
BASE_DIM, MEMORY_DIM = 53, 4
MEMORY_AGE_CAP = 20
MAX_AGE = 20
"""Oldest observation ``observe`` takes, in steps (the largest ``obs_delay``)."""
EXTRA_FORCES = ("flank", "search", "sep_p", "herd")
_CLOCKWISE = (3, 2, 0, 1)  # a wander heading turned clockwise: up->right, down->left, ...
_SECTOR_TO_ACTION = np.array([3, 0, 2, 1], dtype=np.int64)  # right, up, left, down


def control_moves(control: np.ndarray, stay_norm: float = 1e-8) -> np.ndarray:
    """Eq. 19: control vectors (..., 2) -> moves. θ = atan2(F_y, F_x) in degrees mod 360:
    right [315, 360) ∪ [0, 45), up [45, 135), left [135, 225), down [225, 315); ``stay``
    when ‖F‖ < stay_norm."""
    vec = np.asarray(control, dtype=np.float64)
    theta = np.mod(np.degrees(np.arctan2(vec[..., 1], vec[..., 0])), 360.0)
    sector = np.minimum(np.mod(theta + 45.0, 360.0) // 90.0, 3).astype(np.int64)
    return np.where(np.hypot(vec[..., 0], vec[..., 1]) < stay_norm, STAY,
                    _SECTOR_TO_ACTION[sector])


def score_moves(scores: np.ndarray) -> np.ndarray:
    """The move of the highest of the five scores (N, 5), the first on ties (PPO's mode,
    DQN's greedy move)."""
    return np.argmax(np.asarray(scores), axis=-1).astype(np.int64)


# ----------------------------------------------------------------- forces (Eq. 9-14, §3.1)
def _pursuit(rel_e, pres_e):
    """Eq. 9-10: unit vector to the nearest present evader; zero if none (or on it)."""
    out, best = [0.0, 0.0], math.inf
    for j in range(len(rel_e)):
        if pres_e[j]:
            d = math.sqrt(rel_e[j][0] * rel_e[j][0] + rel_e[j][1] * rel_e[j][1])
            if d < best:
                best = d
                out = [rel_e[j][0] / d, rel_e[j][1] / d] if d > 0 else [0.0, 0.0]
    return out


def _cohesion(rel_p, pres_p, r_rep):
    """Eq. 11-12: mean unit vector to pursuers with r_rep < d <= r_s; zero if none."""
    sx, sy, n = 0.0, 0.0, 0
    for j in range(len(rel_p)):
        if pres_p[j]:
            d = math.sqrt(rel_p[j][0] * rel_p[j][0] + rel_p[j][1] * rel_p[j][1])
            if d > r_rep:
                sx += rel_p[j][0] / d
                sy += rel_p[j][1] / d
                n += 1
    return [sx / n if n else 0.0, sy / n if n else 0.0]


def _separation(rel, pres, r_rep, out):
    """Eq. 13-14: ``out -= Σ (p_j - p_a)/d²`` over agents with 0 < d <= r_rep."""
    r2 = r_rep * r_rep
    for j in range(len(rel)):
        if pres[j]:
            d2 = rel[j][0] * rel[j][0] + rel[j][1] * rel[j][1]
            if 0 < d2 <= r2:
                out[0] -= rel[j][0] / d2
                out[1] -= rel[j][1] / d2
    return out


def _blocked(patch, cx, cy):
    if abs(cx) > PATCH_RADIUS or abs(cy) > PATCH_RADIUS:
        return False  # beyond the patch: unknown, free
    return patch[PATCH_RADIUS - cy][cx + PATCH_RADIUS] > 0.5


def _move_free(m, rel_p, pres_p, rel_e, pres_e, patch):
    cx, cy = int(MOVES[m, 0]), int(MOVES[m, 1])
    if _blocked(patch, cx, cy):
        return False
    for rel, pres in ((rel_p, pres_p), (rel_e, pres_e)):
        for j in range(len(rel)):
            if pres[j] and round(rel[j][0]) == cx and round(rel[j][1]) == cy:
                return False
    return True


def _nearest_evader(rel_e, pres_e):
    best, best_j = math.inf, -1
    for j in range(len(rel_e)):
        if pres_e[j]:
            d2 = rel_e[j][0] * rel_e[j][0] + rel_e[j][1] * rel_e[j][1]
            if d2 < best:
                best, best_j = d2, j
    if best_j < 0:
        return None
    return round(rel_e[best_j][0]), round(rel_e[best_j][1])


def _before(ax, ay, bx, by):
    return ax < bx or (ax == bx and ay < by)


def _flank_target(rel_p, pres_p, rel_e, pres_e, patch):
    """The encircle target: the side of the nearest evader this pursuer is allocated
    greedily (nearest pair first, ties lower x, lower y, earlier side), else the evader."""
    e = _nearest_evader(rel_e, pres_e)
    if e is None:
        return 0.0, 0.0
    ex, ey = e
    px, py = [0], [0]
    for j in range(len(rel_p)):
        if pres_p[j]:
            px.append(round(rel_p[j][0]))
            py.append(round(rel_p[j][1]))
    n = len(px)
    side_free = [not _blocked(patch, ex + int(MOVES[s, 0]), ey + int(MOVES[s, 1]))
                 for s in range(4)]
    assigned = [False] * n
    while True:
        best_d, best_i, best_s = 1 << 62, -1, -1
        for s in range(4):
            if not side_free[s]:
                continue
            cx, cy = ex + int(MOVES[s, 0]), ey + int(MOVES[s, 1])
            for i in range(n):
                if assigned[i]:
                    continue
                d = abs(cx - px[i]) + abs(cy - py[i])
                if d < best_d or (d == best_d and _before(px[i], py[i], px[best_i],
                                                          py[best_i])):
                    best_d, best_i, best_s = d, i, s
        if best_i < 0:
            return float(ex), float(ey)
        if best_i == 0:
            return float(ex + int(MOVES[best_s, 0])), float(ey + int(MOVES[best_s, 1]))
        assigned[best_i] = True
        side_free[best_s] = False


def _herd_target(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s):
    """The beater cell between the nearest evader and its nearest known wall, for the
    pursuer nearest to it; (0, 0) for every other."""
    e = _nearest_evader(rel_e, pres_e)
    if e is None:
        return 0.0, 0.0
    ex, ey = e
    best_d, best_w = 1 << 62, -1
    for w in range(4):
        if walls[w] > r_s - 1e-3:  # capped at r_s: that wall is unknown
            continue
        d = round(walls[w]) - (ex * int(MOVES[w, 0]) + ey * int(MOVES[w, 1]))
        if 1 <= d < best_d:
            best_d, best_w = d, w
    if best_w < 0:
        return 0.0, 0.0
    bx, by = ex + int(MOVES[best_w, 0]), ey + int(MOVES[best_w, 1])
    if _blocked(patch, bx, by):
        return 0.0, 0.0
    mine = abs(bx) + abs(by)
    for j in range(len(rel_p)):
        if pres_p[j]:
            px, py = round(rel_p[j][0]), round(rel_p[j][1])
            d = abs(bx - px) + abs(by - py)
            if d < mine or (d == mine and _before(px, py, 0, 0)):
                return 0.0, 0.0
    return float(bx), float(by)


def _unit(x, y):
    d = math.sqrt(x * x + y * y)
    return [x / d if d > 0 else 0.0, y / d if d > 0 else 0.0]


# ------------------------------------------------------------------------ the observation
class PolicyRuntime:
    """An exported policy's observation builder and move mapping, configured by its sidecar.

    Keeps per pursuer what the observation remembers across steps (the memory's last-seen
    evader, F_search's wander heading); ``reset`` forgets it, as an episode start does.
    """

    def __init__(self, meta: dict[str, Any]):
        if meta.get("runtime_version") != RUNTIME_VERSION:
            raise ValueError(f"runtime_version: this runtime reads {RUNTIME_VERSION}, the "
                             f"sidecar has {meta.get('runtime_version')!r}")
        self.meta = dict(meta)
        sc = meta["scenario"]
        self.width, self.height = int(sc["width"]), int(sc["height"])
        self.r_s, self.r_rep = float(sc["r_s"]), float(sc["r_rep"])
        self.memory = bool(sc["memory"])
        self.extra_forces = tuple(sc["extra_forces"])
        unknown = [f for f in self.extra_forces if f not in EXTRA_FORCES]
        if unknown:
            raise ValueError(f"scenario.extra_forces: unknown {unknown}; allowed: "
                             f"{list(EXTRA_FORCES)}")
        self.history = int(sc.get("history", 0))
        if self.history < 0:
            raise ValueError(f"scenario.history: must be >= 0, got {self.history}")
        self.dead_reckoning = sc.get("dead_reckoning", False)
        if not isinstance(self.dead_reckoning, bool):
            raise ValueError(f"scenario.dead_reckoning: must be true or false, got "
                             f"{self.dead_reckoning!r}")
        self.obs_dim = int(meta["obs_dim"])
        self.frame_dim = BASE_DIM + MEMORY_DIM * self.memory + 2 * len(self.extra_forces)
        expected = self.frame_dim * (1 + self.history)
        if self.obs_dim != expected:
            raise ValueError(f"obs_dim: the policy reads {self.obs_dim} floats, but the "
                             f"observation this runtime builds from memory={self.memory}, "
                             f"extra_forces={list(self.extra_forces)}, "
                             f"history={self.history} has {expected}")
        self.stay_norm = float(meta["stay_norm"])
        self.action = meta["action"]
        if self.action not in ("eq19", "argmax"):
            raise ValueError(f"action: must be 'eq19' or 'argmax', got {self.action!r}")
        self.reset()

    @classmethod
    def load(cls, sidecar: str | Path) -> PolicyRuntime:
        """The runtime of the exported policy whose JSON sidecar is ``sidecar``."""
        return cls(json.loads(Path(sidecar).read_text()))

    @property
    def scenario_fields(self) -> dict[str, Any]:
        """The scenario fields the observation depends on (``pe_mujoco`` Scenario names)."""
        return dict(self.meta["scenario"])

    def reset(self) -> None:
        """Forget the memory, the wander headings and the moves returned, and restart the
        step counter."""
        self.t = 0
        self._mem: dict[int, tuple[float, float, int]] = {}  # pursuer -> (x, y, step seen)
        self._heading: dict[int, int] = {}
        self._past: np.ndarray | None = None  # (history, P, frame_dim), newest first
        self._moved: dict[int, np.ndarray] = {}  # step -> (P, 2) cells each move went

    def move(self, output: np.ndarray) -> np.ndarray:
        """The moves (N,) of the graph's first output: Eq. 19 on a control (N, 2) with the
        policy's ``stay_norm``, or the best of five move scores (N, 5). With
        ``dead_reckoning`` they are remembered as the pursuers' commands of the step last
        observed (a second call in that step replaces them)."""
        moves = (control_moves(output, self.stay_norm) if self.action == "eq19"
                 else score_moves(output))
        if self.dead_reckoning:
            self.commanded(moves)
        return moves

    def commanded(self, moves: np.ndarray) -> None:
        """Remember ``moves`` (P,), Table 1 order, as the pursuers' commands of the step last
        observed (``move`` calls it; a robot that sends other moves calls it with those)."""
        moves = np.asarray(moves, dtype=np.int64).reshape(-1)
        if moves.size and (moves.min() < 0 or moves.max() >= len(MOVES)):
            raise ValueError(f"moves: each must be in 0..{len(MOVES) - 1} (up, down, left, "
                             f"right, stay), got {moves.tolist()}")
        step = self.t - 1
        self._moved[step] = MOVES[moves]
        for old in [s for s in self._moved if s < step - MAX_AGE]:
            del self._moved[old]

    def _reckoned(self, pursuers: np.ndarray, step: int, age: int) -> np.ndarray:
        """DESIGN §5.1: p̂ = clamp(p_{t-d} + Σ_{τ=t-d}^{t-1} m_τ) with d = ``age``, m_τ the
        move returned at step τ (none before the episode start, nor for a step without a
        ``move`` call)."""
        total = np.zeros_like(pursuers)
        for tau in range(max(0, step - age), step):
            moved = self._moved.get(tau)
            if moved is None:
                continue
            if moved.shape != pursuers.shape:
                raise ValueError(f"pursuers: {len(pursuers)} cells, but the moves returned "
                                 f"at step {tau} were for {len(moved)} pursuers")
            total += moved
        return np.clip(pursuers + total, 0, (self.width - 1, self.height - 1))

    def observe(self, pursuers: np.ndarray, evaders: np.ndarray,
                alive: np.ndarray | None = None, obstacles: np.ndarray | None = None,
                t: int | None = None, age: int = 0) -> np.ndarray:
        """(P, obs_dim) float32 observations of the pursuers at cells ``pursuers`` (P, 2).

        ``evaders`` (E, 2) cells, ``alive`` (E,) whether each is still free (default all),
        ``obstacles`` (K, 2) blocked cells (static and dynamic obstacles), ``t`` the step
        of the episode (default: 0 after ``reset``, then one more per call), which the
        memory and F_search read; a call at ``t = 0`` starts an episode. ``age``: how many
        steps old the cells are (0 to ``MAX_AGE``; from the localisation's timestamps);
        with ``dead_reckoning`` each pursuer then sees itself advanced by the moves ``move``
        returned in the last ``age`` steps, and the other bodies where the cells put them.
        """
        if isinstance(age, bool) or not isinstance(age, (int, np.integer)) or not (
                0 <= age <= MAX_AGE):
            raise ValueError(f"age: must be an int in [0, {MAX_AGE}] (steps), got {age!r}")
        pursuers = np.asarray(pursuers, dtype=np.int64).reshape(-1, 2)
        evaders = np.asarray(evaders, dtype=np.int64).reshape(-1, 2)
        alive = (np.ones(len(evaders), bool) if alive is None
                 else np.asarray(alive, dtype=bool).reshape(-1))
        if alive.shape != (len(evaders),):
            raise ValueError(f"alive: must hold one flag per evader ({len(evaders)}), got "
                             f"shape {alive.shape}")
        for name, cells in (("pursuers", pursuers), ("evaders", evaders)):
            self._check_inside(name, cells)
        R = PATCH_RADIUS
        blocked = np.ones((self.width + 2 * R, self.height + 2 * R), bool)
        blocked[R:-R, R:-R] = False
        if obstacles is not None:
            cells = np.asarray(obstacles, dtype=np.int64).reshape(-1, 2)
            self._check_inside("obstacles", cells)
            blocked[cells[:, 0] + R, cells[:, 1] + R] = True
        step = self.t if t is None else int(t)
        if step == 0:
            self.reset()
        self.t = step + 1
        own = (self._reckoned(pursuers, step, int(age)) if self.dead_reckoning and age
               else pursuers)
        obs = np.zeros((len(pursuers), self.frame_dim), np.float32)
        for a in range(len(pursuers)):
            rel_p, pres_p, rel_e, pres_e = self._local(pursuers, own[a], evaders, alive,
                                                       blocked, a, obs[a])
            if self.memory:
                self._remember(a, own[a], rel_e, pres_e, step, obs[a])
            if self.extra_forces:
                self._extra(a, rel_p, pres_p, rel_e, pres_e, step, obs[a])
        return self._stack(obs)

    def _stack(self, frame: np.ndarray) -> np.ndarray:
        """DESIGN §3's history: [o_t, o_(t-1), ..., o_(t-k)], the past frames copies of the
        first one at an episode's start."""
        if not self.history:
            return frame
        if self._past is None or self._past.shape[1] != len(frame):
            self._past = np.repeat(frame[None], self.history, axis=0)
        row = np.concatenate([frame, *self._past], axis=1)
        self._past = np.concatenate([frame[None], self._past[:-1]])
        return row

    def _check_inside(self, name: str, cells: np.ndarray) -> None:
        outside = ((cells < 0) | (cells >= (self.width, self.height))).any(axis=1)
        if outside.any():
            raise ValueError(f"{name}: cells must lie in the {self.width} x {self.height} "
                             f"grid (0 <= x < {self.width}, 0 <= y < {self.height}), got "
                             f"{cells[outside][0].tolist()}")

    def _nearest(self, cells, x, y, skip, live, k):
        """The ``k`` nearest bodies within r_s, nearest first, index order on ties."""
        found = []
        for j in range(len(cells)):
            if j == skip or (live is not None and not live[j]):
                continue
            dx, dy = float(cells[j, 0] - x), float(cells[j, 1] - y)
            d2 = dx * dx + dy * dy
            if d2 <= self.r_s * self.r_s:
                found.append((d2, j, dx, dy))
        found.sort(key=lambda f: (f[0], f[1]))
        rel = [[f[2], f[3]] for f in found[:k]] + [[0.0, 0.0]] * max(0, k - len(found))
        return rel, [s < len(found) for s in range(k)]

    def _local(self, pursuers, cell, evaders, alive, blocked, a, row):
        """DESIGN §3: neighbour slots, walls, patch and F_goal, F_coh, F_sep into ``row``,
        of pursuer ``a`` at ``cell``."""
        x, y = int(cell[0]), int(cell[1])
        r_s, W, H = self.r_s, self.width, self.height
        rel_p, pres_p = self._nearest(pursuers, x, y, a, None, N_OBS_PURSUERS)
        rel_e, pres_e = self._nearest(evaders, x, y, -1, alive, N_OBS_EVADERS)
        for first, rel, pres in ((0, rel_p, pres_p), (12, rel_e, pres_e)):
            for s in range(len(rel)):
                row[first + 3 * s] = rel[s][0] / r_s
                row[first + 3 * s + 1] = rel[s][1] / r_s
                row[first + 3 * s + 2] = 1.0 if pres[s] else 0.0
        row[18] = min(H - 1 - y, r_s) / r_s
        row[19] = min(y, r_s) / r_s
        row[20] = min(x, r_s) / r_s
        row[21] = min(W - 1 - x, r_s) / r_s
        # ``blocked`` is padded by the patch radius with blocked cells (outside the grid):
        # its window [x, x + S) x [y, y + S) is the patch, transposed and upside down
        # (row 0 is dy = +R, column 0 is dx = -R).
        window = blocked[x:x + PATCH_SIDE, y:y + PATCH_SIDE]
        row[22:22 + PATCH_SIDE * PATCH_SIDE] = window.T[::-1].ravel()
        f_sep = _separation(rel_e, pres_e, self.r_rep, _separation(rel_p, pres_p, self.r_rep,
                                                                   [0.0, 0.0]))
        for k, f in enumerate((_pursuit(rel_e, pres_e), _cohesion(rel_p, pres_p, self.r_rep),
                               f_sep)):
            row[47 + 2 * k], row[48 + 2 * k] = f[0], f[1]
        return rel_p, pres_p, rel_e, pres_e

    def _remember(self, a, cell, rel_e, pres_e, t, row):
        """The last-seen evader (DESIGN §3), kept in the pursuer's own frame."""
        x, y = float(cell[0]), float(cell[1])
        mem = self._mem.get(a)
        if mem is not None and t < mem[2]:
            mem = None
        if pres_e[0]:
            mem = (x + rel_e[0][0], y + rel_e[0][1], t)
        elif mem is not None:
            dx, dy = mem[0] - x, mem[1] - y
            if t - mem[2] > MEMORY_AGE_CAP or dx * dx + dy * dy < 0.25:
                mem = None
        if mem is None:
            self._mem.pop(a, None)
            return
        self._mem[a] = mem
        row[53] = (mem[0] - x) / self.r_s
        row[54] = (mem[1] - y) / self.r_s
        row[55] = (t - mem[2]) / MEMORY_AGE_CAP
        row[56] = 1.0

    def _extra(self, a, rel_p, pres_p, rel_e, pres_e, t, row):
        """F_flank, F_search, F_sep^P, F_herd (DESIGN §3.1), read as the compiled code reads
        them: from the float32 row (patch, walls, memory) where it does."""
        r_s = self.r_s
        patch = [[float(row[22 + PATCH_SIDE * r + c]) for c in range(PATCH_SIDE)]
                 for r in range(PATCH_SIDE)]
        slot = BASE_DIM + MEMORY_DIM * self.memory
        for name in self.extra_forces:
            if name == "flank":
                f = _unit(*_flank_target(rel_p, pres_p, rel_e, pres_e, patch))
            elif name == "search":
                if t == 0 or a not in self._heading:
                    self._heading[a] = a % 4
                for _ in range(4):
                    if _move_free(self._heading[a], rel_p, pres_p, rel_e, pres_e, patch):
                        break
                    self._heading[a] = _CLOCKWISE[self._heading[a]]
                if self.memory and row[56] > 0.5 and (round(float(row[53]) * r_s) != 0
                                                      or round(float(row[54]) * r_s) != 0):
                    f = _unit(float(round(float(row[53]) * r_s)),
                              float(round(float(row[54]) * r_s)))
                else:
                    f = [float(MOVES[self._heading[a], 0]), float(MOVES[self._heading[a], 1])]
            elif name == "sep_p":
                f = _separation(rel_p, pres_p, self.r_rep, [0.0, 0.0])
            else:
                walls = [float(row[18 + w]) * r_s for w in range(4)]
                f = _unit(*_herd_target(rel_p, pres_p, rel_e, pres_e, patch, walls, r_s))
            row[slot], row[slot + 1] = f[0], f[1]
            slot += 2
