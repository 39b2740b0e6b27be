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
reader cannot miss.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from expert.plan import Plan
from limetime_env.constants import MJ
from limetime_env.simulator import Trajectory, simulate

ARRIVAL_TOL = 0.05
"""Arrival within this many seconds of the deadline counts as on time [s]."""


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
        (``100 (exact − PWA)/exact``; means over all N+1 nodes, standstill included)."""
        exact = float(np.mean(self.model_speed))
        pwa = float(np.mean(self.pwa_speed))
        return exact, pwa, 100.0 * (exact - pwa) / exact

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
        """Exact battery energy [J]."""
        return self.trajectory.total_battery_energy

    @property
    def model_energy(self) -> float:
        """Model battery energy [J]."""
        return self.plan.total_battery_energy

    # ------------------------------------------------------------------ reports
    def verdict(self) -> str:
        """One line about the arrival, in capitals when the plan fails under exact dynamics."""
        traj, T = self.trajectory, self.plan.trip_time
        if traj.stalled:
            return (
                f"STALLS in interval {traj.stall_interval} at {traj.stall_position:.1f} m: "
                "NEVER ARRIVES under the exact dynamics"
            )
        lead = (
            f"(exact arrival {self.exact_arrival:.2f} s, deadline {T:g} s, model predicted "
            f"{self.predicted_arrival:.2f} s)"
        )
        if self.lateness > ARRIVAL_TOL:
            return f"ARRIVES {self.lateness:.1f} s LATE {lead}"
        if self.lateness < -ARRIVAL_TOL:
            if self.plan.deadline == "equal":
                return f"ARRIVES {-self.lateness:.1f} s EARLY (deadline t_N = T_max) {lead}"
            return f"arrives {-self.lateness:.1f} s early, within the deadline {lead}"
        return f"arrives on time {lead}"

    def summary(self) -> str:
        """Verdict, speed, time and energy comparison in a few lines."""
        exact, pwa, diff = self.table12()
        v_err = np.nanmax(np.abs(self.speed_error)) if self.exact_speed.size else math.nan
        dt = self.model_interval_time - self.exact_interval_time
        lines = [
            self.verdict(),
            f"plan: {self.plan.formulation} on {self.plan.route_name}, {self.plan.status_line}",
            f"time: model - exact per interval from {np.nanmin(dt):+.2f} to {np.nanmax(dt):+.2f} s;"
            f" arrival error {self.arrival_error:+.2f} s",
            f"speed (Table 12): mean sqrt(2E) {exact:.2f} m/s, mean PWA {pwa:.2f} m/s, "
            f"difference {diff:.2f} %; max |model - exact| node speed {v_err:.2e} m/s",
            f"battery energy: model {self.model_energy / MJ:.3f} MJ, exact "
            f"{self.exact_energy / MJ:.3f} MJ ({self._energy_diff_pct():+.2f} %)",
        ]
        if self.trajectory.overspeed:
            lines.append(f"OVERSPEED in intervals {list(self.trajectory.overspeed_intervals)}")
        return "\n".join(lines)

    def _energy_diff_pct(self) -> float:
        if self.exact_energy == 0:
            return math.nan
        return 100.0 * (self.model_energy - self.exact_energy) / abs(self.exact_energy)

    def table(self) -> str:
        """Per-interval comparison table, then :meth:`summary`."""
        head = (
            f"{'i':>3} {'v exact':>8} {'v model':>8} {'v PWA':>7} {'dt exact':>9} "
            f"{'dt model':>9} {'batt exact MJ':>13} {'batt model MJ':>13}"
        )
        lines = [head, "-" * len(head)]
        for i in range(self.plan.n):
            lines.append(
                f"{i:>3} {self.exact_speed[i + 1]:>8.3f} {self.model_speed[i + 1]:>8.3f} "
                f"{self.pwa_speed[i + 1]:>7.2f} {self.exact_interval_time[i]:>9.2f} "
                f"{self.model_interval_time[i]:>9.2f} "
                f"{self.exact_battery_energy[i] / MJ:>13.3f} "
                f"{self.model_battery_energy[i] / MJ:>13.3f}"
            )
        lines.append("-" * len(head))
        lines.append(self.summary())
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready totals and per-node/interval arrays."""
        exact, pwa, diff = self.table12()
        return {
            "verdict": self.verdict(),
            "on_time": self.on_time,
            "exact_arrival_s": _num(self.exact_arrival),
            "predicted_arrival_s": self.predicted_arrival,
            "arrival_error_s": _num(self.arrival_error),
            "exact_energy_MJ": self.exact_energy / MJ,
            "model_energy_MJ": self.model_energy / MJ,
            "table12": {"exact_mps": exact, "pwa_mps": pwa, "difference_pct": diff},
            "stalled": self.trajectory.stalled,
            "overspeed": self.trajectory.overspeed,
            "exact_speeds_mps": [_num(v) for v in self.exact_speed],
            "exact_times_s": [_num(t) for t in self.exact_time],
        }


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def validate(plan: Plan) -> Validation:
    """Replay ``plan`` through the exact simulator (module docstring)."""
    traj = simulate(
        plan.forces,
        plan.route,
        plan.vehicle,
        efficiency_map=plan.efficiency_map,
        e0=float(plan.E[0]),
    )
    return Validation(plan, traj)
