"""The per-episode dynamics of DESIGN §5.1 on wheeled robots (``body="diffdrive"``).

``realism.BodyDraws`` draws one factor or coefficient per agent; this module writes them into
a robot arena, where each has its robot counterpart:

- ``mass_spread``: the chassis mass and inertia (the wheels are not scaled);
- ``gain_spread`` and the weak or dead actuators: the motors' torque constant, which scales
  both the wheel-speed servo's gain and its torque limit;
- ``damping_spread``: the wheel-speed servo's gain alone (the servo is a damper towards the
  commanded wheel speed; a robot has no position-servo damping ratio);
- ``radius_spread``: the agent collider, as for holonomic bodies (no joint limits to move);
- ``floor_friction``: the tyres' grip, nominal x U(0.4, 1) per episode (the same draw of the
  floor-friction stream; a rolling robot has no sliding floor drag, and the field's mu sets
  only whether the grip varies, since a tyre's coefficient belongs to the robot's piece);
- ``agent_friction``, ``wall_friction``: the colliders', walls' and obstacles' sliding
  friction, as for holonomic bodies.

The controller keeps planning with the nominal robot (``diffdrive.Robots`` reads the model
before any draw), as a real robot's controller knows only its datasheet.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .config import PhysicsConfig
from .realism import BodyDraws, apply_contact_draws, scale_masses


class NominalRobots:
    """The compiled values of a robot arena that the draws scale, read once."""

    def __init__(self, model: mujoco.MjModel, bodies: np.ndarray, colliders: np.ndarray,
                 statics: np.ndarray, names: tuple[str, ...]):
        self.bodies, self.colliders, self.statics = bodies, colliders, statics
        n = len(bodies)
        self.motors = np.arange(2 * n).reshape(n, 2)  # the wheels' servos come first
        self.tyres = np.array([[model.geom(f"{name}/tyre_{side}").id
                                for side in ("left", "right")] for name in names], np.int64)
        self.mass = model.body_mass[bodies].copy()
        self.inertia = model.body_inertia[bodies].copy()
        self.kv = model.actuator_gainprm[: 2 * n, 0].reshape(n, 2).copy()
        self.torque = model.actuator_forcerange[: 2 * n].reshape(n, 2, 2).copy()
        self.grip = model.geom_friction[self.tyres, 0].copy()
        self.radius = model.geom_size[colliders, 0].copy()
        self.rbound = model.geom_rbound[colliders].copy()


def apply_robots(model: mujoco.MjModel, data: mujoco.MjData, nominal: NominalRobots,
                 cfg: PhysicsConfig, draws: BodyDraws) -> None:
    """Write one episode's robot dynamics into ``model`` (each env owns its model)."""
    nr = nominal
    if cfg.mass_spread:
        scale_masses(model, nr, draws)
    motor = (draws.gain * draws.actuator)[:, None]
    kv = nr.kv * motor * draws.damping[:, None]
    model.actuator_gainprm[: kv.size, 0] = kv.ravel()
    model.actuator_biasprm[: kv.size, 2] = -kv.ravel()
    model.actuator_forcerange[: kv.size] = (nr.torque * motor[:, :, None]).reshape(-1, 2)
    apply_contact_draws(model, nr, cfg, draws)
    if cfg.floor_friction:
        # floor_mu = mu x U(0.4, 1): the factor, applied to the tyres' own coefficient.
        model.geom_friction[nr.tyres, 0] = nr.grip * draws.floor_grip[:, None]
    if cfg.mass_spread:
        mujoco.mj_setConst(model, data)  # constraint scaling follows the new masses
