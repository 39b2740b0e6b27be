"""Decision rules of ``LiMETIME-v0``: the one place that states them, for one train or many.

Everything the environment decides around the exact interval step is here, one small pure
function per rule: the force envelope, action ↔ force (:func:`action_to_force`), the
acceleration limits (:func:`acceleration_force_range`), the train-protection rule
(:func:`protect`: speed limit, intermediate and final stops), the stops of a journey
(:func:`stop_outcome`, :func:`departure`) and the end of an episode (:func:`terminate`). What a
step costs, the reward and the info keys are :mod:`limetime_env.envs.costs`.
:class:`~limetime_env.envs.limetime_env.LiMETIMEEnv` and
:class:`~limetime_env.envs.vector.LiMETIMEVectorEnv` both call them; neither states a rule
itself.

The rules of a step (:func:`action_to_force`, :func:`protect`, :func:`terminate`, the
envelope) take Python floats (one train: plain arithmetic, no numpy on the hot path) or numpy
arrays with one entry per train (the same equations, evaluated elementwise), as Gymnasium's
functional environments do; a docstring states its rule once, as an equation, for both.
Per-route data comes from a :class:`~limetime_env.envs.course.Course` (its tuples for one
train, :attr:`~limetime_env.envs.course.Course.arrays` for many).

Notation (SI units): interval ``i`` of length ``Δs`` [m], entered with kinetic energy per unit
mass ``E0 = v0²/2`` [J/kg]; ``u`` the force [N] (traction > 0, braking < 0), constant over the
interval; ``E1(u)`` the end energy of the exact step, non-decreasing in ``u``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from limetime_env.dynamics import E_TOL
from limetime_env.physics import end_energy, eta, force_to, phi
from limetime_env.simulator import OVERSPEED_TOL, STOP_POSITION_TOL, force_root
from limetime_env.vehicle import Vehicle

if TYPE_CHECKING:
    from limetime_env.envs.course import Course

_ARRAY = np.ndarray
"""The type that selects the many-trains form of a rule (anything else is one train)."""

SPEED_TOL = OVERSPEED_TOL
"""Speeds up to this much [m/s] above a bound are rounding (the simulator's overspeed rule)."""

STOP_SHORT_TOL = STOP_POSITION_TOL
"""A train that comes to a halt at most this far [m] before a stopping point (the final one or
an intermediate stop) is at rest there: the simulator's
:data:`~limetime_env.simulator.STOP_POSITION_TOL` (1 cm, numerical noise of a replayed plan,
far below a platform's stopping accuracy)."""

# Intervention kinds reported in ``info["intervention_kind"]``.
NONE = ""
"""The agent's force was applied unchanged."""
LIMIT = "speed_limit"
"""Traction reduced (or braking added) just enough to meet the speed bound at the interval end."""
STOP = "stop"
"""Braking added just enough to reach ``v_end`` exactly at the final stopping point, to stop
exactly at an intermediate stop, or to keep the braking curve of the next stop."""
FULL_BRAKE = "full_brake"
"""Full braking applied: it cannot keep the bound (overspeed or overrun is reported), or the
interval was entered above its speed limit."""
ACCELERATION = "acceleration_limit"
"""The force clipped so that the acceleration at the interval's start stays within the
vehicle's ``max_acceleration`` / ``max_deceleration`` (:func:`acceleration_force_range`)."""


# ---------------------------------------------------------------------------- force envelope
@dataclass(frozen=True)
class ForceEnvelope:
    """The forces a vehicle can apply at a given speed.

    :meth:`traction` and :meth:`braking` take a speed as a float or as an array (one per
    train).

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

    def traction(self, v: Any) -> Any:
        """Available traction force at speed ``v``: ``min(u_max, P/v)`` (``u_max`` at rest).

        For an array of speeds an array, or the float ``u_max`` (it broadcasts) when there is
        no power limit.
        """
        if type(v) is _ARRAY:
            if not math.isfinite(self.traction_power):
                return self.max_traction
            with np.errstate(divide="ignore"):
                limited = np.minimum(self.max_traction, self.traction_power / v)
            return np.where(v > 0.0, limited, self.max_traction)
        if v <= 0.0:
            return self.max_traction
        limited = self.traction_power / v
        return limited if limited < self.max_traction else self.max_traction

    def braking(self, v: Any) -> Any:
        """Available total braking force at speed ``v``, positive:
        ``min(F_regen, P_regen/v) + F_friction``.

        For an array of speeds an array, or a float (it broadcasts) when there is no power
        limit.
        """
        if type(v) is _ARRAY:
            if not math.isfinite(self.regen_power):
                return self.max_regen + self.friction
            with np.errstate(divide="ignore"):
                limited = np.minimum(self.max_regen, self.regen_power / v)
            return np.where(v > 0.0, limited, self.max_regen) + self.friction
        if v <= 0.0:
            return self.max_regen + self.friction
        limited = self.regen_power / v
        return (limited if limited < self.max_regen else self.max_regen) + self.friction


def action_to_force(a: Any, v: Any, envelope: ForceEnvelope) -> Any:
    """Force [N] of action ``a ∈ [−1, 1]`` at speed ``v`` (floats, or arrays of one shape).

    ``u = a · traction(v)`` for ``a ≥ 0`` and ``u = a · braking(v)`` for ``a < 0``.
    """
    if type(a) is _ARRAY:
        return a * np.where(a >= 0.0, envelope.traction(v), envelope.braking(v))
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


def force_fraction(u: Any, envelope: ForceEnvelope) -> Any:
    """``u`` as a fraction of the vehicle's absolute limits, in ``[−1, 1]``:
    ``u / u_max`` in traction, ``u / (F_regen + F_friction)`` when braking."""
    if type(u) is _ARRAY:
        x = np.where(u >= 0.0, u / envelope.max_traction, u / envelope.max_brake)
        return np.minimum(np.maximum(x, -1.0), 1.0)
    x = u / envelope.max_traction if u >= 0.0 else u / envelope.max_brake
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


# ---------------------------------------------------------------------------- protection
KEEP, SPEED_LIMIT, FINAL_STOP, FULL_BRAKING, ACCELERATION_LIMIT = 0, 1, 2, 3, 4
"""Intervention codes returned by :func:`protect` (ints, or int arrays for many trains)."""

INTERVENTION_KINDS = (NONE, LIMIT, STOP, FULL_BRAKE, ACCELERATION)
"""``info["intervention_kind"]`` by intervention code."""


def end_bounds(
    limits: tuple[float, ...], v_end: float, caps: Sequence[float] | None = None
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Target and trigger energies [J/kg] at the end of each interval.

    The bound at the end of interval ``i`` is the speed ``V̄_i = min(V_i, V_{i+1}, cap_i)``
    (the train enters the next segment at or below its limit) and ``V̄_{N−1} = v_end`` (the
    final stop), with ``V_i = min(segment limit, v_max)`` and ``cap_i`` the stops' braking
    curve (:func:`stop_caps`; none without stops). The protection intervenes when the end
    energy exceeds the *trigger* ``max(Ē + E_TOL, (V̄ + SPEED_TOL)²/2)`` and then aims at the
    *target* ``Ē = V̄²/2``.

    Returns:
        ``(targets, triggers)``, each with one entry per interval.
    """
    n = len(limits)
    speeds = [min(limits[i], limits[i + 1]) for i in range(n - 1)] + [v_end]
    if caps is not None:
        speeds = [s if s <= c else c for s, c in zip(speeds, caps, strict=True)]
    targets = tuple(0.5 * s * s for s in speeds)
    triggers = tuple(
        max(e + E_TOL, 0.5 * (s + SPEED_TOL) ** 2) for e, s in zip(targets, speeds, strict=True)
    )
    return targets, triggers


def acceleration_force_range(
    course: Course, i: Any, v0: Any, envelope: ForceEnvelope
) -> tuple[Any, Any]:
    """The forces [N] that keep the acceleration at the start of interval ``i`` within the
    vehicle's limits: ``(u_lo, u_hi)`` (floats, or arrays for arrays).

    The quantity bounded is the one the simulator reports and the exact expert constrains,
    the acceleration of the command along the track,
    ``a(u, v) = (u − c0_i − c1 v − c2_i v²)/(mρ)`` (``c0_i`` with the grade), here at the
    interval's start speed ``v0``: ``u_lo = R0 − D mρ``, ``u_hi = R0 + A mρ`` with
    ``R0 = c0_i + c1 v0 + c2_i v0²``, ``A``/``D`` the vehicle's ``max_acceleration`` /
    ``max_deceleration`` (a missing one is ``inf``), each clamped into the envelope
    ``[−braking(v0), traction(v0)]`` (where the limit cannot be kept at all — full braking
    still accelerates faster than ``A`` downhill, full traction decelerates more than ``D``
    uphill — the envelope's end that comes closest).

    Why the start node: ``R`` grows with ``v``, so while the train speeds up its acceleration
    falls along the interval and while it slows down its deceleration falls: the start is the
    extreme of the interval. The applied force is never stronger than the command (traction
    ``min(u, P/v)``; braking up to the command, weaker where power-limited regeneration and
    friction cannot give it), which only lowers both. The one case the start does not cover is
    braking while the speed still rises (a steep downhill) with power-limited regeneration,
    where the applied braking weakens as the speed grows; the simulator flags such a
    violation (``Trajectory.acceleration_violations``).
    """
    A, D = course.acceleration_limits  # type: ignore[misc]
    m_rho = course.m_rho
    if type(v0) is _ARRAY:
        a = course.arrays
        resistance = a.c0[i] + course.c1 * v0 + a.c2[i] * v0 * v0
        top = envelope.traction(v0)
        bottom = -envelope.braking(v0)
        hi = np.minimum(np.maximum(resistance + A * m_rho, bottom), top)
        lo = np.minimum(np.maximum(resistance - D * m_rho, bottom), top)
        return lo, hi
    resistance = course.c0[i] + course.c1 * v0 + course.c2[i] * v0 * v0
    top = envelope.traction(v0)
    bottom = -envelope.braking(v0)
    hi = resistance + A * m_rho
    lo = resistance - D * m_rho
    hi = bottom if hi < bottom else (top if hi > top else hi)
    lo = bottom if lo < bottom else (top if lo > top else lo)
    return lo, hi


def stop_caps(
    step: Callable[[int, float, float], Any],
    limits: Sequence[float],
    v_end: float,
    stop_nodes: Sequence[int],
    floor: Callable[[int, float], float],
    iterations: int = 60,
) -> tuple[float, ...]:
    """The braking curve of the intermediate stops: a speed cap [m/s] per interval end.

    A stop at node ``k`` caps the end of interval ``k − 1`` at 0. Going back from it, the cap at
    the end of interval ``j − 1`` is the highest speed at node ``j`` from which full braking
    ``floor(j, v)`` (the vehicle's, within its deceleration limit: :func:`protect`'s floor)
    through interval ``j`` ends at or below the bound at its end (:func:`end_bounds` with the
    caps found so far), by bisection on the entry energy of the exact step ``step`` (its end
    energy grows with the entry energy); it stops where the cap no longer binds. With these
    bounds the one-interval protection of :func:`protect` stops every train at every stop:
    no action passes a stop at speed. The final stop keeps its one-interval rule (``v_end``
    at the end of the last interval only).

    Args:
        step: The exact step ``step(i, E0, u) -> IntervalResult``.
        limits: Speed limits per interval [m/s].
        v_end: Speed at the final stop [m/s].
        stop_nodes: Node index of each intermediate stop.
        floor: Full braking force ``floor(i, v0)`` [N] at the start of interval ``i``.
        iterations: Bisection steps.

    Returns:
        One cap per interval (``inf`` where no stop binds).
    """
    n = len(limits)
    caps = [math.inf] * n
    speeds = [min(limits[i], limits[i + 1]) for i in range(n - 1)] + [v_end]
    previous = 0
    for k in stop_nodes:
        caps[k - 1] = 0.0
        for j in range(k - 1, previous, -1):  # the entry of interval j: the end of j − 1
            bound = min(speeds[j], caps[j])
            target = 0.5 * bound * bound
            e_hi = 0.5 * speeds[j - 1] ** 2

            def ends_above(e0: float, j: int = j, target: float = target) -> bool:
                res = step(j, e0, floor(j, math.sqrt(2.0 * e0)))
                return not res.stalled and res.E1 > target + E_TOL

            if not ends_above(e_hi):
                break  # the limit before is slow enough: the curve ends here
            lo, hi = 0.0, e_hi
            for _ in range(iterations):
                mid = 0.5 * (lo + hi)
                if ends_above(mid):
                    hi = mid
                else:
                    lo = mid
            # 2·SPEED_TOL below: a train that ends interval j − 1 at its trigger still stops
            caps[j - 1] = max(0.0, math.sqrt(2.0 * lo) - 2.0 * SPEED_TOL)
        previous = k
    return tuple(caps)


def protect(
    course: Course, i: Any, E0: Any, u_req: Any, v0: Any, envelope: ForceEnvelope
) -> tuple[Any, Any]:
    """The force applied for the requested force ``u_req`` and the intervention code.

    With the trigger ``Ẽ_i`` and the target ``Ē_i`` of :func:`end_bounds` and full braking
    ``u_floor = −braking(v0)``. With acceleration limits (``course.acceleration_limits``)
    ``u_req`` is first clipped into :func:`acceleration_force_range` ``[u_lo, u_hi]`` and full
    braking is ``u_floor = u_lo`` (the strongest braking the deceleration limit allows); then:

    * ``E1(u_req) ≤ Ẽ_i`` (or, for general vehicles, the train stalls under ``u_req``):
      ``u_req``, :data:`KEEP` (:data:`ACCELERATION_LIMIT` when the clip changed it);
    * else the force ``u*`` with ``E1(u*) = Ē_i``: closed form ``c0 + mρ ((Ē − E0)/φ − η E0)``
      (:meth:`~limetime_env.physics.IntervalCoefficients.force_to`), or a bracketed root of
      the exact step (:func:`bracket_force`) for general vehicles; :data:`FINAL_STOP` where
      the bound is a stop's (the last interval, the interval into an intermediate stop, the
      stop's braking curve), else :data:`SPEED_LIMIT` (``course.bound_codes``);
    * ``u_floor`` and :data:`FULL_BRAKING` where ``u* < u_floor`` (general vehicles: where
      even full braking ends above ``Ẽ_i``).

    Args:
        course: The route's precomputed data.
        i: Interval index (an int, or an int array with one entry per train).
        E0: Start energy [J/kg] (float or array).
        u_req: Requested force [N] (float or array).
        v0: Start speed [m/s] (float or array), for the braking limit.
        envelope: The vehicle's force envelope.

    Returns:
        ``(u, code)``: applied force [N] and intervention code (arrays for arrays).
    """
    if type(E0) is _ARRAY:
        return _protect_trains(course, i, E0, u_req, v0, envelope)
    trigger = course.triggers[i]
    keep = KEEP
    u_floor = None
    if course.acceleration_limits is not None:
        u_floor, u_hi = acceleration_force_range(course, i, v0, envelope)
        if not u_floor <= u_req <= u_hi:
            u_req = u_floor if u_req < u_floor else u_hi
            keep = ACCELERATION_LIMIT
    if course.closed_form:
        if end_energy(E0, u_req, course.c0[i], course.m_rho, course.eta[i], course.phi[i]) <= (
            trigger
        ):
            return u_req, keep
        if u_floor is None:
            u_floor = -envelope.braking(v0)
        u = course.coefficients.force_to(i, E0, course.targets[i])
    else:
        step = course.stepper.step
        res = step(i, E0, u_req)
        if res.stalled or res.E1 <= trigger:
            return u_req, keep
        if u_floor is None:
            u_floor = -envelope.braking(v0)
        floor = step(i, E0, u_floor)
        if not floor.stalled and floor.E1 > trigger:
            return u_floor, FULL_BRAKING

        def end_state(u: float) -> tuple[float, bool]:
            r = step(i, E0, u)
            return r.E1, r.stalled

        u = bracket_force(end_state, u_floor, u_req, course.targets[i], trigger)
    if u < u_floor:
        return u_floor, FULL_BRAKING
    return u, course.bound_codes[i]


def _protect_trains(
    course: Course,
    i: np.ndarray,
    E0: np.ndarray,
    u_req: np.ndarray,
    v0: np.ndarray,
    envelope: ForceEnvelope,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`protect` for many trains (closed form only)."""
    if not course.closed_form:
        raise ValueError(
            "protecting many trains at once needs the closed form (no linear resistance, no "
            "power limit); step general vehicles one by one"
        )
    a = course.arrays
    c0, eta_i, phi_i = a.c0[i], a.eta[i], a.phi[i]
    m_rho = course.m_rho
    keep: Any = KEEP
    if course.acceleration_limits is not None:
        u_floor, u_hi = acceleration_force_range(course, i, v0, envelope)
        clipped = np.minimum(np.maximum(u_req, u_floor), u_hi)
        keep = np.where(clipped != u_req, ACCELERATION_LIMIT, KEEP)
        u_req = clipped
    else:
        u_floor = None
    intervene = end_energy(E0, u_req, c0, m_rho, eta_i, phi_i) > a.triggers[i]
    if not intervene.any():
        return u_req, (np.zeros(E0.shape, dtype=np.intp) if u_floor is None else keep)
    u_cf = force_to(a.targets[i], E0, c0, m_rho, eta_i, phi_i)
    if u_floor is None:
        u_floor = -envelope.braking(v0)
    full = intervene & (u_cf < u_floor)
    u = np.where(intervene, np.where(full, u_floor, u_cf), u_req)
    code = np.where(intervene, np.where(full, FULL_BRAKING, a.bound_codes[i]), keep)
    return u, code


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


# ---------------------------------------------------------------------------- stops
def stop_outcome(
    course: Course, i: Any, stalled: Any, distance: Any, E1: Any, u: Any, v1: Any
) -> tuple[Any, Any]:
    """``(rested, missed)`` after interval ``i``, which ends at an intermediate stop
    (``course.stop_at[i] ≥ 0``): the simulator's rule (``docs/real-lines.md``).

    The train is at rest at the stop when it stalls at most :data:`STOP_SHORT_TOL` (1 cm)
    before the node, or reaches the node with ``E1 ≤ E_TOL`` or ``E1 ≤ STOP_SHORT_TOL · |a|``
    while decelerating (``a = dE/ds`` the acceleration there, :meth:`IntervalStepper.
    acceleration`: decelerating as it does, it would stop within 1 cm after the node). It has
    *missed* the stop when it reaches the node faster. A stall farther before the node is
    neither (a stall, :func:`terminate`).

    Args:
        course: The route's precomputed data.
        i: Interval index (int, or int array: every entry must end at a stop).
        stalled, distance: Of the exact step (bool and [m]).
        E1, u, v1: End energy [J/kg], applied force [N] and end speed [m/s].
    """
    if type(E1) is _ARRAY:
        a = course.arrays
        short = stalled & (a.lengths[i] - distance <= STOP_SHORT_TOL)
        slope = (u - a.c0[i] - course.c1 * v1 - a.c2[i] * v1 * v1) / course.m_rho
        slow = (E1 <= E_TOL) | ((slope < 0.0) & (E1 <= -slope * STOP_SHORT_TOL))
        reached = ~stalled
        return short | (reached & slow), reached & ~slow
    if stalled:
        return course.lengths[i] - distance <= STOP_SHORT_TOL, False
    if E1 <= E_TOL:
        return True, False
    slope = course.stepper.acceleration(i, u, v1)
    rested = slope < 0.0 and E1 <= -slope * STOP_SHORT_TOL
    return rested, not rested


def departure(course: Course, i: Any, arrival: Any) -> Any:
    """When a train that came to rest at the stop at the end of interval ``i`` at ``arrival``
    [s] leaves: the simulator's dwell rule :meth:`~limetime_env.route.Stop.departure_time`,
    ``max(arrival + min_dwell, departure_earliest)``."""
    if type(arrival) is _ARRAY:
        w = course.arrays.windows[i]
        return np.maximum(arrival + w[:, 4], w[:, 2])
    return course.route.stops[course.stop_at[i]].departure_time(arrival)  # type: ignore[index]


# ---------------------------------------------------------------------------- episode end
def terminate(
    course: Course, i: Any, stalled: Any, distance: Any, missed: Any = False
) -> tuple[Any, Any, Any]:
    """Whether the episode ends after interval ``i``, and why (rules 3, 5 and the arrival).

    A train that halts at most :data:`STOP_SHORT_TOL` before the end of the last interval has
    arrived, not stalled; a train arrives when it completes the last interval; the episode
    terminates on arrival, stall or a missed stop (``missed``, of :func:`stop_outcome`).

    Args:
        course: The route's precomputed data.
        i: Interval index (int or int array).
        stalled: Whether the exact step stalled (bool or bool array); ``False`` for a train
            that came to rest at an intermediate stop.
        distance: Distance covered in the interval [m] (float or array).
        missed: Whether the train passed an intermediate stop without stopping.

    Returns:
        ``(terminated, stalled, arrived)``.
    """
    if type(distance) is _ARRAY:
        last = i == course.last
        if stalled.any():
            short = course.arrays.lengths[i] - distance <= STOP_SHORT_TOL
            stalled = stalled & ~(last & short)
        arrived = last & ~stalled
        return stalled | arrived | missed, stalled, arrived
    if i == course.last:
        if stalled and course.lengths[i] - distance <= STOP_SHORT_TOL:
            stalled = False  # halted within 1 cm of the stopping point: arrived
        return True, stalled, not stalled
    return stalled or missed, stalled, False
