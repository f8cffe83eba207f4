"""Imperfect sensors (DESIGN §5.1) without MuJoCo, shared by both backends.

``obs_noise``, ``obs_delay`` and ``obs_dropout`` act on what the pursuers' observations read,
not on the game, so the grid backend takes them as well as the arena. Both draw them the same
way: from ``EpisodeStreams`` of the episode's seed (``GridGame.spawn_episode_seed``), so a grid
episode and an arena episode with the same seed see the same faults. ``physics.realism``
builds on this module for the arena's other imperfections.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .grid.rules import MOVES
from .validate import check_choice, check_int, check_number

STREAMS = ("mass", "gain", "damping", "radius", "floor_friction", "wall_friction",
           "agent_friction", "actuator", "pushes", "position_noise", "obs_noise", "obs_dropout",
           "randomise")
"""One generator per randomised quantity; a new one goes at the end, so that the children
spawned for the others (and every draw they make) stay the same."""
SENSING_FIELDS = ("obs_noise", "obs_delay", "obs_dropout")
RANDOMISE_MODES = ("off", "uniform")
"""``randomise``: ``"off"`` uses the configured levels in every episode; ``"uniform"`` draws
each episode's level of every realism field between off and the configured value."""


def check_sensing(obs_noise: Any, obs_delay: Any, obs_dropout: Any) -> tuple[float, int, float]:
    """The three sensing fields validated (errors name the field and its range)."""
    return (float(check_number("obs_noise", obs_noise, 0.0, 3.0)),
            check_int("obs_delay", obs_delay, 0, 20),
            float(check_number("obs_dropout", obs_dropout, 0.0, 1.0, high_open=True)))


def check_randomise(randomise: Any) -> str:
    return check_choice("randomise", randomise, RANDOMISE_MODES)


class SensorLevels(Protocol):
    """What the sensor draws read of a config: the grid's ``SensingConfig`` or the arena's
    ``PhysicsConfig``, or one episode's drawn levels of either."""

    position_noise: float
    obs_noise: float
    obs_delay: int
    obs_dropout: float


@dataclass(frozen=True)
class SensingConfig:
    """The grid backend's options (DESIGN §5.1): the sensing fields of ``PhysicsConfig``, with
    the same ranges and meaning, and ``randomise``."""

    obs_noise: float = 0.0
    obs_delay: int = 0
    obs_dropout: float = 0.0
    randomise: str = "off"

    def __post_init__(self) -> None:
        noise, delay, dropout = check_sensing(self.obs_noise, self.obs_delay, self.obs_dropout)
        object.__setattr__(self, "obs_noise", noise)
        object.__setattr__(self, "obs_delay", delay)
        object.__setattr__(self, "obs_dropout", dropout)
        check_randomise(self.randomise)

    @property
    def position_noise(self) -> float:
        """Always 0: the grid has no discretisation layer to read positions."""
        return 0.0

    @property
    def sensing_on(self) -> bool:
        return bool(self.obs_noise or self.obs_delay or self.obs_dropout)


class EpisodeStreams:
    """One ``numpy`` generator per randomised quantity (``STREAMS``) of one episode."""

    def __init__(self, seed: np.random.SeedSequence):
        children = seed.spawn(len(STREAMS))
        self.rng = {name: np.random.default_rng(child)
                    for name, child in zip(STREAMS, children, strict=True)}

    def __getitem__(self, name: str) -> np.random.Generator:
        return self.rng[name]


class SensorDraws:
    """One episode's sensor errors, drawn at its start: the position noise of each
    discretisation read, and each step's neighbour noise and dropouts.

    ``cfg`` says which errors exist (the backend's arrays are built for them), ``levels``
    how large they are this episode (default: ``cfg``'s own, else a ``randomise`` draw).
    """

    def __init__(self, cfg: SensorLevels, n_agents: int, n_pursuers: int, reads: int,
                 steps: int, streams: EpisodeStreams, levels: SensorLevels | None = None):
        lv = cfg if levels is None else levels
        shape = (steps, n_pursuers, n_agents)
        self.position = (streams["position_noise"].normal(0.0, lv.position_noise,
                                                          (reads, n_agents, 2))
                         if cfg.position_noise else None)
        self.noise = (streams["obs_noise"].normal(0.0, lv.obs_noise, (*shape, 2))
                      if cfg.obs_noise else None)
        self.seen = (streams["obs_dropout"].random(shape) >= lv.obs_dropout
                     if cfg.obs_dropout else None)
        self.delay = lv.obs_delay
        self.reads = 0

    def next_position_noise(self) -> np.ndarray:
        """The noise of the next discretisation read (cycling if an episode reads more)."""
        row = self.position[self.reads % len(self.position)]
        self.reads += 1
        return row


class SensorHistory:
    """What each env's pursuers sense: cells ``obs_delay`` steps old, dropouts and noise.

    ``pursuers``/``evaders``/``alive``/``occ`` are the sensed (delayed) arrays; ``seen``
    (B, P, N) and ``noise`` (B, P, N, 2) are None when that imperfection is off. They are
    drawn when an env resets or steps, so reading the observation twice gives the same.
    ``game`` is anything with the grid's cell arrays and its ``scenario`` (a ``GridGame``).

    With the scenario's ``dead_reckoning`` and a delay, ``own`` (B, P, 2) is each pursuer's
    estimate of its current cell from a ring of the moves it was commanded (``record_step``);
    otherwise ``own`` is None and a pursuer's own cell is its sensed one.
    """

    NAMES = ("pursuers", "evaders", "alive", "occ")

    def __init__(self, cfg: SensorLevels, game: Any, num_envs: int):
        # The ring holds the configured delay; an episode may read fewer steps back.
        self.delay = d = cfg.obs_delay
        B = num_envs
        P, E = game.pursuers.shape[1], game.evaders.shape[1]
        self._count = np.zeros(B, np.int64)  # steps recorded this episode
        if d:
            self._ring = {name: np.zeros((d + 1, *getattr(game, name).shape),
                                         getattr(game, name).dtype) for name in self.NAMES}
            for name in self.NAMES:
                setattr(self, name, getattr(game, name).copy())
        else:  # the sensors read the current cells
            for name in self.NAMES:
                setattr(self, name, getattr(game, name))
        self.seen = np.ones((B, P, P + E), np.bool_) if cfg.obs_dropout else None
        self.noise = np.zeros((B, P, P + E, 2)) if cfg.obs_noise else None
        self.own: np.ndarray | None = None
        if d and game.scenario.dead_reckoning:
            # Slot tau % (d + 1): the (dx, dy) of the moves commanded at step tau; ``_ahead``
            # their sum over each env's window, kept as a running sum; ``_window`` its d.
            self._moved = np.zeros((d + 1, B, P, 2), np.int64)
            self._ahead = np.zeros((B, P, 2), np.int64)
            self._window = np.zeros(B, np.int64)
            self.own = self.pursuers.copy()
            self._top = np.array([game.occ.shape[1] - 1, game.occ.shape[2] - 1], np.int64)

    def record(self, game: Any, b: int, draws: SensorDraws, fresh: bool) -> None:
        """Env ``b`` reset (``fresh``) or stepped: store its cells, take its sensor errors
        (a step's commanded moves come through ``record_step``)."""
        ring_d = self.delay
        t = self._count[b] = 0 if fresh else self._count[b] + 1
        if ring_d:
            slot = t % (ring_d + 1)
            for name, ring in self._ring.items():
                if fresh:
                    ring[:, b] = getattr(game, name)[b]
                else:
                    ring[slot, b] = getattr(game, name)[b]
            # Step t - d, or step 0 while t < d (slot 0 keeps it until step ring_d + 1).
            d = draws.delay
            old = (t - d) % (ring_d + 1) if t >= d else 0
            for name, ring in self._ring.items():
                getattr(self, name)[b] = ring[old, b]
            if fresh and self.own is not None:  # no move before the episode start
                self._moved[:, b] = 0
                self._ahead[b] = 0
                self._window[b] = d
                self.own[b] = self.pursuers[b]
        if self.seen is not None:
            self.seen[b] = draws.seen[min(t, len(draws.seen) - 1)]
        if self.noise is not None:
            self.noise[b] = draws.noise[min(t, len(draws.noise) - 1)]

    def record_step(self, game: Any, draws_of: Callable[[int], SensorDraws],
                    active: np.ndarray | None, num_envs: int,
                    moves: np.ndarray | None = None) -> None:
        """The ``active`` envs (default all) stepped with the commanded ``moves`` (B, P),
        Table 1 order (needed with ``own``); ``draws_of(b)``: env ``b``'s draws."""
        envs = np.arange(num_envs) if active is None else np.flatnonzero(active)
        for b in envs:
            self.record(game, int(b), draws_of(int(b)), fresh=False)
        if self.own is not None:
            if moves is None:
                raise ValueError("dead_reckoning: a step must pass its commanded moves")
            self._reckon(envs, np.asarray(moves, np.int64))

    def _reckon(self, envs: np.ndarray, moves: np.ndarray) -> None:
        """DESIGN §5.1: ``own`` of the stepped ``envs`` is
        p̂ = clamp(p_{t-d} + Σ_{τ=t-d}^{t-1} m_τ), m_τ the unit vector of the move commanded
        at step τ (none before step 0), p_{t-d} the sensed cells; the sum is kept running:
        the step's move enters the window and the one of step t - 1 - d leaves it."""
        moved, ahead = self._moved, self._ahead
        t, d = self._count[envs], self._window[envs]
        new = MOVES[moves[envs]]
        moved[(t - 1) % len(moved), envs] = new
        ahead[envs] += new
        leaving = t - 1 - d
        out = leaving >= 0
        ahead[envs[out]] -= moved[leaving[out] % len(moved), envs[out]]
        self.own[envs] = np.clip(self.pursuers[envs] + ahead[envs], 0, self._top)
