"""``formulation="exact"`` in the registry: dispatch, and the :class:`~expert.plan.Plan` of an
:class:`~expert.formulations.exact.closed_form.ExactResult`.

Plan fields for this formulation: ``time`` and ``E`` are the **simulator's** node times and
energies of the plan's forces (the model's node energies agree to rounding for thesis-type
vehicles, and to :data:`~expert.formulations.exact.general.MATCH_TOL` for general ones; its times
are exact, so "predicted" and exact arrival coincide); ``pwa_speed`` holds the exact speed ``√(2E)``
(no PWA is involved) and ``region`` zeros; ``battery_energy`` is the model's per-interval battery
energy, ``energy_J`` the **simulator's** total; ``extra`` holds the cut loop's account (rounds,
cuts, energy discrepancy, refinements, SLP history).

Status of thesis-type vehicles: from the certificate of :mod:`expert.formulations.exact.certify` (a
lower bound of the true problem over constant-force plans on the solved intervals; ``lower_bound_J``
and ``certified_gap`` of the plan): ``optimal`` when the certified gap ``(objective − bound)/bound``
is within the MIP gap tolerance (``mip_rel_gap``, 1e-4 by default), else ``feasible (certified gap x
%)``; ``mip_gap`` stays the map loop's gap between its own model's bound and the plan. Without a
certificate: ``gap limit`` from that gap, and with a map :data:`UNCERTIFIED` where the map model
alone is optimal (its cells are not the true battery energy, so that is no proof). General
vehicles are a fixed point of the sequential linearisation (the power envelope makes the
problem non-convex), reported as ``local optimum (sequential linearisation)`` and never as
proven optimal.

A solve cut short by ``time_limit`` (which bounds the whole solve, every cut round, MILP,
refinement and linearisation step together) is reported as ``time limit`` (``interrupted``
after an interrupt), never optimal, with ``mip_gap`` the relative gap between the plan and the
best MILP bound when one is known and ``None`` otherwise; when it stopped before any plan,
:class:`~expert.errors.NoSolutionError` says so.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from expert.blocks.exact import MJ
from expert.errors import InfeasiblePlanError, NoSolutionError, SolveStopped
from expert.formulations.exact.certify import certified_status, certify_result
from expert.formulations.exact.closed_form import (
    MIN_MEAN_SPEED,
    WINDOW_MODES,
    ExactResult,
    exact_data,
    is_closed_form,
    slowest_trip_error,
    split_intervals,
)
from expert.formulations.exact.cuts import ARRIVAL_TOL
from expert.formulations.exact.discretisation import solve_mesh
from expert.formulations.exact.general import solve_general_map
from expert.formulations.exact.model import ExactLP
from expert.plan import Plan, assemble_plan
from expert.problem import Problem, SolverOptions
from expert.spec import BuiltModel, Decoded
from limetime_env import Route
from limetime_env._validate import json_ready
from limetime_env.windows import check_windows

UNCERTIFIED = "optimal for the map model (not certified)"
"""Status of a map plan whose certificate is missing (the bound model stopped or failed):
proven for the model's cells only, so not called ``optimal``."""


def _solver_kwargs(solver: SolverOptions) -> dict[str, Any]:
    return {
        "threads": solver.threads,
        "time_limit": solver.time_limit,
        "mip_rel_gap": solver.mip_rel_gap,
    }


def _flag(extra: dict[str, Any], name: str) -> bool | None:
    value = extra.get(name)
    if value is None or isinstance(value, bool | np.bool_):
        return None if value is None else bool(value)
    raise ValueError(f"{name} must be True, False or None, got {value!r}")


def journey_problem(problem: Problem) -> Problem:
    """The problem the exact model solves (module docstring of
    :mod:`expert.formulations.exact.closed_form`):

    * train length (``train_length``, default: when the vehicle has a length):
      :meth:`~limetime_env.route.Route.for_train_length`, so that the plan is made and
      replayed against the limits a train of that length must keep;
    * acceleration limits (``acceleration_limits``, default: when the vehicle has them): off
      drops ``max_acceleration``/``max_deceleration`` from the vehicle the model sees;
    * journey windows (``windows``: ``hard``, the default, or ``soft``): with ``hard`` the
      windows are first checked by :func:`limetime_env.windows.check_windows`, and a journey
      whose windows cannot all be met is refused with the conflicts it names;
    * an interval with both ends at rest (next to a stop) is cut in two (a constant force
      cannot leave and reach standstill in one interval).
    """
    extra = problem.extra
    route, vehicle = problem.route, problem.vehicle
    train = _flag(extra, "train_length")
    if train and vehicle.length is None:
        raise ValueError(
            f"train_length=True needs a vehicle with a length; vehicle {vehicle.name!r} has none "
            "(leave train_length out, or pass False)"
        )
    if train is not False and vehicle.length is not None:
        route = route.for_train_length(vehicle.length)
    if _flag(extra, "acceleration_limits") is False:
        vehicle = vehicle.replace(max_acceleration=None, max_deceleration=None)
    windows = extra.get("windows", "hard")
    if windows not in WINDOW_MODES:
        raise ValueError(f"windows must be one of {', '.join(WINDOW_MODES)}, got {windows!r}")
    if route.has_windows and windows == "hard":
        check = check_windows(route, vehicle, train_length=False)  # route already adjusted
        if not check.feasible:
            raise InfeasiblePlanError(
                f"the journey's windows on route {route.name!r} cannot all be met by vehicle "
                f"{vehicle.name!r}: {'; '.join(check.conflicts + check.issues)}; plan with "
                "windows='soft' (--windows soft) to penalise the violations instead",
                min_time=check.minimum_trip_time,
            )
    route = split_rest_intervals(route)
    return problem.replace(route=route, vehicle=vehicle)


def split_rest_intervals(route: Route) -> Route:
    """``route`` with every control interval whose two nodes are at rest (the start at
    ``v_start = 0``, a stop, the end at ``v_end = 0``) cut into two equal halves."""
    rest = set(route.stop_nodes)
    if route.v_start == 0.0:
        rest.add(0)
    if route.v_end == 0.0:
        rest.add(route.n)
    which = [i for i in range(route.n) if i in rest and i + 1 in rest]
    return split_intervals(route, which) if which else route


def solve_exact_problem(problem: Problem, solver: SolverOptions) -> Plan:
    """The registry's solve hook: ``(Problem, SolverOptions) → Plan``.

    The route, vehicle and journey options are resolved first (:func:`journey_problem`); the
    plan's route is the route solved (with the train-length limits)."""
    original = problem
    problem = journey_problem(problem)
    extra = dict(problem.extra)
    tol = float(extra.get("arrival_tol", ARRIVAL_TOL))
    length = extra.get("max_interval_length")
    mesh_tol = extra.get("discretisation_tol")
    common: dict[str, Any] = {
        "comfort": problem.comfort,
        "deadline": problem.deadline,
        "arrival_tol": tol,
    }
    if problem.route.has_windows:
        common["windows"] = extra.get("windows", "hard")
        if extra.get("window_weight") is not None:
            common["window_weight"] = float(extra["window_weight"])
    kw = _solver_kwargs(solver)
    t0 = time.perf_counter()
    too_slow = slowest_trip_error(problem.route)
    if too_slow is not None:
        raise InfeasiblePlanError(str(too_slow), max_time=problem.route.length / MIN_MEAN_SPEED)
    try:
        if is_closed_form(problem.vehicle):
            res = solve_mesh(  # the mesh: max_interval_length (formulations.exact.discretisation)
                problem.route,
                problem.vehicle,
                problem.efficiency_map,
                length,
                tol_pct=mesh_tol,
                **common,
                **kw,
            )
            limit = solver.time_limit
            left = None if limit is None else limit - (time.perf_counter() - t0)
            res = certify_result(
                res,
                problem.vehicle,
                problem.efficiency_map,
                arrival_tol=tol,
                threads=solver.threads,
                time_limit=left,
            )
        else:
            kw.pop("mip_rel_gap")
            if problem.efficiency_map is not None:  # map cells in the linearisation
                if mesh_tol is not None:
                    raise ValueError(
                        f"discretisation_tol {mesh_tol!r}: with an efficiency map the mesh "
                        "is refined at regime changes, not to an estimate (no estimate with "
                        "a map); drop --discretisation-tol or the map"
                    )
                res = solve_general_map(
                    problem.route, problem.vehicle, problem.efficiency_map, length, **common, **kw
                )
            else:
                res = solve_mesh(
                    problem.route, problem.vehicle, None, length, tol_pct=mesh_tol, **common, **kw
                )
    except SolveStopped as stop:
        raise NoSolutionError(_no_plan_message(problem, solver, stop)) from None
    # the plan carries the vehicle as given (its limits are what the replay reports against)
    return to_plan(res, problem.replace(vehicle=original.vehicle), solver, time.perf_counter() - t0)


def _no_plan_message(problem: Problem, solver: SolverOptions, stop: SolveStopped) -> str:
    where = f"formulation 'exact' found no feasible plan for route {problem.route.name!r}"
    if stop.status == "interrupted":
        return f"{where}: the solve was interrupted before the first plan"
    limit = solver.time_limit
    assert limit is not None, "only a time limit stops a solve without an interrupt"
    return (
        f"{where} within the time limit {limit:g} s (time_limit, --solver-time-limit on the "
        f"command line); it bounds the whole solve: give at least {max(10 * limit, 1.0):g} s, "
        "or no limit"
    )


def journey_extra(res: ExactResult, problem: Problem) -> dict[str, Any]:
    """The plan's account of the real-line options: the train length whose limits were used
    (``train_length_m``, ``None`` for the route's own), whether acceleration limits were
    constraints, and on a route with a journey the window mode, the soft penalty and each
    window bound against the **replay**'s time (``window_violations``)."""
    veh, extra = problem.vehicle, problem.extra
    has_limits = veh.max_acceleration is not None or veh.max_deceleration is not None
    out: dict[str, Any] = {
        "train_length_m": res.route.metadata.get("train_length_m"),
        "acceleration_limits": has_limits and extra.get("acceleration_limits") is not False,
    }
    data = res.data
    if not res.route.has_windows or data is None:
        return out
    traj = res.trajectory
    departures = np.full(len(data.stops), math.nan)
    for k, visit in enumerate(traj.stops):
        departures[k] = visit.departure
    times = data.bound_times(np.asarray(traj.t, dtype=float), departures)
    out["windows"] = "soft" if data.soft_windows else "hard"
    out["window_penalty_MJ"] = res.solution.penalty / MJ
    out["window_bounds"] = [
        {
            "label": b.label,
            "position_m": b.position,
            "bound": "earliest" if b.lower else "latest",
            "bound_s": b.value,
            "time_s": float(x),
            "violation_s": max(0.0, b.excess(float(x))),
        }
        for b, x in zip(data.bounds, times, strict=True)
    ]
    return out


def to_plan(res: ExactResult, problem: Problem, solver: SolverOptions, seconds: float) -> Plan:
    """The :class:`~expert.plan.Plan` of an exact result (module docstring for the fields)."""
    route, veh = res.route, problem.vehicle
    traj = res.trajectory
    u = np.asarray(res.solution.u, dtype=float)
    E = np.asarray(traj.E, dtype=float)
    speed = np.sqrt(2.0 * np.maximum(E, 0.0))
    wheel = u * np.asarray(route.lengths)
    cell = None
    if res.solution.cells is not None:
        cell = np.array(res.solution.cells, dtype=int)
        batt = np.asarray(res.solution.battery, dtype=float)
        safe = np.where(batt == 0, 1.0, batt)
        eff = np.where(
            wheel > 0, wheel / safe, np.where(wheel < 0, batt / np.where(wheel == 0, 1, wheel), 1.0)
        )
    else:
        eff = np.where(u >= 0, veh.traction_efficiency, veh.regen_efficiency)
    model_batt = np.asarray(res.solution.battery, dtype=float)
    late = traj.arrival_time - route.trip_time
    status = res.solution.status
    gap: float | None = 0.0
    if cell is not None:  # the certificate: MILP bound (cut model) against the plan
        gap = max(float(res.solution.mip_gap), float(res.notes.get("bound_gap", 0.0)))
        if status == "optimal" and gap > 1e-4 * (1 + 1e-9):
            status = "gap limit"
    cert = res.notes.get("certificate")
    if cert is not None and status in ("optimal", "gap limit"):  # the truth's certificate
        status = certified_status(cert["certified_gap_pct"] / 100.0, solver.mip_rel_gap)
    elif cell is not None and status == "optimal":  # the map model's optimum, not the truth's
        status = UNCERTIFIED
    if "slp" in res.notes:  # general vehicles: a fixed point of the linearisation
        status = "local optimum (sequential linearisation)"
    if "stopped" in res.notes:  # cut short (time limit, interrupt): never optimal
        status = str(res.notes["stopped"])
        gap = res.notes.get("stopped_gap")
        if gap is not None and not math.isfinite(gap):
            gap = None
    tol = problem.extra.get("arrival_tol", ARRIVAL_TOL)
    notes = [
        "exact interval times by tangent cuts; arrival checked by the simulator "
        f"({late:+.3f} s against the deadline, tolerance {tol} s)",
        f"model vs simulator battery energy: {100 * res.discrepancy:.3f} % "
        f"({res.model_energy / 1e6:.3f} vs {res.energy / 1e6:.3f} MJ)",
    ]
    if route.n != problem.route.n:
        notes.append(
            f"solved on {route.n} control intervals (route split/refined from {problem.route.n})"
        )
    mesh = res.notes.get("discretisation")
    if isinstance(mesh, dict) and mesh.get("error_pct") is not None:
        notes.append(
            f"discretisation ({mesh['mesh']}, {route.n} intervals): energy estimated "
            f"{mesh['error_pct']:.3f} % above the converged one"
        )
    extra = {
        "rounds": res.rounds,
        "n_cuts": res.n_cuts,
        "exact_arrival_s": traj.arrival_time,
        "exact_energy_J": res.energy,
        "model_energy_J": res.model_energy,
        "energy_discrepancy": res.discrepancy,
        **{k: v for k, v in res.notes.items() if k != "energy_discrepancy"},
        **journey_extra(res, problem),
    }
    return assemble_plan(
        problem,
        solver,
        formulation="exact",
        route=route,
        forces=u,
        E=E,
        time=np.asarray(traj.t, dtype=float),
        speed=speed,
        region=np.zeros(route.n + 1, dtype=int),
        cell=cell,
        efficiency=eff,
        wheel_energy=wheel,
        battery_energy=model_batt,
        energy_J=res.energy,
        comfort_J=res.solution.comfort,
        objective_J=res.energy + res.solution.comfort,
        energy_kind="battery",
        status=status,
        mip_gap=gap,
        lower_bound_J=None if cert is None else cert["lower_bound_MJ"] * 1e6,
        certified_gap=None if cert is None else cert["certified_gap_pct"] / 100.0,
        solve_time_s=seconds,
        build_time_s=0.0,
        size=res.model_size,
        notes=tuple(notes),
        extra=json_ready(extra),
    )


def build_exact(problem: Problem) -> BuiltModel:
    """The exact model before any cut (for inspection, e.g. ``writeModel``); solving goes
    through :func:`solve_exact_problem`, which adds the cuts in a loop."""
    assert problem.comfort is not None, "Problem.__post_init__ resolves comfort to a float"
    data = exact_data(
        problem.route, problem.vehicle, comfort=problem.comfort, deadline=problem.deadline
    )
    lp = ExactLP(data)

    def decode(x: np.ndarray) -> Decoded:
        E = np.asarray(x)[lp.var["E"]]
        t = np.r_[0.0, np.cumsum(np.asarray(x)[lp.var["t"]])]
        return Decoded(
            u=np.asarray(x)[lp.var["u"]] * 1e3, E=E, t=t, region=np.zeros(E.size, dtype=int)
        )

    return BuiltModel(model=lp.model, decode=decode, energy="battery")
