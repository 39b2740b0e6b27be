"""Per-route data of ``LiMETIME-v0``, computed once when a route is set (construction or reset).

A :class:`Course` holds the exact interval stepper of the route, the interval coefficients as
Python tuples (the rules of :mod:`limetime_env.envs.rules` read them without numpy for one
train) and, on first use, as numpy arrays (:class:`CourseArrays`, for many trains), the speed
bounds of :func:`limetime_env.envs.rules.end_bounds` (with the braking curve of the
intermediate stops, :func:`~limetime_env.envs.rules.stop_caps`), the stops and windows of a
journey, the vehicle's acceleration limits, and the static observation table. Building one
applies the train length (:meth:`~limetime_env.route.Route.for_train_length`) and checks that
the deadline is not below the route's minimum running time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs import observation
from limetime_env.envs.rules import (
    FINAL_STOP,
    SPEED_LIMIT,
    ForceEnvelope,
    acceleration_force_range,
    end_bounds,
    stop_caps,
)
from limetime_env.route import Route, resolve_route
from limetime_env.simulator import IntervalStepper
from limetime_env.vehicle import Vehicle

RouteLike = Route | str | Path
"""What names a route: a :class:`Route`, a preset name, ``ttobench:<id or path>``, a JSON path."""


def minimum_running_time(route: Route, vehicle: Vehicle) -> float:
    """The continuous-control lower bound on the running time [s]: the same quantity as
    :func:`limetime_env.min_time.minimum_running_time`, which it calls (imported when first
    needed, so that building an environment does not load scipy before it must)."""
    from limetime_env.min_time import minimum_running_time as t_min

    return float(t_min(route, vehicle))


def check_deadline(route: Route, vehicle: Vehicle, t_min: float | None = None) -> float:
    """The minimum running time of ``route``; raises if the deadline is below it.

    Args:
        route: The route.
        vehicle: The vehicle.
        t_min: A minimum running time already computed for this route and vehicle (the
            random-route sampler's), else ``None`` to compute it.

    Raises:
        ValueError: ``route.trip_time`` below the minimum running time (the message gives both),
            or a route the vehicle cannot drive at all (infinite minimum running time: a climb
            beyond its traction, a limit or a stop its brakes cannot meet).
    """
    if t_min is None:
        t_min = minimum_running_time(route, vehicle)
    if not math.isfinite(t_min):
        from limetime_env.min_time import minimum_time_profile

        issues = "; ".join(minimum_time_profile(route, vehicle).issues) or "no finite time"
        raise ValueError(
            f"route {route.name!r} cannot be driven by vehicle {vehicle.name!r} within its speed "
            f"limits (minimum running time inf s): {issues}"
        )
    if route.trip_time < t_min * (1.0 - 1e-12):
        raise ValueError(
            f"route {route.name!r}: deadline {route.trip_time:.2f} s is below the minimum "
            f"running time {t_min:.2f} s of this route for vehicle {vehicle.name!r}; give a "
            f"trip_time of at least {t_min:.2f} s (e.g. route.with_trip_time({t_min * 1.1:.1f}))"
        )
    return t_min


@dataclass(frozen=True)
class CourseArrays:
    """The per-interval data of a :class:`Course` as read-only float arrays, one entry per
    interval (``positions``, ``next_windows``, ``next_positions``: per node; ``table``: the
    static observation table), so that the data of many trains' intervals is one fancy index
    ``arrays.c0[i]`` away."""

    c0: np.ndarray
    c2: np.ndarray
    eta: np.ndarray
    phi: np.ndarray
    lengths: np.ndarray
    positions: np.ndarray
    limits: np.ndarray
    bounds: np.ndarray
    targets: np.ndarray
    triggers: np.ndarray
    table: np.ndarray
    windows: np.ndarray
    bound_codes: np.ndarray
    stop_at: np.ndarray
    has_point: np.ndarray
    next_windows: np.ndarray
    next_positions: np.ndarray

    @classmethod
    def of(cls, course: Course) -> CourseArrays:
        """The arrays of ``course`` (its own numbers, as float64; the table as float32, the
        intervention codes and stop indices as integers, ``has_point`` as bools). The journey
        data is given for every route: ``stop_at`` −1, ``has_point`` ``False`` where the
        course has none, ``next_windows`` ``(−inf, inf)`` where it has no journey entries."""
        dtypes: dict[str, Any] = {"table": np.float32, "bound_codes": np.intp}
        dtypes |= {"stop_at": np.intp, "has_point": np.bool_}
        n = course.n
        defaults = {
            "stop_at": (-1,) * n,
            "has_point": (False,) * n,
            "next_windows": ((-math.inf, math.inf),) * (n + 1),
        }
        values = {}
        for name in cls.__dataclass_fields__:
            value = getattr(course, name)
            arr = np.array(
                defaults[name] if value is None else value, dtype=dtypes.get(name, float)
            )
            arr.setflags(write=False)
            values[name] = arr
        return cls(**values)


class Course:
    """Everything the environment needs about one route, precomputed.

    Attributes:
        route: The route as driven (after splitting into control intervals).
        stepper: Its exact :class:`IntervalStepper`.
        n: Number of control intervals N; ``last = N − 1``.
        closed_form: Whether the closed-form protection rule applies (thesis-type vehicle).
        coefficients: The route's :class:`~limetime_env.physics.IntervalCoefficients`.
        lengths, c0, c2, eta, phi: Interval data (the stepper's tuples): Δs_i [m], c0_i [N],
            c2_i [N/(m/s)²], η_i = −2 c2_i/(mρ) [1/m], φ(η_i, Δs_i) [m].
        c1: Linear resistance c1 [N/(m/s)].
        m_rho: Inertial mass mρ [kg].
        positions: Node positions [m] (N + 1).
        length: Route length L [m].
        limits: Speed limits ``min(segment limit, v_max)`` [m/s] per interval.
        bounds: Speed bound at the end of each interval [m/s] (next limit, or ``v_end``).
        targets, triggers: Protection energies [J/kg] per interval (:func:`end_bounds`, with
            the stops' braking curve).
        bound_codes: The intervention code of a protection that meets the bound at the end of
            each interval: ``FINAL_STOP`` where a stop sets it, else ``SPEED_LIMIT``.
        acceleration_limits: ``(A, D)`` [m/s²] (``inf`` for a missing one) when the protection
            keeps the vehicle's acceleration limits, else ``None``.
        stop_at: Per interval, the index of the stop at its end node, or −1; ``None`` without
            stops.
        has_point: Per interval, whether its end node has a stop or timing point; ``None``
            without any.
        windows: Per interval, the windows at its end node ``(earliest, latest,
            departure_earliest, departure_latest, min_dwell)`` [s] (``±inf`` where open).
        journey: Whether the observation has the journey entries.
        next_windows: Per node, ``(earliest, latest)`` [s] of the next stop or timing point
            ahead (``(−inf, inf)`` when none), for the journey entries; ``None`` without them.
        next_positions: Per node, the position [m] of that point (the end when none).
        next_flags: Per node, ``(is stop, min_dwell / T)`` of that point (0, 0 when none).
        trip_time: Deadline T [s].
        v_start, v_end: Boundary speeds [m/s].
        minimum_running_time: Continuous-control minimum running time [s].
        table: Static observation table, ``(N + 1, dim)`` float32.
        rows: The table's rows, one per node (a step copies one).
        rpm_per_speed: Motor speed per vehicle speed [rpm/(m/s)].
        arrays: The per-interval data as numpy arrays (:class:`CourseArrays`, built on first
            use).
    """

    __slots__ = (
        "route",
        "stepper",
        "n",
        "last",
        "closed_form",
        "coefficients",
        "lengths",
        "c0",
        "c2",
        "c1",
        "eta",
        "phi",
        "m_rho",
        "positions",
        "length",
        "limits",
        "bounds",
        "targets",
        "triggers",
        "bound_codes",
        "acceleration_limits",
        "stop_at",
        "has_point",
        "windows",
        "journey",
        "next_windows",
        "next_positions",
        "next_flags",
        "trip_time",
        "v_start",
        "v_end",
        "minimum_running_time",
        "table",
        "rows",
        "rpm_per_speed",
        "_arrays",
    )

    def __init__(
        self,
        route: Route,
        vehicle: Vehicle,
        efficiency_map: EfficiencyMap | None,
        lookahead: int,
        minimum_running_time: float,
        *,
        acceleration_limits: bool = False,
        journey: bool = False,
    ) -> None:
        stepper = IntervalStepper(route, vehicle, efficiency_map)
        self.route = route
        self.stepper = stepper
        self.n = stepper.n
        self.last = stepper.n - 1
        self.closed_form = stepper.closed_form
        self.coefficients = stepper.coefficients
        self.lengths = stepper.lengths
        self.c0 = stepper.c0
        self.c2 = stepper.c2
        self.c1 = stepper.c1
        self.m_rho = stepper.m_rho
        self.eta = stepper.eta
        self.phi = stepper.phi
        self.positions = tuple(float(x) for x in route.positions)
        self.length = self.positions[-1]
        self.limits = stepper.limits
        self.bounds = tuple(min(self.limits[i], self.limits[i + 1]) for i in range(self.n - 1)) + (
            route.v_end,
        )
        self.acceleration_limits: tuple[float, float] | None = None
        if acceleration_limits:
            self.acceleration_limits = (
                math.inf if vehicle.max_acceleration is None else vehicle.max_acceleration,
                math.inf if vehicle.max_deceleration is None else vehicle.max_deceleration,
            )
        codes = [SPEED_LIMIT] * (self.n - 1) + [FINAL_STOP]
        caps = None
        if route.stops:
            caps = self._stop_caps(vehicle)
            codes = [FINAL_STOP if c < math.inf else k for c, k in zip(caps, codes, strict=True)]
        self.bound_codes = tuple(codes)
        self.targets, self.triggers = end_bounds(self.limits, route.v_end, caps)
        self.trip_time = route.trip_time
        self.v_start = route.v_start
        self.v_end = route.v_end
        self.minimum_running_time = minimum_running_time
        self.rpm_per_speed = stepper.energy.rpm_per_speed
        self._journey(route, journey)
        self.table = observation.static_table(
            route.lengths,
            route.gradients,
            np.asarray(stepper.limits),
            route.v_end,
            vehicle.max_speed,
            route.trip_time,
            lookahead,
        )
        if journey:
            self.table = observation.with_journey(
                self.table, route.positions, self.next_positions, self.next_flags
            )
        self.rows = tuple(self.table)
        self._arrays: CourseArrays | None = None

    def _stop_caps(self, vehicle: Vehicle) -> tuple[float, ...]:
        """The braking curve of the intermediate stops (:func:`stop_caps`), with the
        protection's full braking (within the deceleration limit when it is kept)."""
        envelope = ForceEnvelope.of(vehicle)

        def floor(i: int, v0: float) -> float:
            if self.acceleration_limits is not None:
                return float(acceleration_force_range(self, i, v0, envelope)[0])
            return -float(envelope.braking(v0))

        return stop_caps(
            self.stepper.step, self.limits, self.route.v_end, self.route.stop_nodes, floor
        )

    def _journey(self, route: Route, journey: bool) -> None:
        """The stops, windows and next points of ``route`` (attributes above)."""
        n = self.n
        open_ = (-math.inf, math.inf, -math.inf, math.inf, 0.0)
        windows = [open_] * n
        flags = [False] * n
        stop_at = [-1] * n
        # (node, position, earliest, latest, is stop, min dwell) of every point, by node
        points = []
        for k, (p, node) in enumerate(zip(route.stops, route.stop_nodes, strict=True)):
            w = (
                _bound(p.arrival_earliest, -math.inf),
                _bound(p.arrival_latest, math.inf),
                _bound(p.departure_earliest, -math.inf),
                _bound(p.departure_latest, math.inf),
                p.min_dwell,
            )
            windows[node - 1], flags[node - 1], stop_at[node - 1] = w, True, k
            points.append((node, p.position, w[0], w[1], 1.0, p.min_dwell))
        for tp, node in zip(route.timing_points, route.timing_nodes, strict=True):
            if node == 0:
                continue  # passed at the departure
            earliest, latest = _bound(tp.earliest, -math.inf), _bound(tp.latest, math.inf)
            windows[node - 1] = (earliest, latest, -math.inf, math.inf, 0.0)
            flags[node - 1] = True
            points.append((node, tp.position, earliest, latest, 0.0, 0.0))
        self.windows = tuple(windows)
        self.stop_at = tuple(stop_at) if route.stops else None
        self.has_point = tuple(flags) if any(flags) else None
        self.journey = journey
        self.next_windows = None
        points.sort()
        nxt: list[tuple[float, float, float, float, float]] = []
        j = 0
        for node in range(n + 1):
            while j < len(points) and points[j][0] <= node:
                j += 1
            if j < len(points):
                nxt.append(points[j][1:])
            else:  # none ahead: the end, open
                nxt.append((self.length, -math.inf, math.inf, 0.0, 0.0))
        self.next_positions = tuple(x[0] for x in nxt)
        self.next_flags = tuple((x[3], x[4] / self.trip_time) for x in nxt)
        if journey:
            self.next_windows = tuple((x[1], x[2]) for x in nxt)

    @property
    def arrays(self) -> CourseArrays:
        """The per-interval data as numpy arrays (computed once, on first use)."""
        if self._arrays is None:
            self._arrays = CourseArrays.of(self)
        return self._arrays


def _bound(value: float | None, default: float) -> float:
    return default if value is None else float(value)


def prepare_course(
    route: RouteLike,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None,
    lookahead: int,
    max_interval_length: float | None,
    t_min: float | None = None,
    *,
    train_length: bool = False,
    acceleration_limits: bool = False,
    journey: bool = False,
) -> Course:
    """Resolve, check and split a route, and precompute its :class:`Course`.

    Args:
        route: A route or its name (:data:`RouteLike`).
        vehicle: The vehicle.
        efficiency_map: The map, or ``None``.
        lookahead: Observation lookahead [intervals].
        max_interval_length: Split segments into control intervals no longer than this [m]
            (``None``: the segments are the control intervals).
        t_min: A known minimum running time (skips recomputing it), or ``None``.
        train_length: Drive the limits of :meth:`Route.for_train_length` for the vehicle's
            length (no change for a vehicle without one).
        acceleration_limits: Keep the vehicle's acceleration limits in the protection (no
            change for a vehicle without them).
        journey: Build the observation table with the journey entries.

    Raises:
        ValueError: An unknown route, a deadline below the minimum running time, a start or end
            speed above the vehicle's maximum speed.
    """
    if not isinstance(route, Route | str | Path):
        raise ValueError(
            f"route must be a Route, a preset name, 'ttobench:<id>' or a JSON path (the "
            f"environment's route argument also takes a sampler callable), got {route!r}"
        )
    route = resolve_route(route)
    if train_length and vehicle.length is not None:
        route = route.for_train_length(vehicle.length)
    for name, speed in (("v_start", route.v_start), ("v_end", route.v_end)):
        if speed > vehicle.max_speed:
            raise ValueError(
                f"route {route.name!r}: {name} {speed!r} m/s exceeds the maximum speed "
                f"{vehicle.max_speed!r} m/s of vehicle {vehicle.name!r}"
            )
    t_min = check_deadline(route, vehicle, t_min)
    if max_interval_length is not None:
        route = route.split(max_interval_length)
    if not math.isfinite(route.length):
        raise ValueError(f"route {route.name!r} has a non-finite length {route.length!r}")
    has_limits = vehicle.max_acceleration is not None or vehicle.max_deceleration is not None
    return Course(
        route,
        vehicle,
        efficiency_map,
        lookahead,
        t_min,
        acceleration_limits=acceleration_limits and has_limits,
        journey=journey,
    )
