"""One episode of a policy played to frames, ``frames_per_step`` per grid step.

Frame j of a step (j = 0 .. N-1) shows the game a fraction j / N into that step, with the
decision of that step drawn: frame 0 is the state the policy acted on, frames 1 .. N-1 come
from inside the step, and after the last step one more frame shows the end (so an episode
of T steps has T N + 1 frames). On the MuJoCo arena the in-between frames are rendered by
the arena's frame hook, from the physics substeps themselves; on the grid the bodies slide
along the cells they visited (``motion.GridMotion``). Rendering only reads the simulation:
the episode is the same with or without a video.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import Scenario
from ..envs.core import RENDER_FPS, GameFront
from ..grid.rules import STAY
from ..policies import DEFAULT_HEADS, explained_heads, observed_scenario, start_episodes
from .compose import stack_frame
from .hud import BACKGROUND, Hud, HudText
from .motion import GridMotion
from .palette import TOTAL_COLOUR, display_arrows, head_colours, role_colours
from .panel import WeightsPanel

PANEL_SHARE = 0.6  # panel width / arena width


@dataclass(frozen=True)
class VideoStyle:
    """What a video shows; the command's flags, validated there."""

    frames_per_step: int = 5
    hud: bool = True
    arrows: bool = True  # the policy's weighted forces
    panel: bool = False
    agent: int | None = None  # the panel's one pursuer (None: all)
    sensing: bool = False
    trails: int = 0  # past cells per pursuer
    camera: str = "top"
    width: int = 480
    height: int = 480
    quality: str = "fast"


def panel_width(arena_width: int) -> int:
    return max(160, int(round(PANEL_SHARE * arena_width / 16)) * 16)


class EpisodePlayer:
    """Plays ``policy`` for at most ``steps`` grid steps of ``scenario`` from ``seed`` on a
    backend of one env, handing back each step's frames (``start``, then ``step``)."""

    def __init__(self, scenario: Scenario, backend: str, backend_options: dict[str, Any],
                 policy: Any, seed: int, steps: int, style: VideoStyle,
                 title: str | None = None, start_state: dict | None = None):
        self.start_state = start_state  # reset options: a hand-built first state
        scenario = observed_scenario(scenario, policy)
        self.scenario, self.policy, self.seed = scenario, policy, seed
        self.steps, self.style = steps, style
        self.backend_name = backend
        options = dict(backend_options)
        if backend == "mujoco":
            options = {"camera": style.camera if style.camera != "follow" else "top",
                       "frame_width": style.width, "frame_height": style.height,
                       "quality": style.quality, **options}
        self.front = GameFront(scenario, backend, 1, options)
        self.backend = self.front.backend
        self.title = title or f"{backend} · {policy.name} · seed {seed}"
        self.fps_step = style.frames_per_step
        if backend == "mujoco":
            cfg = self.backend.config
            self.step_seconds = cfg.timestep * cfg.substeps
            self.backend.set_frame_hook(self._capture, style.frames_per_step)
        else:
            self.step_seconds = 1.0 / RENDER_FPS
        self.hud_log: list[HudText] = []
        self.hud = self.panel = None
        self._pending: list[np.ndarray] = []
        self._hook_index = 0  # in-between frames taken so far in this step
        self.moves = np.full(scenario.n_pursuers, STAY, np.int64)
        self.weights = self.forces = None
        self.heads: tuple[str, ...] | None = None  # the policy's heads, once it explains
        self._trail: deque[np.ndarray] = deque(maxlen=style.trails + 1)
        self.t = 0
        self.outcome: str | None = None
        self.done = False
        self.last_frame: np.ndarray | None = None

    # ---------------------------------------------------------------- playing
    def start(self) -> np.ndarray:
        """Reset to the episode's start; its first frame."""
        self.front.backend.reset(seeds=[self.seed], options=[self.start_state])
        start_episodes(self.policy, [self.seed], self.scenario.n_pursuers)  # as evaluate does
        self.t, self.outcome, self.done = 0, None, False
        self.hud_log.clear()
        self._trail.clear()
        self._decide()
        style = self.style
        if style.hud and self.hud is None:
            self.hud = Hud(style.width, self.title, self.heads)
        if style.panel:
            if self.weights is None:
                raise ValueError(f"--panel: policy {self.policy.name!r} has no role weights "
                                 f"to plot (explain() gives none)")
            P = self.scenario.n_pursuers
            agents = list(range(P)) if style.agent is None else [style.agent]
            height = style.height + (self.hud.header_height + self.hud.footer_height
                                     if self.hud else 0)
            self.panel = WeightsPanel(panel_width(style.width), height, agents, self.steps,
                                      self.heads)
        frame = self._frame(0.0)
        self.last_frame = frame
        return frame

    def step(self) -> list[np.ndarray]:
        """The ``frames_per_step`` frames that follow: the rest of this step and the first
        of the next one (or the end). Once the episode is over, its last frame again."""
        n = self.fps_step
        if self.done:
            return [self.last_frame] * n
        backend = self.backend
        grid = self.backend_name != "mujoco"
        if grid:
            before = (backend.pursuers[0].copy(), backend.evaders[0].copy(),
                      backend.alive[0].copy(), backend.dynamic_obstacles[0].copy())
        self._pending = []
        self._hook_index = 0
        out = backend.step(self.moves[None].astype(np.int64))
        if grid:
            p0, e0, alive0, d0 = before
            motion = GridMotion(p0, backend.pursuers[0], e0, alive0, out, d0,
                                backend.dynamic_obstacles[0])
            for j in range(1, n):
                self._pending.append(self._frame(j / n, motion.at(j / n)))
        if len(self._pending) != n - 1:
            raise RuntimeError(f"{len(self._pending)} in-between frames in a step, "
                               f"expected {n - 1}")
        self.t += 1
        if out.terminated[0]:
            self.outcome = "success"
        elif out.truncated[0]:
            self.outcome = "timeout"
        self.done = self.outcome is not None or self.t >= self.steps
        if self.done:
            self.captured = int((~backend.alive[0]).sum())
            self._overlay = self._end_overlay()
        else:
            self._decide()
        frame = self._frame(0.0)
        self._pending.append(frame)
        self.last_frame = frame
        return self._pending

    def close(self) -> None:
        self.front.close()

    # -------------------------------------------------------------- internals
    def _capture(self) -> None:
        """The arena's frame hook: the next in-between frame, from inside the step."""
        self._hook_index += 1
        self._pending.append(self._frame(self._hook_index / self.fps_step))

    def _decide(self) -> None:
        """The policy's move for the current state, and what the frames of this step show."""
        obs = self.front.observe()[0].copy()
        self.moves = np.asarray(self.policy.act(obs), np.int64)
        explained = self.policy.explain(obs)
        self.weights = None if explained is None else explained.get("weights")
        self.forces = None if explained is None else explained.get("forces")
        if explained is not None:
            heads = explained_heads(explained)
            if self.heads is not None and heads != self.heads:
                raise RuntimeError(f"policy {self.policy.name!r}: explain() named heads "
                                   f"{list(self.heads)}, then {list(heads)}")
            self.heads = heads
        self.captured = int((~self.backend.alive[0]).sum())
        self._trail.append(self.backend.pursuers[0].astype(np.float64))
        self._overlay = self._step_overlay()

    def _step_overlay(self) -> dict[str, Any]:
        style, overlay = self.style, {}
        if style.arrows and self.forces is not None:
            # The renderers' own arrows know the paper's three forces only; other heads
            # are drawn on the HUD's visibility scale with or without the HUD.
            if style.hud or self.heads != DEFAULT_HEADS:
                weights = (self.weights if self.weights is not None
                           else np.ones(self.forces.shape[:2]))
                overlay["arrows"] = display_arrows(weights, self.forces,
                                                   self.moves != STAY)
                overlay["arrow_colours"] = head_colours(self.heads) + [TOTAL_COLOUR]
            else:  # today's look: weights times forces at the renderer's own scale
                overlay["forces"] = self.forces
                if self.weights is not None:
                    overlay["weights"] = self.weights
        if style.hud:
            if self.weights is not None:
                overlay["colours"] = role_colours(self.weights, self.heads)
            overlay["holding"] = self.moves == STAY
        overlay.update(self._marks())
        return overlay

    def _end_overlay(self) -> dict[str, Any]:
        overlay = self._marks()
        if self.style.hud and self.weights is not None:
            overlay["colours"] = role_colours(self.weights, self.heads)
        return overlay

    def _marks(self) -> dict[str, Any]:
        marks: dict[str, Any] = {}
        if self.style.sensing:
            marks["sensing"] = float(self.scenario.r_s)
        if self.style.trails and len(self._trail) > 1:
            past = list(self._trail)[:-1]
            marks["trails"] = np.stack(past, axis=1)  # (P, K, 2), oldest first
        return marks

    def _arena(self, positions: dict | None) -> np.ndarray:
        if self.backend_name == "mujoco":
            frame = self.backend.render(0, overlay=self._overlay or None,
                                        camera=self.style.camera)
            if self.style.camera != "top":
                # Without the skybox (fast quality) the sky is black; the HUD's paper is
                # calmer beside it. Lit geoms are never exactly black.
                frame[~frame.any(axis=2)] = BACKGROUND
            return frame
        return self.backend.render(0, overlay=self._overlay or None, positions=positions,
                                   frame_size=(self.style.width, self.style.height))

    def _frame(self, s: float, positions: dict | None = None) -> np.ndarray:
        arena = self._arena(positions)
        header = footer = panel = None
        if self.hud is not None:
            text = HudText(self.t, self.steps, (self.t + s) * self.step_seconds,
                           self.captured, self.scenario.n_evaders,
                           self.outcome if self.done else None,
                           self.hud.title)
            self.hud_log.append(text)
            header, footer = self.hud.header(text), self.hud.footer
        if self.panel is not None:
            self.panel.advance(self.t + s, self.weights)
            panel = self.panel.frame()
        return stack_frame(arena, header, footer, panel)
