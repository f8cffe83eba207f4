"""What a real robot brings to the arena (DESIGN §5.1): per-episode dynamics, random pushes,
imperfect sensing.

Every random quantity has its own generator, a child of the episode's seed
(``GridGame.spawn_episode_seed``): an episode draws the same masses, kicks and noise whatever
the batch size, and turning one imperfection on never changes the draws of another or of the
game itself. With every realism field off nothing here runs and the arena is the exact one.
The streams and the sensor draws, which the grid backend shares, live in ``pe_mujoco.sensing``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..sensing import STREAMS as STREAMS  # the arena draws from the same streams
from ..sensing import EpisodeStreams
from .config import PhysicsConfig

FRICTION_DRAW = (0.4, 1.0)
"""A friction coefficient mu of the config is drawn as mu x U(0.4, 1) per episode."""
GRAVITY = 9.81


@dataclass(frozen=True)
class BodyDraws:
    """Per-episode factors and coefficients of the N agents (pursuers first)."""

    mass: np.ndarray  # (N,) factor on mass and inertia
    gain: np.ndarray  # (N,) factor on the actuator stiffness kp
    damping: np.ndarray  # (N,) factor on the damping ratio
    radius: np.ndarray  # (N,) factor on the collider radius
    floor_mu: np.ndarray  # (N,) Coulomb coefficient against the floor
    floor_grip: np.ndarray  # (N,) floor_mu / mu in [0.4, 1] (1 when mu is 0): robots' tyres
    agent_mu: np.ndarray  # (N,) sliding friction coefficient of each collider
    wall_mu: float  # sliding friction of walls and obstacles
    actuator: np.ndarray  # (N,) factor on the actuator force: 1, weak gain or 0 (dead)

    @staticmethod
    def draw(cfg: PhysicsConfig, n_agents: int, n_pursuers: int, streams: EpisodeStreams
             ) -> BodyDraws:
        """The draws at ``cfg``'s levels (the arena's own, or one episode's randomised)."""
        def spread(name: str, s: float, low: float | None = None) -> np.ndarray:
            return streams[name].uniform(1.0 - s if low is None else low, 1.0 + s, n_agents)

        def friction(name: str, mu: float, size: int | None) -> np.ndarray:
            return mu * streams[name].uniform(*FRICTION_DRAW, size)

        # Nested thresholds: raising one probability never turns a dead actuator weak.
        u = streams["actuator"].random(n_agents)
        actuator = np.ones(n_agents)
        weak = (u >= cfg.dead_actuator_prob) & (u < cfg.dead_actuator_prob
                                                + cfg.weak_actuator_prob)
        actuator[weak] = cfg.weak_actuator_gain
        actuator[u < cfg.dead_actuator_prob] = 0.0
        actuator[n_pursuers:] = 1.0  # only pursuers' actuators fail
        r, mu = cfg.radius_spread, cfg.floor_friction
        floor_mu = friction("floor_friction", mu, n_agents)
        return BodyDraws(
            mass=spread("mass", cfg.mass_spread), gain=spread("gain", cfg.gain_spread),
            damping=spread("damping", cfg.damping_spread),
            radius=streams["radius"].uniform(1.0 - r, 1.0, n_agents),
            floor_mu=floor_mu,
            floor_grip=(np.clip(floor_mu / mu, *FRICTION_DRAW) if mu else np.ones(n_agents)),
            agent_mu=friction("agent_friction", cfg.agent_friction, n_agents),
            wall_mu=float(friction("wall_friction", cfg.wall_friction, None)),
            actuator=actuator)


class NominalBodies:
    """The compiled (nominal) values the per-episode draws scale, read once from a model."""

    def __init__(self, model: mujoco.MjModel, bodies: np.ndarray, colliders: np.ndarray,
                 statics: np.ndarray):
        self.bodies, self.colliders, self.statics = bodies, colliders, statics
        n = len(bodies)
        self.dofs = np.arange(2 * n).reshape(n, 2)  # agents' slide joints come first
        self.mass = model.body_mass[bodies].copy()
        self.inertia = model.body_inertia[bodies].copy()
        self.kp = model.actuator_gainprm[: 2 * n, 0].reshape(n, 2).copy()
        self.kv = -model.actuator_biasprm[: 2 * n, 2].reshape(n, 2).copy()
        self.radius = model.geom_size[colliders, 0].copy()
        self.rbound = model.geom_rbound[colliders].copy()
        self.range = model.jnt_range[: 2 * n].reshape(n, 2, 2).copy()
        self.limited = bool(model.jnt_limited[: 2 * n].all())


def scale_masses(model: mujoco.MjModel, nominal, draws: BodyDraws) -> None:
    """Each agent body's mass and inertia x its draw (``nominal``: ``bodies``, ``mass``,
    ``inertia``, as ``NominalBodies`` and ``robot_realism.NominalRobots`` hold them)."""
    model.body_mass[nominal.bodies] = nominal.mass * draws.mass
    model.body_inertia[nominal.bodies] = nominal.inertia * draws.mass[:, None]


def apply_contact_draws(model: mujoco.MjModel, nominal, cfg: PhysicsConfig,
                        draws: BodyDraws) -> None:
    """What every body shares: collider radius, body-body and wall friction
    (``nominal``: ``colliders``, ``radius``, ``rbound``, ``statics``)."""
    if cfg.radius_spread:
        model.geom_size[nominal.colliders, 0] = nominal.radius * draws.radius
        model.geom_rbound[nominal.colliders] = nominal.rbound * draws.radius
    if cfg.agent_friction:
        model.geom_friction[nominal.colliders, 0] = draws.agent_mu
    if cfg.wall_friction:
        model.geom_friction[nominal.statics, 0] = draws.wall_mu


def apply_bodies(model: mujoco.MjModel, data: mujoco.MjData, nominal: NominalBodies,
                 cfg: PhysicsConfig, draws: BodyDraws) -> None:
    """Write one episode's dynamics into ``model`` (each env owns its model)."""
    nb = nominal
    if cfg.mass_spread:
        scale_masses(model, nb, draws)
    # kv = 2 zeta sqrt(kp m): the damping ratio scales kv, stiffness enters by its root.
    kp = nb.kp * draws.gain[:, None]
    kv = nb.kv * draws.damping[:, None] * np.sqrt(draws.gain)[:, None]
    force = draws.actuator[:, None]
    model.actuator_gainprm[: kp.size, 0] = (kp * force).ravel()
    model.actuator_biasprm[: kp.size, 1] = -(kp * force).ravel()
    model.actuator_biasprm[: kp.size, 2] = -(kv * force).ravel()
    apply_contact_draws(model, nb, cfg, draws)
    if cfg.radius_spread and nb.limited:  # the walls are joint limits at face - radius
        shrink = (nb.radius - nb.radius * draws.radius)[:, None]
        model.jnt_range[: 2 * len(shrink), 0] = (nb.range[:, :, 0] - shrink).ravel()
        model.jnt_range[: 2 * len(shrink), 1] = (nb.range[:, :, 1] + shrink).ravel()
    if cfg.floor_friction:
        # mu m g: the dry friction force, or the drag at 1 cell/s (N s/m).
        force = (draws.floor_mu * model.body_mass[nb.bodies] * GRAVITY)[:, None]
        if cfg.floor_friction_model == "coulomb":
            model.dof_frictionloss[nb.dofs] = force
        else:
            model.dof_damping[nb.dofs] = force
    if cfg.mass_spread:
        mujoco.mj_setConst(model, data)  # constraint scaling follows the new masses


class KickSchedule:
    """The random kicks of one episode, drawn at its start.

    A Poisson process of ``push_rate`` kicks per agent per second over the episode's longest
    run of substeps; each delivers ``push_impulse`` N s within one substep (a force of
    impulse / timestep on that substep) in a uniform random direction.
    """

    def __init__(self, cfg: PhysicsConfig, bodies: np.ndarray, max_steps: int,
                 rng: np.random.Generator):
        n, span = len(bodies), cfg.substeps * max_steps
        k = int(rng.poisson(cfg.push_rate * n * cfg.step_duration * max_steps))
        when = np.sort(rng.integers(0, span, k))
        who = bodies[rng.integers(0, n, k)]
        angle = rng.uniform(0.0, 2.0 * np.pi, k)
        scale = cfg.push_impulse / cfg.timestep
        # Python lists: the schedule is read a few items at a time, between mj_step calls.
        self.when = when.tolist()
        self.kicks = list(zip(who.tolist(), (scale * np.cos(angle)).tolist(),
                              (scale * np.sin(angle)).tolist(), strict=True))
        self._next = 0
        self._active: list[int] = []

    def apply(self, xfrc: np.ndarray, clock: int, horizon: int) -> int:
        """Set the kicks of substep ``clock`` into ``xfrc_applied``; return the substep up to
        which the forces stay as set (at most ``horizon``)."""
        for body in self._active:
            xfrc[body, 0] = xfrc[body, 1] = 0.0
        self._active.clear()
        when, i = self.when, self._next
        while i < len(when) and when[i] < clock:  # kicks of substeps already run
            i += 1
        while i < len(when) and when[i] == clock:
            body, fx, fy = self.kicks[i]
            xfrc[body, 0] += fx
            xfrc[body, 1] += fy
            self._active.append(body)
            i += 1
        self._next = i
        if self._active:
            return min(horizon, clock + 1)
        return min(horizon, when[i]) if i < len(when) else horizon
