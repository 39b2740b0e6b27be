"""Force arithmetic the baselines share with supervision, and the supervision rules,
re-exported from their owner, :mod:`limetime_env.supervision`: actions ↔ forces, the force that
reaches an end value, the braking curve, the guards and the station-approach controller (which
take a :class:`~limetime_env.supervision.RouteContext`).

``end_energy`` here is :func:`limetime_env.supervision.end_value` (the end energy of the exact
step, or the negative distance short of the end after a stall), not
:func:`limetime_env.physics.end_energy`.
"""

from __future__ import annotations

from limetime_env.supervision import (
    approach_action,
    arrival_action,
    available_forces,
    braking_curve,
    constant_stop_force,
    curve_action,
    end_value,
    force_to_action,
    force_to_reach,
    stop_action,
)

end_energy = end_value
"""The name the baselines use for :func:`limetime_env.supervision.end_value`."""

__all__ = [
    "approach_action",
    "arrival_action",
    "available_forces",
    "braking_curve",
    "constant_stop_force",
    "curve_action",
    "end_energy",
    "end_value",
    "force_to_action",
    "force_to_reach",
    "stop_action",
]
