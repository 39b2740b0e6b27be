"""Decision rules of ``LiMETIME-v0`` as pure scalar functions.

Everything the environment decides between the agent's action and the exact interval step is
here, one small function per rule, on Python floats (no numpy on the hot path): the force
envelope, action ↔ force, the train-protection rule (speed limit and final stop), and the cost
terms of the reward. The native vector environment mirrors these functions with numpy, so each
docstring states the rule as an equation.

Notation (SI units): interval ``i`` of length ``Δs`` [m], entered with kinetic energy per unit
mass ``E0 = v0²/2`` [J/kg]; ``u`` the force [N] (traction > 0, braking < 0), constant over the
interval; ``E1(u)`` the end energy of the exact step, non-decreasing in ``u``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from limetime_env.constants import COMFORT_LAMBDA as COMFORT_LAMBDA
from limetime_env.constants import MJ as _MJ
from limetime_env.dynamics import E_TOL
from limetime_env.physics import eta, force_to, phi
from limetime_env.simulator import OVERSPEED_TOL, force_root
from limetime_env.vehicle import Vehicle

SPEED_TOL = OVERSPEED_TOL
"""Speeds up to this much [m/s] above a bound are rounding (the simulator's overspeed rule)."""

STOP_SHORT_TOL = 0.01
"""A train that comes to a halt at most this far [m] before the final stopping point has
arrived (numerical noise of a replayed plan, far below a platform's stopping accuracy)."""

MJ = _MJ
"""One MJ in J (reward unit; :data:`limetime_env.constants.MJ`)."""

# Intervention kinds reported in ``info["intervention_kind"]``.
NONE = ""
"""The agent's force was applied unchanged."""
LIMIT = "speed_limit"
"""Traction reduced (or braking added) just enough to meet the speed bound at the interval end."""
STOP = "stop"
"""Braking added just enough to reach ``v_end`` exactly at the final stopping point."""
FULL_BRAKE = "full_brake"
"""Full braking applied: it cannot keep the bound (overspeed or overrun is reported), or the
interval was entered above its speed limit."""

REWARD_TERMS = (
    "energy",
    "comfort",
    "lateness",
    "intervention",
    "overspeed",
    "stall",
    "overrun",
)
"""Names of the reward terms, in ``info["rewards"]`` order."""

DEFAULT_REWARD_WEIGHTS: Mapping[str, float] = {
    "energy": 1.0,
    "comfort": 1.0,
    "lateness": 10.0,
    "intervention": 0.1,
    "overspeed": 100.0,
    "stall": 100.0,
    "overrun": 100.0,
}
"""Default weights ``w_k`` (reward ``= −Σ_k w_k c_k``, each cost ``c_k`` in its unit):

* energy [MJ⁻¹ · MJ]: 1 — battery energy of the interval,
* comfort [–]: 1 — ``λ |Δu|`` in MJ, λ the vehicle's ``comfort_weight`` (500 m for the
  thesis vehicle, 0 for the others),
* lateness [MJ/s]: 10 — seconds late at arrival (above the deadline's shadow price on the
  thesis routes, so being late never pays),
* intervention [–]: 0.1 — work ``|Δu| Δs`` [MJ] of the force the protection system changed,
* overspeed [MJ/(m/s)]: 100 — speed above a bound that full braking could not prevent,
* stall [MJ]: 100 per (1 + remaining km) — a stall ends the trip as a failure,
* overrun [MJ/(m/s)]: 100 — speed above ``v_end`` at the final stopping point.

With these weights an episode that replays a feasible plan (no penalty) returns minus the
plan's objective ``(battery energy + λ Σ|Δu|)`` in MJ.
"""


def reward_weights(overrides: Mapping[str, float] | None) -> dict[str, float]:
    """The default weights updated with ``overrides``; unknown names or bad values raise.

    Raises:
        ValueError: A key that is not a reward term, or a weight that is not a finite number.
    """
    weights = dict(DEFAULT_REWARD_WEIGHTS)
    if overrides is None:
        return weights
    if not isinstance(overrides, Mapping):
        raise ValueError(f"reward_weights must be a dict of term -> weight, got {overrides!r}")
    unknown = sorted(set(overrides) - set(REWARD_TERMS))
    if unknown:
        raise ValueError(f"unknown reward terms {unknown}; valid terms: {list(REWARD_TERMS)}")
    for key, value in overrides.items():
        try:
            w = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"reward weight {key!r} must be a number, got {value!r}") from None
        if not math.isfinite(w):
            raise ValueError(f"reward weight {key!r} must be finite, got {value!r}")
        weights[key] = w
    return weights


# ---------------------------------------------------------------------------- force envelope
@dataclass(frozen=True)
class ForceEnvelope:
    """The forces a vehicle can apply at a given speed, as plain floats.

    Attributes:
        max_traction: Traction force limit u_max [N].
        traction_power: Traction power limit [W] (``inf`` for none).
        max_regen: Electric braking force limit [N], ≥ 0.
        regen_power: Electric braking power limit [W] (``inf`` for none).
        friction: Friction braking force limit [N], ≥ 0.
    """

    max_traction: float
    traction_power: float
    max_regen: float
    regen_power: float
    friction: float

    @classmethod
    def of(cls, vehicle: Vehicle) -> ForceEnvelope:
        """The envelope of ``vehicle``."""
        return cls(
            max_traction=float(vehicle.max_traction_force),
            traction_power=math.inf
            if vehicle.max_traction_power is None
            else float(vehicle.max_traction_power),
            max_regen=float(vehicle.max_regen_force),
            regen_power=math.inf
            if vehicle.max_regen_power is None
            else float(vehicle.max_regen_power),
            friction=float(vehicle.max_friction_brake_force),
        )

    @property
    def speed_dependent(self) -> bool:
        """Whether a power limit makes the envelope depend on speed."""
        return math.isfinite(self.traction_power) or math.isfinite(self.regen_power)

    @property
    def max_brake(self) -> float:
        """Total braking force limit (electric + friction) [N], positive."""
        return self.max_regen + self.friction

    def traction(self, v: float) -> float:
        """Available traction force at speed ``v``: ``min(u_max, P/v)`` (``u_max`` at rest)."""
        if v <= 0.0:
            return self.max_traction
        return min(self.max_traction, self.traction_power / v)

    def braking(self, v: float) -> float:
        """Available total braking force at speed ``v``, positive:
        ``min(F_regen, P_regen/v) + F_friction``."""
        if v <= 0.0:
            return self.max_regen + self.friction
        return min(self.max_regen, self.regen_power / v) + self.friction


def action_to_force(a: float, v: float, envelope: ForceEnvelope) -> float:
    """Force [N] of action ``a ∈ [−1, 1]`` at speed ``v``.

    ``u = a · traction(v)`` for ``a ≥ 0`` and ``u = a · braking(v)`` for ``a < 0``.
    """
    return a * envelope.traction(v) if a >= 0.0 else a * envelope.braking(v)


def force_to_action(u: float, v: float, envelope: ForceEnvelope | Vehicle) -> float:
    """The action that commands force ``u`` [N] at speed ``v`` [m/s] (the inverse of
    :func:`action_to_force`); ``envelope`` may be the vehicle itself.

    The result is not clipped: a value outside ``[−1, 1]`` means the force is not available at
    that speed (``step`` would clip it).
    """
    if isinstance(envelope, Vehicle):
        envelope = ForceEnvelope.of(envelope)
    if u >= 0.0:
        return u / envelope.traction(v)
    return u / envelope.braking(v)


def force_fraction(u: float, envelope: ForceEnvelope) -> float:
    """``u`` as a fraction of the vehicle's absolute limits, in ``[−1, 1]``:
    ``u / u_max`` in traction, ``u / (F_regen + F_friction)`` when braking."""
    x = u / envelope.max_traction if u >= 0.0 else u / envelope.max_brake
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


# ---------------------------------------------------------------------------- protection
def end_bounds(
    limits: tuple[float, ...], v_end: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Target and trigger energies [J/kg] at the end of each interval.

    The bound at the end of interval ``i`` is the speed ``V̄_i = min(V_i, V_{i+1})`` (the train
    enters the next segment at or below its limit) and ``V̄_{N−1} = v_end`` (the final stop),
    with ``V_i = min(segment limit, v_max)``. The protection intervenes when the end energy
    exceeds the *trigger* ``max(Ē + E_TOL, (V̄ + SPEED_TOL)²/2)`` and then aims at the
    *target* ``Ē = V̄²/2``.

    Returns:
        ``(targets, triggers)``, each with one entry per interval.
    """
    n = len(limits)
    speeds = [min(limits[i], limits[i + 1]) for i in range(n - 1)] + [v_end]
    targets = tuple(0.5 * s * s for s in speeds)
    triggers = tuple(
        max(e + E_TOL, 0.5 * (s + SPEED_TOL) ** 2) for e, s in zip(targets, speeds, strict=True)
    )
    return targets, triggers


def closed_form_force(
    E0: float, E_target: float, c0: float, c2: float, m_rho: float, ds: float
) -> float:
    """The constant force whose closed-form trajectory ends at ``E_target`` (SPEC §3).

    ``E1 = E0 + (b + η E0) φ(η, Δs)`` with ``b = (u − c0)/(mρ)`` and ``η = −2 c2/(mρ)`` is
    linear in ``u``, so ``u = c0 + mρ ((E_target − E0)/φ(η, Δs) − η E0)``
    (:func:`limetime_env.physics.force_to`; a route's intervals have it precomputed as
    :meth:`~limetime_env.physics.IntervalCoefficients.force_to`).
    """
    k = eta(c2, m_rho)
    return force_to(E_target, E0, c0, m_rho, k, phi(k, ds))


def bracket_force(
    end_state: Callable[[float], tuple[float, bool]],
    u_lo: float,
    u_hi: float,
    target: float,
    trigger: float,
    max_iter: int = 200,
) -> float:
    """A force in ``[u_lo, u_hi]`` whose exact end energy meets ``target`` (general vehicles).

    ``end_state(u) -> (E1, stalled)`` must be non-decreasing in ``u``, with
    ``E1(u_lo) ≤ target`` or a stall, and ``E1(u_hi) > trigger``: the root of
    :func:`limetime_env.simulator.force_root` to the tolerance ``trigger − target``, i.e.
    until ``|E1 − target| ≤ trigger − target`` without a stall.

    Returns:
        The accepted force; if ``max_iter`` is reached (the bracket has collapsed onto a
        discontinuity), the upper end for a stop (``target`` ≤ E_TOL, where below is a stall),
        else the lower end (never above the speed bound).
    """
    return force_root(end_state, u_lo, u_hi, target, trigger - target, max_iter)


# ---------------------------------------------------------------------------- cost terms
def comfort_cost(u: float, u_prev: float | None, weight: float) -> float:
    """Comfort ``λ |u − u_prev|`` [MJ] (SPEC §5) with ``λ = weight`` [J/N] (the vehicle's
    :attr:`~limetime_env.vehicle.Vehicle.comfort_weight`); 0 without a previous force."""
    return 0.0 if u_prev is None else weight * abs(u - u_prev) / MJ


def lateness(t: float, trip_time: float) -> float:
    """Seconds late: ``max(0, t − T)``."""
    return t - trip_time if t > trip_time else 0.0


def stall_cost(distance_left: float) -> float:
    """Stall cost ``1 + remaining distance [km]``: a failure, worse the earlier it happens."""
    return 1.0 + distance_left / 1000.0


def intervention_cost(u: float, u_requested: float, distance: float) -> float:
    """Work of the force the protection system changed, ``|u − u_req| · Δs`` [MJ]."""
    return abs(u - u_requested) * distance / MJ
