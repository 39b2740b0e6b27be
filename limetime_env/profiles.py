"""Classic driving regimes as force profiles: full traction, cruise, full braking.

Reference drivers for ``limetime simulate`` and quick experiments; they are built on the exact
stepper, so they stop exactly at the end of the route.
"""

from __future__ import annotations

import math

import numpy as np

from limetime_env.route import Route
from limetime_env.vehicle import Vehicle


def accelerate_cruise_brake(route: Route, vehicle: Vehicle, cruise_speed: float) -> np.ndarray:
    """Full traction up to ``cruise_speed``, hold it, then full braking to stop at the end.

    Built on the exact stepper. A backward pass finds, per node, the highest energy from which
    full braking can still reach the end speed; the forward pass then takes in each interval
    the largest force whose end energy stays below both that bound and the cruise energy — so
    the last interval brakes *exactly* to ``route.v_end``.
    """
    from limetime_env.simulator import IntervalStepper

    st = IntervalStepper(route, vehicle)
    n = route.n
    allow = [0.0] * (n + 1)
    allow[n] = 0.5 * route.v_end**2
    e_top = 0.5 * vehicle.max_speed**2
    for i in range(n - 1, -1, -1):
        lo, hi = 0.0, e_top
        if st.step(i, hi, vehicle.u_min).E1 <= allow[i + 1]:
            allow[i] = hi
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            res = st.step(i, mid, vehicle.u_min)
            if res.stalled or res.E1 <= allow[i + 1]:
                lo = mid
            else:
                hi = mid
        allow[i] = lo
    e_cruise = 0.5 * cruise_speed**2
    forces, E = [], 0.5 * route.v_start**2
    for i in range(n):
        target = allow[i + 1] if i == n - 1 else min(e_cruise, allow[i + 1])
        u = _force_to_reach(st, i, E, target, vehicle.u_min, vehicle.u_max)
        res = st.step(i, E, u)
        forces.append(u)
        if res.stalled:
            break
        E = res.E1
    return np.array(forces + [0.0] * (n - len(forces)))


def on_time_profile(route: Route, vehicle: Vehicle) -> np.ndarray:
    """:func:`accelerate_cruise_brake` with the lowest cruise speed (bisection, 0.01 m/s) whose
    exact arrival meets the deadline; flat-out if none does."""
    from limetime_env.simulator import simulate

    def arrival(v: float) -> float:
        t = simulate(accelerate_cruise_brake(route, vehicle, v), route, vehicle).arrival_time
        return t if math.isfinite(t) else math.inf

    lo, hi = 0.5, float(min(vehicle.max_speed, route.speed_limits.max()))
    if arrival(hi) > route.trip_time:
        return accelerate_cruise_brake(route, vehicle, hi)
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if arrival(mid) > route.trip_time else (lo, mid)
    return accelerate_cruise_brake(route, vehicle, hi)


def _force_to_reach(st, i: int, E0: float, e_target: float, u_lo: float, u_hi: float) -> float:
    """Largest force in [u_lo, u_hi] whose interval end energy stays ≤ ``e_target``."""
    if st.step(i, E0, u_hi).E1 <= e_target:
        return u_hi
    lo, hi = u_lo, u_hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        res = st.step(i, E0, mid)
        if not res.stalled and res.E1 > e_target:
            hi = mid
        else:
            lo = mid
    return lo
