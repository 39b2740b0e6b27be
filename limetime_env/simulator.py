"""The exact segment simulator: a force per control interval in, the true trajectory out.

:func:`simulate` replays a force profile through the exact nonlinear dynamics (SPEC §3) and
counts battery energy with the efficiency map along the true speed (SPEC §4). It is the referee
for the environment, the MILP plans and the agents alike. Pure functions, no Gym.

* Thesis-type vehicles (no linear resistance ``r1``, no power envelope): closed form,
  :mod:`limetime_env.dynamics`.
* Otherwise (Davis ``r1 ≠ 0``, power limits ``u ≤ P/v``): the same one-dimensional integrals
  ``s(v) = ∫ mρ v dv / F(v)`` and ``t(v) = ∫ mρ dv / F(v)``, integrated exactly by partial
  fractions on each branch of the force law, with the end speed found by a safeguarded Newton
  solve, :mod:`limetime_env.numerical`.

Curve and tunnel resistance only change the interval coefficients ``c0_i`` and ``c2_i``
(:mod:`limetime_env.physics`), so they keep the closed form where it applies.

Real-line rules (SPEC §9, ``docs/real-lines.md``):

* **Stops** (``Route.stops``): the train must come to rest at the stop's node. It is at rest
  when it stalls at most :data:`STOP_POSITION_TOL` before the node, or reaches the node so
  slowly that, decelerating as it does there, it would stop within :data:`STOP_POSITION_TOL`
  after it (``E ≤ STOP_POSITION_TOL · |dE/ds|``). Then its energy is set to 0, it stands for
  the dwell (:meth:`~limetime_env.route.Stop.departure_time`: the minimum dwell, or until the
  departure window opens) and the next interval starts from rest at the departure time
  (``Trajectory.t`` at the stop node is the arrival). A train that reaches the stop faster is
  reported as not stopped and drives on with its speed (no dwell); one that stalls farther
  before the node is a stall, as anywhere else.
* **Timing points** (``Route.timing_points``): the time and speed at the point's node, and how
  far they lie outside the windows.
* **Acceleration** ``a = dv/dt = dE/ds = (f(u, v) − c0_i − c1 v − c2_i v²)/(mρ)`` with the
  applied force ``f`` (the envelope's ``α + β/v`` on each speed range). Within an interval the
  speed is monotone, so the extremes of ``a`` lie at the two end nodes or, with a power
  envelope, at a kink of the envelope crossed inside (or, on a ``−P/v`` braking branch, where
  ``a`` is stationary); :attr:`~limetime_env.trajectory.Trajectory.acceleration_extremes`
  evaluates all of them, exactly. The interval's mean ``(v1² − v0²)/(2Δs)`` (the distance
  mean of ``a``) never exceeds them.
* **Train length**: with ``train_length`` the overspeed check uses the limits of
  :meth:`~limetime_env.route.Route.for_train_length` (the lowest limit under the train),
  checked exactly at every point where they change.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from limetime_env import _validate as check
from limetime_env.dynamics import E_TOL, IntervalResult, motion
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.efficiency_map import preset_names as map_presets
from limetime_env.energy import EnergyModel
from limetime_env.physics import interval_coefficients
from limetime_env.route import NODE_TOL, Route, resolve_route
from limetime_env.trajectory import StopVisit, TimingPass, Trajectory
from limetime_env.vehicle import Vehicle
from limetime_env.vehicle import preset_names as vehicle_presets

if TYPE_CHECKING:
    from limetime_env.numerical import _Context

OVERSPEED_TOL = 1e-6
"""Speeds up to this much [m/s] above a limit are rounding, not overspeed."""

PROGRESS_CHUNK = 4096
"""Intervals between two ``progress`` calls of :func:`simulate`."""

STOP_POSITION_TOL = 0.01
"""How far [m] from a stop's node the train may come to rest and count as stopped there: the
environment's "stopped short" tolerance (``limetime_env.envs.rules.STOP_SHORT_TOL``), far below
a platform's stopping accuracy (tens of centimetres). In time it is small too: braking at
0.5 m/s², the last centimetre takes 0.2 s, the last millimetre 0.06 s."""

FORCE_TOL = 1e-10
"""Default tolerance [J/kg] on the end energy of :meth:`IntervalStepper.force_to` (general
vehicles): about 1e-9 N of force on a 500 m interval of the thesis train."""


class IntervalStepper:
    """Steps one control interval at a time for a fixed route, vehicle and map.

    Precomputes the interval coefficients (:attr:`coefficients`; ``c0``, ``c2``, ``eta``,
    ``phi`` and ``lengths`` are their per-interval tuples of Python floats) and the map constants
    once; :meth:`step` is the hot path of :func:`simulate` and of the environment.
    """

    _numerical_context: _Context
    """Constants of the numerical path (:mod:`limetime_env.numerical`), set on first use."""

    def __init__(
        self, route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None = None
    ) -> None:
        self.route = route
        self.vehicle = vehicle
        self.efficiency_map = efficiency_map
        coeffs = interval_coefficients(route, vehicle)
        self.coefficients = coeffs
        self.c0 = tuple(float(x) for x in coeffs.c0)
        self.c2 = tuple(float(x) for x in coeffs.c2)
        self.c1 = float(coeffs.c1)
        self.eta = coeffs.etas
        self.phi = coeffs.phis
        self.lengths = tuple(float(x) for x in route.lengths)
        self.m_rho = coeffs.m_rho
        self.energy = EnergyModel(vehicle, efficiency_map)
        self.closed_form = coeffs.closed_form
        self.limits = tuple(min(float(x), vehicle.max_speed) for x in route.speed_limits)

    @property
    def n(self) -> int:
        """Number of control intervals."""
        return len(self.lengths)

    def step(self, i: int, E0: float, u: float) -> IntervalResult:
        """Exact outcome of interval ``i`` entered with energy ``E0`` [J/kg] under force ``u``."""
        if self.closed_form:
            m_rho, c0, eta = self.m_rho, self.c0[i], self.eta[i]
            E1, dt, dist, stalled = motion(E0, u, c0, m_rho, eta, self.phi[i], self.lengths[i])
            b = (u - c0) / m_rho
            wheel, battery, cells = self.energy.constant_force(u, E0, E1, b, eta, dist)
            trq = u * self.energy.torque_per_force
            return IntervalResult(E1, dt, dist, stalled, wheel, battery, cells, (trq, trq))
        from limetime_env.numerical import numerical_interval

        return numerical_interval(self, i, E0, u)

    def force_to(
        self,
        i: int,
        E0: float,
        E_target: float,
        u_lo: float,
        u_hi: float,
        tol: float = FORCE_TOL,
    ) -> float:
        """The constant force in ``[u_lo, u_hi]`` [N] that ends interval ``i`` at ``E_target``
        [J/kg] from ``E0`` under the exact dynamics.

        Closed form (:meth:`~limetime_env.physics.IntervalCoefficients.force_to`) where it
        applies; otherwise the root of the exact step (:func:`force_root`, to ``tol`` J/kg). A
        target out of reach gives the bound that comes closest (``u_hi`` when even it ends at
        or below the target, ``u_lo`` when even it ends at or above it).
        """
        if self.closed_form:
            u = self.coefficients.force_to(i, E0, E_target)
            return u_lo if u < u_lo else (u_hi if u > u_hi else u)
        step = self.step

        def end_state(u: float) -> tuple[float, bool]:
            r = step(i, E0, u)
            return r.E1, r.stalled

        e_hi, stalled_hi = end_state(u_hi)
        if stalled_hi or e_hi <= E_target:
            return u_hi
        e_lo, stalled_lo = end_state(u_lo)
        if not stalled_lo and e_lo >= E_target:
            return u_lo
        return force_root(end_state, u_lo, u_hi, E_target, tol)

    def acceleration(self, i: int, u: float, v: float) -> float:
        """``dv/dt`` [m/s²] in interval ``i`` under command ``u`` at speed ``v`` (module
        docstring): the applied force of the envelope minus the resistance, over ``mρ``."""
        if self.closed_form:
            f = u
        else:
            f = _applied_force(self._envelope, u, v)
        return (f - self.c0[i] - self.c1 * v - self.c2[i] * v * v) / self.m_rho

    def acceleration_range(
        self, i: int, u: float, v_lo: float, v_hi: float
    ) -> tuple[float, float, float, float]:
        """``(a_min, v_at_min, a_max, v_at_max)``: the extremes of ``dv/dt`` [m/s²] over speeds
        ``[v_lo, v_hi]`` in interval ``i`` under ``u``, and the speeds [m/s] where they occur.

        Candidates: the two ends; with a power envelope also the kinks of the applied force
        inside and the stationary points of ``a`` on ``α + β/v`` branches (``2 c2 v³ + c1 v²
        + β = 0``). Without a power envelope ``a`` is monotone in ``v`` and the ends suffice.
        """
        speeds = [v_lo, v_hi]
        if not self.closed_form and self.vehicle.has_power_limit:
            c1, c2 = self.c1, self.c2[i]
            for lo, hi, _, beta, _, _ in self._envelope.ranges(u):
                if v_lo < lo < v_hi:
                    speeds.append(lo)
                if beta < 0.0 and (c1 > 0.0 or c2 > 0.0):
                    for root in np.roots([2.0 * c2, c1, 0.0, beta]):
                        r = float(root.real)
                        if abs(root.imag) < 1e-9 * max(1.0, abs(r)) and max(lo, v_lo) < r < min(
                            hi, v_hi
                        ):
                            speeds.append(r)
        acc = [(self.acceleration(i, u, v), v) for v in speeds]
        a_min, v_min = min(acc)
        a_max, v_max = max(acc)
        return a_min, v_min, a_max, v_max

    @functools.cached_property
    def _envelope(self) -> Any:
        from limetime_env.numerical import AppliedForceLaws

        return AppliedForceLaws(self.vehicle)

    def distance_to_speed(self, i: int, u: float, v0: float, v: float) -> float:
        """Distance [m] from the start of interval ``i`` (entered at ``v0`` [m/s] under ``u``)
        to where the speed is ``v`` (between ``v0`` and the end speed):
        ``∫ v dv / a(v)`` by adaptive quadrature, split at the envelope's kinks."""
        from scipy.integrate import quad

        if v == v0:
            return 0.0
        lo, hi = min(v0, v), max(v0, v)
        edges = [lo, hi]
        if not self.closed_form:
            edges += [r[0] for r in self._envelope.ranges(u) if lo < r[0] < hi]
        edges.sort()
        total = 0.0
        for a, b in zip(edges[:-1], edges[1:], strict=False):
            part, _ = quad(lambda w: w / self.acceleration(i, u, w), a, b, limit=200)
            total += part
        return abs(total)


def force_root(
    end_state: Callable[[float], tuple[float, bool]],
    u_lo: float,
    u_hi: float,
    target: float,
    tol: float,
    max_iter: int = 200,
) -> float:
    """A force in ``[u_lo, u_hi]`` whose exact end energy is within ``tol`` of ``target``.

    The one root-finder of the force that reaches a target energy (the environment's
    protection, the drivers' guards, the expert's defect correction all come here, through
    :meth:`IntervalStepper.force_to` or :func:`limetime_env.envs.rules.bracket_force`).

    ``end_state(u) -> (E1, stalled)`` must be non-decreasing in ``u`` (it is: the comparison
    principle for the scalar ODE), with ``E1(u_lo) ≤ target`` or a stall, and
    ``E1(u_hi) > target``. Illinois regula falsi, falling back to bisection while the lower
    end stalls, until ``|E1 − target| ≤ tol`` without a stall.

    Returns:
        The accepted force; if ``max_iter`` is reached (the bracket has collapsed onto a
        discontinuity), the upper end for a stop (``target`` ≤ E_TOL, where below is a stall),
        else the lower end (never above the target).
    """
    e, stalled = end_state(u_lo)
    g_lo: float | None = None if stalled else e - target
    e, _ = end_state(u_hi)
    g_hi = e - target
    side = 0
    for _ in range(max_iter):
        if g_lo is None:
            u = 0.5 * (u_lo + u_hi)
        else:
            u = u_hi - g_hi * (u_hi - u_lo) / (g_hi - g_lo)
            if not u_lo < u < u_hi:
                u = 0.5 * (u_lo + u_hi)
        e, stalled = end_state(u)
        g = e - target
        if not stalled and abs(g) <= tol:
            return u
        if stalled or g < 0.0:
            u_lo, g_lo = u, (None if stalled else g)
            if side == -1 and g_hi is not None:
                g_hi *= 0.5
            side = -1
        else:
            u_hi, g_hi = u, g
            if side == 1 and g_lo is not None:
                g_lo *= 0.5
            side = 1
    return u_hi if target <= E_TOL else u_lo


def _applied_force(envelope: Any, u: float, v: float) -> float:
    """The force [N] the vehicle applies at speed ``v`` under command ``u`` (the envelope's
    ``α + β/v`` on the speed range that holds ``v``)."""
    for _lo, hi, alpha, beta, _, _ in envelope.ranges(u):
        if v < hi or hi == math.inf:
            return alpha + (beta / v if beta != 0.0 and v > 0.0 else 0.0)
    raise AssertionError("force ranges cover [0, inf)")


def simulate(
    forces: Any,
    route: Route | str | Path,
    vehicle: Vehicle | str,
    efficiency_map: EfficiencyMap | str | Path | None = None,
    e0: float | None = None,
    *,
    progress: Callable[[int], None] | None = None,
    train_length: bool | None = None,
) -> Trajectory:
    """Replay a force profile exactly.

    Args:
        forces: One commanded force per control interval [N], length ``route.n``. With a power
            envelope the applied force is ``min(u, P/v)`` in traction (and the electric braking
            force ``≤ P_regen/v``) along the interval.
        route: The route (each segment is one control interval), or its name as the
            environment and the expert take it: a preset, ``ttobench:<id or path>`` or a route
            JSON path (:func:`~limetime_env.route.resolve_route`).
        vehicle: The vehicle, or a preset name / ``ttobench:<train id or path>``.
        efficiency_map: Motor/inverter map for battery energy, or a preset name or CSV path;
            ``None`` (or ``"none"``) uses the vehicle's constant efficiencies (the literature
            energy for the thesis vehicle).
        e0: Initial kinetic energy per unit mass [J/kg]; default ``route.v_start²/2``.
        progress: Called with the number of intervals simulated since its last call, every
            :data:`PROGRESS_CHUNK` intervals (for a progress bar on long routes).
        train_length: Whether the overspeed check keeps each limit until the train's tail
            has left its section (``Vehicle.length``, SPEC §9); ``None`` (default): when the
            vehicle has a length. ``True`` for a vehicle without one is an error.

    Returns:
        The :class:`~limetime_env.trajectory.Trajectory`. A stall ends the simulation (later
        nodes NaN); overspeed is flagged, not corrected.

    Raises:
        ValueError: Forces of the wrong length, non-finite or outside the vehicle's static
            force range ``[u_min, u_max]`` (nothing is clipped silently), a negative ``e0``,
            an unknown route, vehicle or map name.
        TypeError: A route, vehicle or map that is neither the object nor a name.
    """
    route, vehicle, efficiency_map = resolve_inputs(route, vehicle, efficiency_map)
    u = check.finite_array("forces", forces)
    if u.ndim != 1 or u.size != route.n:
        raise ValueError(
            f"forces must hold one value per control interval ({route.n} for route "
            f"{route.name!r}), got shape {u.shape}"
        )
    tol = 1e-9 * max(vehicle.u_max, vehicle.max_brake_force)
    outside = (u > vehicle.u_max + tol) | (u < vehicle.u_min - tol)
    if outside.any():
        k = int(np.argmax(outside))
        raise ValueError(
            f"forces[{k}] = {u[k]:g} N is outside the vehicle's force range "
            f"[{vehicle.u_min:g}, {vehicle.u_max:g}] N"
        )
    e0 = 0.5 * route.v_start**2 if e0 is None else check.nonnegative("e0", e0)
    if train_length is not None and not isinstance(train_length, bool | np.bool_):
        raise TypeError(f"train_length must be True, False or None, got {train_length!r}")
    if train_length and vehicle.length is None:
        raise ValueError(
            f"train_length=True needs a vehicle with a length; vehicle {vehicle.name!r} has "
            "none (set Vehicle.length, or pass train_length=None or False)"
        )
    length = vehicle.length if train_length is not False else None
    stepper = _cached_stepper(route, vehicle, efficiency_map)
    return run_stepper(stepper, u, e0, progress, train_length=length)


def resolve_inputs(
    route: Route | str | Path,
    vehicle: Vehicle | str,
    efficiency_map: EfficiencyMap | str | Path | None = None,
) -> tuple[Route, Vehicle, EfficiencyMap | None]:
    """Route, vehicle and map objects from objects or names, by the rules the environment and
    the expert use: :func:`~limetime_env.route.resolve_route`, :meth:`Vehicle.preset`
    (``ttobench:`` included) and :meth:`EfficiencyMap.load` (``None`` or ``"none"``: no map)."""
    route = resolve_route(route)
    if isinstance(vehicle, str):
        vehicle = Vehicle.preset(vehicle)
    elif not isinstance(vehicle, Vehicle):
        raise TypeError(
            "vehicle must be a Vehicle or a preset name "
            f"({', '.join(vehicle_presets())}, ttobench:<train id or path>), "
            f"got {type(vehicle).__name__}"
        )
    if isinstance(efficiency_map, str | Path):
        name = str(efficiency_map)
        efficiency_map = None if name.lower() == "none" else EfficiencyMap.load(name)
    elif efficiency_map is not None and not isinstance(efficiency_map, EfficiencyMap):
        raise TypeError(
            "efficiency_map must be an EfficiencyMap, a preset name "
            f"({', '.join(map_presets())}), a CSV path, 'none' or None, "
            f"got {type(efficiency_map).__name__}"
        )
    return route, vehicle, efficiency_map


@functools.lru_cache(maxsize=64)
def _cached_stepper(
    route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None
) -> IntervalStepper:
    """Steppers are immutable after construction; reuse them for repeated replays."""
    return IntervalStepper(route, vehicle, efficiency_map)


def run_stepper(
    stepper: IntervalStepper,
    u: np.ndarray,
    e0: float,
    progress: Callable[[int], None] | None = None,
    *,
    train_length: float | None = None,
) -> Trajectory:
    """Run a prepared :class:`IntervalStepper` over the force profile ``u`` from ``e0``;
    ``progress(k)`` (if given) is told every :data:`PROGRESS_CHUNK` intervals how many more
    were simulated. The route's stops are applied (module docstring); ``train_length`` [m]
    switches the overspeed check to the limits a train of that length must keep."""
    n = stepper.n
    E_list = [e0]
    t_list = [0.0]
    results = []
    stall_interval = None
    stall_position = None
    route = stepper.route
    positions = route.positions
    step = stepper.step
    forces = u.tolist()
    chunk = max(n, 1) if progress is None else PROGRESS_CHUNK
    stop_nodes = route.stop_nodes if route.stops else ()
    bounds = (*stop_nodes, n)
    visits: list[StopVisit] = []
    arrival_speed: dict[int, float] = {}
    start = 0
    for leg, end in enumerate(bounds):
        for lo in range(start, end, chunk):
            for i, ui in enumerate(forces[lo : min(lo + chunk, end)], lo):
                res = step(i, E_list[-1], ui)
                results.append(res)
                if res.stalled:
                    stall_interval = i
                    stall_position = float(positions[i] + res.distance)
                    break
                E_list.append(res.E1)
                t_list.append(t_list[-1] + res.dt)
            if progress is not None:
                progress(len(results) - lo)
            if stall_interval is not None:
                break
        if end == n:
            break
        stop = route.stops[leg]
        last = results[-1]
        i = end - 1
        if stall_interval is not None:
            short = float(positions[end]) - stall_position  # type: ignore[operator]
            if stall_interval != i or short > STOP_POSITION_TOL or not math.isfinite(last.dt):
                break  # stalled before the stop: a stall like any other
            stall_interval = stall_position = None  # came to rest within the tolerance
            E_list.append(0.0)
            t_list.append(t_list[-1] + last.dt)
            v_arr = 0.0
            stopped = True
        else:
            E1 = E_list[-1]
            v_arr = math.sqrt(2.0 * E1)
            slope = stepper.acceleration(i, forces[i], v_arr)  # dE/ds = dv/dt
            stopped = E1 <= E_TOL or (slope < 0.0 and E1 <= -slope * STOP_POSITION_TOL)
        arrival = t_list[-1]
        departure = arrival
        if stopped:
            E_list[-1] = 0.0
            departure = stop.departure_time(arrival)
            arrival_speed[end] = v_arr
        visits.append(StopVisit(stop, end, arrival, departure, stopped, v_arr))
        t_list[-1] = departure  # the next interval starts at the departure
        start = end
    # t at a stop node is the arrival (the departure was the running clock)
    for visit in visits:
        if visit.node < len(t_list):
            t_list[visit.node] = visit.arrival
    done = len(results)
    E = np.full(n + 1, np.nan)
    t = np.full(n + 1, np.nan)
    E[: len(E_list)] = E_list
    t[: len(t_list)] = t_list
    wheel = np.zeros(n)
    battery = np.zeros(n)
    trq = np.full((n, 2), np.nan)
    if done:
        wheel[:done] = [r.wheel for r in results]
        battery[:done] = [r.battery for r in results]
        trq[:done] = [r.torque for r in results]
    cells = tuple(r.cells for r in results) + ((),) * (n - done)
    v = np.sqrt(2.0 * E)
    v_lo = np.fmin(v[:-1], v[1:])
    v_hi = np.fmax(v[:-1], v[1:])
    if stall_interval is not None:
        v_lo[stall_interval] = 0.0
        v_hi[stall_interval] = v[stall_interval]
    rpm = np.stack([v_lo, v_hi], axis=1) * stepper.energy.rpm_per_speed
    with np.errstate(invalid="ignore", divide="ignore"):
        eff = np.where(wheel > 0, wheel / battery, np.where(wheel < 0, battery / wheel, np.nan))
    excess = np.nan_to_num(v_hi - np.asarray(stepper.limits), nan=0.0)
    if train_length:
        _train_length_excess(stepper, forces, E, stall_interval, train_length, excess)
    over = excess > OVERSPEED_TOL
    passes: tuple[TimingPass, ...] = ()
    if route.timing_points:
        passes = tuple(
            TimingPass(p, k, float(t[k]), float(v[k]))
            for p, k in zip(route.timing_points, route.timing_nodes, strict=True)
        )
    return Trajectory(
        positions=positions,
        E=E,
        v=v,
        t=t,
        forces=u.copy(),
        wheel_energy=wheel,
        battery_energy=battery,
        torque_range=trq,
        rpm_range=rpm,
        efficiency=eff,
        cells=cells,
        stalled=stall_interval is not None,
        stall_interval=stall_interval,
        stall_position=stall_position,
        overspeed=bool(over.any()),
        overspeed_intervals=tuple(int(i) for i in np.flatnonzero(over)),
        overspeed_by=np.clip(excess, 0.0, None),
        stops=tuple(visits),
        timing_points=passes,
        train_length=train_length or None,
        stepper=stepper,
    )


def _train_length_excess(
    stepper: IntervalStepper,
    forces: list[float],
    E: np.ndarray,
    stall_interval: int | None,
    length: float,
    excess: np.ndarray,
) -> None:
    """Raise ``excess`` [m/s] per interval to the overspeed against the limits of a train of
    ``length`` (:meth:`Route.for_train_length`), exactly: each interval whose effective limit
    is lower somewhere is replayed piece by piece on the effective route's intervals, from its
    own start energy under its own force, and every piece's speeds are checked against its
    limit."""
    route = stepper.route
    eff = route.for_train_length(length)
    if eff is route or eff.n == route.n and (eff.speed_limits == route.speed_limits).all():
        return
    sub = _cached_stepper(eff, stepper.vehicle, None)
    parent = np.searchsorted(route.positions, eff.positions[:-1] + NODE_TOL, side="right") - 1
    own = np.asarray(stepper.limits)[parent]
    lower = np.flatnonzero(np.asarray(sub.limits) < own)
    reached = len(forces) if stall_interval is None else stall_interval + 1
    for i in sorted({int(parent[j]) for j in lower}):
        if i >= reached:
            break
        energy = float(E[i])
        worst = -math.inf
        for j in np.flatnonzero(parent == i):
            res = sub.step(int(j), energy, forces[i])
            v_top = math.sqrt(2.0 * max(energy, res.E1))
            worst = max(worst, v_top - sub.limits[j])
            if res.stalled:
                break
            energy = res.E1
        excess[i] = max(excess[i], worst)
