"""Validation of a plan under the exact dynamics: what the MILP believed versus what happens.

:func:`validate` replays the plan's forces through :func:`limetime_env.simulator.simulate` (the
exact closed-form dynamics and the map-based battery energy along the true speed) and compares,
per interval and in total:

* speed — the model's node speed ``√(2E)``, the PWA speed ``g(E)`` the MILP used for the RPM,
  and the exact speed (Table 12 of the thesis compares the first two);
* time — the PWA (trapezoid) time against the exact ``∫ ds/v``, and the arrival;
* battery energy — the model's (one cell per interval, PWA RPM) against the exact one.

For the thesis vehicle the recursion in the MILP is exact, so the exact node speeds equal the
model's; the errors are in time (the PWA of ``1/(2√(2E))`` underestimates it: at ``E = 145``
Table 7 gives 0.0235 s/m where the truth is 0.0294) and in energy (cells from the PWA RPM).
:meth:`Validation.summary` starts with a verdict line — ``ARRIVES 61.3 s LATE`` — that a
reader cannot miss; it states the on-time tolerance :data:`ARRIVAL_TOL`. A plan whose exact
replay stalls is a failed trip: it has no arrival time and no trip energy, so the reports show
``failed (stalled at 1757.9 m)`` and :meth:`Validation.to_dict` gives ``null`` for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from expert.plan import Plan
from limetime_env.constants import MJ, PLAN_ARRIVAL_TOL_S
from limetime_env.simulator import Trajectory, simulate

ARRIVAL_TOL = PLAN_ARRIVAL_TOL_S
"""Arrival within this many seconds of the deadline counts as on time [s]: the one tolerance of
every expert verdict (:data:`limetime_env.constants.PLAN_ARRIVAL_TOL_S`, where the exact
formulation's cut loop stops too)."""

TRIP_STATUSES = ("on time", "late", "early", "stalled")
"""Values of :attr:`Validation.trip_status`."""


@dataclass(frozen=True, eq=False)
class Validation:
    """A plan replayed exactly.

    Attributes:
        plan: The plan.
        trajectory: The exact trajectory of its forces.
    """

    plan: Plan
    trajectory: Trajectory

    # ------------------------------------------------------------------ speed
    @property
    def exact_speed(self) -> np.ndarray:
        """Exact node speeds [m/s] (NaN after a stall)."""
        return self.trajectory.v

    @property
    def model_speed(self) -> np.ndarray:
        """Model node speeds ``√(2E)`` [m/s]."""
        return self.plan.model_speed

    @property
    def pwa_speed(self) -> np.ndarray:
        """PWA node speeds [m/s]."""
        return self.plan.pwa_speed

    @property
    def speed_error(self) -> np.ndarray:
        """Model minus exact node speed [m/s]."""
        return self.model_speed - self.exact_speed

    def table12(self) -> tuple[float, float, float]:
        """Thesis Table 12: mean node speed ``√(2E)``, mean PWA speed [m/s], difference [%]
        (``100 (exact − PWA)/exact``; means over all N+1 nodes, standstill included; the
        difference is NaN for a plan that never moves)."""
        exact = float(np.mean(self.model_speed))
        pwa = float(np.mean(self.pwa_speed))
        diff = 100.0 * (exact - pwa) / exact if exact > 1e-6 else math.nan  # a standing train
        return exact, pwa, diff

    # ------------------------------------------------------------------ time
    @property
    def exact_time(self) -> np.ndarray:
        """Exact node times [s]."""
        return self.trajectory.t

    @property
    def model_time(self) -> np.ndarray:
        """Model (PWA) node times [s]."""
        return self.plan.time

    @property
    def exact_interval_time(self) -> np.ndarray:
        """Exact time per interval [s]."""
        return np.diff(self.exact_time)

    @property
    def model_interval_time(self) -> np.ndarray:
        """Model time per interval [s]."""
        return np.diff(self.model_time)

    @property
    def exact_arrival(self) -> float:
        """Exact arrival time [s] (NaN after a stall)."""
        return self.trajectory.arrival_time

    @property
    def predicted_arrival(self) -> float:
        """Arrival the model predicted [s]."""
        return self.plan.predicted_arrival

    @property
    def arrival_error(self) -> float:
        """Exact minus predicted arrival [s]."""
        return self.exact_arrival - self.predicted_arrival

    @property
    def lateness(self) -> float:
        """Exact arrival minus the deadline [s] (positive: late)."""
        return self.exact_arrival - self.plan.trip_time

    @property
    def on_time(self) -> bool:
        """Arrives by the deadline (and, for ``deadline="equal"``, not early), within
        :data:`ARRIVAL_TOL`."""
        if self.trajectory.stalled or not math.isfinite(self.exact_arrival):
            return False
        if self.lateness > ARRIVAL_TOL:
            return False
        return not (self.plan.deadline == "equal" and self.lateness < -ARRIVAL_TOL)

    @property
    def trip_status(self) -> str:
        """``"stalled"`` (never arrives), ``"late"``, ``"early"`` (before an ``equal``
        deadline) or ``"on time"``; within :data:`ARRIVAL_TOL`."""
        if self.trajectory.stalled or not math.isfinite(self.exact_arrival):
            return "stalled"
        if self.lateness > ARRIVAL_TOL:
            return "late"
        if self.plan.deadline == "equal" and self.lateness < -ARRIVAL_TOL:
            return "early"
        return "on time"

    @property
    def failed(self) -> bool:
        """The exact replay never reaches the end of the route (a stall)."""
        return self.trip_status == "stalled"

    @property
    def failure(self) -> str | None:
        """``failed (stalled at 1757.9 m)`` for a failed trip (what the reports print in place
        of its arrival and energy), else ``None``."""
        if not self.failed:
            return None
        where = self.trajectory.stall_position
        return "failed (stalled)" if where is None else f"failed (stalled at {where:.1f} m)"

    # ------------------------------------------------------------------ energy
    @property
    def exact_battery_energy(self) -> np.ndarray:
        """Exact battery energy per interval [J]."""
        return self.trajectory.battery_energy

    @property
    def model_battery_energy(self) -> np.ndarray:
        """Model battery energy per interval [J]."""
        return self.plan.battery_energy

    @property
    def exact_energy(self) -> float:
        """Exact battery energy [J] (up to the stall for a failed trip: not a trip energy)."""
        return self.trajectory.total_battery_energy

    @property
    def model_energy(self) -> float:
        """Model battery energy [J]."""
        return self.plan.total_battery_energy

    # ------------------------------------------------------------------ reports
    def verdict(self) -> str:
        """One line about the arrival, in capitals when the plan fails under exact dynamics;
        it states the deadline and the on-time tolerance :data:`ARRIVAL_TOL`."""
        traj, T = self.trajectory, self.plan.trip_time
        failure = self.failure  # None exactly when the trip did not fail
        if failure is not None:
            where = "" if traj.stall_interval is None else f" in interval {traj.stall_interval}"
            return (
                f"FAILED {failure.removeprefix('failed ')}: NEVER ARRIVES under the exact "
                f"dynamics (stops{where}; deadline {T:g} s)"
            )
        lead = (
            f"(exact arrival {self.exact_arrival:.2f} s, deadline {T:g} s, tolerance "
            f"{ARRIVAL_TOL:g} s, model predicted {self.predicted_arrival:.2f} s)"
        )
        if self.lateness > ARRIVAL_TOL:
            return f"ARRIVES {self.lateness:.1f} s LATE {lead}"
        if self.lateness < -ARRIVAL_TOL:
            if self.plan.deadline == "equal":
                return f"ARRIVES {-self.lateness:.1f} s EARLY (deadline t_N = T_max) {lead}"
            return f"arrives {-self.lateness:.1f} s early, within the deadline {lead}"
        return f"arrives on time {lead}"

    def summary(self) -> str:
        """Verdict, speed, time and energy comparison in a few lines; a failed trip shows
        :attr:`failure` where its arrival and energy would be."""
        exact, pwa, diff = self.table12()
        finite = np.isfinite(self.speed_error)
        v_err = float(np.max(np.abs(self.speed_error[finite]))) if finite.any() else math.nan
        plan_line = f"plan: {self.plan.formulation} on {self.plan.route_name}, "
        if self.failed:
            plan_line += (
                f"solver: {self.plan.status_line} for its model, but the plan FAILS under the "
                "exact dynamics"
            )
            time_line = (
                f"time: exact arrival {self.failure}; model predicted "
                f"{self.predicted_arrival:.2f} s"
            )
            energy = f"exact {self.failure}"
        else:
            plan_line += self.plan.status_line
            dt = self.model_interval_time - self.exact_interval_time
            time_line = (
                f"time: model - exact per interval from {np.min(dt):+.2f} to "
                f"{np.max(dt):+.2f} s; arrival error {self.arrival_error:+.2f} s"
            )
            energy = (
                f"exact {self.exact_energy / MJ:.3f} MJ ({_fmt(self._energy_diff_pct(), '+.2f')} %)"
            )
        lines = [
            self.verdict(),
            plan_line,
            time_line,
            f"speed (Table 12): mean sqrt(2E) {exact:.2f} m/s, mean PWA {pwa:.2f} m/s, "
            f"difference {_fmt(diff, '.2f')} %; max |model - exact| node speed "
            f"{_fmt(v_err, '.2e')} m/s",
            f"battery energy: model {self.model_energy / MJ:.3f} MJ, {energy}",
        ]
        if self.trajectory.overspeed:
            lines.append(f"OVERSPEED in intervals {list(self.trajectory.overspeed_intervals)}")
        lines += self.journey_lines()
        return "\n".join(lines)

    def journey_lines(self) -> list[str]:
        """Stops, timing points and accelerations of the replay, in the simulator's words
        (:meth:`limetime_env.simulator.Trajectory.table_lines`, without its interval table)."""
        traj = self.trajectory
        if not (traj.stops or traj.timing_points or traj.stepper is not None):
            return []
        keep = ("stop ", "timing point ", "max acceleration", "ACCELERATION LIMIT", "DECELERATION")
        return [
            line for line in traj.table_lines() if line.startswith(keep) or "more (interv" in line
        ]

    def _energy_diff_pct(self) -> float:
        if self.exact_energy == 0 or self.failed:
            return math.nan
        return 100.0 * (self.model_energy - self.exact_energy) / abs(self.exact_energy)

    def table(self) -> str:
        """Per-interval comparison table, then :meth:`summary` (``—`` after a stall)."""
        head = (
            f"{'i':>3} {'v exact':>8} {'v model':>8} {'v PWA':>7} {'dt exact':>9} "
            f"{'dt model':>9} {'batt exact MJ':>13} {'batt model MJ':>13}"
        )
        lines = [head, "-" * len(head)]
        stall = self.trajectory.stall_interval
        for i in range(self.plan.n):
            after = stall is not None and i >= stall
            batt = math.nan if after else self.exact_battery_energy[i] / MJ
            lines.append(
                f"{i:>3} {_fmt(self.exact_speed[i + 1], '>8.3f')} "
                f"{self.model_speed[i + 1]:>8.3f} {self.pwa_speed[i + 1]:>7.2f} "
                f"{_fmt(self.exact_interval_time[i], '>9.2f')} "
                f"{self.model_interval_time[i]:>9.2f} {_fmt(batt, '>13.3f')} "
                f"{self.model_battery_energy[i] / MJ:>13.3f}"
            )
        lines.append("-" * len(head))
        lines.append(self.summary())
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready totals and per-node/interval arrays: no NaN or infinity anywhere; a
        value that does not exist (the arrival and energy of a failed trip) is ``None``."""
        exact, pwa, diff = self.table12()
        return {
            "verdict": self.verdict(),
            "trip_status": self.trip_status,
            "on_time": self.on_time,
            "arrival_tol_s": ARRIVAL_TOL,
            "exact_arrival_s": _num(self.exact_arrival),
            "predicted_arrival_s": _num(self.predicted_arrival),
            "arrival_error_s": _num(self.arrival_error),
            "exact_energy_MJ": None if self.failed else _num(self.exact_energy / MJ),
            "model_energy_MJ": _num(self.model_energy / MJ),
            "table12": {
                "exact_mps": _num(exact),
                "pwa_mps": _num(pwa),
                "difference_pct": _num(diff),
            },
            "stalled": self.trajectory.stalled,
            "stall_position_m": _num(self.trajectory.stall_position),
            "overspeed": self.trajectory.overspeed,
            "exact_speeds_mps": [_num(v) for v in self.exact_speed],
            "exact_times_s": [_num(t) for t in self.exact_time],
            **self.journey_dict(),
        }

    def journey_dict(self) -> dict[str, Any]:
        """The replay's report of stops, timing points, accelerations and the train length
        whose limits it checked (the keys of :meth:`limetime_env.simulator.Trajectory.to_dict`:
        ``stops``, ``timing_points``, ``max_acceleration_mps2``, ``max_deceleration_mps2``,
        ``acceleration_violation``, ``acceleration_violations``, ``train_length_m``)."""
        d = self.trajectory.to_dict()
        keys = (
            "stops",
            "timing_points",
            "max_acceleration_mps2",
            "max_deceleration_mps2",
            "acceleration_violation",
            "acceleration_violations",
            "train_length_m",
        )
        return {k: d[k] for k in keys}


def _fmt(x: float, spec: str) -> str:
    """``x`` formatted by ``spec``, or ``—`` (same width) where it does not exist (NaN)."""
    if x is not None and math.isfinite(x):
        return format(x, spec)
    width = "".join(c for c in spec.split(".")[0] if c.isdigit())
    return format("—", f">{width}" if width else "")


def _num(x: float | None) -> float | None:
    """``x`` as a plain float, ``None`` where it does not exist (``None``, NaN, ±inf)."""
    return None if x is None or not math.isfinite(x) else float(x)


def validate(plan: Plan) -> Validation:
    """Replay ``plan`` through the exact simulator (module docstring), with the route's stops
    and timing points, the vehicle's acceleration limits and its train length (the simulator's
    default: when the vehicle has a length; off when the plan says it was made without it,
    ``extra["train_length_m"]`` null)."""
    train_length = None
    if plan.vehicle.length is not None and "train_length_m" in plan.extra:
        train_length = plan.extra["train_length_m"] is not None
    traj = simulate(
        plan.forces,
        plan.route,
        plan.vehicle,
        efficiency_map=plan.efficiency_map,
        e0=float(plan.E[0]),
        train_length=train_length,
    )
    return Validation(plan, traj)
