"""The result of an exact replay: :class:`Trajectory` and its journey and acceleration reports.

:func:`~limetime_env.simulator.simulate` (and :func:`~limetime_env.simulator.run_stepper`)
return a :class:`Trajectory`: the node and interval arrays of the exact dynamics, what the train
did at each stop (:class:`StopVisit`) and timing point (:class:`TimingPass`), and, computed on
first use from the :class:`~limetime_env.simulator.IntervalStepper` that produced it, the exact
accelerations and any violation of the vehicle's limits (the rules in
:mod:`limetime_env.simulator`). It also renders the trip as a text table
(:meth:`Trajectory.table`, what ``limetime simulate`` prints) and as JSON-ready data
(:meth:`Trajectory.to_dict`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from limetime_env.journey import Stop, TimingPoint

if TYPE_CHECKING:
    from limetime_env.simulator import IntervalStepper

ACCEL_TOL = 1e-6
"""Accelerations up to this much [m/s²] above a vehicle's limit are rounding, not violations."""

SHOWN_VIOLATIONS = 5
"""Acceleration violations listed in :meth:`Trajectory.table` (all are in the dict)."""


@dataclass(frozen=True)
class StopVisit:
    """What the train did at one :class:`~limetime_env.route.Stop`.

    Attributes:
        stop: The stop (its position, minimum dwell and windows).
        node: Its node index.
        arrival: Arrival time [s] (when it came to rest, or passed the node).
        departure: Departure time [s] (:meth:`~limetime_env.journey.Stop.departure_time`; the
            arrival if it did not stop).
        stopped: Whether it came to rest there (the rule in
            :mod:`limetime_env.simulator`).
        arrival_speed: Speed [m/s] at the node before coming to rest (0 if it stopped within
            the tolerance short of it).
    """

    stop: Stop
    node: int
    arrival: float
    departure: float
    stopped: bool
    arrival_speed: float

    @property
    def dwell(self) -> float:
        """Standing time [s]."""
        return self.departure - self.arrival

    def to_dict(self) -> dict[str, Any]:
        """``position_m``, ``arrival_s``, ``departure_s``, ``dwell_s``, whether it stopped, the
        windows and how far the times lie outside them (0 inside)."""
        st = self.stop
        return {
            "position_m": st.position,
            "arrival_s": self.arrival,
            "departure_s": self.departure,
            "dwell_s": self.dwell,
            "stopped": self.stopped,
            "arrival_speed_mps": self.arrival_speed,
            "min_dwell_s": st.min_dwell,
            "arrival_earliest_s": st.arrival_earliest,
            "arrival_latest_s": st.arrival_latest,
            "departure_earliest_s": st.departure_earliest,
            "departure_latest_s": st.departure_latest,
            "arrival_violation_s": st.arrival_violation(self.arrival),
            "departure_violation_s": st.departure_violation(self.departure),
        }


@dataclass(frozen=True)
class TimingPass:
    """When and how fast the train passed one :class:`~limetime_env.route.TimingPoint`
    (``time``/``speed`` NaN if it never got there)."""

    point: TimingPoint
    node: int
    time: float
    speed: float

    @property
    def violation(self) -> float | None:
        """Seconds outside the time window (0 inside, ``None`` if not reached)."""
        return None if math.isnan(self.time) else self.point.time_violation(self.time)

    @property
    def speed_violation(self) -> float | None:
        """m/s outside the speed window (0 inside, ``None`` if not reached)."""
        return None if math.isnan(self.speed) else self.point.speed_violation(self.speed)

    def to_dict(self) -> dict[str, Any]:
        """``position_m``, ``time_s``, ``earliest_s``, ``latest_s``, ``violation_s`` and the
        same for the speed window."""
        p = self.point
        reached = not math.isnan(self.time)
        return {
            "position_m": p.position,
            "time_s": self.time if reached else None,
            "earliest_s": p.earliest,
            "latest_s": p.latest,
            "violation_s": self.violation,
            "speed_mps": self.speed if reached else None,
            "v_min_mps": p.v_min,
            "v_max_mps": p.v_max,
            "speed_violation_mps": self.speed_violation,
        }


@dataclass(frozen=True)
class Trajectory:
    """The exact trajectory of a force profile.

    Node arrays have N+1 entries (NaN after a stall), interval arrays N.

    Attributes:
        positions: Node positions [m].
        E: Kinetic energy per unit mass at the nodes [J/kg].
        v: Speed at the nodes [m/s].
        t: Time at the nodes [s].
        forces: Commanded force per interval [N].
        wheel_energy: Work of the applied force per interval [J].
        battery_energy: Battery energy per interval [J] (returned energy negative).
        torque_range: Motor torque (min, max) per interval [N·m].
        rpm_range: Motor speed (min, max) per interval [rpm].
        efficiency: Effective efficiency per interval: wheel/battery in traction,
            battery/wheel when braking, NaN when coasting.
        cells: Per interval ``((row, col, metres), ...)``, the map cells passed.
        stalled: Whether the train came to a standstill before the end of an interval.
        stall_interval: Index of that interval, else ``None``.
        stall_position: Where it stopped [m], else ``None``.
        overspeed: Whether the speed exceeded a limit (route or vehicle) anywhere.
        overspeed_intervals: Intervals where it did.
        overspeed_by: Largest excess over the limit per interval [m/s] (0 where none).
        stops: What the train did at each of the route's stops (:class:`StopVisit`, only
            those reached).
        timing_points: When and how fast it passed each timing point (:class:`TimingPass`).
        train_length: The train length [m] whose limits the overspeed check used (SPEC §9),
            or ``None`` for the route's own limits.
        stepper: The :class:`~limetime_env.simulator.IntervalStepper` that produced it (for the
            accelerations).

    ``t`` at a stop node is the arrival; the dwell lies between it and the next node's time.
    Accelerations (:attr:`node_accelerations`, :attr:`acceleration_extremes`, …) are computed
    on first use.
    """

    positions: np.ndarray
    E: np.ndarray
    v: np.ndarray
    t: np.ndarray
    forces: np.ndarray
    wheel_energy: np.ndarray
    battery_energy: np.ndarray
    torque_range: np.ndarray
    rpm_range: np.ndarray
    efficiency: np.ndarray
    cells: tuple[tuple[tuple[int, int, float], ...], ...]
    stalled: bool
    stall_interval: int | None
    stall_position: float | None
    overspeed: bool
    overspeed_intervals: tuple[int, ...]
    overspeed_by: np.ndarray
    stops: tuple[StopVisit, ...] = ()
    timing_points: tuple[TimingPass, ...] = ()
    train_length: float | None = None
    stepper: IntervalStepper | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ accelerations
    @property
    def _reached(self) -> int:
        """Intervals driven (all, or up to and including the stall)."""
        return len(self.forces) if self.stall_interval is None else self.stall_interval + 1

    def _end_speeds(self, i: int) -> tuple[float, float]:
        """Speed at the start of interval ``i`` and at its end (0 at a stall point; the
        speed before a stop's reset to rest)."""
        v0 = float(self.v[i])
        if i == self.stall_interval:
            return v0, 0.0
        return v0, self._arrival_speeds.get(i + 1, float(self.v[i + 1]))

    @functools.cached_property
    def _arrival_speeds(self) -> dict[int, float]:
        return {visit.node: visit.arrival_speed for visit in self.stops}

    @functools.cached_property
    def node_accelerations(self) -> np.ndarray:
        """``dv/dt`` [m/s²] at the start and at the end of each interval under its force,
        shape (N, 2) (NaN where not driven; at a stall, the end is the stall point)."""
        out = np.full((len(self.forces), 2), np.nan)
        st = self.stepper
        if st is None:
            return out
        for i in range(self._reached):
            v0, v1 = self._end_speeds(i)
            u = float(self.forces[i])
            out[i] = st.acceleration(i, u, v0), st.acceleration(i, u, v1)
        return out

    @functools.cached_property
    def mean_accelerations(self) -> np.ndarray:
        """``(v1² − v0²)/(2 Δs)`` [m/s²] per interval: the distance mean of ``dv/dt`` (NaN
        where not driven; over the stall distance at a stall)."""
        out = np.full(len(self.forces), np.nan)
        for i in range(self._reached):
            v0, v1 = self._end_speeds(i)
            ds = self.positions[i + 1] - self.positions[i]
            if i == self.stall_interval and self.stall_position is not None:
                ds = self.stall_position - self.positions[i]
            out[i] = (v1 * v1 - v0 * v0) / (2.0 * ds) if ds > 0 else 0.0
        return out

    @property
    def acceleration_extremes(self) -> np.ndarray:
        """Exact ``(min, max)`` of ``dv/dt`` [m/s²] over each interval, shape (N, 2): the end
        nodes and, with a power envelope, the kinks and stationary points inside
        (:meth:`~limetime_env.simulator.IntervalStepper.acceleration_range`). NaN where not
        driven."""
        return self._extremes[0]

    @functools.cached_property
    def _extremes(self) -> tuple[np.ndarray, np.ndarray]:
        """The extremes and the speeds where they occur."""
        out = np.full((len(self.forces), 2), np.nan)
        speeds = np.full((len(self.forces), 2), np.nan)
        st = self.stepper
        if st is None:
            return out, speeds
        for i in range(self._reached):
            v0, v1 = self._end_speeds(i)
            a_min, w_min, a_max, w_max = st.acceleration_range(
                i, float(self.forces[i]), min(v0, v1), max(v0, v1)
            )
            out[i] = a_min, a_max
            speeds[i] = w_min, w_max
        return out, speeds

    @property
    def max_acceleration(self) -> float | None:
        """Largest ``dv/dt`` [m/s²] anywhere on the trip (``None`` if nothing was driven)."""
        ext = self.acceleration_extremes[: self._reached]
        return float(np.max(ext[:, 1])) if len(ext) and self.stepper is not None else None

    @property
    def max_deceleration(self) -> float | None:
        """Largest deceleration ``−dv/dt`` [m/s²] anywhere on the trip (positive when the
        train slows down somewhere)."""
        ext = self.acceleration_extremes[: self._reached]
        return float(-np.min(ext[:, 0])) if len(ext) and self.stepper is not None else None

    @functools.cached_property
    def acceleration_violations(self) -> tuple[dict[str, Any], ...]:
        """Where ``dv/dt`` exceeds ``Vehicle.max_acceleration`` or ``−dv/dt`` exceeds
        ``Vehicle.max_deceleration`` (by more than :data:`ACCEL_TOL`): one entry per interval
        and kind with the interval, the position of the extreme, its value and the limit."""
        st = self.stepper
        if st is None:
            return ()
        veh = st.vehicle
        if veh.max_acceleration is None and veh.max_deceleration is None:
            return ()
        ext, speeds = self._extremes
        out = []
        for i in range(self._reached):
            for kind, limit, value, w in (
                ("acceleration", veh.max_acceleration, ext[i, 1], speeds[i, 1]),
                ("deceleration", veh.max_deceleration, -ext[i, 0], speeds[i, 0]),
            ):
                if limit is None or value <= limit + ACCEL_TOL:
                    continue
                out.append(
                    {
                        "interval": i,
                        "kind": kind,
                        "position_m": self._position_at_speed(i, float(w)),
                        "speed_mps": float(w),
                        "value_mps2": float(value),
                        "limit_mps2": float(limit),
                    }
                )
        return tuple(out)

    def _position_at_speed(self, i: int, w: float) -> float:
        v0, v1 = self._end_speeds(i)
        if w == v0:
            return float(self.positions[i])
        if w == v1:
            if i == self.stall_interval and self.stall_position is not None:
                return self.stall_position
            return float(self.positions[i + 1])
        assert self.stepper is not None
        return float(self.positions[i]) + self.stepper.distance_to_speed(
            i, float(self.forces[i]), v0, w
        )

    @property
    def acceleration_violation(self) -> bool:
        """Whether any acceleration or deceleration limit of the vehicle is exceeded."""
        return bool(self.acceleration_violations)

    @property
    def arrival_time(self) -> float:
        """Time at the last node [s] (NaN after a stall)."""
        return float(self.t[-1])

    @property
    def status(self) -> str:
        """``"arrived"`` (reached the end of the route) or ``"stalled"``."""
        return "stalled" if self.stalled else "arrived"

    def verdict(self) -> str:
        """One line: ``arrival 599.87 s, wheel 189.39 MJ, battery 249.28 MJ`` or
        ``failed (stalled at 1757.9 m in interval 3): …``."""
        if self.stalled:
            before = ""
            stepper = self.stepper
            if stepper is not None and self.stall_position is not None:
                ahead = [s for s in stepper.route.stops if s.position > self.stall_position]
                if len(self.stops) < len(stepper.route.stops) and ahead:
                    gap = ahead[0].position - self.stall_position
                    before = f", {gap:.2f} m before the stop at {ahead[0].position:g} m"
            return (
                f"failed (stalled at {self.stall_position:.1f} m in interval "
                f"{self.stall_interval}{before}): no arrival time, no trip energy"
            )
        missed = [v.stop.position for v in self.stops if not v.stopped]
        note = f"; did not stop at {', '.join(f'{x:g} m' for x in missed)}" if missed else ""
        return (
            f"arrival {self.arrival_time:.2f} s, wheel {self.total_wheel_energy / 1e6:.3f} MJ, "
            f"battery {self.total_battery_energy / 1e6:.3f} MJ{note}"
        )

    @property
    def total_battery_energy(self) -> float:
        """Battery energy over the whole trajectory [J]."""
        return float(self.battery_energy.sum())

    @property
    def total_wheel_energy(self) -> float:
        """Wheel work over the whole trajectory [J]."""
        return float(self.wheel_energy.sum())

    def table(self) -> str:
        """A per-interval text table (what ``limetime simulate`` prints)."""
        return "\n".join(self.table_lines())

    def table_lines(self) -> Iterator[str]:
        """The lines of :meth:`table`, one at a time."""
        head = (
            f"{'i':>3} {'s0 [m]':>9} {'s1 [m]':>9} {'u [kN]':>8} {'v0 [m/s]':>9} "
            f"{'v1 [m/s]':>9} {'t1 [s]':>9} {'wheel [MJ]':>10} {'batt [MJ]':>10} {'eff':>6}"
        )
        yield head
        yield "-" * len(head)
        done = len(self.forces) if self.stall_interval is None else self.stall_interval + 1
        for i in range(done):
            eff = self.efficiency[i]
            s1 = self.positions[i + 1] if i != self.stall_interval else self.stall_position
            v1 = f"{self.v[i + 1]:>9.3f}" if i != self.stall_interval else f"{0.0:>9.3f}"
            t1 = f"{self.t[i + 1]:>9.2f}" if math.isfinite(self.t[i + 1]) else f"{'-':>9}"
            yield (
                f"{i:>3} {self.positions[i]:>9.1f} {s1:>9.1f} "
                f"{self.forces[i] / 1e3:>8.1f} {self.v[i]:>9.3f} {v1} {t1} "
                f"{self.wheel_energy[i] / 1e6:>10.3f} {self.battery_energy[i] / 1e6:>10.3f} "
                f"{'' if math.isnan(eff) else f'{eff:.3f}':>6}"
            )
        if done < len(self.forces):
            yield f"    (intervals {done}..{len(self.forces) - 1} not reached)"
        yield "-" * len(head)
        yield self.verdict()
        if self.overspeed:
            which = "" if self.train_length is None else f" (train length {self.train_length:g} m)"
            yield (
                f"OVERSPEED{which} in intervals {list(self.overspeed_intervals)} "
                f"(by up to {self.overspeed_by.max():.3f} m/s)"
            )
        for visit in self.stops:
            d = visit.to_dict()
            state = "stopped" if visit.stopped else f"NOT STOPPED ({visit.arrival_speed:.2f} m/s)"
            yield (
                f"stop {d['position_m']:g} m: {state}, arrival {visit.arrival:.2f} s, departure "
                f"{visit.departure:.2f} s, dwell {visit.dwell:.2f} s"
                + _window_note(
                    "arrival", d["arrival_violation_s"], visit.arrival, *_win(d, "arrival")
                )
                + _window_note(
                    "departure", d["departure_violation_s"], visit.departure, *_win(d, "departure")
                )
            )
        for tp in self.timing_points:
            if math.isnan(tp.time):
                yield f"timing point {tp.point.position:g} m: not reached"
                continue
            p = tp.point
            yield (
                f"timing point {p.position:g} m: {tp.time:.2f} s at {tp.speed:.2f} m/s"
                + _window_note("time", tp.violation or 0.0, tp.time, p.earliest, p.latest)
                + _window_note("speed", tp.speed_violation or 0.0, tp.speed, p.v_min, p.v_max)
            )
        if self.stepper is not None and self._reached:
            yield (
                f"max acceleration {self.max_acceleration:.3f} m/s², max deceleration "
                f"{self.max_deceleration:.3f} m/s²" + self._limit_note()
            )
        bad_list = self.acceleration_violations
        for bad in bad_list[:SHOWN_VIOLATIONS]:
            yield (
                f"{bad['kind'].upper()} LIMIT exceeded in interval {bad['interval']} at "
                f"{bad['position_m']:.1f} m: {bad['value_mps2']:.3f} > {bad['limit_mps2']:g} m/s²"
            )
        if len(bad_list) > SHOWN_VIOLATIONS:
            more = [b["interval"] for b in bad_list[SHOWN_VIOLATIONS:]]
            yield f"  ... and {len(more)} more (intervals {more[0]}..{more[-1]}; all in --json)"

    def _limit_note(self) -> str:
        assert self.stepper is not None
        veh = self.stepper.vehicle
        parts = []
        if veh.max_acceleration is not None:
            parts.append(f"limit {veh.max_acceleration:g}")
        if veh.max_deceleration is not None:
            parts.append(f"deceleration limit {veh.max_deceleration:g}")
        return f" ({', '.join(parts)} m/s²)" if parts else ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary and arrays: only finite numbers, ``null`` where a value does not
        exist (arrival time and trip energies of a stalled trip, nodes after the stall), so
        ``json.dumps(..., allow_nan=False)`` always works."""
        stalled = self.stalled
        return {
            "status": self.status,
            "arrival_s": None if stalled else self.arrival_time,
            "battery_energy_MJ": None if stalled else self.total_battery_energy / 1e6,
            "wheel_energy_MJ": None if stalled else self.total_wheel_energy / 1e6,
            "stalled": stalled,
            "stall_interval": self.stall_interval,
            "stall_position_m": self.stall_position,
            "overspeed": self.overspeed,
            "overspeed_intervals": list(self.overspeed_intervals),
            "positions_m": self.positions.tolist(),
            "speeds_mps": _finite_list(self.v),
            "times_s": _finite_list(self.t),
            "forces_N": self.forces.tolist(),
            "battery_energy_J": self.battery_energy.tolist(),
            "wheel_energy_J": self.wheel_energy.tolist(),
            "train_length_m": self.train_length,
            "stops": [visit.to_dict() for visit in self.stops],
            "timing_points": [tp.to_dict() for tp in self.timing_points],
            "max_acceleration_mps2": self.max_acceleration,
            "max_deceleration_mps2": self.max_deceleration,
            "acceleration_violation": self.acceleration_violation,
            "acceleration_violations": list(self.acceleration_violations),
        }


def _win(d: dict[str, Any], what: str) -> tuple[float | None, float | None]:
    return d[f"{what}_earliest_s"], d[f"{what}_latest_s"]


def _window_note(
    what: str, violation: float, value: float, lo: float | None, hi: float | None
) -> str:
    """`` (time outside [620, 680] by 12.3)`` when ``value`` misses its window, else ``""``."""
    if lo is None and hi is None:
        return ""
    window = f"[{'-' if lo is None else f'{lo:g}'}, {'-' if hi is None else f'{hi:g}'}]"
    if violation <= 0.0:
        return f", {what} in {window}"
    return f", {what.upper()} OUTSIDE {window} by {violation:.2f}"


def _finite_list(values: np.ndarray) -> list[float | None]:
    """``values`` as a list, ``None`` for NaN or infinite entries."""
    return [x if math.isfinite(x) else None for x in values.tolist()]
