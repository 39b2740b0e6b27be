"""Tangent-cut generation and the cut loop of the exact formulation.

Kelley's cutting-plane method on the convex interval times (:mod:`expert.blocks.interval_time`):
solve the model with the cuts known so far (a relaxation: every cut is a lower bound of ``T_i``),
evaluate the exact ``T_i`` at the solution, add the tangent where the model's ``t_i`` is below it,
and re-solve warm. The loop stops when the **simulator's** arrival time (the referee, not the model)
meets the deadline within the tolerance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from expert.blocks.exact import ExactData
from expert.blocks.interval_time import Cut, tangent_cut
from expert.errors import InfeasibleError, SolveStopped
from expert.formulations.exact.model import ExactLP, ExactSolution
from expert.milp.highs import EARLY_STOP
from limetime_env.constants import PLAN_ARRIVAL_TOL_S

ARRIVAL_TOL = PLAN_ARRIVAL_TOL_S
"""Exact arrival must meet the deadline within this many seconds (the one owner:
:data:`limetime_env.constants.PLAN_ARRIVAL_TOL_S`)."""

CUT_TOL = 1e-7
"""A cut is added where the exact time exceeds the model's ``t_i`` by more than this [s]."""

MAX_CUT_ROUNDS = 400
"""Safety limit on cut rounds of one loop."""

__all__ = [
    "ARRIVAL_TOL",
    "CUT_TOL",
    "GRID",
    "MAX_CUT_ROUNDS",
    "InfeasibleError",
    "LoopResult",
    "Replay",
    "SolveStopped",
    "bundle_cuts",
    "cut_at",
    "floor_energy",
    "initial_cuts",
    "journey_met",
    "run_cut_loop",
    "violated_cuts",
    "window_excess",
]

GRID = (0.35, 0.55, 0.75, 0.9, 1.0, 1.1, 1.25, 1.45, 1.75)
"""Initial cut speeds as multiples of the route's mean speed."""


def floor_energy(data: ExactData) -> float:
    """Smallest free-node energy at which a cut is placed [J/kg]: a free node at exactly 0
    (the gradient diverges there) is lifted to this value, 1e-6 of the mean-speed energy."""
    v_mean = float(np.sum(data.lengths)) / data.trip_time
    return 1e-6 * 0.5 * v_mean**2


def cut_at(data: ExactData, i: int, E0: float, E1: float, fixed: tuple[bool, bool]) -> Cut:
    """The tangent of ``T_i`` at ``(E0, E1)``: a fixed node (``fixed``; a stop's node always)
    is taken at its exact value ``E_start``/``E_end``/0 (a replayed 1e-9 instead of a
    standstill 0 would give a tangent with a ~1e7 slope on a fixed column), so a node fixed to 0
    gives the 1-D standstill tangent; free nodes are lifted to at least :func:`floor_energy`."""
    floor = floor_energy(data)
    f0, f1 = data.fixed_energy(i), data.fixed_energy(i + 1)
    if f0 is not None and (fixed[0] or i > 0):  # a stop's node is fixed at rest
        E0 = max(f0, 0.0)
    else:
        E0 = max(E0, floor)
    if f1 is not None and (fixed[1] or i + 1 < data.n):
        E1 = max(f1, 0.0)
    else:
        E1 = max(E1, floor)
    return tangent_cut(data.shapes[i], i, E0, E1)


def bundle_cuts(data: ExactData, E: np.ndarray, rings: Sequence[float]) -> list[Cut]:
    """A bundle of tangents of every ``T_i`` around the node energies ``E``: at ``E`` itself and
    at ``(a E_i, E_{i+1})``, ``(E_i, a E_{i+1})``, ``(a E_i, a E_{i+1})`` for each factor ``a``
    of ``rings`` (a sharper acceleration, deceleration, or the same shape at another speed).

    Used around a warm start (:func:`expert.formulations.exact.closed_form.solve_closed_form`): the
    exact time is then accurate in the whole neighbourhood that a MILP explores from there, so its
    optimum is rarely at a point the cuts underestimate (which costs another branch-and-bound).
    """
    n = data.n
    points = [(1.0, 1.0)] + [p for a in rings for p in ((a, 1.0), (1.0, a), (a, a))]
    cuts = []
    for i in range(n):
        fixed = data.fixed_pair(i)
        seen = set()
        for a, b in points:
            key = (1.0 if fixed[0] else a, 1.0 if fixed[1] else b)  # a fixed node stays put
            if key not in seen:
                seen.add(key)
                cuts.append(cut_at(data, i, key[0] * float(E[i]), key[1] * float(E[i + 1]), fixed))
    return cuts


def initial_cuts(data: ExactData) -> list[Cut]:
    """Cuts at constant speeds ``v = k·v_mean`` (:data:`GRID`) in every interval, within the
    speed limits; 1-D tangents next to a standstill end."""
    n = data.n
    v_mean = float(np.sum(data.lengths)) / data.trip_time
    v_up = np.sqrt(2.0 * np.asarray(data.e_upper))
    cuts = []
    for i in range(n):
        fixed = data.fixed_pair(i)
        f0, f1 = data.fixed_energy(i), data.fixed_energy(i + 1)
        top = min(v_up[i], v_up[i + 1])
        speeds = sorted({min(k * v_mean, top) for k in GRID} | {top})
        for v in speeds:
            E = 0.5 * v * v
            E0 = E if f0 is None else f0
            E1 = E if f1 is None else f1
            if E0 <= 0.0 and E1 <= 0.0:
                if fixed[0] and fixed[1]:
                    break  # rest at both ends: no plan crosses it (the caller splits it)
                E1 = E
            cuts.append(cut_at(data, i, E0, E1, fixed))
    return cuts


def violated_cuts(data: ExactData, sol: ExactSolution, tol: float = CUT_TOL) -> list[Cut]:
    """Tangents at the solution for every interval whose exact time exceeds ``t_i``."""
    n = data.n
    times = data.times(sol.E) - np.asarray(data.time_offset)
    cuts = []
    for i in range(n):
        if times[i] > sol.t[i] + tol:
            cuts.append(cut_at(data, i, float(sol.E[i]), float(sol.E[i + 1]), data.fixed_pair(i)))
    return cuts


@dataclass
class LoopResult:
    """Outcome of a cut loop.

    Attributes:
        solution: The last model solution.
        arrival: Exact arrival of that solution by the referee [s].
        rounds: Number of solves.
        seconds: Wall time [s].
        accepted: The referee's arrival meets the deadline within the tolerance.
        stopped: HiGHS status that ended the loop early (time limit, interrupt), or ``None``.
            Then ``solution`` may hold no point, and a point is a plan only if ``accepted``.
    """

    solution: ExactSolution
    arrival: float
    rounds: int
    seconds: float
    accepted: bool = True
    stopped: str | None = None


@dataclass(frozen=True)
class Replay:
    """What a referee says about a solution of a route with a journey: the simulator's
    arrival, node times (the arrival at a stop's node) and departures from the stops [s]."""

    arrival: float
    times: np.ndarray
    departures: np.ndarray


def window_excess(
    data: ExactData, times: np.ndarray, departures: np.ndarray, sol: ExactSolution
) -> np.ndarray:
    """Seconds by which each window bound of ``data`` is missed at the node times, beyond the
    model's own violation (soft windows); negative inside."""
    at = data.bound_times(times, departures)
    excess = np.array([b.excess(float(x)) for b, x in zip(data.bounds, at, strict=True)])
    if sol.violation is not None:
        excess = excess - np.asarray(sol.violation)
    return np.where(np.isfinite(excess), excess, math.inf)


def journey_met(data: ExactData, traj: Any, sol: ExactSolution, tol: float) -> bool:
    """Whether the replay ``traj`` (a :class:`~limetime_env.simulator.Trajectory`) rests at
    every stop and meets every window bound of ``data`` within ``tol`` (beyond the model's own
    violation with soft windows). ``True`` for a route without a journey."""
    if not data.stops and not data.bounds:
        return True
    if traj.stalled or len(traj.stops) < len(data.stops):
        return False
    if not all(visit.stopped for visit in traj.stops):
        return False
    if not data.bounds:
        return True
    departures = np.array([visit.departure for visit in traj.stops])
    return bool(np.all(window_excess(data, np.asarray(traj.t), departures, sol) <= tol))


def run_cut_loop(
    lp: ExactLP,
    referee: Callable[[ExactSolution], float | Replay],
    *,
    tol: float = ARRIVAL_TOL,
    max_rounds: int = MAX_CUT_ROUNDS,
    on_infeasible: Callable[[str], Exception] | None = None,
) -> LoopResult:
    """Solve, cut, re-solve until ``referee(solution)`` (exact arrival) meets the deadline.

    ``deadline="max"``: arrival ≤ T + tol. ``"equal"``: also arrival ≥ T − tol; when the
    ``max`` solution arrives early, the inner restriction :meth:`ExactLP.set_arrival_floor`
    (tangents at the current point) is added and updated each round.

    Journeys (``data.bounds``): every window bound must hold within ``tol`` on the model's
    exact schedule (:meth:`ExactData.schedule`) and, when the referee returns a
    :class:`Replay`, on the simulator's node times (beyond the model's own violation with soft
    windows). A latest bound missed is closed by cuts, like the deadline; an earliest bound
    missed gets the floor :meth:`ExactLP.set_window_floor` at the current point, re-centred
    each round (with stops, ``"equal"`` is such a bound at the end).

    A solve that HiGHS stops early (the time budget, an interrupt) ends the loop with
    ``stopped`` set; its point (if any) is checked by the referee like any other.
    """
    data = lp.data
    t0 = time.perf_counter()
    rounds = 0
    floor_on = False
    while True:
        rounds += 1
        sol = lp.solve()
        if sol.status in EARLY_STOP and not sol.has_values:
            return LoopResult(sol, math.nan, rounds, time.perf_counter() - t0, False, sol.status)
        if sol.status != "optimal" and sol.status not in EARLY_STOP:
            err = on_infeasible(sol.status) if on_infeasible else None
            raise err or InfeasibleError(f"exact model: status {sol.status!r}")
        new = violated_cuts(data, sol)
        model_arrival = data.arrival(sol.E)
        T = data.trip_time
        arrival = model_arrival
        late = model_arrival > T + tol
        early_bounds: list[int] = []
        if data.bounds:
            t_model, dep_model = data.schedule(sol.E)
            excess = window_excess(data, t_model, dep_model, sol)
            late = late or any(
                not b.lower and x > tol for b, x in zip(data.bounds, excess, strict=True)
            )
        if not late:
            verdict = referee(sol)
            if isinstance(verdict, Replay):
                arrival = verdict.arrival
                excess = window_excess(data, verdict.times, verdict.departures, sol)
            else:
                arrival = verdict
            late = not math.isfinite(arrival) or arrival > T + tol
            if data.bounds:
                late = late or any(
                    not b.lower and x > tol for b, x in zip(data.bounds, excess, strict=True)
                )
                early_bounds = [
                    k
                    for k, (b, x) in enumerate(zip(data.bounds, excess, strict=True))
                    if b.lower and x > tol
                ]
        early = data.deadline == "equal" and not data.stops and not late and arrival < T - tol
        done = not late and not early and not early_bounds
        stopped = sol.status if sol.status in EARLY_STOP else None
        if done or rounds >= max_rounds or stopped:
            return LoopResult(sol, arrival, rounds, time.perf_counter() - t0, done, stopped)
        if early or floor_on:
            floor_on = True
            lp.set_arrival_floor(
                [
                    cut_at(data, i, float(sol.E[i]), float(sol.E[i + 1]), (i == 0, i == data.n - 1))
                    for i in range(data.n)
                ]
            )
        floors = sorted(set(early_bounds) | set(lp.window_floors))
        if floors:
            _, dep_model = data.schedule(sol.E)
            for k in floors:
                lp.set_window_floor(k, sol.E, dep_model)
        if not new and not early and not early_bounds:
            # Model and referee disagree (general vehicles): the caller corrects the model.
            return LoopResult(sol, arrival, rounds, time.perf_counter() - t0, False)
        lp.add_exact_time_cuts(new)
