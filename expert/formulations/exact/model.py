"""The exact-time model as a live HiGHS LP/MILP (SPEC §3, §5): :class:`ExactLP`.

:class:`ExactLP` builds its model from the blocks of :mod:`expert.blocks.exact` (variables, the
exact force recursion, traction/braking split or efficiency cells, dwells, the deadline, windows,
acceleration limits, comfort) and keeps the HiGHS model live: tangent cuts of the exact interval
time (:meth:`ExactLP.add_exact_time_cuts`) and power-envelope tangents
(:meth:`ExactLP.set_power_tangents`) are added to it, so re-solves are warm. Forces are in kN and
energies in MJ inside the model (better scaling); :meth:`ExactLP.solve` returns SI.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import highspy
import numpy as np

from expert.blocks.exact import (
    KN,
    MJ,
    ExactData,
    add_acceleration_limits,
    add_comfort_terms,
    add_deadline,
    add_dwell,
    add_efficiency_cells,
    add_exact_variables,
    add_force_recursion,
    add_force_split,
    add_windows,
    window_rhs,
)
from expert.blocks.interval_time import Cut
from expert.cells import CellBoxes
from expert.milp.highs import EARLY_STOP, NUMERICAL_TROUBLE, configure, has_point, run, status_word
from expert.milp.model import INF, MilpModel

FEASIBILITY_TOL = 1e-9
"""Primal and dual feasibility tolerance of the exact model (tight: cuts are added to the live
model and the referee checks the arrival to 0.05 s)."""

RETRY_FEASIBILITY_TOL = 1e-7
"""Feasibility tolerance (HiGHS's default) of the last retry after numerical trouble."""

MILP_RESERVE = 0.4
"""Share of a time limit kept back from every MILP (at most :data:`MILP_RESERVE_CAP`), so that
the cut loop that turns the MILP's cells into a plan (:mod:`expert.formulations.exact.mip`) can
still run when the MILP is cut short."""

MILP_RESERVE_CAP = 2.0
"""Largest time kept back from a MILP [s]."""


class TimeBudget:
    """One wall-clock limit shared by every HiGHS run of a solve.

    ``--solver-time-limit`` / ``time_limit=`` bounds the **whole** exact solve (all cut rounds,
    MILPs, map refinements and linearisation steps), not each HiGHS call: every run gets the
    time that is left (:meth:`ExactLP.solve`), and once it is spent no further run starts. The
    first run that HiGHS stops early is recorded in :attr:`stopped` (a status word of
    :data:`~expert.milp.highs.EARLY_STOP`).

    Args:
        limit: Total limit [s], or ``None`` for none.
        clock: Monotonic clock [s] (injectable for tests).
    """

    def __init__(
        self, limit: float | None = None, clock: Callable[[], float] = time.perf_counter
    ) -> None:
        self.limit = None if limit is None else float(limit)
        self.clock = clock
        self.start = clock()
        self.stopped: str | None = None

    def remaining(self, reserve: float = 0.0) -> float:
        """Seconds left, less ``reserve`` seconds (``inf`` without a limit; 0 after an
        interrupt)."""
        if self.stopped == "interrupted":
            return 0.0
        if self.limit is None:
            return math.inf
        return self.limit - reserve - (self.clock() - self.start)

    @property
    def milp_reserve(self) -> float:
        """Seconds kept back from a MILP (:data:`MILP_RESERVE`, :data:`MILP_RESERVE_CAP`)."""
        return 0.0 if self.limit is None else min(MILP_RESERVE * self.limit, MILP_RESERVE_CAP)

    def record(self, status: str) -> None:
        """Note a status word; the first early stop (:data:`~expert.milp.highs.EARLY_STOP`) is
        kept."""
        if status in EARLY_STOP and self.stopped is None:
            self.stopped = status

    @property
    def word(self) -> str | None:
        """Plan status of the early stop (``"time limit"``, ``"interrupted"``), or ``None``."""
        return self.stopped


# ---------------------------------------------------------------------------- the live model
@dataclass
class ExactSolution:
    """One solve of the model (SI units).

    Attributes:
        status: Status word of the run (:func:`expert.milp.highs.status_word`).
        E: Node energies [J/kg].
        u: Forces [N].
        t: Interval time variables [s] (the cut model's lower bound on the exact time).
        objective: Objective [J] (energy + comfort).
        comfort: Comfort term [J].
        cells: Chosen cell per interval ``(row, col)`` or ``None`` without a map.
        mip_gap: HiGHS's relative MIP gap (0 for an LP).
        battery: Battery energy the model counts per interval [J].
        bound: HiGHS's best bound on the objective [J] (the MIP dual bound; the objective
            itself for an LP solved to optimality; NaN when unknown).
        violation: Model's violation per window bound [s] (soft windows), else ``None``.
        penalty: The soft windows' term of the objective [J] (0 when hard).
        dwell: Model dwell per stop [s] (an upper bound of the replay's:
            :func:`~expert.blocks.exact.add_dwell`).
    """

    status: str
    E: np.ndarray
    u: np.ndarray
    t: np.ndarray
    objective: float
    comfort: float
    cells: list[tuple[int, int]] | None
    mip_gap: float
    battery: np.ndarray | None = None
    bound: float = math.nan
    violation: np.ndarray | None = None
    penalty: float = 0.0
    dwell: np.ndarray | None = None

    @property
    def has_values(self) -> bool:
        """Whether the solve returned a point (an early stop may return none)."""
        return self.E.size > 0


class ExactLP:
    """The exact model in a live HiGHS object: cuts, bounds and right-hand sides change in
    place, so re-solves start from the previous basis."""

    def __init__(
        self,
        data: ExactData,
        cells: CellBoxes | None = None,
        *,
        threads: int | None = None,
        time_limit: float | None = None,
        mip_rel_gap: float = 1e-4,
        name: str = "exact",
        budget: TimeBudget | None = None,
    ) -> None:
        self.data = data
        self.cells = cells
        self.budget = budget if budget is not None else TimeBudget(time_limit)
        self._integral = cells is not None
        model = MilpModel(name)
        add_exact_variables(model, data)
        add_force_recursion(model, data)
        if cells is None:
            add_force_split(model, data)
        else:
            add_efficiency_cells(model, data, cells)
        add_dwell(model, data)
        add_deadline(model, data)
        add_windows(model, data)
        add_acceleration_limits(model, data)
        add_comfort_terms(model, data)
        self.model = model
        self.var = model.variables
        self.rows = model.row_blocks
        self.h: highspy.Highs = model.to_highs()
        # With cells the loop always hands HiGHS a feasible incumbent
        # (expert.formulations.exact.mip); its sub-MIP heuristics (RINS/RENS) and restarts then cost
        # more time than they save.
        configure(
            self.h,
            threads=threads,
            mip_rel_gap=mip_rel_gap,
            feasibility_tolerance=FEASIBILITY_TOL,
            tuning=cells is not None,
        )
        self.energy_cost = np.asarray(model.cost, dtype=float)
        self.cuts: list[Cut] = []
        self._power_rows: dict[tuple[str, int, int], int] = {}
        self._floor_row: int | None = None
        self._window_floors: dict[int, int] = {}
        self._comfort_cols = np.r_[
            self.var.get("comfort", np.zeros(0, int)), self.var["comfort_prev"]
        ].astype(int)

    # ------------------------------------------------------------------ blocks on the live model
    def add_exact_time_cuts(self, cuts: Sequence[Cut]) -> None:
        """Tangent planes of the exact time (SPEC §3): ``t_i − g0 E_i − g1 E_{i+1} ≥ c``.

        Valid lower bounds because ``T_i`` is convex (:mod:`expert.blocks.interval_time`).
        """
        if not cuts:
            return
        E, t = self.var["E"], self.var["t"]
        start = self.h.getNumRow()
        idx: list[int] = []
        val: list[float] = []
        ptr: list[int] = []
        lo: list[float] = []
        for c in cuts:
            ptr.append(len(idx))
            i = c.interval
            idx += [int(t[i]), int(E[i]), int(E[i + 1])]
            val += [1.0, -c.g0, -c.g1]
            lo.append(c.c)
        self.h.addRows(
            len(cuts),
            np.array(lo),
            np.full(len(cuts), INF),
            len(idx),
            np.array(ptr, dtype=np.int32),
            np.array(idx, dtype=np.int32),
            np.array(val),
        )
        for k, c in enumerate(cuts):
            self.h.passRowName(start + k, f"exact_time_cut({c.interval},{len(self.cuts) + k})")
        self.cuts.extend(cuts)

    def set_power_tangents(self, E_ref: np.ndarray) -> None:
        """Power envelope ``u v ≤ P`` as tangent restrictions in ``(u, E)`` at ``E_ref``.

        ``u_i ≤ P/√(2E)`` at both nodes of interval i (E monotone: then at every point). The
        right side is convex in E, so its tangent at ``Ē``, ``u ≤ (P/ȳ)(1.5 − E/ȳ²)``
        (``ȳ = √(2Ē)``), lies below it: a conservative linear restriction, re-centred at each
        sequential-linearisation step. Same for the electric braking force and ``P_regen``.
        """
        d = self.data
        E, u = self.var["E"], self.var["u"]
        parts = []
        if d.traction_power is not None:
            parts.append(("traction", d.traction_power, self._traction_col()))
        if d.regen_power is not None:
            parts.append(("regen", d.regen_power, self._regen_col()))
        for kind, P, cols in parts:
            for i in range(d.n):
                for side in (0, 1):
                    e_bar = max(float(E_ref[i + side]), 1e-6)
                    y = math.sqrt(2.0 * e_bar)
                    coef_e = P / (y**3) / KN  # u ≤ 1.5 P/y − (P/y³) E   (kN)
                    rhs = 1.5 * P / y / KN
                    if i + side in (0, d.n):  # fixed node: the exact bound P/y
                        y = math.sqrt(2.0 * max(float(E_ref[i + side]), 1e-12))
                        coef_e, rhs = 0.0, min(P / y, 1e12) / KN
                    key = (kind, i, side)
                    col = int(cols[i]) if cols is not None else int(u[i])
                    if key in self._power_rows:
                        r = self._power_rows[key]
                        self.h.changeCoeff(r, int(E[i + side]), coef_e)
                        self.h.changeRowBounds(r, -INF, rhs)
                    else:
                        r = self.h.getNumRow()
                        self.h.addRow(
                            -INF,
                            rhs,
                            2,
                            np.array([col, int(E[i + side])], np.int32),
                            np.array([1.0, coef_e]),
                        )
                        self.h.passRowName(r, f"power_{kind}({i},{side})")
                        self._power_rows[key] = r

    def _traction_col(self) -> np.ndarray | None:
        return self.var.get("u_traction")

    def _regen_col(self) -> np.ndarray | None:
        return self.var.get("u_regen")

    def set_deadline(self, trip_time: float) -> None:
        """Change ``T_max`` (right-hand side of the deadline row); the window rows follow the
        time offsets."""
        self.data = replace(self.data, trip_time=trip_time)
        assert self.data.time_offset is not None, "ExactData.__post_init__ fills time_offset"
        rhs = trip_time - float(np.sum(self.data.time_offset))
        self.h.changeRowBounds(self.rows["deadline"].start, -INF, rhs)
        for k, b in enumerate(self.data.bounds):
            block = self.rows.get(f"window({k})")
            if block is not None:
                r = window_rhs(self.data, b)
                self.h.changeRowBounds(block.start, *((r, INF) if b.lower else (-INF, r)))

    def set_window_floor(self, k: int, E: np.ndarray, departures: np.ndarray) -> None:
        """An earliest bound ``k`` on the exact times, as an inner restriction at ``E``.

        The exact time of a node is at least the sum of the tangents of ``T_i`` (each below
        ``T_i``) over its leg plus the time offsets, plus the departure of the leg's stop; that
        departure is ``max(arrival + min_dwell, departure_earliest)`` (the simulator's rule), at
        least the constant ``departure_earliest``, or at least the previous leg's lower bound
        plus the minimum dwell: of the two, the branch that is larger at ``E``
        (``departures``: the schedule's at ``E``). The row ``Σ tangents (+ σ_k) ≥ earliest −
        constants`` is linear in E, implies the bound for the exact times (hence for the
        replay, which they are for thesis-type vehicles and at the fixed point of a general
        one), and is tight at ``E``. Created on first use, re-centred on later calls.
        """
        from expert.formulations.exact.cuts import cut_at  # the cut module builds on this one

        d = self.data
        b = d.bounds[k]
        coef = np.zeros(d.n + 1)
        const = 0.0
        offset = np.asarray(d.time_offset)
        node = b.node
        extra = 0.0 if b.stop is None else d.stops[b.stop].min_dwell
        if b.stop is not None:  # a departure: the rule's constant branch is its own floor
            de = d.stops[b.stop].departure_earliest
            if de is not None and de >= departures[b.stop] - 1e-9:
                const, node, extra = de, -1, 0.0
        while node > 0:
            legs = [j for j in d.stop_nodes if j < node]
            start = legs[-1] if legs else 0
            for i in range(start, node):
                c = cut_at(d, i, float(E[i]), float(E[i + 1]), d.fixed_pair(i))
                coef[i] += c.g0
                coef[i + 1] += c.g1
                const += c.c + float(offset[i])
            const += extra
            if not legs:
                break
            s = d.stop_nodes.index(start)
            stop = d.stops[s]
            de = stop.departure_earliest
            if de is not None and de >= departures[s] - 1e-9:
                const += de
                break
            node, extra = start, stop.min_dwell
        Ecols = self.var["E"]
        r = self._window_floors.get(k)
        if r is None:
            r = self.h.getNumRow()
            self.h.addRow(-INF, INF, 0, np.zeros(0, np.int32), np.zeros(0))
            self.h.passRowName(r, f"window_floor({k})")
            self._window_floors[k] = r
            if "window_violation" in self.var:
                self.h.changeCoeff(r, int(self.var["window_violation"][k]), 1.0)
        for j in range(d.n + 1):
            self.h.changeCoeff(r, int(Ecols[j]), float(coef[j]))
        self.h.changeRowBounds(r, b.value - const, INF)

    @property
    def window_floors(self) -> tuple[int, ...]:
        """The window bounds that have a floor row (:meth:`set_window_floor`)."""
        return tuple(self._window_floors)

    def set_time_offset(self, offset: np.ndarray) -> None:
        """Change the per-interval time offsets δt (general vehicles)."""
        self.data = replace(self.data, time_offset=np.asarray(offset, dtype=float))
        self.set_deadline(self.data.trip_time)

    def update_surrogate(self, data: ExactData) -> None:
        """New ``c0_i`` and time offsets δt_i with the same ``η_i`` (so every cut stays valid):
        only right-hand sides change, and the next solve is warm."""
        if not np.array_equal(np.asarray(data.eta), np.asarray(self.data.eta)):
            raise ValueError("update_surrogate needs the same η per interval (cuts depend on it)")
        self.data = replace(data, e_start=self.data.e_start)
        rows = self.rows["force_recursion"].rows.astype(np.int32)
        rhs = np.asarray(data.c0, dtype=float) / KN
        # highspy's stubs omit Highs.changeRowsBounds, which the extension defines
        self.h.changeRowsBounds(rows.size, rows, rhs, rhs)  # type: ignore[attr-defined]
        self.set_deadline(data.trip_time)

    def set_start(self, e_start: float) -> None:
        """Fix ``E_0``."""
        j = int(self.var["E"][0])
        self.data = replace(self.data, e_start=e_start)
        self.h.changeColBounds(j, e_start, e_start)

    def set_previous_force(self, u_prev: float | None) -> None:
        """Comfort ``λ|u_0 − u_prev|`` for a re-solve (``None``: no previous force)."""
        up, down = self.rows["comfort_prev_up"].start, self.rows["comfort_prev_down"].start
        if u_prev is None:
            self.h.changeRowBounds(up, -INF, INF)
            self.h.changeRowBounds(down, -INF, INF)
        else:
            self.h.changeRowBounds(up, -u_prev / KN, INF)
            self.h.changeRowBounds(down, u_prev / KN, INF)

    def set_arrival_floor(self, cuts: Sequence[Cut] | None) -> None:
        """``deadline="equal"``: ``Σ_i (g0 E_i + g1 E_{i+1} + c) ≥ T_max − Σ δt`` from tangents.

        A tangent lies below ``T_i``, so any point satisfying this has exact arrival ≥ T_max:
        a convex inner restriction of the (non-convex) equality, used only when the ``max``
        optimum arrives early. ``None`` removes it.
        """
        E = self.var["E"]
        n = self.data.n
        if self._floor_row is None:
            r = self.h.getNumRow()
            self.h.addRow(-INF, INF, 0, np.zeros(0, np.int32), np.zeros(0))
            self.h.passRowName(r, "arrival_floor")
            self._floor_row = r
        r = self._floor_row
        if cuts is None:
            self.h.changeRowBounds(r, -INF, INF)
            return
        coef = np.zeros(n + 1)
        const = 0.0
        for c in cuts:
            coef[c.interval] += c.g0
            coef[c.interval + 1] += c.g1
            const += c.c
        for j in range(n + 1):
            self.h.changeCoeff(r, int(E[j]), float(coef[j]))
        assert self.data.time_offset is not None, "ExactData.__post_init__ fills time_offset"
        rhs = self.data.trip_time - float(np.sum(self.data.time_offset)) - const
        self.h.changeRowBounds(r, rhs, INF)

    def use_time_objective(self, on: bool) -> None:
        """Minimise ``Σ t_i`` (minimum running time) instead of energy + comfort."""
        n_col = self.h.getNumCol()
        cost = np.zeros(n_col)
        if on:
            cost[self.var["t"]] = 1.0
            self.h.changeRowBounds(self.rows["deadline"].start, -INF, INF)
        else:
            cost[: self.energy_cost.size] = self.energy_cost
            self.set_deadline(self.data.trip_time)
        self.h.changeColsCost(n_col, np.arange(n_col, dtype=np.int32), cost)

    def relax_integrality(self, relax: bool) -> None:
        """Solve the LP relaxation (``True``) or the MILP (``False``)."""
        if "cell" not in self.var:
            return
        cols = self.var["cell"].ravel().astype(np.int32)
        kind = np.full(cols.size, 0 if relax else 1, dtype=np.uint8)
        self.h.changeColsIntegrality(cols.size, cols, kind)
        self._integral = not relax

    # ------------------------------------------------------------------ solve
    def solve(self, reserve: float = 0.0) -> ExactSolution:
        """Run HiGHS within what is left of the time budget and read the solution back (SI).

        HiGHS gets the budget's remaining time less ``reserve`` seconds (the map loop passes
        :attr:`TimeBudget.milp_reserve` for its MILPs); when none is left, HiGHS is not run and
        the status is ``"time limit"`` without a point. A run that HiGHS stops early
        (time limit, interrupt) returns its feasible point if it has one and is recorded in the
        budget.
        """
        h = self.h
        if self.budget.remaining(reserve) <= 0.0:
            self.budget.record("time limit")
            return self._no_point("time limit")
        status = self._run(reserve)
        if status == "not set":  # HiGHS's global scheduler runs another thread count
            status = self._run(reserve)
        if status in NUMERICAL_TROUBLE:  # cold restart, then looser tolerances
            h.clearSolver()
            status = self._run(reserve)
            if status in NUMERICAL_TROUBLE:
                configure(h, feasibility_tolerance=RETRY_FEASIBILITY_TOL)
                h.clearSolver()
                status = self._run(reserve)
        self.budget.record(status)
        if status != "optimal" and not (status in EARLY_STOP and has_point(h)):
            return self._no_point(status)
        x = np.asarray(h.getSolution().col_value)
        info = h.getInfo()
        E = x[self.var["E"]]
        u = x[self.var["u"]] * KN
        t = x[self.var["t"]]
        comfort = float(self.energy_cost[self._comfort_cols] @ x[self._comfort_cols]) * MJ
        objective = float(self.energy_cost @ x[: self.energy_cost.size]) * MJ
        cells = None
        if self.cells is not None:
            k = x[self.var["cell"]].argmax(axis=1)
            cells = [(int(self.cells.row[j]), int(self.cells.col_first[j])) for j in k]
        gap = float(info.mip_gap) if "cell" in self.var else 0.0
        bound = objective if status == "optimal" else math.nan
        if self._integral and math.isfinite(info.mip_dual_bound):
            # HiGHS's objective and bound share its offset: their difference is in MJ
            bound = objective - (info.objective_function_value - info.mip_dual_bound) * MJ
        cost = self.energy_cost
        blocks = ("cell_force",) if "cell" in self.var else ("u_traction", "u_regen")
        battery = np.zeros(self.data.n)
        for name in blocks:
            cols = self.var[name].reshape(self.data.n, -1)
            battery += (cost[cols] * x[cols]).sum(axis=1) * MJ
        violation = None
        penalty = 0.0
        if "window_violation" in self.var:
            cols = self.var["window_violation"]
            violation = np.maximum(x[cols], 0.0)
            penalty = float(cost[cols] @ x[cols]) * MJ
        dwell = x[self.var["dwell"]] if "dwell" in self.var else None
        return ExactSolution(
            status,
            E,
            u,
            t,
            objective,
            comfort,
            cells,
            gap,
            battery,
            bound,
            violation,
            penalty,
            dwell,
        )

    def _run(self, reserve: float) -> str:
        """One HiGHS run with the remaining budget as its time limit; its status word."""
        h = self.h
        left = self.budget.remaining(reserve)
        # HiGHS compares its time_limit with the run time summed over all runs of this object
        limit = h.getRunTime() + max(left, 1e-3) if math.isfinite(left) else math.inf
        configure(h, time_limit=limit)
        return status_word(run(h))

    @staticmethod
    def _no_point(status: str) -> ExactSolution:
        empty = np.zeros(0)
        return ExactSolution(status, empty, empty, empty, math.nan, math.nan, None, math.nan)
