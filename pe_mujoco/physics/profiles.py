"""Physics profiles (DESIGN §5.1): named sets of the realism fields of ``PhysicsConfig``.

``physics_profile="ideal"`` is the exact arena (every realism field off); ``"realistic"`` is a
moderate mix of the imperfections of small indoor robots; ``"harsh"`` stresses a policy at
the edge of what the arena stays sound under. A field given explicitly overrides its
profile's value.
"""

from __future__ import annotations

REALISM_DEFAULTS: dict[str, float | int] = {
    "mass_spread": 0.0,
    "gain_spread": 0.0,
    "damping_spread": 0.0,
    "radius_spread": 0.0,
    "floor_friction": 0.0,
    "wall_friction": 0.0,
    "agent_friction": 0.0,
    "push_rate": 0.0,
    "push_impulse": 0.0,
    "position_noise": 0.0,
    "obs_noise": 0.0,
    "obs_delay": 0,
    "obs_dropout": 0.0,
    "command_latency": 0,
    "weak_actuator_prob": 0.0,
    "weak_actuator_gain": 0.5,
    "dead_actuator_prob": 0.0,
}
"""The ideal arena: every imperfection off (``weak_actuator_gain`` acts only with a
``weak_actuator_prob`` above 0)."""

PROFILES: dict[str, dict[str, float | int]] = {
    "ideal": dict(REALISM_DEFAULTS),
    "realistic": {
        **REALISM_DEFAULTS,
        # Manufacturing spread of a few per cent to ten per cent.
        "mass_spread": 0.1, "gain_spread": 0.1, "damping_spread": 0.1, "radius_spread": 0.05,
        # Rubber on a lab floor; plastic shells rubbing each other and the walls.
        "floor_friction": 0.3, "wall_friction": 0.3, "agent_friction": 0.3,
        # A bump every few seconds, a tenth of a cell per step in velocity.
        "push_rate": 0.2, "push_impulse": 0.5,
        # Centimetre localisation, decimetre neighbour detection, a dropped detection in 20.
        "position_noise": 0.02, "obs_noise": 0.1, "obs_delay": 1, "obs_dropout": 0.05,
        # Two control periods of bus latency; one motor in 20 runs at half torque.
        "command_latency": 2, "weak_actuator_prob": 0.05, "weak_actuator_gain": 0.5,
    },
    "harsh": {
        **REALISM_DEFAULTS,
        "mass_spread": 0.3, "gain_spread": 0.3, "damping_spread": 0.3, "radius_spread": 0.15,
        "floor_friction": 0.8, "wall_friction": 0.8, "agent_friction": 0.8,
        "push_rate": 1.0, "push_impulse": 1.5,
        "position_noise": 0.06, "obs_noise": 0.4, "obs_delay": 3, "obs_dropout": 0.25,
        "command_latency": 8, "weak_actuator_prob": 0.2, "weak_actuator_gain": 0.3,
        "dead_actuator_prob": 0.05,
    },
}
PHYSICS_PROFILES = tuple(PROFILES)
REALISM_FIELDS = tuple(REALISM_DEFAULTS)
