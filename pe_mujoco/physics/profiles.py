"""Physics profiles (DESIGN §5.1): named sets of the realism fields of ``PhysicsConfig``.

``physics_profile="ideal"`` is the exact arena (every realism field off); ``"realistic"`` is a
moderate mix of the imperfections of small indoor robots; ``"harsh"`` stresses a policy at
the edge of what the arena stays sound under. A field given explicitly overrides its
profile's value. ``randomise="uniform"`` draws each episode's level of every field between
off and that value (``draw_levels``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

# Each realism field's value in the (ideal, realistic, harsh) profiles (module docstring);
# the comments say what the realistic values stand for.
_VALUES: dict[str, tuple[float | int, float | int, float | int]] = {
    # Manufacturing spread of a few per cent to ten per cent.
    "mass_spread": (0.0, 0.1, 0.3),
    "gain_spread": (0.0, 0.1, 0.3),
    "damping_spread": (0.0, 0.1, 0.3),
    "radius_spread": (0.0, 0.05, 0.15),
    # Rubber on a lab floor; plastic shells rubbing each other and the walls.
    "floor_friction": (0.0, 0.3, 0.8),
    "wall_friction": (0.0, 0.3, 0.8),
    "agent_friction": (0.0, 0.3, 0.8),
    # A bump every few seconds, a tenth of a cell per step in velocity.
    "push_rate": (0.0, 0.2, 1.0),
    "push_impulse": (0.0, 0.5, 1.5),
    # Centimetre localisation, decimetre neighbour detection, a dropped detection in 20.
    "position_noise": (0.0, 0.02, 0.06),
    "obs_noise": (0.0, 0.1, 0.4),
    "obs_delay": (0, 1, 3),
    "obs_dropout": (0.0, 0.05, 0.25),
    # Two control periods of bus latency; one motor in 20 runs at half torque.
    "command_latency": (0, 2, 8),
    "weak_actuator_prob": (0.0, 0.05, 0.2),
    "weak_actuator_gain": (0.5, 0.5, 0.3),
    "dead_actuator_prob": (0.0, 0.0, 0.05),
}
PROFILES: dict[str, dict[str, float | int]] = {
    name: {field: values[i] for field, values in _VALUES.items()}
    for i, name in enumerate(("ideal", "realistic", "harsh"))}
REALISM_DEFAULTS: dict[str, float | int] = dict(PROFILES["ideal"])
"""The ideal arena: every imperfection off (``weak_actuator_gain`` acts only with a
``weak_actuator_prob`` above 0)."""

PHYSICS_PROFILES = tuple(PROFILES)
REALISM_FIELDS = tuple(REALISM_DEFAULTS)

INTEGER_FIELDS = ("obs_delay", "command_latency")
UNIT_OFF = ("weak_actuator_gain",)
"""Fields whose off value is 1 (a factor), not 0."""


def draw_levels(values: Mapping[str, float | int], rng: np.random.Generator
                ) -> dict[str, float | int]:
    """One episode's level of each realism field of ``values`` (``randomise="uniform"``).

    An integer field d takes a uniform integer in 0..d, a factor g (``UNIT_OFF``) U(g, 1),
    every other field v (a probability, spread, coefficient, rate or sigma) U(0, v), each
    independently. One uniform is drawn per field of ``REALISM_FIELDS`` whichever fields
    ``values`` holds, so a backend that randomises a few (the grid: sensing) draws the same
    levels of them as one that randomises all.
    """
    u = rng.random(len(REALISM_FIELDS))
    levels: dict[str, float | int] = {}
    for name, draw in zip(REALISM_FIELDS, u.tolist(), strict=True):
        if name not in values:
            continue
        value = values[name]
        if name in INTEGER_FIELDS:
            levels[name] = int(draw * (int(value) + 1))
        elif name in UNIT_OFF:
            levels[name] = 1.0 - (1.0 - float(value)) * draw
        else:
            levels[name] = float(value) * draw
    return levels
