"""Solving: build a registered formulation, run HiGHS, and return a :class:`~expert.plan.Plan`.

:func:`solve` is the public entry point. Building (:mod:`expert.formulations`) never solves;
:func:`run_highs` applies the solver options and runs HiGHS once; :func:`assemble_plan` turns the
decoded solution into a plan. An infeasible instance raises
:class:`~expert.errors.InfeasiblePlanError`, whose message states the route's minimum running
time under the same time model (a min-time solve) when the deadline is the reason, or the
conflicting constraints from HiGHS's irreducible infeasible subset otherwise.

A plan that stands still (kinetic energy 0 at both nodes of an interval, which the PWA time
model counts as moving at its lowest speed ``g(0)``) is never returned: under the exact
dynamics such a train never arrives. It is the model's answer only when the deadline is at or
beyond the longest running time the PWA model can represent (``deadline="max"`` with a very
late deadline), and :func:`standstill_error` says so with that time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import highspy
import numpy as np

from expert.cells import cell_table
from expert.errors import InfeasiblePlanError, NoSolutionError
from expert.formulations.literature import build_weighted_literature
from expert.milp import highs
from expert.milp.highs import configure, iis_names
from expert.milp.model import MilpModel
from expert.plan import Plan, motor_point
from expert.plan import assemble_plan as assemble
from expert.problem import OPTIMALITY_GAP, Problem, SolverOptions, make_problem
from expert.registry import BuiltModel, Formulation, get_formulation
from limetime_env import EfficiencyMap, Route, Vehicle

TIME_TOL = 1e-6
"""Relative tolerance when comparing a deadline with the minimum/maximum running time."""

STANDSTILL_E = 1e-9
"""Kinetic energy per unit mass [J/kg] at or below which a node counts as standing still."""


@dataclass
class HighsRun:
    """Outcome of one HiGHS run.

    Attributes:
        status: Our status string (``optimal``, ``gap limit``, ``time limit``, ``infeasible``…).
        highs_status: HiGHS's model status, as HiGHS spells it.
        x: Column values, or ``None`` without a feasible solution.
        objective: Objective value [J] (NaN without a solution).
        mip_gap: Relative MIP gap (``None`` if unknown).
        run_time: HiGHS run time [s] (with a warm start: including it).
        highs: The solver object (kept for the IIS of an infeasible model).
    """

    status: str
    highs_status: str
    x: np.ndarray | None
    objective: float
    mip_gap: float | None
    run_time: float
    highs: highspy.Highs

    def row_values(self, model: MilpModel, block: str) -> np.ndarray:
        """Activities of the rows of constraint block ``block`` (HiGHS ``constrValue``)."""
        rows = model.row_blocks[block].rows
        return np.asarray(self.highs.constrValue(rows), dtype=float).reshape(-1)


def run_highs(
    model: MilpModel,
    solver: SolverOptions,
    *,
    start: np.ndarray | None = None,
    fix: tuple[np.ndarray, np.ndarray] | None = None,
) -> HighsRun:
    """Hand ``model`` to HiGHS with ``solver``'s options and
    :data:`~expert.milp.highs.HIGHS_TUNING`, run once (:func:`expert.milp.highs.run`).

    Args:
        model: The built model.
        solver: Solver controls.
        start: A full solution vector to start from (MIP start), or ``None``.
        fix: ``(columns, values)`` to fix before solving, or ``None``.
    """
    h = model.to_highs()
    if fix is not None:
        cols, vals = np.asarray(fix[0], dtype=np.int32), np.asarray(fix[1], dtype=float)
        h.changeColsBounds(cols.size, cols, vals, vals)
    if start is not None:
        h.setSolution(start.size, np.arange(start.size, dtype=np.int32), np.asarray(start, float))
    configure(
        h,
        tuning=True,
        mip_rel_gap=solver.mip_rel_gap,
        time_limit=solver.time_limit,
        threads=solver.threads,
        random_seed=solver.random_seed,
        log_file=solver.log_file,
        output_flag=solver.output_flag,
    )
    ms = highs.run(h)
    info = h.getInfo()
    has_x = highs.has_point(h)
    gap: float | None = float(info.mip_gap) if model.n_binaries else 0.0
    if gap is not None and not math.isfinite(gap):
        gap = None
    status = highs.mip_status_word(ms, gap, OPTIMALITY_GAP)
    x = np.array(h.getSolution().col_value) if has_x else None
    obj = float(info.objective_function_value) if has_x else math.nan
    return HighsRun(status, h.modelStatusToString(ms), x, obj, gap, float(h.getRunTime()), h)


# ---------------------------------------------------------------------------- entry point
def solve(
    route: Route | str | Path,
    vehicle: Vehicle | str | None = None,
    efficiency_map: EfficiencyMap | str | Path | None = None,
    formulation: str = "literature",
    **options: Any,
) -> Plan:
    """Solve an energy-optimal driving plan with a registered MILP formulation.

    Args:
        route: A :class:`~limetime_env.Route`, a preset name (``"thesis-1"``), a JSON path or
            ``"ttobench:<id>"``.
        vehicle: A :class:`~limetime_env.Vehicle` or preset name; default ``"thesis"``.
        efficiency_map: A map or preset/CSV (``"thesis-table9"``); required by the map
            formulations, optional for ``literature`` (then used to price the plan only).
        formulation: A name in :data:`expert.FORMULATIONS` (``literature``,
            ``limetime-literal``, ``limetime``, …).
        **options: ``deadline`` (``"equal"`` as the thesis, or ``"max"``), ``comfort`` (λ,
            default :func:`~expert.problem.default_comfort`: 500 for the thesis vehicle, 0
            otherwise), ``pwa_regions`` (``None``: Tables 7/8; an int n: least-squares tables
            with n regions; or :class:`~expert.pwa.PwaTables`), ``valid_cuts`` (default True),
            ``trip_time`` [s], ``v0`` / ``v_end`` [m/s] (override the route's), and the solver
            controls ``time_limit`` [s], ``mip_rel_gap``, ``threads``, ``random_seed``,
            ``log_file``, ``output_flag``; plus the options a formulation registers.

    Returns:
        The :class:`~expert.plan.Plan`. ``plan.optimal`` is True only for a proven optimum;
        a time- or gap-limited plan carries its status and gap.

    Raises:
        InfeasiblePlanError: No plan meets the constraints (the message says why).
        NoSolutionError: The solver stopped before finding a feasible plan.
        ValueError: Unknown formulation or option, invalid inputs.
    """
    spec = get_formulation(formulation)
    problem, solver = make_problem(
        route, vehicle, efficiency_map, extra_names=spec.options, **options
    )
    if spec.needs_map and problem.efficiency_map is None:
        raise ValueError(
            f"formulation {spec.name!r} needs an efficiency map: pass efficiency_map= "
            "(e.g. 'thesis-table9', or --map on the command line)"
        )
    if spec.solve is not None:
        return spec.solve(problem, solver)
    return solve_problem(spec, problem, solver)


def build(
    route: Route | str | Path,
    vehicle: Vehicle | str | None = None,
    efficiency_map: EfficiencyMap | str | Path | None = None,
    formulation: str = "literature",
    **options: Any,
) -> BuiltModel:
    """Build (never solve) a formulation, e.g. to inspect it as an LP file::

        expert.build("thesis-1").model.to_highs().writeModel("plan.lp")

    Arguments as :func:`solve`; solver options are accepted and ignored.
    """
    spec = get_formulation(formulation)
    problem, _ = make_problem(route, vehicle, efficiency_map, extra_names=spec.options, **options)
    if spec.needs_map and problem.efficiency_map is None:
        raise ValueError(f"formulation {spec.name!r} needs an efficiency map: pass efficiency_map=")
    return spec.build(problem)


def solve_problem(spec: Formulation, problem: Problem, solver: SolverOptions) -> Plan:
    """Build ``spec`` for ``problem``, solve once and assemble the plan (or raise)."""
    t0 = time.perf_counter()
    built = spec.build(problem)
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    start = warm_start(problem, built, solver) if solver.warm_start else None
    warm_s = time.perf_counter() - t1
    main = solver
    if solver.time_limit is not None:  # the warm start counts against the limit
        main = replace(solver, time_limit=max(solver.time_limit - warm_s, 0.01))
    run = run_highs(built.model, main, start=start)
    run.run_time += warm_s
    if run.status in ("infeasible", "infeasible or unbounded"):
        raise diagnose_infeasible(spec, problem, solver, built.model, run)
    if run.x is None:
        limit = f" within the time limit {solver.time_limit:g} s" if solver.time_limit else ""
        raise NoSolutionError(
            f"HiGHS found no feasible {spec.name} plan for route {problem.route.name!r}{limit} "
            f"(status: {run.status}); raise time_limit or relax the problem"
        )
    still = standstill_intervals(built.decode(run.x).E)
    if still.size:
        raise standstill_error(spec, problem, solver, int(still[0]))
    return assemble_plan(spec.name, problem, built, run, build_s, solver)


def standstill_intervals(E: np.ndarray) -> np.ndarray:
    """Intervals whose two nodes both stand still (``E ≤`` :data:`STANDSTILL_E`)."""
    rest = np.asarray(E, dtype=float) <= STANDSTILL_E
    return np.flatnonzero(rest[:-1] & rest[1:])


def standstill_error(
    spec: Formulation, problem: Problem, solver: SolverOptions, interval: int
) -> InfeasiblePlanError:
    """The error for a plan that stands still from ``interval`` on: the deadline and the
    longest running time the PWA time model can represent on the route."""
    bounds = spec.time_bounds or time_bounds
    try:
        t_min, t_max = bounds(problem.replace(deadline="equal"), solver)
    except InfeasiblePlanError as err:
        return err
    T, name = problem.trip_time, problem.route.name
    g0 = float(problem.pwa.speed(np.zeros(1), np.zeros(1, dtype=int))[0])
    at = float(problem.route.positions[interval])
    longest = "unknown" if t_max is None else f"{t_max:.2f} s"
    return InfeasiblePlanError(
        f"deadline {T:g} s (deadline={problem.deadline!r}): the {spec.name} plan of route "
        f"{name!r} stands still from {at:.0f} m on (kinetic energy 0 at consecutive nodes, "
        f"which the {problem.pwa.name} PWA time model counts as moving at {g0:.2f} m/s) and "
        f"would never arrive; that model can represent running times of at most {longest} on "
        "this route, and only a deadline below it gives a moving plan: choose a trip time "
        f"below {longest} (formulation 'exact' times slower trips exactly)",
        min_time=t_min,
        max_time=t_max,
    )


WARM_START_ROUNDS = 2
"""Re-weighting rounds of the warm-start heuristic."""


def warm_start(problem: Problem, built: BuiltModel, solver: SolverOptions) -> np.ndarray | None:
    """A good feasible start for a battery-energy formulation (a heuristic; ``None`` if none).

    1. Solve the literature model; complete ``built`` with its forces fixed (regions, cells and
       the rest follow), which is feasible because every torque and RPM lies in some cell.
    2. :data:`WARM_START_ROUNDS` times: read each interval's efficiency factors from the
       current cells, solve the literature model with that fixed battery pricing
       (:func:`expert.formulations.literature.build_weighted_literature`), complete ``built`` with
       the new forces fixed, keep the better plan.

    The heuristic plan is close to the optimum on the thesis routes, so
    even a time-limited solve has a good plan and the branch and bound prunes early.
    """
    if built.energy != "battery" or problem.objective != "energy" or built.cells is None:
        return None
    quick = SolverOptions(threads=solver.threads, time_limit=solver.time_limit, warm_start=False)
    u_col = built.model.variables["u"]
    lit = get_formulation("literature").build(problem)
    first = run_highs(lit.model, quick)
    if first.x is None:
        return None
    best = run_highs(built.model, quick, fix=(u_col, first.x[lit.model.variables["u"]]))
    if best.x is None:
        return None
    cells = built.cells
    regen_rows = np.flatnonzero(cells.regen)
    first_traction = int(np.flatnonzero(~cells.regen)[0])
    for _ in range(WARM_START_ROUNDS):
        d = built.decode(best.x)
        assert d.cell is not None, "a model with cells decodes the chosen cell"
        rows, cols = d.cell[:, 0], d.cell[:, 1]
        k_plus = cells.factor[np.where(cells.regen[rows], first_traction, rows), cols]
        k_minus = cells.factor[regen_rows[0], cols] if regen_rows.size else np.zeros(problem.n)
        weighted = build_weighted_literature(problem, k_plus, np.minimum(k_minus, 1.0))
        step = run_highs(weighted.model, quick)
        if step.x is None:
            break
        cand = run_highs(built.model, quick, fix=(u_col, step.x[weighted.model.variables["u"]]))
        if cand.x is None or cand.objective >= best.objective * (1 - 1e-9):
            break
        best = cand
    return best.x


# ---------------------------------------------------------------------------- plan assembly
def assemble_plan(
    name: str,
    problem: Problem,
    built: BuiltModel,
    run: HighsRun,
    build_s: float,
    solver: SolverOptions,
    notes: tuple[str, ...] = (),
) -> Plan:
    """The :class:`Plan` of a solved model: decode, price each interval (SPEC §4), then
    :func:`expert.plan.assemble_plan`."""
    assert run.x is not None, "assemble_plan is called with a solved run"
    assert problem.comfort is not None, "Problem.__post_init__ resolves comfort to a float"
    d = built.decode(run.x)
    veh, route = problem.vehicle, problem.route
    E = np.maximum(d.E, 0.0)
    pwa_speed = problem.pwa.speed(E, d.region)
    torque, rpm = motor_point(d.u, pwa_speed, veh)
    wheel = d.u * np.asarray(route.lengths)
    cell = None
    if problem.efficiency_map is not None:
        cells = built.cells or cell_table(problem.efficiency_map, veh, problem.rpm_top)
        idx = d.cell
        if idx is None:  # price the plan: the cell holding the model's torque and RPM
            a = np.clip(np.searchsorted(cells.trq_hi, torque, side="left"), 0, cells.shape[0] - 1)
            b = np.clip(np.searchsorted(cells.rpm_hi, rpm, side="left"), 0, cells.shape[1] - 1)
            idx = np.stack([a, b], axis=1)
        eff = cells.efficiency[idx[:, 0], idx[:, 1]]
        battery = cells.factor[idx[:, 0], idx[:, 1]] * wheel
        cell = np.stack([cells.map_rows[idx[:, 0]], idx[:, 1]], axis=1)
    else:
        eff = np.where(d.u >= 0, veh.traction_efficiency, veh.regen_efficiency)
        battery = np.where(
            wheel >= 0, wheel / veh.traction_efficiency, wheel * veh.regen_efficiency
        )
    comfort = problem.comfort * float(np.abs(np.diff(d.u)).sum())
    energy = float(wheel.sum() if built.energy == "wheel" else battery.sum())
    model_notes = list(notes)
    if name == "limetime-literal":
        model_notes.append(
            "thesis §2.2 plus 'exactly one cell per segment' and an exact linearisation of "
            "u/eta; eq. 11 (rounding) omitted"
        )
    return assemble(
        problem,
        solver,
        formulation=name,
        route=route,
        forces=d.u,
        E=E,
        time=d.t,
        speed=pwa_speed,
        region=d.region,
        cell=cell,
        efficiency=eff,
        wheel_energy=wheel,
        battery_energy=battery,
        energy_J=energy,
        comfort_J=comfort,
        objective_J=run.objective,
        energy_kind=built.energy,
        status=run.status,
        mip_gap=run.mip_gap,
        solve_time_s=run.run_time,
        build_time_s=build_s,
        size=(built.model.n_cols, built.model.n_binaries, built.model.n_rows),
        notes=tuple(model_notes),
    )


# ---------------------------------------------------------------------------- infeasibility
def time_bounds(problem: Problem, solver: SolverOptions) -> tuple[float, float | None]:
    """Minimum and (for ``deadline="equal"``) maximum running time under the literature time
    model — the same dynamics, PWA time, limits and boundary speeds as every thesis
    formulation (map cells never restrict force or speed: every torque and RPM lies in one).

    Raises:
        InfeasiblePlanError: Even without a deadline no trajectory exists (with the IIS).
    """
    spec = get_formulation("literature")
    quick = SolverOptions(mip_rel_gap=1e-6, threads=solver.threads, time_limit=solver.time_limit)
    out: list[float | None] = []
    for objective in ("min_time", "max_time"):
        if objective == "max_time" and problem.deadline != "equal":
            out.append(None)
            continue
        built = spec.build(problem.replace(objective=objective))
        run = run_highs(built.model, quick)
        if run.x is None:
            conflict = iis_names(run.highs, built.model)
            raise InfeasiblePlanError(
                f"route {problem.route.name!r} has no feasible trajectory even without a "
                f"deadline (vehicle {problem.vehicle.name!r}, v0 = {problem.route.v_start:g} "
                f"m/s, v_end = {problem.route.v_end:g} m/s); conflicting constraints: "
                f"{', '.join(conflict) or 'unknown'}",
                conflict=conflict,
            )
        out.append(float(run.x[built.model.variables["t"][-1]]))
    t_min = out[0]
    assert t_min is not None, "the minimum running time is always solved for"
    return t_min, out[1]


def diagnose_infeasible(
    spec: Formulation,
    problem: Problem,
    solver: SolverOptions,
    model: MilpModel,
    run: HighsRun,
) -> InfeasiblePlanError:
    """The :class:`InfeasiblePlanError` explaining why ``problem`` has no plan."""
    bounds = spec.time_bounds or time_bounds
    try:
        t_min, t_max = bounds(problem, solver)
    except InfeasiblePlanError as err:
        return err
    T, name = problem.trip_time, problem.route.name
    model_name = f"the {problem.pwa.name} PWA time model"
    if T < t_min * (1 - TIME_TOL):
        return InfeasiblePlanError(
            f"deadline {T:g} s is below the minimum running time {t_min:.2f} s of route "
            f"{name!r} under {model_name} (same dynamics and limits, {spec.name} "
            f"formulation); choose a trip time of at least {math.ceil(t_min * 100) / 100:.2f} s",
            min_time=t_min,
            max_time=t_max,
        )
    if t_max is not None and T > t_max * (1 + TIME_TOL):
        return InfeasiblePlanError(
            f"deadline {T:g} s is above the longest running time {t_max:.2f} s that "
            f"{model_name} can represent on route {name!r} with t_N = T_max "
            "(deadline='equal'; with deadline='max' its slowest plan stands still); use a trip "
            "time of at most "
            f"{math.floor(t_max * 100) / 100:.2f} s",
            min_time=t_min,
            max_time=t_max,
        )
    conflict = iis_names(run.highs, model)
    return InfeasiblePlanError(
        f"the {spec.name} model of route {name!r} is infeasible although the deadline {T:g} s "
        f"lies within the feasible running times [{t_min:.2f}, "
        f"{'∞' if t_max is None else f'{t_max:.2f}'}] s; conflicting constraints (HiGHS IIS): "
        f"{', '.join(conflict) or 'not identified'}",
        min_time=t_min,
        max_time=t_max,
        conflict=conflict,
    )
