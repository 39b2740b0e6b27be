"""Which journey windows a vehicle can meet: minimum running times between the constrained
points of a route (SPEC §9, ``docs/real-lines.md``).

:func:`check_windows` walks the route's constrained events in driving order: the departure at
the start (time 0), every timing point, the arrival at and the departure from every stop, and
the arrival at the end (the deadline ``trip_time`` as its latest time). Between two consecutive
events the smallest possible separation ``τ`` is

* inside a leg (between two stops, or a stop and an end of the route): the difference of the
  times of the flat-out profile of that leg, started and ended at rest (at the route's own
  start and end speed at its ends) — :func:`limetime_env.min_time.minimum_time_profile`, whose
  speed is the highest any admissible trajectory can have at each position, so that
  ``∫ ds / v`` between any two positions is a lower bound on the running time between them;
* at a stop, from the arrival to the departure: the minimum dwell.

Forward, the earliest time an event can happen is ``lo_k = max(earliest_k, lo_{k−1} + τ_k)``;
backward, the latest is ``hi_k = min(latest_k, hi_{k+1} − τ_{k+1})``. A window whose
``lo_k > hi_k`` cannot be met. Each conflict is explained by the pair of windows that causes it:
events ``j < k`` with ``earliest_j + τ(j→k) > latest_k`` — the minimum running time between
the two points exceeds what the windows allow — reported for the smallest such pairs. A speed
window ``v_min`` above the flat-out speed at its point cannot be met either. These are
necessary conditions: they use lower bounds that are each attainable, but not always together.

With ``train_length`` (default: when the vehicle has a length) the flat-out profile keeps the
limits of :meth:`~limetime_env.route.Route.for_train_length`. Acceleration comfort limits are
not applied (they would only lengthen ``τ``), as in :mod:`limetime_env.min_time`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from limetime_env.min_time import minimum_time_profile
from limetime_env.route import Route
from limetime_env.vehicle import Vehicle

TIME_TOL = 1e-6
"""Seconds by which a bound may miss a window and still count as meeting it (rounding)."""


@dataclass(frozen=True)
class WindowEvent:
    """One constrained event of the trip, with what the vehicle can reach.

    Attributes:
        label: ``"start"``, ``"timing point 12500 m"``, ``"arrival at stop 15000 m"``,
            ``"departure from stop 15000 m"`` or ``"end"``.
        position: Where [m].
        earliest, latest: The window [s] (``None`` = open).
        earliest_possible: The earliest time [s] the event can happen given every window before
            it and the minimum running times (``lo``).
        latest_possible: The latest time [s] it can happen and still meet every later window
            (``hi``; ``inf`` when nothing later bounds it).
        gap_before: Minimum separation [s] from the previous event (``τ``; 0 for the start).
        max_speed: The flat-out speed [m/s] at the position (the highest possible).
        v_min: The speed window's lower bound [m/s] of a timing point, else ``None``.
    """

    label: str
    position: float
    earliest: float | None
    latest: float | None
    earliest_possible: float
    latest_possible: float
    gap_before: float
    max_speed: float
    v_min: float | None = None

    @property
    def feasible(self) -> bool:
        """Whether the window can be met (``lo ≤ hi``, and the speed window if any)."""
        speed_ok = self.v_min is None or self.max_speed >= self.v_min - 1e-9
        return self.earliest_possible <= self.latest_possible + TIME_TOL and speed_ok

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``null`` for open bounds and infinities)."""

        def num(x: float | None) -> float | None:
            return x if x is not None and math.isfinite(x) else None

        return {
            "label": self.label,
            "position_m": self.position,
            "earliest_s": self.earliest,
            "latest_s": self.latest,
            "earliest_possible_s": num(self.earliest_possible),
            "latest_possible_s": num(self.latest_possible),
            "min_gap_from_previous_s": num(self.gap_before),
            "max_speed_mps": self.max_speed,
            "v_min_mps": self.v_min,
            "feasible": self.feasible,
        }


@dataclass(frozen=True)
class WindowCheck:
    """The result of :func:`check_windows`.

    Attributes:
        events: The constrained events in driving order (:class:`WindowEvent`).
        conflicts: One line per pair of windows that cannot both be met, and per unreachable
            speed window: ``"timing point 20000 m (latest 1250 s) cannot be reached from
            departure from stop 15000 m (earliest 800 s): the minimum running time is 463.2 s,
            the windows allow 450 s"``.
        issues: Why a leg cannot be driven at all (from the flat-out profile), if any.
        minimum_trip_time: The earliest possible arrival at the end [s], windows included.
        train_length: The train length [m] whose limits were used, or ``None``.
    """

    events: tuple[WindowEvent, ...]
    conflicts: tuple[str, ...]
    issues: tuple[str, ...] = ()
    minimum_trip_time: float = math.nan
    train_length: float | None = None
    leg_times: tuple[float, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        """Whether no conflict or issue was found (a necessary condition, module docstring)."""
        return not self.conflicts and not self.issues

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "feasible": self.feasible,
            "conflicts": list(self.conflicts),
            "issues": list(self.issues),
            "minimum_trip_time_s": (
                self.minimum_trip_time if math.isfinite(self.minimum_trip_time) else None
            ),
            "train_length_m": self.train_length,
            "leg_minimum_running_times_s": [
                t if math.isfinite(t) else None for t in self.leg_times
            ],
            "events": [e.to_dict() for e in self.events],
        }

    def lines(self) -> list[str]:
        """Human-readable report, one event or conflict per line."""
        out = []
        for e in self.events:
            window = _window(e.earliest, e.latest)
            reach = _window(e.earliest_possible, e.latest_possible)
            mark = "ok" if e.feasible else "CANNOT BE MET"
            out.append(f"{e.label}: window {window}, reachable {reach}: {mark}")
        out += [f"conflict: {c}" for c in self.conflicts]
        out += [f"issue: {x}" for x in self.issues]
        return out


def check_windows(
    route: Route, vehicle: Vehicle, *, train_length: bool | None = None
) -> WindowCheck:
    """Check which windows of ``route`` ``vehicle`` can meet (module docstring).

    Args:
        route: The route with its stops and timing points (none: only the deadline).
        vehicle: The vehicle.
        train_length: Keep each limit until the tail has passed (``Vehicle.length``); ``None``
            (default): when the vehicle has a length.

    Returns:
        The :class:`WindowCheck`.

    Raises:
        ValueError: ``train_length=True`` for a vehicle without a length.
    """
    if train_length and vehicle.length is None:
        raise ValueError(
            f"train_length=True needs a vehicle with a length; vehicle {vehicle.name!r} has none"
        )
    length = vehicle.length if train_length is not False else None
    if length:
        route = route.for_train_length(length)
    n = route.n
    bounds = [0, *route.stop_nodes, n]
    node_time = [math.nan] * (n + 1)  # flat-out time from the start of the node's leg
    node_speed = [math.nan] * (n + 1)
    issues: list[str] = []
    leg_times = []
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        leg = Route(
            name=f"{route.name} leg {k}",
            segments=route.segments[a:b],
            trip_time=route.trip_time,
            v_start=route.v_start if a == 0 else 0.0,
            v_end=route.v_end if b == n else 0.0,
        )
        prof = minimum_time_profile(leg, vehicle)
        offset = float(route.positions[a])
        issues += [f"leg {k} (from {offset:g} m): {x}" for x in prof.issues]
        leg_times.append(prof.running_time)
        for j in range(a, b + 1):
            if j == a and k > 0:
                continue  # a stop node: the arrival belongs to the leg before
            node_time[j] = float(prof.node_times[j - a])
            node_speed[j] = float(prof.node_speeds[j - a])
    raw = _events(route)
    gaps = [0.0]
    for prev, cur in zip(raw[:-1], raw[1:], strict=True):
        if cur.dwell is not None:  # a stop's departure: at least the minimum dwell
            gaps.append(cur.dwell)
        elif prev.dwell is not None or prev.node == 0:  # a leg's clock starts at its departure
            gaps.append(node_time[cur.node])
        else:
            gaps.append(node_time[cur.node] - node_time[prev.node])
    lo = [0.0] * len(raw)
    for k in range(1, len(raw)):
        lo[k] = lo[k - 1] + gaps[k]
        earliest = raw[k].earliest
        if earliest is not None:
            lo[k] = max(lo[k], earliest)
    hi = [math.inf] * len(raw)
    for k in range(len(raw) - 1, -1, -1):
        nxt = hi[k + 1] - gaps[k + 1] if k + 1 < len(raw) else math.inf
        latest = raw[k].latest
        hi[k] = nxt if latest is None else min(latest, nxt)
    events = tuple(
        WindowEvent(
            label=r.label,
            position=float(route.positions[r.node]),
            earliest=r.earliest,
            latest=r.latest,
            earliest_possible=lo[k],
            latest_possible=hi[k],
            gap_before=gaps[k],
            max_speed=node_speed[r.node],
            v_min=r.v_min,
        )
        for k, r in enumerate(raw)
    )
    conflicts = _conflicts(events, gaps)
    for e in events:
        if e.v_min is not None and e.max_speed < e.v_min - 1e-9:
            conflicts.append(
                f"{e.label}: the fastest possible speed there is {e.max_speed:.2f} m/s, below "
                f"the window's v_min {e.v_min:.2f} m/s"
            )
    return WindowCheck(
        events=events,
        conflicts=tuple(conflicts),
        issues=tuple(issues),
        minimum_trip_time=lo[-1],
        train_length=length,
        leg_times=tuple(leg_times),
    )


@dataclass(frozen=True)
class _Event:
    label: str
    node: int
    earliest: float | None
    latest: float | None
    v_min: float | None = None
    dwell: float | None = None  # a stop's departure: the minimum dwell after the arrival


def _events(route: Route) -> list[_Event]:
    """The constrained events in driving order (module docstring)."""
    out = [_Event("start", 0, 0.0, 0.0)]
    items: list[tuple[int, int, list[_Event]]] = []
    for node, p in zip(route.timing_nodes, route.timing_points, strict=True):
        label = f"timing point {p.position:g} m"
        items.append((node, 1, [_Event(label, node, p.earliest, p.latest, p.v_min)]))
    for node, s in zip(route.stop_nodes, route.stops, strict=True):
        where = f"stop {s.position:g} m"
        arrive = _Event(f"arrival at {where}", node, s.arrival_earliest, s.arrival_latest)
        leave = _Event(
            f"departure from {where}",
            node,
            s.departure_earliest,
            s.departure_latest,
            dwell=s.min_dwell,
        )
        items.append((node, 0, [arrive, leave]))
    for _, _, events in sorted(items, key=lambda x: (x[0], x[1])):
        out += events
    out.append(_Event("end", route.n, None, route.trip_time))
    return out


def _conflicts(events: tuple[WindowEvent, ...], gaps: list[float]) -> list[str]:
    """The smallest pairs ``j < k`` with ``earliest_j + τ(j→k) > latest_k`` (module
    docstring): no pair nested strictly inside a reported one conflicts."""
    found: list[tuple[int, int, float]] = []
    m = len(events)
    for k in range(m):
        latest = events[k].latest
        if latest is None:
            continue
        tau = 0.0
        for j in range(k - 1, -1, -1):
            tau += gaps[j + 1]
            e_j = events[j].earliest
            if e_j is None:
                continue
            if e_j + tau > latest + TIME_TOL:
                found.append((j, k, tau))
                break  # a farther j gives a pair that contains this one
    minimal = [f for f in found if not any(g[0] >= f[0] and g[1] <= f[1] and g != f for g in found)]
    out = []
    for j, k, tau in minimal:
        a, b = events[j], events[k]
        assert a.earliest is not None and b.latest is not None
        allowed = b.latest - a.earliest
        out.append(
            f"{b.label} (latest {b.latest:g} s) cannot be reached from {a.label} (earliest "
            f"{a.earliest:g} s): the minimum running time between them is {tau:.1f} s, the "
            f"windows allow {allowed:g} s"
        )
    return out


def _window(lo: float | None, hi: float | None) -> str:
    def num(x: float | None) -> str:
        return "-" if x is None or not math.isfinite(x) else f"{x:.1f}"

    return f"[{num(lo)}, {num(hi)}]"
