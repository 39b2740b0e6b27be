"""Classic driving regimes as force profiles: full traction, cruise, full braking.

Reference drivers for ``limetime simulate`` and quick experiments. They stop exactly at the end
of the route, and they cost about as much as one replay in the simulator:

* For thesis-type vehicles (closed form, :mod:`limetime_env.dynamics`) the end energy of an
  interval is affine in the force and in the start energy,
  ``E1 = E0 e^{η Δs} + φ(η, Δs) (u − c0)/(mρ)``, so the force that reaches a target energy and
  the highest energy from which full braking still meets the next bound are solved directly.
* Otherwise (Davis ``r1``, power envelope) the same quantities are found by a bracketed secant
  search (Illinois) on the exact stepper, started from the closed-form estimate.

:func:`on_time_profile` searches the cruise speed with the bisection it documents (to 0.01 m/s),
but decides each bisection step from a bracket of the arrival time that a secant search
shrinks, so that a handful of forward passes replace one full simulation per step. Arrival
time is non-increasing in the cruise speed (a higher cap never lowers the speed anywhere), which
is what makes a decided step the same as an evaluated one.

Stops (``Route.stops``) are honoured: the braking bound is 0 at every stop node, so the profile
brakes to rest there, and the forward pass stands for the dwell
(:meth:`~limetime_env.route.Stop.departure_time`) before it starts again from rest. The
deadline of :func:`on_time_profile` is the arrival at the end, dwell included. Passing windows
are not aimed at (these are reference drivers, not planners).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from limetime_env.dynamics import E_TOL, interval_time
from limetime_env.physics import end_energy, force_to
from limetime_env.route import Route
from limetime_env.vehicle import Vehicle

SPEED_RESOLUTION = 0.01
"""Width [m/s] of the final cruise-speed bracket of :func:`on_time_profile`."""

LOWEST_CRUISE = 0.5
"""Lowest cruise speed [m/s] :func:`on_time_profile` considers."""


def accelerate_cruise_brake(
    route: Route,
    vehicle: Vehicle,
    cruise_speed: float,
    *,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Full traction up to ``cruise_speed``, hold it, then full braking to stop at the end.

    A backward pass finds, per node, the highest energy from which full braking can still reach
    the end speed; the forward pass then takes in each interval the largest force whose end
    energy stays below both that bound and the cruise energy — so the last interval brakes
    *exactly* to ``route.v_end``. ``progress(route.n)`` is called after each pass over the
    route (for a progress bar).
    """
    plan = _Planner(route, vehicle, progress)
    return plan.forward(0.5 * cruise_speed**2)[0]


def on_time_profile(
    route: Route, vehicle: Vehicle, *, progress: Callable[[int], None] | None = None
) -> np.ndarray:
    """:func:`accelerate_cruise_brake` with the lowest cruise speed (bisection, 0.01 m/s) whose
    exact arrival meets the deadline; flat-out if none does. ``progress(route.n)`` is called
    after each pass over the route (about ten)."""
    plan = _Planner(route, vehicle, progress)
    deadline = route.trip_time
    passes: dict[float, tuple[np.ndarray, float]] = {}

    def arrival(v: float) -> float:
        if v not in passes:
            passes[v] = plan.forward(0.5 * v * v)
        return passes[v][1]

    lo, hi = LOWEST_CRUISE, float(min(vehicle.max_speed, route.speed_limits.max()))
    if arrival(hi) > deadline:
        return passes[hi][0]
    late = _Bracket(arrival, deadline, hi)
    while hi - lo > SPEED_RESOLUTION:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if late(mid) else (lo, mid)
    arrival(hi)
    return passes[hi][0]


class _Bracket:
    """Decides ``arrival(v) > deadline`` for the bisection of :func:`on_time_profile`.

    Keeps the largest speed known to be late (``v_late``) and the smallest known to be on time
    (``v_on``); a speed outside ``(v_late, v_on)`` is decided without a pass. Inside, it
    estimates the threshold speed by a secant in ``1/v`` (cruise time is about length / v) and
    evaluates a probe a tenth of the way from that estimate towards the speed asked about: if
    the estimate is good, the probe decides the question and tightens the bracket. After
    :attr:`TRIES` probes the speed itself is evaluated, as the plain bisection would.
    """

    TRIES = 3

    def __init__(self, arrival: Callable[[float], float], deadline: float, v_on: float) -> None:
        self.arrival = arrival
        self.deadline = deadline
        self.v_late: float | None = None
        self.g_late = math.nan
        self.v_on = v_on
        self.g_on = arrival(v_on) - deadline

    def _learn(self, v: float) -> bool:
        g = self.arrival(v) - self.deadline
        if g > 0.0:
            self.v_late, self.g_late = v, g
            return True
        self.v_on, self.g_on = v, g
        return False

    def _known(self, v: float) -> bool | None:
        if self.v_late is not None and v <= self.v_late:
            return True
        if v >= self.v_on:
            return False
        return None

    def __call__(self, v: float) -> bool:
        for _ in range(self.TRIES):
            known = self._known(v)
            if known is not None:
                return known
            if self.v_late is None or not math.isfinite(self.g_late):
                break
            w_late, w_on = 1.0 / self.v_late, 1.0 / self.v_on
            w = w_on + self.g_on * (w_late - w_on) / (self.g_on - self.g_late)
            guess = 1.0 / w
            probe = guess + 0.1 * (v - guess)
            if not self.v_late < probe < self.v_on:
                break
            self._learn(probe)
        known = self._known(v)
        return self._learn(v) if known is None else known


class _Planner:
    """The backward braking bound and the forward pass of :func:`accelerate_cruise_brake` for
    one route and vehicle."""

    def __init__(
        self, route: Route, vehicle: Vehicle, progress: Callable[[int], None] | None = None
    ) -> None:
        from limetime_env.simulator import IntervalStepper

        self.progress = progress
        self.route = route
        self.vehicle = vehicle
        self.stepper = st = IntervalStepper(route, vehicle)
        self.closed = st.closed_form
        self.u_min, self.u_max = vehicle.u_min, vehicle.u_max
        m_rho = st.m_rho
        self.eta = st.eta
        self.phi = st.phi
        self.b_max = tuple((self.u_max - c0) / m_rho for c0 in st.c0)
        self.stops = dict(zip(route.stop_nodes, route.stops, strict=True))
        self.allow = self._allow()
        if progress is not None:
            progress(route.n)

    # ------------------------------------------------------------------ backward bound
    def _allow(self) -> list[float]:
        """Per node, the highest energy [J/kg] (≤ v_max²/2) from which full braking can still
        keep every later node within its bound and end at ``route.v_end``."""
        st, n = self.stepper, self.route.n
        allow = [0.0] * (n + 1)
        allow[n] = 0.5 * self.route.v_end**2
        e_top = 0.5 * self.vehicle.max_speed**2
        stops = set(self.route.stop_nodes)
        for i in range(n - 1, -1, -1):
            if i + 1 in stops:
                allow[i + 1] = 0.0
            if self.closed:
                # E1 = E0 (1 + η φ) + b φ is increasing in E0: solve E1 = allow[i+1]
                ph, eta = self.phi[i], self.eta[i]
                b = (self.u_min - st.c0[i]) / st.m_rho
                decay = 1.0 + eta * ph  # e^{η Δs}; 0 when the interval forgets E0
                if decay <= 0.0:
                    allow[i] = e_top if b * ph <= allow[i + 1] else 0.0
                    continue
                e0 = (allow[i + 1] - b * ph) / decay
                allow[i] = min(max(e0, 0.0), e_top)
                continue
            if _end_gap(st, i, e_top, self.u_min, allow[i + 1]) <= 0.0:
                allow[i] = e_top
                continue

            def start_gap(e0: float, i: int = i) -> float:
                return _end_gap(st, i, e0, self.u_min, allow[i + 1])

            allow[i] = _largest_root(
                start_gap,
                0.0,
                e_top,
                xtol=1e-15 * e_top,
                ftol=1e-13 * max(allow[i + 1], 1.0),
            )
        return allow

    # ------------------------------------------------------------------ forward pass
    def forward(self, e_cruise: float) -> tuple[np.ndarray, float]:
        """Forces of the profile with cruise energy ``e_cruise`` [J/kg] and its exact arrival
        time [s] (``inf`` if it stalls)."""
        if self.closed:
            out = self._forward_closed(e_cruise)
        else:
            out = self._forward_numerical(e_cruise)
        if self.progress is not None:
            self.progress(self.route.n)
        return out

    def _forward_closed(self, e_cruise: float) -> tuple[np.ndarray, float]:
        st, n, allow = self.stepper, self.route.n, self.allow
        m_rho, u_lo, u_hi = st.m_rho, self.u_min, self.u_max
        c0s, etas, phis, b_maxs, lengths = st.c0, self.eta, self.phi, self.b_max, st.lengths
        forces = [0.0] * n
        E = 0.5 * self.route.v_start**2
        y = math.sqrt(2.0 * E)
        t = 0.0
        for i in range(n):
            target = allow[i + 1] if i == n - 1 else min(e_cruise, allow[i + 1])
            eta, ph = etas[i], phis[i]
            b = b_maxs[i]
            E1 = end_energy(E, u_hi, c0s[i], m_rho, eta, ph)
            if E1 <= target:
                u = u_hi
            else:  # the force whose end energy is the target, within the force range
                b = (target - E) / ph - eta * E
                u = force_to(target, E, c0s[i], m_rho, eta, ph)
                if u < u_lo:
                    u = u_lo
                    b = (u - c0s[i]) / m_rho
                E1 = E + (b + eta * E) * ph
            forces[i] = u
            if (E <= 0.0 and b + eta * E <= 0.0) or E1 < -E_TOL:
                return np.array(forces), math.inf  # stalled: later forces stay 0
            if E1 < 0.0:
                E1 = 0.0
            y1 = math.sqrt(2.0 * E1)
            t += interval_time(y, y1, b, eta, lengths[i])
            E, y = E1, y1
            stop = self.stops.get(i + 1)
            if stop is not None:  # at rest (the target was 0): stand for the dwell
                E, y, t = 0.0, 0.0, stop.departure_time(t)
        return np.array(forces), t

    def _forward_numerical(self, e_cruise: float) -> tuple[np.ndarray, float]:
        from limetime_env.simulator import STOP_POSITION_TOL

        st, n, allow = self.stepper, self.route.n, self.allow
        u_lo, u_hi = self.u_min, self.u_max
        forces = [0.0] * n
        E = 0.5 * self.route.v_start**2
        t = 0.0
        for i in range(n):
            target = allow[i + 1] if i == n - 1 else min(e_cruise, allow[i + 1])
            res = st.step(i, E, u_hi)
            u = u_hi
            if not (res.stalled or res.E1 <= target):

                def force_gap(x: float, i: int = i, E: float = E, target: float = target) -> float:
                    return _end_gap(st, i, E, x, target)

                u = _largest_root(
                    force_gap,
                    u_lo,
                    u_hi,
                    xtol=1e-13 * (u_hi - u_lo),
                    guess=force_to(target, E, st.c0[i], st.m_rho, self.eta[i], self.phi[i]),
                )
                res = st.step(i, E, u)
            forces[i] = u
            stop = self.stops.get(i + 1)
            if res.stalled and not (
                stop is not None and st.lengths[i] - res.distance <= STOP_POSITION_TOL
            ):
                return np.array(forces), math.inf
            E = res.E1
            t += res.dt
            if stop is not None:
                E, t = 0.0, stop.departure_time(t)
        return np.array(forces), t


def _end_gap(st, i: int, E0: float, u: float, target: float) -> float:
    """How far interval ``i``, entered with ``E0`` under force ``u``, ends above ``target``
    [J/kg]; ≤ 0 when it ends at or below it or stalls (a stall short of the end by ``d``
    metres counts as ``−|slope| d − target``, so the gap is continuous at the stall)."""
    res = st.step(i, E0, u)
    if res.stalled:
        slope = abs(u - st.c0[i]) / st.m_rho
        return -slope * (st.lengths[i] - res.distance) - target
    return res.E1 - target


def _largest_root(
    gap: Callable[[float], float],
    lo: float,
    hi: float,
    *,
    xtol: float,
    ftol: float = 0.0,
    guess: float | None = None,
) -> float:
    """The point in ``[lo, hi]`` where the non-decreasing ``gap`` turns positive, given
    ``gap(hi) > 0``: ``lo`` if ``gap(lo) > 0`` too, else found to ``xtol`` (or to a point with
    ``−ftol ≤ gap ≤ 0``) by a bracketed secant search (Illinois) started at ``guess``, with a
    bisection step whenever the bracket fails to halve. Returns a point with ``gap ≤ 0``."""
    g_hi = gap(hi)
    if guess is not None and lo < guess < hi:
        g = gap(guess)
        if g > 0.0:
            hi, g_hi = guess, g
        else:
            lo = guess
    g_lo = gap(lo)
    if g_lo > 0.0:
        return lo
    side = 0
    width = hi - lo
    for k in range(200):
        if hi - lo <= xtol or g_lo >= -ftol:
            break
        x = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        if k % 2 == 1:  # every other step: bisect unless the bracket halved meanwhile
            if hi - lo > 0.5 * width:
                x = 0.5 * (lo + hi)
            width = hi - lo
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
        g = gap(x)
        if g > 0.0:
            hi, g_hi = x, g
            if side == 1:
                g_lo *= 0.5
            side = 1
        else:
            lo, g_lo = x, g
            if side == -1:
                g_hi *= 0.5
            side = -1
    return lo
