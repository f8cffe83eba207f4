"""One episode recorded for the replay page: positions per frame, the policy's decision per
step (docs/replay.md describes the format, ``FORMAT`` version ``VERSION``).

Frames follow the videos' sampling (``video.player``): ``frames_per_step`` frames per grid
step, frame ``s * N + j`` a fraction j / N into step s, one last frame at the end. On the
MuJoCo arena the in-between positions come from inside the physics step (the arena's frame
hook reads the bodies; the physics is unchanged by it); on the grid the bodies slide along
the cells they visited (``video.motion.GridMotion``). Positions are stored in 1/``SCALE``
cell, weights, forces and observation entries in 1/``SCALE``, as integers in flat lists.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import Scenario
from ..envs.core import RENDER_FPS, GameFront
from ..observe import MEMORY_LAYOUT, OBS_LAYOUT
from ..policies import DEFAULT_HEADS, explained_heads, observed_scenario, start_episodes
from ..video.motion import GridMotion

FORMAT = "pe-mujoco-replay"
VERSION = 1
SCALE = 1000


def quantise(values: Any) -> list[int]:
    """``values`` flattened to integers in 1/SCALE (NaN stored as 0)."""
    a = np.nan_to_num(np.asarray(values, np.float64), nan=0.0)
    return np.rint(a * SCALE).astype(np.int64).ravel().tolist()


class _Frames:
    """Body positions of env 0, appended once per frame."""

    def __init__(self, backend: Any, mujoco: bool):
        self.backend, self.mujoco = backend, mujoco
        self.pursuers: list[np.ndarray] = []
        self.evaders: list[np.ndarray] = []
        self.dynamic: list[np.ndarray] = []
        self.P = backend.pursuers.shape[1]

    def take(self) -> None:
        """The bodies now (MuJoCo: the simulation; grid: the cells)."""
        b = self.backend
        if self.mujoco:
            arena = b.arenas[0]
            xy = np.asarray(arena.positions, np.float64)
            self.add(xy[: self.P], xy[self.P:],
                     arena.mocap[arena.index.dynamic_mocap, :2])
        else:
            self.add(b.pursuers[0], b.evaders[0], b.dynamic_obstacles[0])

    def add(self, pursuers: Any, evaders: Any, dynamic: Any) -> None:
        self.pursuers.append(np.array(pursuers, np.float64))
        self.evaders.append(np.array(evaders, np.float64))
        self.dynamic.append(np.array(dynamic, np.float64).reshape(-1, 2))


def record_replay(policy: Any, scenario: Scenario, scenario_name: str, seed: int,
                  steps: int | None = None, backend: str = "grid",
                  backend_options: dict[str, Any] | None = None, frames_per_step: int = 5,
                  label: str | None = None) -> dict[str, Any]:
    """The replay trace (a JSON-ready dict, docs/replay.md) of one noise-free episode of
    ``policy`` from ``seed``: at most ``steps`` grid steps (default the scenario's)."""
    scenario = observed_scenario(scenario, policy)
    steps = steps or scenario.max_steps
    options = dict(backend_options or {})
    mujoco = backend == "mujoco"
    front = GameFront(scenario, backend, 1, options)
    game = front.backend
    P, E, N = scenario.n_pursuers, scenario.n_evaders, frames_per_step
    frames = _Frames(game, mujoco)
    if mujoco:
        game.set_frame_hook(frames.take, N)
        step_seconds = game.config.timestep * game.config.substeps
    else:
        step_seconds = 1.0 / RENDER_FPS
    heads: tuple[str, ...] | None = None
    weights, forces, control, move, invalid = [], [], [], [], []
    seen_p, seen_e, memory = [], [], []
    alive, captured = [], []
    outcome = "steps"
    try:
        game.reset(seeds=[seed])
        start_episodes(policy, [seed], P)
        frames.take()
        for _ in range(steps):
            alive.append(game.alive[0].copy())
            captured.append(int((~game.alive[0]).sum()))
            obs = front.observe()[0].copy()
            moves = np.asarray(policy.act(obs), np.int64)
            info = policy.explain(obs)
            paper = obs[:, OBS_LAYOUT["forces"]].reshape(P, 3, 2).astype(np.float64)
            if info is not None:
                now = explained_heads(info)
                w = np.asarray(info["weights"], np.float64)
                f = np.asarray(info.get("forces", paper), np.float64)
                c = info.get("action")
                c = np.einsum("nk,nkd->nd", w, f) if c is None else np.asarray(c)
            else:
                now, f = DEFAULT_HEADS, paper
                w = np.full((P, 3), np.nan)
                c = (policy.control(obs) if hasattr(policy, "control")
                     else np.full((P, 2), np.nan))
            if heads is None:
                heads = now
            elif now != heads:
                raise RuntimeError(f"policy {policy.name!r}: explain() named heads "
                                   f"{list(heads)}, then {list(now)}")
            weights.append(w)
            forces.append(f)
            control.append(c)
            move.append(moves)
            seen_p.append(obs[:, OBS_LAYOUT["pursuers"]])
            seen_e.append(obs[:, OBS_LAYOUT["evaders"]])
            if scenario.memory:
                memory.append(obs[:, MEMORY_LAYOUT["memory"]])
            before = None if mujoco else (game.pursuers[0].copy(), game.evaders[0].copy(),
                                          game.alive[0].copy(),
                                          game.dynamic_obstacles[0].copy())
            out = game.step(moves[None])
            invalid.append(out.invalid[0].copy())  # the referee refused the move (Eq. 6's r_m)
            if before is not None:
                p0, e0, alive0, d0 = before
                motion = GridMotion(p0, game.pursuers[0], e0, alive0, out, d0,
                                    game.dynamic_obstacles[0])
                for j in range(1, N):
                    at = motion.at(j / N)
                    frames.add(at["pursuers"], at["evaders"], at["dynamic"])
            frames.take()
            if out.terminated[0]:
                outcome = "success"
                break
            if out.truncated[0]:
                outcome = "timeout"
                break
        alive.append(game.alive[0].copy())
        captured.append(int((~game.alive[0]).sum()))
        static = np.asarray(getattr(game, "game", game).static_obstacles[0])
        profile = options.get("physics_profile")
        conflicts = options.get("conflicts", "reserve") if mujoco else None
    finally:
        front.close()
    T = len(move)
    heads = heads or DEFAULT_HEADS
    has_weights = not np.isnan(np.asarray(weights)).all()
    meta = {
        "scenario": scenario_name, "policy": policy.name, "seed": seed, "backend": backend,
        "label": label or backend, "physics_profile": profile, "conflicts": conflicts,
        "width": scenario.width, "height": scenario.height, "r_s": float(scenario.r_s),
        "n_pursuers": P, "n_evaders": E, "n_dynamic": int(frames.dynamic[0].shape[0]),
        "frames_per_step": N, "step_seconds": step_seconds, "steps": T,
        "max_steps": scenario.max_steps,
        "outcome": outcome, "captured": captured[-1], "heads": list(heads),
        "has_weights": bool(has_weights), "memory": bool(scenario.memory),
    }
    trace = {
        "format": FORMAT, "version": VERSION, "scale": SCALE, "meta": meta,
        "obstacles": quantise(static),
        "frames": {"pursuers": quantise(frames.pursuers), "evaders": quantise(frames.evaders),
                   "dynamic": quantise(frames.dynamic)},
        "steps": {
            "alive": np.asarray(alive, np.int64).ravel().tolist(),
            "captured": captured,
            "weights": quantise(weights) if has_weights else [],
            "forces": quantise(forces), "control": quantise(control),
            "move": np.asarray(move, np.int64).ravel().tolist(),
            "invalid": np.asarray(invalid, np.int64).ravel().tolist(),
            "seen_pursuers": quantise(seen_p), "seen_evaders": quantise(seen_e),
            "memory": quantise(memory) if memory else [],
        },
    }
    if len(frames.pursuers) != T * N + 1:
        raise RuntimeError(f"{len(frames.pursuers)} frames for {T} steps of {N}")
    return trace

