"""``formulation="exact"`` in the registry: dispatch, and the :class:`~expert.plan.Plan` of an
:class:`~expert.exact.ExactResult`.

Plan fields for this formulation: ``time`` and ``E`` are the **simulator's** node times and
energies of the plan's forces (the model's node energies agree to rounding for thesis-type
vehicles, and to :data:`~expert.exact_general.MATCH_TOL` for general ones; its times are exact,
so "predicted" and exact arrival coincide); ``pwa_speed`` holds the exact speed ``√(2E)`` (no
PWA is involved) and ``region`` zeros; ``battery_energy`` is the model's per-interval battery
energy, ``energy_J`` the **simulator's** total; ``extra`` holds the cut loop's account
(rounds, cuts, energy discrepancy, refinements, SLP history).

Status: ``optimal`` for thesis-type vehicles (a convex LP solved to the cut tolerance, or, with a
map, a MILP bound within 1e-4 of the plan: ``mip_gap`` is that certificate); ``gap limit`` when
the map loop stopped above 1e-4; general vehicles are a fixed point of the sequential
linearisation (the power envelope makes the problem non-convex), reported as ``local optimum
(sequential linearisation)`` and never as proven optimal.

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

from expert.errors import InfeasiblePlanError, NoSolutionError, SolveStopped
from expert.exact import (
    MIN_MEAN_SPEED,
    ExactResult,
    exact_data,
    is_closed_form,
    slowest_trip_error,
    solve_thesis_type,
)
from expert.exact_cuts import ARRIVAL_TOL
from expert.exact_general import solve_general, solve_general_refined
from expert.exact_model import ExactLP
from expert.plan import Plan, assemble_plan
from expert.problem import Problem, SolverOptions
from expert.spec import BuiltModel, Decoded
from limetime_env._validate import json_ready


def _solver_kwargs(solver: SolverOptions) -> dict[str, Any]:
    return {
        "threads": solver.threads,
        "time_limit": solver.time_limit,
        "mip_rel_gap": solver.mip_rel_gap,
    }


def solve_exact_problem(problem: Problem, solver: SolverOptions) -> Plan:
    """The registry's solve hook: ``(Problem, SolverOptions) → Plan``."""
    extra = dict(problem.extra)
    tol = float(extra.get("arrival_tol", ARRIVAL_TOL))
    length = extra.get("max_interval_length")
    common: dict[str, Any] = {
        "comfort": problem.comfort,
        "deadline": problem.deadline,
        "arrival_tol": tol,
    }
    kw = _solver_kwargs(solver)
    t0 = time.perf_counter()
    too_slow = slowest_trip_error(problem.route)
    if too_slow is not None:
        raise InfeasiblePlanError(str(too_slow), max_time=problem.route.length / MIN_MEAN_SPEED)
    try:
        if is_closed_form(problem.vehicle):
            res = solve_thesis_type(
                problem.route,
                problem.vehicle,
                problem.efficiency_map,
                max_interval_length=length,
                **common,
                **kw,
            )
        else:
            if problem.efficiency_map is not None:
                raise ValueError(
                    f"formulation 'exact' for vehicle {problem.vehicle.name!r} (r1 or power "
                    "limits) supports constant efficiencies only; drop the efficiency map"
                )
            kw.pop("mip_rel_gap")
            if length is not None:
                res = solve_general(
                    problem.route.split(float(length)), problem.vehicle, **common, **kw
                )
            else:
                res = solve_general_refined(problem.route, problem.vehicle, **common, **kw)
    except SolveStopped as stop:
        raise NoSolutionError(_no_plan_message(problem, solver, stop)) from None
    return to_plan(res, problem, solver, time.perf_counter() - t0)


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
    extra = {
        "rounds": res.rounds,
        "n_cuts": res.n_cuts,
        "exact_arrival_s": traj.arrival_time,
        "exact_energy_J": res.energy,
        "model_energy_J": res.model_energy,
        "energy_discrepancy": res.discrepancy,
        **{k: v for k, v in res.notes.items() if k != "energy_discrepancy"},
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
