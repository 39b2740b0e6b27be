"""Per-route data of ``LiMETIME-v0``, computed once when a route is set (construction or reset).

A :class:`Course` holds the exact interval stepper of the route, the interval coefficients as
Python tuples (the rules of :mod:`limetime_env.envs.rules` read them without numpy for one
train) and, on first use, as numpy arrays (:class:`CourseArrays`, for many trains), the speed
bounds of :func:`limetime_env.envs.rules.end_bounds`, and the static observation table.
Building one checks that the deadline is not below the route's minimum running time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs import observation
from limetime_env.envs.rules import end_bounds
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
    interval (``positions``: per node; ``table``: the static observation table), so that the
    data of many trains' intervals is one fancy index ``arrays.c0[i]`` away."""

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

    @classmethod
    def of(cls, course: Course) -> CourseArrays:
        """The arrays of ``course`` (its own numbers, as float64; the table as float32)."""
        values = {}
        for name in cls.__dataclass_fields__:
            arr = np.array(getattr(course, name), dtype=np.float32 if name == "table" else float)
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
        m_rho: Inertial mass mρ [kg].
        positions: Node positions [m] (N + 1).
        length: Route length L [m].
        limits: Speed limits ``min(segment limit, v_max)`` [m/s] per interval.
        bounds: Speed bound at the end of each interval [m/s] (next limit, or ``v_end``).
        targets, triggers: Protection energies [J/kg] per interval (:func:`end_bounds`).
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
        "eta",
        "phi",
        "m_rho",
        "positions",
        "length",
        "limits",
        "bounds",
        "targets",
        "triggers",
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
        self.m_rho = stepper.m_rho
        self.eta = stepper.eta
        self.phi = stepper.phi
        self.positions = tuple(float(x) for x in route.positions)
        self.length = self.positions[-1]
        self.limits = stepper.limits
        self.bounds = tuple(min(self.limits[i], self.limits[i + 1]) for i in range(self.n - 1)) + (
            route.v_end,
        )
        self.targets, self.triggers = end_bounds(self.limits, route.v_end)
        self.trip_time = route.trip_time
        self.v_start = route.v_start
        self.v_end = route.v_end
        self.minimum_running_time = minimum_running_time
        self.rpm_per_speed = stepper.energy.rpm_per_speed
        self.table = observation.static_table(
            route.lengths,
            route.gradients,
            np.asarray(stepper.limits),
            route.v_end,
            vehicle.max_speed,
            route.trip_time,
            lookahead,
        )
        self.rows = tuple(self.table)
        self._arrays: CourseArrays | None = None

    @property
    def arrays(self) -> CourseArrays:
        """The per-interval data as numpy arrays (computed once, on first use)."""
        if self._arrays is None:
            self._arrays = CourseArrays.of(self)
        return self._arrays


def prepare_course(
    route: RouteLike,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None,
    lookahead: int,
    max_interval_length: float | None,
    t_min: float | None = None,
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
    return Course(route, vehicle, efficiency_map, lookahead, t_min)
