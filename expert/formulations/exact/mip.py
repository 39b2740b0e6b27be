"""The cut loop with efficiency-map binaries: bounds from the MILP, plans from fixed cells.

Re-solving the MILP after every cut round is slow, so the loop works with two bounds:

1. cut loop on the LP relaxation (cheap cuts near the optimum);
2. MILP with those cuts, started from the cells of the relaxed point (a feasible incumbent):
   its objective is a **lower bound** of the exact optimum (every cut is a lower bound of the
   exact time, so the cut model is a relaxation);
3. cells fixed to the MILP's choice, cut loop on the remaining LP until the simulator's
   arrival meets the deadline: a plan, i.e. an **upper bound**;
4. stop when ``(upper − lower)/|upper| ≤ gap``; otherwise the cuts of step 3 stay in the
   model and the MILP is re-solved from the fixed plan's cells (an incumbent again).

Under a time budget (:class:`~expert.formulations.exact.model.TimeBudget`) every MILP leaves
:attr:`~expert.formulations.exact.model.TimeBudget.milp_reserve` to step 3. A MILP cut short still
gives cells (its incumbent, or else the start cells) and its best bound; the loop then ends
with the best plan so far, reported as stopped (``notes["stopped"]``) with the gap to the
largest MILP bound (``notes["stopped_gap"]``, ``None`` when no bound is known). Without a
plan it raises :class:`~expert.errors.SolveStopped`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from expert.formulations.exact.cuts import LoopResult, SolveStopped, run_cut_loop
from expert.formulations.exact.model import ExactLP, ExactSolution
from expert.milp.highs import EARLY_STOP

MAP_GAP = 1e-4
"""Relative gap between the MILP bound and the plan at which the map loop stops."""

MAX_MILP_SOLVES = 4
"""Safety limit on MILP solves."""


def cells_of_point(lp: ExactLP, sol: ExactSolution) -> np.ndarray:
    """A 0/1 cell choice ``(N, K)`` consistent with ``(u, E)`` of a (relaxed) solution: per
    interval the cheapest box that contains its force and mid energy."""
    boxes = lp.cells
    assert boxes is not None
    mid = 0.5 * (sol.E[:-1] + sol.E[1:])
    z = np.zeros((lp.data.n, boxes.size))
    for i in range(lp.data.n):
        ue = max(float(sol.u[i]), -float(lp.data.regen_max[i]))
        inside = (
            (boxes.f_lo - 1e-6 <= ue)
            & (ue <= boxes.f_hi + 1e-6)
            & (boxes.e_lo - 1e-9 <= mid[i])
            & (mid[i] <= boxes.e_hi + 1e-9)
        )
        ks = np.flatnonzero(inside)
        if ks.size == 0:  # force on a margin: nearest box by force, then energy
            dist = np.abs(np.clip(ue, boxes.f_lo, boxes.f_hi) - ue) + np.abs(
                np.clip(mid[i], boxes.e_lo, boxes.e_hi) - mid[i]
            )
            ks = np.array([int(np.argmin(dist))])
        z[i, ks[np.argmin(boxes.factor[ks] * np.sign(ue))]] = 1.0
    return z


def run_map_loop(
    lp: ExactLP,
    referee: Callable[[ExactSolution], float],
    *,
    tol: float,
    max_rounds: int,
    on_infeasible: Callable[[str], Exception],
    gap: float = MAP_GAP,
    warm: ExactSolution | None = None,
) -> tuple[LoopResult, dict[str, Any]]:
    """Steps 1–4 of the module docstring; returns the plan's loop result and notes.

    ``warm``: forces and node energies of a nearby plan (the previous refinement); its cells
    start the first MILP instead of those of the relaxed point.
    """
    cols = lp.var["cell"].ravel().astype(np.int32)
    lp.relax_integrality(True)
    relaxed = run_cut_loop(lp, referee, tol=tol, max_rounds=max_rounds, on_infeasible=on_infeasible)
    rounds = relaxed.rounds
    if relaxed.stopped:  # no time left for a MILP nor a plan
        lp.relax_integrality(False)
        raise SolveStopped(relaxed.stopped)
    start = cells_of_point(lp, relaxed.solution if warm is None else warm)
    lp.set_arrival_floor(None)  # the relaxation's "equal" restriction is not the MILP's
    lp.relax_integrality(False)
    notes: dict[str, Any] = {"lp_relaxation_rounds": relaxed.rounds, "milp_solves": 0}
    best: LoopResult | None = None
    lower = -np.inf
    bound = -np.inf  # largest MILP best bound (a lower bound of the cut model's optimum)
    stopped: str | None = None
    for _ in range(MAX_MILP_SOLVES):
        lp.h.setSolution(cols.size, cols, start.ravel())
        mip = lp.solve(reserve=lp.budget.milp_reserve)
        notes["milp_solves"] += 1
        rounds += 1
        if mip.status in EARLY_STOP:
            stopped = mip.status
        elif mip.status != "optimal":
            raise on_infeasible(mip.status)
        chosen = start  # the incumbent handed to HiGHS, when it stopped without a point
        if mip.has_values:
            lower = max(lower, mip.objective)
            bound = max(bound, mip.bound)
            notes["milp_gap"] = mip.mip_gap
            chosen = np.zeros_like(start)
            chosen[
                np.arange(lp.data.n),
                np.asarray(lp.h.getSolution().col_value)[lp.var["cell"]].argmax(axis=1),
            ] = 1.0
        lp.h.changeColsBounds(cols.size, cols, chosen.ravel(), chosen.ravel())
        plan = run_cut_loop(
            lp, referee, tol=tol, max_rounds=max_rounds, on_infeasible=on_infeasible
        )
        lp.h.changeColsBounds(cols.size, cols, np.zeros(cols.size), np.ones(cols.size))
        rounds += plan.rounds
        stopped = stopped or plan.stopped
        usable = not plan.stopped or (plan.accepted and plan.solution.has_values)
        if usable and (best is None or plan.solution.objective < best.solution.objective):
            best = plan
        start = chosen
        if best is None or stopped:
            break
        upper = best.solution.objective
        if (upper - lower) <= gap * abs(upper):
            break
    if best is None:
        raise SolveStopped(stopped or "time limit")
    notes["lower_bound_J"] = lower
    notes["bound_gap"] = (best.solution.objective - lower) / max(abs(best.solution.objective), 1)
    if stopped:
        notes["stopped"] = stopped
        upper = best.solution.objective
        notes["stopped_gap"] = (
            (upper - bound) / max(abs(upper), 1.0) if np.isfinite(bound) else None
        )
    best.rounds = rounds
    return best, notes
