"""Force arithmetic shared by the baselines: actions ↔ forces, forces that reach a speed, the
braking curve; and the learned drivers' guards built on them (:func:`stop_action`,
:func:`arrival_action`, :func:`curve_action`) and their optional station-approach controller
(:func:`approach_action`).

Pure functions over a :class:`~limetime_env.simulator.IntervalStepper` (the simulator's own
exact interval step), no Gym. The environment's action is a fraction of the force available
at the speed the interval starts with: ``a > 0`` → ``a · traction_force_limit(v0)``,
``a < 0`` → ``a · brake_force_limit(v0)``.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from limetime_env.envs import rules
from limetime_env.envs.rules import ForceEnvelope
from limetime_env.simulator import IntervalStepper
from limetime_env.vehicle import Vehicle

BISECTION_STEPS = 48
"""Bisection steps: on a force range of ~1 MN (:func:`force_to_reach`'s stop-short case),
resolution ~4e-9 N; on :func:`braking_curve`'s energy range of ~1250 J/kg, ~4e-12 J/kg."""

CURVE_MARGIN = 1e-6
"""Relative margin below the braking curve: a float32 action is exact to ~6e-8 of the force,
which moves the end energy by ~1e-5 J/kg; aiming 1e-6 (relative) lower keeps full braking able
to meet every later bound."""


def available_forces(vehicle: Vehicle, v: float) -> tuple[float, float]:
    """``(traction, braking)`` force available at speed ``v`` [N], both positive (the
    environment's :class:`~limetime_env.envs.rules.ForceEnvelope`)."""
    env = ForceEnvelope.of(vehicle)
    return env.traction(v), env.braking(v)


def force_to_action(vehicle: Vehicle, v: float, force: float) -> float:
    """The action in ``[-1, 1]`` that commands ``force`` [N] at speed ``v`` [m/s] (clipped;
    the environment's :func:`~limetime_env.envs.rules.force_to_action`)."""
    a = rules.force_to_action(float(force), float(v), ForceEnvelope.of(vehicle))
    return float(np.clip(a, -1.0, 1.0))


def end_energy(stepper: IntervalStepper, i: int, E0: float, u: float) -> float:
    """Energy per mass [J/kg] at the end of interval ``i``; a stall gives the negative
    distance short of the end (so the value stays monotone in ``u`` and in ``E0``)."""
    res = stepper.step(i, E0, u)
    if res.stalled:
        return -(stepper.lengths[i] - res.distance)
    return res.E1


def force_to_reach(
    stepper: IntervalStepper, i: int, E0: float, E1: float, u_lo: float, u_hi: float
) -> float:
    """The constant force in ``[u_lo, u_hi]`` that ends interval ``i`` at energy ``E1``.

    For ``E1 ≥ 0`` the simulator's :meth:`~limetime_env.simulator.IntervalStepper.force_to`
    (closed form for thesis-type vehicles, else the root of the exact step). A negative ``E1``
    is :func:`end_energy`'s stall value: stop ``−E1`` metres short of the interval's end,
    found by bisection on that monotone value. A target out of reach gives the bound that
    comes closest.
    """
    if E1 >= 0.0:
        return stepper.force_to(i, E0, E1, u_lo, u_hi)
    if end_energy(stepper, i, E0, u_hi) <= E1:
        return u_hi
    if end_energy(stepper, i, E0, u_lo) >= E1:
        return u_lo
    lo, hi = u_lo, u_hi
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if end_energy(stepper, i, E0, mid) < E1:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def braking_curve(stepper: IntervalStepper, e_end: float) -> np.ndarray:
    """Largest node energies [J/kg] from which full braking keeps every later speed limit and
    reaches the end with at most ``e_end`` (the classic braking curve, per node).

    Node ``k`` is capped by the limits of both adjacent intervals and the vehicle's maximum
    speed; going backwards, node ``k`` may hold no more energy than full braking over interval
    ``k`` can bring down to the cap of node ``k + 1``.
    """
    n = stepper.n
    limits = np.asarray(stepper.limits)
    node_cap = np.empty(n + 1)
    node_cap[0] = 0.5 * limits[0] ** 2
    node_cap[n] = min(0.5 * limits[-1] ** 2, e_end)
    node_cap[1:n] = 0.5 * np.minimum(limits[:-1], limits[1:]) ** 2
    cap = node_cap.copy()
    vehicle = stepper.vehicle
    for k in range(n - 1, -1, -1):
        target = cap[k + 1]
        hi = node_cap[k]
        brake = -float(vehicle.brake_force_limit(math.sqrt(2.0 * hi)))
        if end_energy(stepper, k, hi, brake) <= target:
            continue
        lo = 0.0
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            u = -float(vehicle.brake_force_limit(math.sqrt(2.0 * mid)))
            if end_energy(stepper, k, mid, u) <= target:
                lo = mid
            else:
                hi = mid
        cap[k] = lo * (1.0 - CURVE_MARGIN)
    return cap


def stop_action(env: Any, info: dict[str, Any]) -> float | None:
    """In the last interval, the action that brings the train to ``v_end`` exactly at the
    stopping point (the environment's own stop rule); ``None`` elsewhere.

    Braking more than this stops the train short of the platform, which the environment
    scores as a stall; braking less is corrected by its stop protection. Learned drivers use
    it as a floor in the last interval (:class:`agents.drivers.SB3Driver`).
    """
    base = env.unwrapped
    course = base.course
    i = int(info["interval"])
    if course is None or i != course.n - 1:
        return None
    E0 = float(info["E"])
    target = course.targets[i]
    if course.closed_form:
        u = course.coefficients.force_to(i, E0, target)
    else:
        v = math.sqrt(2.0 * E0)
        traction, braking = available_forces(base.vehicle, v)
        u = force_to_reach(course.stepper, i, E0, target, -braking, traction)
    return float(np.clip(base.force_to_action(u, math.sqrt(2.0 * E0)), -1.0, 1.0))


ARRIVAL_BISECTION_STEPS = 24
"""Bisection steps of :func:`arrival_action` on an action range of at most 2 (~1e-7)."""


def arrival_action(env: Any, info: dict[str, Any], action: float) -> float | None:
    """In the second-to-last interval, the smallest action ``≥ action`` after which the
    train, stopping exactly in the last interval (:func:`stop_action`), still arrives by the
    deadline; ``None`` elsewhere, or when ``action`` itself arrives in time.

    Why this interval: the last one has no freedom left (one constant force that stops the
    train at the platform), and its duration is ``≈ 2 Δs / v`` for the speed ``v`` it starts
    with, so the arrival time hangs on the second-to-last action: on a 500 m last interval
    entered at 40 km/h, 1 km/h less is 2.5 s later. Every candidate is tried on a copy of the
    environment itself (its rules included), so the answer is exact. If no action arrives in
    time, full traction (the earliest arrival) is returned.
    """
    base = env.unwrapped
    course = base.course
    i = int(info["interval"])
    if course is None or course.n < 2 or i != course.n - 2:
        return None
    deadline = float(base.route.trip_time)

    def arrival(a: float) -> float:
        sim = copy.deepcopy(base)
        _, _, terminated, truncated, step_info = sim.step(np.array([a], dtype=np.float32))
        if terminated or truncated:  # a stall or an overrun in this interval: never in time
            return math.inf
        stop = stop_action(sim, step_info)
        _, _, _, _, step_info = sim.step(np.array([stop], dtype=np.float32))
        return float(step_info["t"])

    lo = float(np.clip(action, -1.0, 1.0))
    if arrival(lo) <= deadline:
        return None
    hi = 1.0
    if arrival(hi) > deadline:
        return hi
    for _ in range(ARRIVAL_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if arrival(mid) <= deadline:
            hi = mid
        else:
            lo = mid
    return hi


_CURVES: dict[int, tuple[Any, np.ndarray]] = {}
"""Braking curves per course (keyed by ``id``, the course kept alive beside its curve)."""


def course_braking_curve(course: Any, v_end: float) -> np.ndarray:
    """:func:`braking_curve` of an environment's course (cached per course)."""
    entry = _CURVES.get(id(course))
    if entry is None or entry[0] is not course:
        if len(_CURVES) >= 64:
            _CURVES.pop(next(iter(_CURVES)))
        entry = (course, braking_curve(course.stepper, 0.5 * v_end**2))
        _CURVES[id(course)] = entry
    return entry[1]


def curve_action(env: Any, info: dict[str, Any], action: float) -> float | None:
    """The largest action ``≤ action`` that ends the interval on or below the braking curve
    (:func:`braking_curve`: from there full braking still keeps every later speed limit and
    stops at the platform); ``None`` when ``action`` already does, and in the last interval
    (the stop guard's, :func:`stop_action`).

    The environment's protection looks one interval ahead only (it meets the bound at the
    interval's end); a train carried above the braking curve reaches a lower limit or the
    platform too fast for full braking: an overspeed or an overrun, the trip failed. This is
    the supervision a real train-protection system applies.
    """
    base = env.unwrapped
    course = base.course
    i = int(info["interval"])
    if course is None or i >= course.n - 1:
        return None
    cap = float(course_braking_curve(course, float(base.route.v_end))[i + 1])
    E0 = float(info["E"])
    v = math.sqrt(2.0 * max(E0, 0.0))
    traction, braking = available_forces(base.vehicle, v)
    a = float(np.clip(action, -1.0, 1.0))
    u = a * (traction if a >= 0.0 else braking)
    if end_energy(course.stepper, i, E0, u) <= cap:
        return None
    u = force_to_reach(course.stepper, i, E0, cap, -braking, u)
    return min(force_to_action(base.vehicle, v, u), a)


def _trip_end(stepper: IntervalStepper, i: int, E0: float, u: float) -> tuple[float, float]:
    """``(end value, duration)`` of intervals ``i..n-1`` under the constant force ``u``: the
    end value is the energy at the stopping point [J/kg], or for a stall the negative distance
    short of it [m] (monotone in ``u``, as :func:`end_energy`); the duration is up to the end
    or the stall [s]."""
    E, duration = E0, 0.0
    for k in range(i, stepper.n):
        res = stepper.step(k, E, u)
        duration += res.dt
        if res.stalled:
            return -(stepper.lengths[k] - res.distance) - sum(stepper.lengths[k + 1 :]), duration
        E = res.E1
    return E, duration


def constant_stop_force(
    stepper: IntervalStepper, i: int, E0: float, e_end: float, braking: float
) -> tuple[float, float] | None:
    """The constant braking force [N] that, applied from interval ``i`` to the end, stops the
    train at the stopping point with energy ``e_end``, and the time [s] that takes; ``None``
    when no force in ``[−braking, 0]`` does (coasting already stops short, or full braking
    cannot stop in time). Bisection on the exact interval steps."""
    lo, hi = -float(braking), 0.0
    end_hi, duration = _trip_end(stepper, i, E0, hi)
    if end_hi <= e_end or _trip_end(stepper, i, E0, lo)[0] > e_end:
        return None
    for _ in range(APPROACH_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        end_mid, duration_mid = _trip_end(stepper, i, E0, mid)
        if end_mid < e_end:
            lo = mid
        else:
            hi, duration = mid, duration_mid
    return hi, duration


APPROACH_BISECTION_STEPS = 32
"""Bisection steps of :func:`constant_stop_force` on a braking range of ~300 kN: ~1e-4 N."""


def approach_action(
    env: Any, info: dict[str, Any], action: float, share: float, engaged: bool
) -> float | None:
    """The station-approach controller: the action of the constant brake that stops the train
    exactly at the platform from here (:func:`constant_stop_force`), or ``None`` to leave
    ``action`` as it is.

    It takes over (returns a force) when ``engaged`` — it took over earlier in the trip — or
    when the driver's own ``action`` brakes at least ``share`` of that constant brake and
    braking constantly from here still arrives by the deadline. The exact expert's plans end
    with such a constant brake (the comfort term ``λ Σ|Δu|`` charges every change), while a
    network ends its trips with a few uneven brake steps, the last one set by the stop rule
    from wherever the others left the train. Automatic train operation splits the work the
    same way: the driver (or ATO) chooses when to brake, the station-stopping controller how
    hard.
    """
    base = env.unwrapped
    course = base.course
    a = float(np.clip(action, -1.0, 1.0))
    if course is None or (a >= 0.0 and not engaged):
        return None
    i = int(info["interval"])
    E0 = float(info["E"])
    v = math.sqrt(2.0 * max(E0, 0.0))
    braking = available_forces(base.vehicle, v)[1]
    e_end = 0.5 * float(base.route.v_end) ** 2
    found = constant_stop_force(course.stepper, i, E0, e_end, braking)
    if found is None:
        return None
    u, duration = found
    if not engaged:
        if a * braking > share * u:  # brakes less than `share` of the constant brake
            return None
        if float(info["t"]) + duration > float(base.route.trip_time):
            return None
    return force_to_action(base.vehicle, v, u)
