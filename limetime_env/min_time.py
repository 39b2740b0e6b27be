"""Minimum running time of a route: the flat-out speed profile under continuous control.

The fastest admissible trajectory (Howlett & Pudney, *Energy-Efficient Train Control*, 1995,
ch. 3; the "maximum-performance" run of running-time calculations) accelerates with the full
traction envelope ``min(u_max, P/v)``, never exceeds the speed limit ``V(s) = min(V_i, v_max)``
and brakes with the full braking envelope (electric ``min(R_e, P_r/v)`` plus friction) to meet
every drop of the limit and the end speed. It is the pointwise minimum of

* the **braking envelope** ``v_b(s)``: integrated backwards from ``v_end`` at the end, capped by
  ``V(s)`` — the highest speed from which every later limit can still be obeyed, and
* the **traction profile** ``v_f(s)``: integrated forwards from ``v_start`` with full traction,
  capped by ``min(V(s), v_b(s))``.

Every trajectory that respects the limits satisfies ``v(s) ≤ min(v_f, v_b, V)`` (comparison of
``m ρ v dv/ds = F(v)`` with the extreme forces, forwards and backwards), so
``T_min = ∫ ds / v(s)`` is a **lower bound** on the running time of any driver, in particular of
any piecewise-constant-force one: a deadline below it is physically impossible.

Within a segment each part of the profile is an arc of the interval ODE under a constant command,
so distances and times come from the closed-form integrals of :mod:`limetime_env.arcs`
(accurate to rounding), not from time stepping. A traction arc meets the braking curve at most
once per segment (at a crossing ``v_f' − v_b' = (F_t − F_b)/(m ρ v) > 0``), found by Brent's
method on the position.

Comfort limits on acceleration are not applied (that would only raise the bound). A speed limit
the vehicle cannot hold on a descent (full braking too weak) is still used as a cap, which keeps
the bound valid; such and other infeasibilities (cannot climb, cannot stop, cannot reach the end
speed) are reported in :attr:`MinTimeProfile.issues`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from limetime_env.numerical import (
    AppliedForceLaws,
    Arc,
    ForceLaw,
    balanced,
    guess_speed,
    power_law,
)
from limetime_env.physics import interval_coefficients
from limetime_env.route import Route
from limetime_env.vehicle import Vehicle

_INF = math.inf
_SAMPLES = 12
"""Profile points per accelerating or braking part (for plotting; the time is exact anyway)."""


@dataclass(frozen=True)
class MinTimeProfile:
    """The flat-out speed profile of a route.

    Attributes:
        positions: Sample positions [m], increasing, including every node and phase change.
        speeds: Speed at each sample [m/s].
        times: Time at each sample [s].
        node_times: Time at each route node [s] (N + 1).
        node_speeds: Speed at each route node [m/s] (N + 1).
        running_time: ``times[-1]``, the minimum running time [s] (``inf`` if the train cannot
            get through, e.g. a climb beyond its traction).
        feasible: Whether the profile is drivable as computed (see ``issues``).
        issues: Human-readable reasons the route is not drivable as specified.
    """

    positions: np.ndarray
    speeds: np.ndarray
    times: np.ndarray
    node_times: np.ndarray
    node_speeds: np.ndarray
    running_time: float
    feasible: bool
    issues: tuple[str, ...]


def minimum_running_time(route: Route, vehicle: Vehicle) -> float:
    """The minimum running time [s] of ``route`` for ``vehicle`` (module docstring).

    A lower bound on the arrival time of every driver that keeps the speed limits; ``inf`` when
    the vehicle cannot get through (see :func:`minimum_time_profile` for the reasons).
    """
    return minimum_time_profile(route, vehicle).running_time


# ---------------------------------------------------------------------------------- curves


class _Curve:
    """The speed along distance under one constant command in one segment, from ``v0``.

    Forward curves measure distance ``d`` from the segment start in the driving direction;
    reversed curves (``reverse=True``, law ``−F``) measure it backwards from the segment end, so a
    braking curve that must end at ``v0`` is traced back from there. ``d`` and the time are
    positive along the curve.
    """

    def __init__(self, ranges: list[tuple[float, float, ForceLaw]], v0: float) -> None:
        self.v0 = v0
        self.pieces: list[tuple] = []  # (arc, v_from, v_to or None, s_from, t_from, s_to, t_to)
        self.stop: float | None = None  # distance where the speed reaches 0
        j = 0
        while v0 >= ranges[j][1]:
            j += 1
        law = ranges[j][2]
        f = law.force(v0) if v0 > 0.0 else law.a
        self.direction = 0
        if v0 == 0.0 and f <= 0.0:
            self.stop = 0.0  # cannot leave standstill
            return
        if v0 > 0.0 and balanced(law, v0, f):
            return  # constant speed
        self.direction = d = 1 if f > 0.0 else -1
        if d < 0 and v0 == ranges[j][0]:
            j -= 1
        s = t = 0.0
        v = v0
        while True:
            lo, hi, law = ranges[j]
            f = law.force(v) if v > 0.0 else law.a
            if f * d <= 0.0 or (v > 0.0 and balanced(law, v, f)):  # equilibrium at a kink
                self.pieces.append((None, v, None, s, t, _INF, _INF))
                return
            arc = Arc(law, v, d)
            v_end = hi if d > 0 else lo
            reachable = arc.ahead is None or (arc.ahead - v_end) * d > 0.0
            if not reachable or v_end == _INF:
                self.pieces.append((arc, v, None, s, t, _INF, _INF))
                return
            sb, tb, _ = arc.distance_time(arc.parameter(v_end))
            self.pieces.append((arc, v, v_end, s, t, s + sb, t + tb))
            s, t, v = s + sb, t + tb, v_end
            if v_end == 0.0:
                self.stop = s
                return
            j += d

    def at_speed(self, w: float) -> tuple[float, float] | None:
        """``(distance, time)`` where the curve first has speed ``w``, or ``None`` if never."""
        if w == self.v0:
            return 0.0, 0.0
        d = self.direction
        if d == 0 or (w - self.v0) * d < 0.0:
            return None
        for arc, _, v_to, s_from, t_from, _, _ in self.pieces:
            if arc is None:
                return None
            if v_to is not None and (v_to - w) * d < 0.0:
                continue
            if not arc.inside(w):
                return None
            s, t, _ = arc.distance_time(arc.parameter(w))
            return s_from + s, t_from + t
        return None

    def at_distance(self, dist: float) -> tuple[float, float, bool]:
        """``(speed, time, stopped)`` after ``dist`` metres (``stopped``: the speed reached 0
        before; then speed 0 and the time to the stop)."""
        if dist <= 0.0:
            return self.v0, 0.0, self.v0 == 0.0 and self.stop == 0.0
        if self.direction == 0:
            if self.stop == 0.0:
                return 0.0, _INF, True
            return self.v0, dist / self.v0, False
        for arc, v_from, v_to, s_from, t_from, s_to, t_to in self.pieces:
            if dist > s_to:
                continue
            if arc is None:  # constant speed after an equilibrium at a kink
                return v_from, t_from + (dist - s_from) / v_from, False
            if dist == s_to:
                return v_to, t_to, False
            goal = dist - s_from
            x_hi = arc.parameter(v_to) if v_to is not None else arc.x_max
            s1, t1, v1 = arc.solve(goal, 0.0, x_hi, guess_speed(arc.law, arc.va, goal))
            return v1, t_from + t1, False
        last = self.pieces[-1]
        return 0.0, last[6], True

    def speed(self, dist: float) -> float:
        """Speed after ``dist`` metres (0 after a stop)."""
        return self.at_distance(dist)[0]


def _laws(
    envelope: AppliedForceLaws,
    command: float,
    c0: float,
    c1: float,
    c2: float,
    m_rho: float,
    reverse: bool,
) -> list[tuple[float, float, ForceLaw]]:
    """The force law of each speed range of ``command`` (reversed: ``−F``)."""
    out = []
    sign = -1.0 if reverse else 1.0
    for lo, hi, alpha, beta, _, _ in envelope.ranges(command):
        args = (sign * (alpha - c0), sign * beta, sign * c1, sign * c2, m_rho)
        law = power_law(*args) if beta != 0.0 else ForceLaw(*args)
        out.append((lo, hi, law))
    return out


# ---------------------------------------------------------------------------------- profile


def minimum_time_profile(route: Route, vehicle: Vehicle) -> MinTimeProfile:
    """The flat-out profile (positions, speeds, times) and its running time.

    Args:
        route: The route (its segments, speed limits, ``v_start`` and ``v_end``).
        vehicle: The vehicle (force and power envelopes, maximum speed).

    Returns:
        The :class:`MinTimeProfile`; its ``running_time`` is the minimum running time [s].
    """
    coeffs = interval_coefficients(route, vehicle)
    envelope = AppliedForceLaws(vehicle)
    n = route.n
    pos = [float(x) for x in route.positions]
    lengths = [float(x) for x in route.lengths]
    limits = [min(float(x), vehicle.max_speed) for x in route.speed_limits]
    c1, m_rho = float(coeffs.c1), coeffs.m_rho
    c0 = [float(x) for x in coeffs.c0]
    c2 = [float(x) for x in coeffs.c2]
    issues: list[str] = []

    def curve(i: int, command: float, v0: float, reverse: bool) -> _Curve:
        return _Curve(_laws(envelope, command, c0[i], c1, c2[i], m_rho, reverse), v0)

    # ---- backward pass: braking envelope at the nodes, and where it leaves the limit
    vb = [0.0] * (n + 1)
    vb[n] = min(route.v_end, limits[-1])
    brake_start = [0.0] * n  # distance from the segment start where the braking curve begins
    brake_curves: list[_Curve] = []  # filled from the last segment back, reversed below
    for i in range(n - 1, -1, -1):
        v_exit = min(vb[i + 1], limits[i])
        cb = curve(i, vehicle.u_min, v_exit, reverse=True)
        brake_curves.append(cb)
        length = lengths[i]
        hit = cb.at_speed(limits[i]) if v_exit < limits[i] else (0.0, 0.0)
        if cb.direction > 0 and hit is not None and hit[0] < length:
            brake_start[i] = length - hit[0]
            vb[i] = limits[i]
            continue
        v_at, _, stopped = cb.at_distance(length)
        if stopped:
            issues.append(
                f"segment {i} ({pos[i]:.0f}–{pos[i + 1]:.0f} m): even full braking cannot keep "
                f"the train below {v_exit:.2f} m/s at {pos[i + 1]:.0f} m"
            )
        vb[i] = min(v_at, limits[i])
    brake_curves.reverse()
    # ---- forward pass: full traction under the cap min(V, v_b)
    v_in = min(route.v_start, limits[0])
    if route.v_start > vb[0] * (1.0 + 1e-9) + 1e-9:
        issues.append(
            f"the start speed {route.v_start:.2f} m/s exceeds the braking envelope "
            f"{vb[0]:.2f} m/s: the first limits cannot be met"
        )
    v_in = min(v_in, vb[0])
    samples_s: list[float] = [0.0]
    samples_v: list[float] = [v_in]
    samples_t: list[float] = [0.0]
    node_t = [0.0] * (n + 1)
    node_v = [0.0] * (n + 1)
    node_v[0] = v_in
    t_now = 0.0
    for i in range(n):
        s0, length, limit = pos[i], lengths[i], limits[i]
        cb = brake_curves[i]
        d_c = brake_start[i]
        cf = curve(i, vehicle.u_max, v_in, reverse=False)
        parts: list[tuple[str, float, float]] = []  # (kind, d_from, d_to)
        end_on_brake = True
        d_star = d_c
        hit = cf.at_speed(limit) if cf.direction > 0 else None
        if v_in >= limit and d_c > 0.0 and cf.direction >= 0:  # at the limit and can hold it
            parts.append(("cruise", 0.0, d_c))
        elif d_c > 0.0 and hit is not None and hit[0] <= d_c:
            parts.append(("traction", 0.0, hit[0]))
            if hit[0] < d_c:
                parts.append(("cruise", hit[0], d_c))
        else:

            def gap(d: float, cf: _Curve = cf, cb: _Curve = cb, length: float = length) -> float:
                return cf.speed(d) - cb.speed(length - d)

            g_c = gap(d_c)
            g_end = cf.speed(length) - cb.v0
            if g_c >= 0.0:
                d_star = d_c
            elif g_end <= 0.0:
                end_on_brake = False
                d_star = length
            else:
                d_star = brentq(gap, d_c, length, xtol=1e-12 * length, maxiter=200)
            if d_star > 0.0:
                parts.append(("traction", 0.0, d_star))
        if end_on_brake and d_star < length:
            parts.append(("brake", d_star, length))
        for kind, d0, d1 in parts:
            if d1 <= d0:
                continue
            if kind == "cruise":
                pts = [(d1, limit, (d1 - d0) / limit)]
            elif kind == "traction":
                pts = _sample(cf, d0, d1, forward=True, length=length)
            else:
                pts = _sample(cb, length - d1, length - d0, forward=False, length=length)
            t_base = t_now
            for d, v, dt_from_part_start in pts:
                samples_s.append(s0 + d)
                samples_v.append(v)
                samples_t.append(t_base + dt_from_part_start)
            t_now = samples_t[-1]
            if not math.isfinite(t_now):
                break
        if not math.isfinite(t_now) or (samples_v[-1] == 0.0 and i < n - 1):
            issues.append(
                f"segment {i} ({pos[i]:.0f}–{pos[i + 1]:.0f} m): full traction cannot keep the "
                "train moving (it stalls)"
            )
            t_now = _INF
            node_t[i + 1 :] = [_INF] * (n - i)
            node_v[i + 1 :] = [0.0] * (n - i)
            samples_s.append(pos[-1])
            samples_v.append(0.0)
            samples_t.append(_INF)
            break
        v_in = samples_v[-1]
        node_t[i + 1] = t_now
        node_v[i + 1] = v_in
    if math.isfinite(t_now) and abs(node_v[-1] - route.v_end) > 1e-6 * max(1.0, route.v_end):
        issues.append(
            f"full traction reaches only {node_v[-1]:.3f} m/s at the end, not the end speed "
            f"{route.v_end:.3f} m/s"
        )
    return MinTimeProfile(
        positions=np.array(samples_s),
        speeds=np.array(samples_v),
        times=np.array(samples_t),
        node_times=np.array(node_t),
        node_speeds=np.array(node_v),
        running_time=float(t_now),
        feasible=not issues,
        issues=tuple(issues),
    )


def _sample(
    c: _Curve, d0: float, d1: float, forward: bool, length: float
) -> list[tuple[float, float, float]]:
    """Points ``(distance from segment start, speed, time from the part's start)`` of the part
    ``[d0, d1]`` of curve ``c`` (distances along the curve), in driving order, ending at ``d1``.

    For a reversed (braking) curve, curve distance ``e`` is position ``length − e`` and the time
    along the part is the curve time between its two ends.
    """
    v0, t0, _ = c.at_distance(d0)
    v1, t1, _ = c.at_distance(d1)
    pts: list[tuple[float, float, float]] = []
    for k in range(1, _SAMPLES):
        w = v0 + (v1 - v0) * k / _SAMPLES
        got = c.at_speed(w)
        if got is None or not d0 < got[0] < d1:
            continue
        pts.append((got[0], w, got[1]))
    pts.append((d1, v1, t1))
    if forward:
        return [(d, v, t - t0) for d, v, t in [(d0, v0, t0)] + pts][1:]
    # braking curve traced backwards: driving order is decreasing curve distance
    chain = [(d0, v0, t0)] + pts
    chain.reverse()  # from curve distance d1 (driving start) down to d0 (driving end)
    t_start = chain[0][2]
    return [(length - d, v, t_start - t) for d, v, t in chain[1:]]
