"""Exact plans for general vehicles: sequential linearisation with defect correction.

For Davis ``r1 ≠ 0``, power limits ``u ≤ P/v``, curves and tunnels there is no closed form
(SPEC §3). The exact formulation is applied to a *linear surrogate* of every interval and the
surrogate is corrected from the simulator until both agree on the plan:

1. Surrogate of interval i (thesis-type, so ``T_i`` stays convex and the force affine in the
   node energies): ``mρ dE/ds = u − c0'_i − 2 c2' E`` with the tangent of the linear resistance
   at the route's mean speed ``v̄``, ``c1 v ≈ c1 v̄/2 + (c1/v̄) E``, so ``c2' = c2_i + c1/(2 v̄)``
   (kept fixed over the iterations: the cuts of ``T_i`` stay valid and HiGHS stays warm; with
   ``fixed_eta=False``, also the fallback when that does not converge, it is re-taken at each
   interval's own speed: energies within 1e-5 on the parity instance, twice the time), and
   ``c0'_i`` chosen so that the surrogate joins the simulator's node energies of the current
   plan exactly (defect correction of the force);
   the interval time gets the offset ``δt_i = t_i^sim − T'_i(E_i^sim, E_{i+1}^sim)``. Where the
   replay stalls (typically braking to a stop), the intervals from there on are fitted at the
   plan's own node energies instead: the true constant force joining them (a safeguarded
   Newton solve on the simulator's step) gives ``c0'_i`` and its time ``δt_i``.
2. Power envelope: ``u_i ≤ P/√(2E)`` at both nodes (E monotone, so at every point) as the
   tangent restriction of :meth:`~expert.formulations.exact.model.ExactLP.set_power_tangents` at the
   current node energies where traction (regeneration) is active, and at the node's speed limit
   elsewhere; each tangent lies below the convex ``P/√(2E)``, so the plan of the surrogate always
   respects the envelope at its nodes.
3. Solve the surrogate with the exact-time cut loop; replay the forces in the simulator;
   update ``v̄, c0', δt`` and the tangents from the replay; repeat until the surrogate's node
   energies match the replay (``max |ΔE| ≤`` :data:`MATCH_TOL` J/kg), the replay meets the
   deadline within the tolerance, the envelope and the speed limits hold on the replay (node
   bounds carry a relative margin :data:`SPEED_MARGIN` against the integrator's noise), and the
   power tangents are centred on the plan (or the objective has settled; otherwise the best
   feasible replay is returned and the notes say so).

At the fixed point the surrogate is exact for the plan, so the plan is feasible under the true
dynamics and its reported energy and arrival are the simulator's.

Time limit: one :class:`~expert.formulations.exact.model.TimeBudget` is shared by all steps (and the
refinement levels of :func:`solve_general_refined`). When it runs out, the best replay found so
far that is feasible under the true dynamics is returned with ``notes["stopped"]``; without one
:class:`~expert.errors.SolveStopped` is raised.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from expert.blocks.exact import KN, ExactData
from expert.formulations.exact.closed_form import (
    ExactResult,
    build_lp,
    exact_data,
    infeasible_deadline_error,
)
from expert.formulations.exact.cuts import (
    ARRIVAL_TOL,
    InfeasibleError,
    SolveStopped,
    cut_at,
    initial_cuts,
    journey_met,
    run_cut_loop,
)
from expert.formulations.exact.mip import run_map_loop
from expert.formulations.exact.model import ExactLP, TimeBudget
from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env.constants import COMFORT_LAMBDA
from limetime_env.physics import eta as eta_of
from limetime_env.physics import interval_coefficients
from limetime_env.simulator import IntervalStepper, Trajectory, run_stepper

MATCH_TOL = 1e-3
"""Largest |surrogate − simulator| node energy [J/kg] at convergence."""

MAX_SLP_ITERATIONS = 25
"""Safety limit on linearisation steps."""

SPEED_MARGIN = 1e-5
"""Relative margin on the node energy bounds ``V²/2`` (a speed margin of 5e-6 of the limit):
the replay's node energies differ from the model's by the integrator's noise (~1e-7
relative per interval), which must not show up as overspeed."""

TANGENT_TOL = 1e-2
"""Largest move [J/kg] of a power tangent's point between the last two steps at convergence
(the envelope's linearisation must be centred on the plan, not only feasible)."""

OBJECTIVE_TOL = 1e-5
"""...or a relative objective change below this between the last two steps."""

ENVELOPE_TOL = 1e-6
"""Relative slack allowed on ``u v ≤ P`` in the replay check."""

ACTIVE_SHARE = 0.01
"""A node gets its power tangent at its current energy (at least the corner energy, where the
power limit takes over from the force limit) when an adjacent interval uses more than this share
of the force limit in traction (regeneration); otherwise at its speed limit (a loose tangent
that leaves the node's energy free)."""


def add_electric_braking(lp: ExactLP) -> None:
    """With map cells, the electric braking force as a column of the live model, so that the
    regenerative power tangents
    (:meth:`~expert.formulations.exact.model.ExactLP.set_power_tangents`) bound
    it: ``u^e_i = −Σ_k f_ik`` over the regeneration boxes ``k`` (kN, ≥ 0). It is registered as
    the model's ``u_regen`` block, the column those tangents constrain."""
    boxes = lp.cells
    assert boxes is not None, "only for a model with map cells"
    n = lp.data.n
    regen = np.flatnonzero(np.asarray(boxes.f_hi) <= 0.0)
    first = lp.h.getNumCol()
    ub = np.asarray(lp.data.regen_max, dtype=float) / KN
    lp.h.addCols(
        n,
        np.zeros(n),
        np.zeros(n),
        ub,
        0,
        np.zeros(0, np.int32),
        np.zeros(0, np.int32),
        np.zeros(0),
    )
    cols = np.arange(first, first + n)
    f = lp.var["cell_force"]
    for i in range(n):
        idx = np.r_[cols[i], f[i, regen]].astype(np.int32)
        row = lp.h.getNumRow()
        lp.h.addRow(0.0, 0.0, idx.size, idx, np.r_[1.0, np.ones(regen.size)])
        lp.h.passRowName(row, f"electric_braking({i})")
        lp.h.passColName(int(cols[i]), f"u_regen({i})")
    lp.var["u_regen"] = cols


def envelope_violation(traj: Trajectory, vehicle: Vehicle) -> float:
    """Largest relative excess of ``u v`` over the power limit on the replay (0 if none)."""
    worst = 0.0
    v_hi = np.fmax(traj.v[:-1], traj.v[1:])
    for u, v in zip(traj.forces, v_hi, strict=True):
        if u > 0 and vehicle.max_traction_power is not None:
            worst = max(worst, u * v / vehicle.max_traction_power - 1.0)
        if u < 0 and vehicle.max_regen_power is not None:
            electric = min(-u, vehicle.max_regen_force)
            worst = max(worst, electric * v / vehicle.max_regen_power - 1.0)
    return worst


def tangent_refs(
    data: ExactData, E: np.ndarray | None, u: np.ndarray | None, vehicle: Vehicle
) -> np.ndarray:
    """Node energies [J/kg] at which
    :meth:`~expert.formulations.exact.model.ExactLP.set_power_tangents` places the power-envelope
    tangents: the speed limits without a plan; with a plan ``(E, u)``, the plan's energy (at least
    the corner energy ``(P/F)²/2``) at nodes next to an interval that uses more than
    :data:`ACTIVE_SHARE` of the force limit."""
    ref = np.asarray(data.e_upper, dtype=float).copy()
    ref[0], ref[-1] = data.e_start, data.e_end
    if E is None or u is None:
        return np.maximum(ref, 1e-6)
    n = data.n
    corner_t = _corner(vehicle.max_traction_power, vehicle.max_traction_force)
    corner_r = _corner(vehicle.max_regen_power, vehicle.max_regen_force)
    for j in range(n + 1):
        for i in (j - 1, j):
            if 0 <= i < n:
                if u[i] > ACTIVE_SHARE * vehicle.max_traction_force:
                    ref[j] = min(ref[j], max(E[j], corner_t))
                elif u[i] < -ACTIVE_SHARE * vehicle.max_regen_force:
                    ref[j] = min(ref[j], max(E[j], corner_r))
    ref[0], ref[-1] = data.e_start, data.e_end
    return np.maximum(ref, 1e-6)


def _corner(power: float | None, force: float) -> float:
    """Kinetic energy of the corner speed ``P/F`` where the power limit takes over [J/kg]."""
    return math.inf if power is None else 0.5 * (power / max(force, 1e-9)) ** 2


def true_force(
    stepper: IntervalStepper,
    i: int,
    E0: float,
    E1: float,
    lo: float,
    hi: float,
    tol: float = 1e-7,
) -> tuple[float, float]:
    """The constant force that takes the true dynamics of interval ``i`` from ``E0`` exactly
    to ``E1``, and the time it takes: the simulator's root of the exact step
    (:meth:`~limetime_env.simulator.IntervalStepper.force_to`) on ``[lo, hi]``, to
    ``tol · max(E0, E1, 1)`` J/kg.

    Returns ``(u, dt)``; ``dt = nan`` when no force in ``[lo, hi]`` reaches ``E1``.
    """
    scale = max(E0, E1, 1.0)
    u = stepper.force_to(i, E0, E1, lo, hi, tol * scale)
    r = stepper.step(i, E0, u)
    if r.stalled or abs(r.E1 - E1) > 1e-4 * scale:
        return u, math.nan
    return u, r.dt


def _relinearise(
    data: ExactData,
    route: Route,
    vehicle: Vehicle,
    stepper: IntervalStepper,
    traj: Trajectory,
    E: np.ndarray,
    u: np.ndarray,
    fixed_eta: bool = False,
) -> ExactData:
    """Surrogate coefficients for the next step (step 1 of the module docstring).

    Up to a stall of the replay ``traj`` the surrogate is fitted to the replay: with its node
    energies ``E^r``, ``c0'_i = u_i − k_i (E^r_{i+1} − a_i E^r_i)`` and ``δt_i = t^r_i −
    T'_i(E^r_i, E^r_{i+1})`` (a fixed point reproduces the replay exactly). From a stall on
    (the replay stopped short), interval by interval at the plan's node energies ``E``: the
    true force ``u*_i`` joining ``E_i`` to ``E_{i+1}`` (:func:`true_force`) gives
    ``c0'_i = u*_i − k_i (E_{i+1} − a_i E_i)``.
    """
    co = interval_coefficients(route, vehicle)
    n = data.n
    Er = np.asarray(traj.E, dtype=float)
    stall = n
    if traj.stalled:
        assert traj.stall_interval is not None, "a stalled replay records its interval"
        stall = traj.stall_interval
    ref = np.where(np.arange(n + 1) <= stall, Er, E)
    ref = np.where(np.isfinite(ref), ref, E)
    v_bar = np.maximum(np.sqrt(ref[:-1] + ref[1:]), 0.5)
    c2 = np.asarray(co.c2) + co.c1 / (2.0 * v_bar)
    eta = np.asarray(data.eta) if fixed_eta else eta_of(c2, co.m_rho)
    new = replace(data, eta=eta)
    a, k = new.recursion
    c0 = np.array(data.c0, dtype=float)
    offset = np.array(data.time_offset, dtype=float)
    dts = np.diff(traj.t)
    for visit in traj.stops:  # the interval after a stop starts at the departure
        if visit.node < n:
            dts[visit.node] -= visit.dwell
    lo, hi = vehicle.u_min, vehicle.u_max
    for i in range(n):
        if i < stall:
            E0, E1, force, dt = Er[i], Er[i + 1], u[i], dts[i]
        else:
            E0, E1 = float(E[i]), float(E[i + 1])
            force, dt = true_force(stepper, i, E0, E1, lo, hi)
            if not math.isfinite(dt):
                continue
        c0[i] = force - k[i] * (E1 - a[i] * E0)
        offset[i] = dt - new.shapes[i].time(float(E0), float(E1))
    return replace(new, c0=c0, time_offset=offset)


def solve_general(
    route: Route,
    vehicle: Vehicle,
    *,
    efficiency_map: EfficiencyMap | None = None,
    comfort: float = COMFORT_LAMBDA,
    deadline: str = "max",
    arrival_tol: float = ARRIVAL_TOL,
    threads: int | None = None,
    time_limit: float | None = None,
    max_rounds: int = 400,
    max_iterations: int = MAX_SLP_ITERATIONS,
    fixed_eta: bool = True,
    budget: TimeBudget | None = None,
    windows: str = "hard",
    window_weight: float | None = None,
) -> ExactResult:
    """The exact plan of a general vehicle (module docstring); constant efficiencies only.

    ``budget``: the time budget of the whole solve (default: one of ``time_limit`` seconds).

    Raises:
        InfeasibleError: The deadline is below the minimum running time (stated), or the
            linearisation did not reach a feasible plan (the message says what failed).
        SolveStopped: The budget ran out (or HiGHS was interrupted) before a feasible plan.
    """
    t0 = time.perf_counter()
    if budget is None:
        budget = TimeBudget(time_limit)
    data = exact_data(
        route,
        vehicle,
        comfort=comfort,
        deadline=deadline,
        windows=windows,
        window_weight=window_weight,
    )
    data = replace(data, e_upper=data.e_upper * (1.0 - SPEED_MARGIN))
    stepper = IntervalStepper(route, vehicle, efficiency_map)
    points: list[tuple[int, float, float]] = []
    E_plan = u_plan = None
    history: list[dict[str, Any]] = []
    rounds = 0
    result: ExactResult | None = None
    best: ExactResult | None = None
    lp: ExactLP | None = None
    for it in range(max_iterations):
        if lp is None or not fixed_eta:
            lp = build_lp(route, vehicle, efficiency_map, data, threads=threads, budget=budget)
            if lp.cells is not None and data.regen_power is not None:
                add_electric_braking(lp)
            lp.add_exact_time_cuts(
                [cut_at(data, i, E0, E1, (i == 0, i == data.n - 1)) for i, E0, E1 in points]
            )
        else:
            lp.update_surrogate(data)
        has_power = data.traction_power is not None or data.regen_power is not None
        refs = tangent_refs(data, E_plan, u_plan, vehicle)
        if has_power:
            lp.set_power_tangents(refs)

        def model_arrival(sol: Any, d: ExactData = data) -> float:
            return d.arrival(sol.E)

        def fail(status: str, it: int = it) -> Exception:
            if status == "infeasible":
                err = infeasible_deadline_error(route, vehicle)
                if it > 0:
                    err = InfeasibleError(
                        f"{err} (or the power-envelope linearisation at step {it} is too "
                        "tight; try a later deadline)"
                    )
                return err
            return InfeasibleError(f"exact model: status {status!r}")

        if lp.cells is None:
            loop = run_cut_loop(
                lp, model_arrival, tol=0.2 * arrival_tol, max_rounds=max_rounds, on_infeasible=fail
            )
        else:  # map cells: LP relaxation, MILP, fixed cells (expert.formulations.exact.mip)
            loop, map_notes = run_map_loop(
                lp, model_arrival, tol=0.2 * arrival_tol, max_rounds=max_rounds, on_infeasible=fail
            )
        rounds += loop.rounds
        if loop.stopped and not loop.solution.has_values:
            break
        points = _active_points(lp, loop.solution, points)
        sol = loop.solution
        traj = run_stepper(stepper, np.asarray(sol.u, dtype=float), data.e_start)
        mismatch = float(np.nanmax(np.abs(traj.E - sol.E))) if not traj.stalled else math.inf
        late = traj.arrival_time - route.trip_time if not traj.stalled else math.inf
        over = envelope_violation(traj, vehicle) if not traj.stalled else math.inf
        history.append(
            {
                "step": it,
                "node_mismatch_J_per_kg": mismatch,
                "arrival_error_s": late,
                "envelope_excess": over,
                "objective_MJ": sol.objective / 1e6,
            }
        )
        ok = (
            mismatch <= MATCH_TOL and abs(late) <= arrival_tol
            if deadline == "equal"
            else mismatch <= MATCH_TOL and late <= arrival_tol
        )
        ok = ok and over <= ENVELOPE_TOL and not traj.overspeed and not traj.stalled
        journey_ok = journey_met(data, traj, sol, arrival_tol)
        ok = ok and journey_ok
        if has_power:
            moved = float(
                np.max(np.abs(tangent_refs(data, sol.E, np.asarray(sol.u), vehicle) - refs))
            )
            history[-1]["tangent_shift_J_per_kg"] = moved
            settled = len(history) > 1 and abs(
                history[-1]["objective_MJ"] - history[-2]["objective_MJ"]
            ) <= OBJECTIVE_TOL * abs(history[-1]["objective_MJ"])
            ok = ok and (moved <= TANGENT_TOL or settled)
        h = lp.h
        result = ExactResult(
            route=route,
            solution=sol,
            trajectory=traj,
            model_energy=sol.objective - sol.comfort - sol.penalty,
            solve_seconds=time.perf_counter() - t0,
            rounds=rounds,
            n_cuts=len(lp.cuts),
            model_size=(
                h.getNumCol(),
                int(lp.var["cell"].size) if "cell" in lp.var else 0,
                h.getNumRow(),
            ),
            notes={"slp": history, "converged": ok},
            data=data,
        )
        feasible = ok or (
            mismatch <= MATCH_TOL
            and (abs(late) <= arrival_tol if deadline == "equal" else late <= arrival_tol)
            and over <= ENVELOPE_TOL
            and not traj.overspeed
            and not traj.stalled
            and journey_ok
        )
        if feasible and (best is None or sol.objective < best.solution.objective):
            best = result
        if ok or loop.stopped:
            break
        E_plan, u_plan = np.asarray(sol.E), np.asarray(sol.u)
        data = _relinearise(
            data,
            route,
            vehicle,
            stepper,
            traj,
            np.asarray(sol.E),
            np.asarray(sol.u),
            fixed_eta=fixed_eta,
        )
    if budget.stopped is not None:
        # cut short: the converged plan (from a solve HiGHS stopped early), else the best
        # feasible replay; no bound is known either way
        final = result if result is not None and result.notes["converged"] else best
        if final is None:
            raise SolveStopped(budget.stopped)
        final.notes.update(stopped=budget.stopped, stopped_gap=None)
        final.notes["energy_discrepancy"] = final.discrepancy
        return final
    assert result is not None
    if not result.notes["converged"] and best is not None:
        # Feasible under the true dynamics, but the envelope's linearisation kept moving:
        # keep the best feasible replay and say so.
        result = best
        result.notes["converged"] = False
        result.notes["slp_note"] = (
            "power-envelope linearisation not settled; best feasible replay returned"
        )
    if result.notes.get("slp_note") is None and not result.notes["converged"]:
        if fixed_eta:  # retry with the surrogate re-linearised at every interval's speed
            return solve_general(
                route,
                vehicle,
                efficiency_map=efficiency_map,
                comfort=comfort,
                deadline=deadline,
                arrival_tol=arrival_tol,
                threads=threads,
                time_limit=time_limit,
                max_rounds=max_rounds,
                max_iterations=max_iterations,
                fixed_eta=False,
                budget=budget,
                windows=windows,
                window_weight=window_weight,
            )
        last = history[-1]
        raise InfeasibleError(
            f"route {route.name!r}: the linearisation did not converge in {len(history)} steps "
            f"(node mismatch {last['node_mismatch_J_per_kg']:.3g} J/kg, arrival error "
            f"{last['arrival_error_s']:.3g} s, envelope excess {last['envelope_excess']:.2g})"
        )
    result.notes["energy_discrepancy"] = result.discrepancy
    return result


def _active_points(
    lp: ExactLP, sol: Any, old: list[tuple[int, float, float]]
) -> list[tuple[int, float, float]]:
    """Cut points to carry into the next linearisation: the solution's own nodes and the
    points of the last three steps (tangents are re-evaluated for the new surrogate)."""
    pts = list(old)
    for i in range(lp.data.n):
        pts.append((i, float(sol.E[i]), float(sol.E[i + 1])))
    return pts[-3 * lp.data.n :]


__all__ = ["solve_general", "envelope_violation", "initial_cuts"]


def regime_intervals(result: ExactResult, vehicle: Vehicle, jump: float = 0.05) -> list[int]:
    """Intervals to refine: on the power envelope, or next to a force change of more than
    ``jump`` of the force limit (a regime change: acceleration, cruise, coast, braking)."""
    u = np.asarray(result.solution.u)
    v_hi = np.fmax(result.trajectory.v[:-1], result.trajectory.v[1:])
    f_max = max(vehicle.max_traction_force, vehicle.max_brake_force)
    out = []
    for i in range(u.size):
        power = 0.0
        if u[i] > 0 and vehicle.max_traction_power is not None:
            power = u[i] * v_hi[i] / vehicle.max_traction_power
        elif u[i] < 0 and vehicle.max_regen_power is not None:
            power = min(-u[i], vehicle.max_regen_force) * v_hi[i] / vehicle.max_regen_power
        change = max(
            abs(u[i] - u[i - 1]) if i > 0 else 0.0, abs(u[i + 1] - u[i]) if i + 1 < u.size else 0.0
        )
        if power > 0.5 or change > jump * f_max:
            out.append(i)
    return out


def solve_general_refined(
    route: Route,
    vehicle: Vehicle,
    *,
    coarse_length: float = 1000.0,
    fine_length: float | tuple[float, ...] = (200.0, 50.0),
    **options: Any,
) -> ExactResult:
    """:func:`solve_general` on intervals of at most ``coarse_length``, then again with the
    regime-change intervals (:func:`regime_intervals`) cut to at most ``fine_length`` (a
    tuple: one refinement level per length, each on the previous level's regime changes).

    ``time_limit`` bounds all levels together; when it runs out during a level, the previous
    level's plan is returned, marked ``notes["stopped"]``."""
    t0 = time.perf_counter()
    if options.get("budget") is None:
        options["budget"] = TimeBudget(options.get("time_limit"))
    current = route.split(coarse_length)
    result = solve_general(current, vehicle, **options)
    levels = []
    for fine in (fine_length,) if isinstance(fine_length, int | float) else fine_length:
        if "stopped" in result.notes:
            break
        which = regime_intervals(result, vehicle)
        if not which:
            break
        segs = []
        for i, seg in enumerate(current.segments):
            parts = max(1, math.ceil(seg.length / fine - 1e-9)) if i in set(which) else 1
            segs.extend([replace(seg, length=seg.length / parts)] * parts)
        levels.append(
            {
                "fine_length_m": fine,
                "refined_intervals": len(which),
                "energy_before_J": result.energy,
            }
        )
        finer = current.replace(segments=tuple(segs))
        try:
            result = solve_general(finer, vehicle, **options)
        except SolveStopped as stop:
            levels.pop()
            result.notes.update(stopped=stop.status, stopped_gap=None)
            break
        current = finer
    result.notes["refinement"] = {
        "coarse_length_m": coarse_length,
        "levels": levels,
        "intervals": current.n,
    }
    result.solve_seconds = time.perf_counter() - t0
    return result


MAP_FINE_LENGTH = (200.0,)
"""Refinement levels of :func:`solve_general_map` (one: each linearisation step with map
cells runs MILPs, so the 50 m level of constant efficiencies costs minutes on long routes)."""


def solve_general_map(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap,
    max_interval_length: float | None = None,
    **options: Any,
) -> ExactResult:
    """A general vehicle with an efficiency map: :func:`solve_general_refined` (or
    :func:`solve_general` on intervals of at most ``max_interval_length``) with the map's
    cells in every linearisation step (:func:`expert.blocks.exact.add_efficiency_cells`;
    each step runs the map loop of :mod:`expert.formulations.exact.mip`) and the replay priced with
    the map."""
    if max_interval_length is not None:
        return solve_general(
            route.split(float(max_interval_length)),
            vehicle,
            efficiency_map=efficiency_map,
            **options,
        )
    return solve_general_refined(
        route, vehicle, efficiency_map=efficiency_map, fine_length=MAP_FINE_LENGTH, **options
    )
