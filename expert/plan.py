"""The result of an expert solve: a :class:`Plan`, with everything needed to replay it.

A plan holds, per interval, the force and what the MILP believed about it (torque, RPM from the
PWA speed, map cell, efficiency, wheel and battery energy); per node the kinetic energy, the
model speed ``√(2E)``, the PWA speed and the model time; the objective split into energy and
comfort; and the solver's account (status, proven optimality, MIP gap, times, model size). It
stores the :class:`~limetime_env.Route`, :class:`~limetime_env.Vehicle` and map themselves, so a
plan file is enough to replay it (:func:`expert.validate`).

Other formulations (e.g. an exact-time one) reuse it: ``formulation`` names the producer,
``notes`` carries free remarks and ``extra`` any JSON-ready diagnostics (cut iterations, …).

JSON (:meth:`Plan.save` / :meth:`Plan.load`): an object with ``"format": "limetime-plan/1"``,
the scalar fields, arrays as lists, ``route`` in the route file format, ``vehicle`` as its
dataclass fields, ``efficiency_map`` as its fields (or ``null``) and ``pwa`` as its tables.
A number that does not exist (NaN, ±inf, e.g. an unknown gap or bound) is ``null``, so the file
is strict JSON; :meth:`Plan.from_dict` reads ``null`` back as NaN. :meth:`Plan.save` writes
atomically (a temporary file, then a rename).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from expert.problem import Problem, SolverOptions
from expert.pwa import PwaTables
from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env import _validate as check
from limetime_env.cliutil import atomic_write_text
from limetime_env.constants import MJ

FORMAT = "limetime-plan/1"

_FLOATS = ("comfort_weight", "energy_J", "comfort_J", "objective_J", "solve_time_s", "build_time_s")
"""Scalar float fields (``null`` in JSON when not finite)."""

_ARRAYS = (
    "forces",
    "E",
    "time",
    "pwa_speed",
    "region",
    "torque",
    "rpm",
    "efficiency",
    "wheel_energy",
    "battery_energy",
)


@dataclass(frozen=True, eq=False)
class Plan:
    """A solved expert plan (module docstring). Arrays are read-only numpy arrays.

    Attributes:
        formulation: Name of the formulation that produced it.
        route: The route (deadline ``route.trip_time``).
        vehicle: The vehicle.
        efficiency_map: The map used by the model or to price the plan, or ``None``.
        pwa: The PWA time and speed tables of the model.
        deadline: ``"equal"`` (``t_N = T_max``) or ``"max"`` (``t_N ≤ T_max``).
        comfort_weight: λ [J/N] used by the solve (explicit, or the vehicle's default:
            :func:`expert.problem.default_comfort`).
        forces: Force per interval [N], (N,).
        E: Kinetic energy per unit mass at the nodes [J/kg], (N+1,).
        time: Model (PWA) time at the nodes [s], (N+1,).
        pwa_speed: PWA speed ``g(E)`` at the nodes [m/s], (N+1,).
        region: PWA region at each node, (N+1,).
        torque: Motor torque per interval [N·m], (N,).
        rpm: Model motor speed per interval (mean PWA speed of its nodes) [rpm], (N,).
        cell: ``(row, col)`` of the map per interval, (N, 2), or ``None`` without a map
            (row −1: the virtual regeneration row of a map without one).
        efficiency: Efficiency the model assigns to each interval [-], (N,).
        wheel_energy: ``u_i Δs_i`` [J], (N,).
        battery_energy: Model battery energy per interval [J], (N,) (SPEC §4).
        energy_J: The objective's energy term [J] (wheel energy for ``literature``, battery
            energy for the map formulations).
        comfort_J: ``λ Σ |u_{i+1} − u_i|`` [J].
        objective_J: The solver's objective value [J].
        energy_kind: ``"wheel"`` or ``"battery"``: what ``energy_J`` counts.
        status: ``"optimal"``, ``"time limit"``, ``"gap limit"``, … (never ``optimal`` unless
            proven).
        optimal: True only for a solve proven optimal to the default gap (1e-4).
        mip_gap: Relative MIP gap at the end (``None`` if unknown).
        solve_time_s: HiGHS run time [s], warm start included.
        build_time_s: Model building time [s].
        n_variables: Columns of the MILP.
        n_binaries: Binary columns.
        n_constraints: Rows.
        solver_options: The solver options used.
        notes: Free remarks (e.g. what was added to the thesis's formulation).
        extra: JSON-ready diagnostics of other formulations.
        lower_bound_J: Lower bound of the true problem's objective [J]
            (:mod:`expert.formulations.exact.certify`; ``None`` where no bound is known, e.g.
            general vehicles or the thesis models).
        certified_gap: ``(objective − lower bound)/lower bound`` [-], or ``None``.
    """

    formulation: str
    route: Route
    vehicle: Vehicle
    efficiency_map: EfficiencyMap | None
    pwa: PwaTables
    deadline: str
    comfort_weight: float
    forces: np.ndarray
    E: np.ndarray
    time: np.ndarray
    pwa_speed: np.ndarray
    region: np.ndarray
    torque: np.ndarray
    rpm: np.ndarray
    cell: np.ndarray | None
    efficiency: np.ndarray
    wheel_energy: np.ndarray
    battery_energy: np.ndarray
    energy_J: float
    comfort_J: float
    objective_J: float
    energy_kind: str
    status: str
    optimal: bool
    mip_gap: float | None
    solve_time_s: float
    build_time_s: float
    n_variables: int
    n_binaries: int
    n_constraints: int
    solver_options: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    lower_bound_J: float | None = None
    certified_gap: float | None = None

    def __post_init__(self) -> None:
        n = self.route.n
        for name in _ARRAYS:
            arr = np.array(getattr(self, name), dtype=int if name == "region" else float)
            want = n + 1 if name in ("E", "time", "pwa_speed", "region") else n
            if arr.shape != (want,):
                raise ValueError(f"Plan.{name} must have shape ({want},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.cell is not None:
            cell = np.array(self.cell, dtype=int)
            if cell.shape != (n, 2):
                raise ValueError(f"Plan.cell must have shape ({n}, 2), got {cell.shape}")
            cell.setflags(write=False)
            object.__setattr__(self, "cell", cell)
        if self.optimal and self.status != "optimal":
            raise ValueError(f"Plan.optimal is True but status is {self.status!r}")
        object.__setattr__(self, "notes", tuple(self.notes))

    # ------------------------------------------------------------------ views
    @property
    def n(self) -> int:
        """Number of control intervals."""
        return self.route.n

    @property
    def positions(self) -> np.ndarray:
        """Node positions [m]."""
        return self.route.positions

    @property
    def model_speed(self) -> np.ndarray:
        """``√(2E)`` at the nodes [m/s] (the thesis's "exact speed")."""
        return np.sqrt(2.0 * np.maximum(self.E, 0.0))

    @property
    def predicted_arrival(self) -> float:
        """Arrival time the model predicts [s]."""
        return float(self.time[-1])

    @property
    def trip_time(self) -> float:
        """The deadline ``T_max`` [s]."""
        return self.route.trip_time

    @property
    def route_name(self) -> str:
        """Route name."""
        return self.route.name

    @property
    def vehicle_name(self) -> str:
        """Vehicle name."""
        return self.vehicle.name

    @property
    def map_name(self) -> str | None:
        """Efficiency map name, or ``None``."""
        return None if self.efficiency_map is None else self.efficiency_map.name

    @property
    def energy_MJ(self) -> float:  # noqa: N802
        """Objective energy term [MJ]."""
        return self.energy_J / MJ

    @property
    def comfort_MJ(self) -> float:  # noqa: N802
        """Comfort term [MJ]."""
        return self.comfort_J / MJ

    @property
    def objective_MJ(self) -> float:  # noqa: N802
        """Objective [MJ] (the thesis's "Final Energy")."""
        return self.objective_J / MJ

    @property
    def lower_bound_MJ(self) -> float | None:  # noqa: N802
        """Certified lower bound of the objective [MJ], or ``None``."""
        return None if self.lower_bound_J is None else self.lower_bound_J / MJ

    @property
    def certified_gap_pct(self) -> float | None:
        """Certified gap [%], or ``None``."""
        return None if self.certified_gap is None else 100.0 * self.certified_gap

    @property
    def total_wheel_energy(self) -> float:
        """``Σ u Δs`` [J]."""
        return float(self.wheel_energy.sum())

    @property
    def total_battery_energy(self) -> float:
        """Model battery energy [J]."""
        return float(self.battery_energy.sum())

    @property
    def status_line(self) -> str:
        """One line: status, and the gap when not proven optimal."""
        if self.optimal:
            return "optimal (proven)"
        gap = "unknown" if self.mip_gap is None else f"{100 * self.mip_gap:.3g} %"
        return f"NOT PROVEN OPTIMAL: {self.status}, MIP gap {gap}"

    def table(self) -> str:
        """A per-interval text table followed by the totals."""
        head = (
            f"{'i':>3} {'s1 [m]':>8} {'u [kN]':>8} {'v1 [m/s]':>9} {'vPWA1':>7} {'t1 [s]':>8} "
            f"{'TRQ [Nm]':>9} {'RPM':>6} {'cell':>6} {'eff':>5} {'wheel MJ':>9} {'batt MJ':>8}"
        )
        lines = [head, "-" * len(head)]
        v = self.model_speed
        for i in range(self.n):
            cell = "" if self.cell is None else f"{self.cell[i, 0]},{self.cell[i, 1]}"
            lines.append(
                f"{i:>3} {self.positions[i + 1]:>8.0f} {self.forces[i] / 1e3:>8.2f} "
                f"{v[i + 1]:>9.3f} {self.pwa_speed[i + 1]:>7.2f} {self.time[i + 1]:>8.2f} "
                f"{self.torque[i]:>9.0f} {self.rpm[i]:>6.0f} {cell:>6} "
                f"{self.efficiency[i]:>5.3f} {self.wheel_energy[i] / MJ:>9.3f} "
                f"{self.battery_energy[i] / MJ:>8.3f}"
            )
        lines.append("-" * len(head))
        lines.append(self.summary())
        return "\n".join(lines)

    def summary(self) -> str:
        """A few lines: formulation, status, objective split, predicted arrival, model size."""
        return "\n".join(
            [
                f"{self.formulation} plan on {self.route_name} ({self.vehicle_name}, map "
                f"{self.map_name or 'none'}, deadline {self.deadline} {self.trip_time:g} s)",
                f"status: {self.status_line}; solve {self.solve_time_s:.3f} s",
                f"objective {self.objective_MJ:.3f} MJ = {self.energy_kind} energy "
                f"{self.energy_MJ:.3f} MJ + comfort {self.comfort_MJ:.3f} MJ "
                f"(λ = {self.comfort_weight:g} J/N)",
                f"predicted arrival (PWA time model) {self.predicted_arrival:.2f} s",
                f"model: {self.n_variables} variables ({self.n_binaries} binary), "
                f"{self.n_constraints} constraints",
            ]
        )

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """The JSON structure of the module docstring (non-finite numbers as ``None``)."""
        out: dict[str, Any] = {"format": FORMAT}
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if f.name == "route":
                out[f.name] = val.to_dict()
            elif f.name == "vehicle":
                out[f.name] = _vehicle_dict(val)
            elif f.name == "efficiency_map":
                out[f.name] = None if val is None else _map_dict(val)
            elif f.name == "pwa":
                out[f.name] = val.to_dict()
            elif isinstance(val, np.ndarray):
                out[f.name] = check.json_ready(val)
            elif f.name == "notes":
                out[f.name] = list(val)
            elif f.name in ("mip_gap", "lower_bound_J", "certified_gap"):
                out[f.name] = None if val is None or not math.isfinite(val) else float(val)
            else:
                out[f.name] = check.json_ready(val)
        return out

    def save(self, path: str | Path) -> None:
        """Write the plan as JSON, atomically (an existing file is replaced only when the new
        one is complete)."""
        atomic_write_text(Path(path), json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "plan") -> Plan:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"{source}: not a plan file (format must be {FORMAT!r})")
        names = {f.name for f in dataclasses.fields(cls)}
        optional = {"solver_options", "notes", "extra", "lower_bound_J", "certified_gap"}
        missing = sorted(names - set(data) - optional)
        if missing:
            raise ValueError(f"{source}: missing keys {missing}")
        kw = {k: data[k] for k in names if k in data}
        for name in _FLOATS:  # null: a number that did not exist
            if name in kw and kw[name] is None:
                kw[name] = math.nan
        kw["route"] = Route.from_dict(data["route"], source=f"{source}: route")
        kw["vehicle"] = _vehicle_from_dict(data["vehicle"])
        emap = data["efficiency_map"]
        kw["efficiency_map"] = None if emap is None else _map_from_dict(emap)
        kw["pwa"] = PwaTables.from_dict(data["pwa"])
        kw["notes"] = tuple(data.get("notes", ()))
        return cls(**kw)

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan JSON file."""
        return cls.from_dict(check.load_json(path), source=str(path))


def motor_point(
    forces: np.ndarray, speed: np.ndarray, vehicle: Vehicle
) -> tuple[np.ndarray, np.ndarray]:
    """Motor torque [N·m] per interval and motor speed [rpm] at the interval's mean node
    speed (SPEC §4), from the forces [N] (N,) and node speeds [m/s] (N+1,)."""
    torque = forces * vehicle.torque_per_force
    rpm = 0.5 * (speed[:-1] + speed[1:]) * vehicle.rpm_per_speed
    return torque, rpm


def assemble_plan(
    problem: Problem,
    solver: SolverOptions,
    *,
    formulation: str,
    route: Route,
    forces: np.ndarray,
    E: np.ndarray,
    time: np.ndarray,
    speed: np.ndarray,
    region: np.ndarray,
    cell: np.ndarray | None,
    efficiency: np.ndarray,
    wheel_energy: np.ndarray,
    battery_energy: np.ndarray,
    energy_J: float,
    comfort_J: float,
    objective_J: float,
    energy_kind: str,
    status: str,
    mip_gap: float | None,
    solve_time_s: float,
    build_time_s: float,
    size: tuple[int, int, int],
    notes: tuple[str, ...] = (),
    extra: dict[str, Any] | None = None,
    lower_bound_J: float | None = None,
    certified_gap: float | None = None,
) -> Plan:
    """The one assembly of a :class:`Plan` from a solved profile, for every formulation.

    The problem gives the vehicle, map, PWA tables, deadline and comfort weight; torque and RPM
    come from :func:`motor_point`; ``optimal`` is ``status == "optimal"``. ``speed`` is the
    speed the model times with at the nodes (the PWA speed, or the exact ``√(2E)``); ``size``
    is ``(variables, binaries, constraints)`` of the model.
    """
    assert problem.comfort is not None, "Problem.__post_init__ resolves comfort to a float"
    torque, rpm = motor_point(forces, speed, problem.vehicle)
    return Plan(
        formulation=formulation,
        route=route,
        vehicle=problem.vehicle,
        efficiency_map=problem.efficiency_map,
        pwa=problem.pwa,
        deadline=problem.deadline,
        comfort_weight=problem.comfort,
        forces=forces,
        E=E,
        time=time,
        pwa_speed=speed,
        region=region,
        torque=torque,
        rpm=rpm,
        cell=cell,
        efficiency=efficiency,
        wheel_energy=wheel_energy,
        battery_energy=battery_energy,
        energy_J=energy_J,
        comfort_J=comfort_J,
        objective_J=objective_J,
        energy_kind=energy_kind,
        status=status,
        optimal=status == "optimal",
        mip_gap=mip_gap,
        solve_time_s=solve_time_s,
        build_time_s=build_time_s,
        n_variables=size[0],
        n_binaries=size[1],
        n_constraints=size[2],
        solver_options=solver.to_dict(),
        notes=notes,
        extra={} if extra is None else extra,
        lower_bound_J=lower_bound_J,
        certified_gap=certified_gap,
    )


def _vehicle_dict(v: Vehicle) -> dict[str, Any]:
    d = dataclasses.asdict(v)
    d["tunnel_resistance"] = [list(p) for p in v.tunnel_resistance]
    return d


def _vehicle_from_dict(d: dict[str, Any]) -> Vehicle:
    d = dict(d)
    d["tunnel_resistance"] = tuple(tuple(p) for p in d.get("tunnel_resistance", ()))
    return Vehicle(**d)


def _map_dict(m: EfficiencyMap) -> dict[str, Any]:
    return {
        "name": m.name,
        "torque_edges": list(m.torque_edges),
        "rpm_edges": list(m.rpm_edges),
        "efficiency": [list(r) for r in m.efficiency],
        "regen_efficiency": m.regen_efficiency,
        "description": m.description,
    }


def _map_from_dict(d: dict[str, Any]) -> EfficiencyMap:
    return EfficiencyMap(
        name=d["name"],
        torque_edges=tuple(d["torque_edges"]),
        rpm_edges=tuple(d["rpm_edges"]),
        efficiency=tuple(tuple(r) for r in d["efficiency"]),
        regen_efficiency=d["regen_efficiency"],
        description=d.get("description", ""),
    )
