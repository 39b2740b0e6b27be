"""Certified optimality of exact plans: a lower bound from a relaxation of the true problem.

What is bounded. The exact expert's decision space is the set of plans with **one constant force
per control interval** of the discretisation it solved (the final, possibly refined route; a
refinement only cuts intervals, so its plans include those of the coarser route). For a
closed-form vehicle every such plan is a vector of node energies ``E`` (the force is affine in
``(E_i, E_{i+1})``, SPEC §3), and its true objective is the simulator's battery energy plus
``λ Σ|Δu|``. :func:`lower_bound` minimises a model whose feasible set contains every such plan
that meets the speed limits, the force bounds and the deadline ``t_N ≤ T_max`` (so also every
plan with ``t_N = T_max``), and whose objective is never above the true one:

* time: the tangent cuts of the convex exact interval time ``T_i(E_i, E_{i+1})`` lie below it
  (:mod:`expert.blocks.interval_time`), and ``Σ t_i ≤ T_max``; the inner restriction of
  ``deadline="equal"`` (:meth:`~expert.formulations.exact.model.ExactLP.set_arrival_floor`) is left
  out;
* energy without a map: ``Σ Δs_i (u⁺_i/η_t − η_r u^r_i)`` with the best split of a braking force
  (the simulator's split, electric first, is one of them): exact;
* energy with a map (:func:`add_column_energy_bound`): the interval's wheel energy ``u_i Δs_i`` is
  split into the parts ``W_ib`` spent in each RPM column ``b``, each charged its cell's factor
  ``κ_ab`` (``1/η`` traction, ``η`` regeneration) of the interval's torque row ``a`` (a binary
  per row; rows closed, so an edge force may take either row). What keeps the split honest:
  a part is 0 in a column the interval's energy range ``[min(E_i,E_{i+1}), max]`` does not
  touch (incremental node energies ``E_j = Σ_b δ_jb`` with filling binaries), and the part in
  a column is at least ``g_iab · mρ ΔE_ib`` of the kinetic energy gained in that column,
  ``ΔE_ib = δ_{i+1,b} − δ_ib`` (exact per column by the filling order), from the energy balance
  ``u ℓ_b = mρ ΔE_b + ∫_b (c0_i + 2 c2_i E) ds`` with the column's resistance and the row's force
  range: ``g = F_hi/(F_hi − r_lo)`` when the resistance ``r`` is positive in the column
  (traction at the row's largest force accelerates fastest). Regeneration parts are bounded in
  the same way. So the bound is exact for an interval inside one column, exact in its kinetic
  part for an interval that crosses an edge, and only the resistance work of a crossing
  interval at less than the row's top force may be charged at the better column;
* comfort ``λ Σ |u_{i+1} − u_i|`` is exact.

The bound is HiGHS's dual bound of that model (an LP without a map, a MILP with one, solved to
:data:`BOUND_MIP_GAP`), and the **certified gap** is ``(objective replayed − bound)/bound``. The
model's own optimum is a plan too (a constant force per interval); replayed in the simulator it
is kept when it is on time and better than the expert's plan (an improved upper bound; its time
cuts are tightened for at most :data:`MAX_BOUND_ROUNDS` MILP solves when it arrives late).

General vehicles (Davis ``r1``, power envelopes) have no such bound here: their plans stay a
"local optimum (sequential linearisation)".
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from expert.blocks.exact import (
    KN,
    MJ,
    ExactData,
    add_comfort_terms,
    add_deadline,
    add_exact_variables,
    add_force_recursion,
    add_force_split,
)
from expert.blocks.interval_time import Cut
from expert.cells import TORQUE_MARGIN, CellTable, cell_table
from expert.formulations.exact.closed_form import ExactResult, replay
from expert.formulations.exact.cuts import ARRIVAL_TOL, cut_at
from expert.formulations.exact.model import FEASIBILITY_TOL, ExactSolution, TimeBudget
from expert.milp.highs import EARLY_STOP, configure, has_point, run, status_word
from expert.milp.model import INF, MilpModel
from limetime_env import EfficiencyMap, Vehicle
from limetime_env.simulator import IntervalStepper, Trajectory

BOUND_MIP_GAP = 5e-5
"""Relative MIP gap of the bound model (its dual bound is the certificate's lower bound)."""

MAX_BOUND_ROUNDS = 2
"""Solves of the bound model at most (the second only when the first one's plan is late)."""

BOUND_TIME_MIN = 10.0
"""Time [s] the bound model may always take (with :data:`BOUND_TIME_FACTOR`)."""

BOUND_TIME_FACTOR = 1.5
"""...or this many times the plan's own solve time, whichever is longer; a bound model stopped
there still gives its dual bound (valid, looser)."""

CUT_TOL = 1e-6
"""A time cut is added where the exact time exceeds the bound model's ``t_i`` by this [s]."""


@dataclass(frozen=True)
class Certificate:
    """A lower bound of the true optimum and the gap of a plan to it.

    Attributes:
        lower_bound_J: Lower bound of the objective [J] over constant-force plans on the
            solved discretisation (module docstring).
        objective_J: Replayed objective of the plan it certifies [J].
        model: ``"lp"`` (no map) or ``"milp"`` (map relaxation).
        solves: Bound-model solves.
        seconds: Wall time of the certification [s].
        improved: Whether the bound model's own plan replaced the expert's plan.
    """

    lower_bound_J: float
    objective_J: float
    model: str
    solves: int
    seconds: float
    improved: bool = False

    @property
    def gap(self) -> float:
        """``(objective − bound)/|bound|`` [-] (never negative)."""
        return max(0.0, (self.objective_J - self.lower_bound_J) / max(abs(self.lower_bound_J), 1.0))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready account (MJ, %)."""
        return {
            "lower_bound_MJ": self.lower_bound_J / MJ,
            "objective_MJ": self.objective_J / MJ,
            "certified_gap_pct": 100.0 * self.gap,
            "bound_model": self.model,
            "bound_solves": self.solves,
            "bound_seconds": self.seconds,
            "improved_plan": self.improved,
        }


# ---------------------------------------------------------------------------- the map relaxation
@dataclass(frozen=True)
class ColumnGrid:
    """Torque rows and RPM columns of a map for the bound model (force and kinetic energy).

    Attributes:
        f_lo: Lowest electric force of each row [N] (closed rows).
        f_hi: Highest electric force of each row [N].
        edges: Kinetic-energy edges of the columns [J/kg], (w+1,), from 0 to the top energy.
        factor: ``κ_ab`` battery per wheel energy, (q, w).
    """

    f_lo: np.ndarray
    f_hi: np.ndarray
    edges: np.ndarray
    factor: np.ndarray

    @property
    def widths(self) -> np.ndarray:
        """Column widths [J/kg]."""
        return np.diff(self.edges)


def column_grid(table: CellTable, vehicle: Vehicle, data: ExactData) -> ColumnGrid:
    """The :class:`ColumnGrid` of a cell table: rows clipped to the force envelope (empty rows
    dropped), columns cut at the largest node energy of ``data``."""
    k = vehicle.torque_per_force
    f_lo = np.maximum(np.asarray(table.trq_lo) / k, -float(np.max(data.regen_max)))
    f_hi = np.minimum(np.asarray(table.trq_hi) / k, float(np.max(data.traction_max)))
    keep = f_hi >= f_lo
    e_top = float(np.max(data.e_upper))
    rpm = np.maximum(np.r_[table.rpm_lo, table.rpm_hi[-1]], 0.0)
    edges = 0.5 * (rpm / vehicle.rpm_per_speed) ** 2
    edges[0] = 0.0
    w = max(1, int(np.sum(edges[:-1] < e_top)))
    edges = np.r_[edges[:w], e_top] if e_top > 0 else np.array([0.0, 1.0])
    return ColumnGrid(
        f_lo=f_lo[keep], f_hi=f_hi[keep], edges=edges, factor=table.factor[keep][:, :w]
    )


def kinetic_factors(data: ExactData, grid: ColumnGrid) -> np.ndarray:
    """``g_iab`` (N, q, w): the wheel energy spent in column b is at least ``g mρ ΔE_b`` of
    the kinetic energy gained there (traction rows; regeneration rows: its magnitude at least
    ``g mρ |ΔE_b|`` of the kinetic energy lost). Derivation in the module docstring; 0 where
    nothing is known."""
    c0 = np.asarray(data.c0, dtype=float)[:, None]
    c2x2 = (-np.asarray(data.eta, dtype=float) * data.m_rho)[:, None]  # 2 c2_i [N/(J/kg)]
    r_lo = c0 + c2x2 * grid.edges[None, :-1]  # resistance at the column's ends [N]
    r_hi = c0 + c2x2 * grid.edges[None, 1:]
    n, q, w = data.n, grid.f_lo.size, grid.edges.size - 1
    g = np.zeros((n, q, w))
    for a in range(q):
        lo, hi = float(grid.f_lo[a]), float(grid.f_hi[a])
        if lo >= 0.0 and hi > 0.0:  # traction: u ℓ = mρ ΔE + R, R ≥ r_lo ℓ
            with np.errstate(divide="ignore", invalid="ignore"):
                pos = np.where(hi > r_lo, hi / (hi - r_lo), 1.0)  # ℓ ≥ mρΔE/(F_hi − r_lo)
                neg = np.where(lo - r_hi > 0, 1.0 + r_lo / (lo - r_hi), 0.0)  # ℓ ≤ …/(F_lo − r_hi)
            g[:, a] = np.where(r_lo >= 0.0, pos, np.maximum(neg, 0.0))
        elif hi <= 0.0:  # regeneration: |u| ℓ = mρ|ΔE| − R, R ≤ r_hi ℓ
            least = -hi  # smallest braking magnitude of the row
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = np.where(least + r_lo > 0, 1.0 - r_hi / (least + r_lo), 0.0)
            g[:, a] = np.where(r_hi <= 0.0, 1.0, np.clip(frac, 0.0, 1.0))
    return g


def add_column_energy_bound(model: MilpModel, data: ExactData, grid: ColumnGrid) -> None:
    """Battery energy with a map as a relaxation from below (module docstring).

    Variables: row binaries ``z_ia``, row forces ``f_ia`` (kN), friction ``u^f_i``, incremental
    node energies ``δ_jb`` with filling binaries ``y_jb`` (``y_jb = 1`` ⇒ column b full, i.e.
    ``E_j ≥ ê_{b+1}``), wheel-energy parts ``W_iab`` (MJ).

    ``Σ_a z_ia = 1``; ``F_lo_a z_ia ≤ f_ia ≤ F_hi_a z_ia``; ``u_i = Σ_a f_ia − u^f_i``;
    ``E_j = Σ_b δ_jb``, ``w_b y_jb ≤ δ_jb``, ``δ_{j,b+1} ≤ w_{b+1} y_jb``;
    ``Σ_b W_iab = Δs_i f_ia``; a part has its row's sign,
    ``min(0, F_lo_a) Δs_i z_ia ≤ W_iab ≤ max(0, F_hi_a) Δs_i z_ia``;
    column b untouched by interval i ⇒ ``W_iab = 0``: ``|W_iab| ≤ M Δs_i (2 − y_ib − y_{i+1,b})``
    and ``|W_iab| ≤ M Δs_i (y_{i,b−1} + y_{i+1,b−1})``;
    kinetic part: ``W_iab ≥ g mρ (δ_{i+1,b} − δ_ib) − g mρ w_b (1 − z_ia)`` on traction rows,
    ``W_iab ≤ g mρ (δ_{i+1,b} − δ_ib) + g mρ w_b (1 − z_ia)`` on regeneration rows;
    objective ``Σ κ_ab W_iab``.
    """
    n, q, w = data.n, grid.f_lo.size, grid.edges.size - 1
    u, E = model.variables["u"], model.variables["E"]
    ds = np.asarray(data.lengths, dtype=float)
    width = grid.widths
    z = model.add_variables("row", (n, q), binary=True)
    f = model.add_variables(
        "row_force",
        (n, q),
        lb=min(0.0, float(grid.f_lo.min())) / KN,
        ub=max(0.0, float(grid.f_hi.max())) / KN,
    )
    uf = model.add_variables("u_friction", n, lb=0.0, ub=data.friction_max / KN)
    delta = model.add_variables("delta", (n + 1, w), lb=0.0, ub=np.broadcast_to(width, (n + 1, w)))
    wlo = np.minimum(0.0, grid.f_lo)[None, :, None] * ds[:, None, None] / MJ
    whi = np.maximum(0.0, grid.f_hi)[None, :, None] * ds[:, None, None] / MJ
    W = model.add_variables(
        "column_energy",
        (n, q, w),
        lb=np.broadcast_to(wlo, (n, q, w)),
        ub=np.broadcast_to(whi, (n, q, w)),
    )
    model.add_constraints("one_row", [(z, 1.0)], lo=1.0, hi=1.0)
    model.add_constraints(
        "row_force_low", [(f.ravel(), 1.0), (z.ravel(), -np.tile(grid.f_lo / KN, n))], lo=0.0
    )
    model.add_constraints(
        "row_force_high", [(f.ravel(), 1.0), (z.ravel(), -np.tile(grid.f_hi / KN, n))], hi=0.0
    )
    model.add_constraints("row_force_sum", [(u, 1.0), (f, -1.0), (uf, 1.0)], lo=0.0, hi=0.0)
    model.add_constraints("column_fill", [(delta, 1.0), (E, -1.0)], lo=0.0, hi=0.0)
    if w > 1:
        y = model.add_variables("column_full", (n + 1, w - 1), binary=True)
        model.add_constraints(
            "column_full_low",
            [(delta[:, :-1].ravel(), 1.0), (y.ravel(), -np.tile(width[:-1], n + 1))],
            lo=0.0,
        )
        model.add_constraints(
            "column_full_next",
            [(delta[:, 1:].ravel(), 1.0), (y.ravel(), -np.tile(width[1:], n + 1))],
            hi=0.0,
        )
    model.add_constraints(
        "column_energy_sum", [(W, 1.0), (f, -(ds[:, None] * KN / MJ))], lo=0.0, hi=0.0
    )
    flat = W.reshape(n, q * w)
    zz = np.repeat(z, w, axis=1)  # z_ia per (a, b)
    lo_ab = np.repeat(np.minimum(0.0, grid.f_lo), w)[None, :] * ds[:, None] / MJ
    hi_ab = np.repeat(np.maximum(0.0, grid.f_hi), w)[None, :] * ds[:, None] / MJ
    model.add_constraints(
        "column_energy_low", [(flat.ravel(), 1.0), (zz.ravel(), -lo_ab.ravel())], lo=0.0
    )
    model.add_constraints(
        "column_energy_high", [(flat.ravel(), 1.0), (zz.ravel(), -hi_ab.ravel())], hi=0.0
    )
    if w > 1:
        big = np.maximum(np.abs(grid.f_lo), np.abs(grid.f_hi))
        rows = np.repeat(np.arange(n), q * w)
        aa = np.tile(np.repeat(np.arange(q), w), n)
        bb = np.tile(np.arange(w), n * q)
        M = big[aa] * ds[rows] / MJ
        Wc = W.ravel()
        # above: column b untouched when both nodes have filled it (b < w−1)
        sel = bb < w - 1
        for sign in (1.0, -1.0):
            model.add_constraints(
                f"column_touch_above{'+' if sign > 0 else '-'}",
                [
                    (Wc[sel], sign),
                    (y[rows[sel], bb[sel]], M[sel]),
                    (y[rows[sel] + 1, bb[sel]], M[sel]),
                ],
                hi=2.0 * M[sel],
            )
        # below: column b untouched when neither node has filled column b−1 (b ≥ 1)
        sel = bb >= 1
        for sign in (1.0, -1.0):
            model.add_constraints(
                f"column_touch_below{'+' if sign > 0 else '-'}",
                [
                    (Wc[sel], sign),
                    (y[rows[sel], bb[sel] - 1], -M[sel]),
                    (y[rows[sel] + 1, bb[sel] - 1], -M[sel]),
                ],
                hi=0.0,
            )
    g = kinetic_factors(data, grid) * data.m_rho / MJ  # MJ per (J/kg)
    for a in range(q):
        traction = grid.f_lo[a] >= 0.0 and grid.f_hi[a] > 0.0
        regen = grid.f_hi[a] <= 0.0
        if not (traction or regen):
            continue
        ga = g[:, a, :]
        sel = ga.ravel() > 0.0
        if not sel.any():
            continue
        ii = np.repeat(np.arange(n), w)[sel]
        bcol = np.tile(np.arange(w), n)[sel]
        gs = ga.ravel()[sel]
        slack = gs * width[bcol]
        terms = [
            (W[ii, a, bcol], 1.0),
            (delta[ii + 1, bcol], -gs),
            (delta[ii, bcol], gs),
            (z[ii, a], -slack if traction else slack),
        ]
        if traction:
            model.add_constraints(f"column_kinetic({a})", terms, lo=-slack)
        else:
            model.add_constraints(f"column_kinetic({a})", terms, hi=slack)
    model.add_objective(W, np.broadcast_to(grid.factor[None, :, :], (n, q, w)))


# ---------------------------------------------------------------------------- the bound
@dataclass
class BoundSolution:
    """One solve of a bound model (SI).

    Attributes:
        status: HiGHS status word.
        bound: Lower bound [J] (HiGHS's dual bound; NaN when none).
        objective: Objective of the model's point [J] (NaN without a point).
        E: Node energies of the point [J/kg] (empty without a point).
        u: Forces of the point [N].
        t: Time variables [s].
    """

    status: str
    bound: float
    objective: float
    E: np.ndarray
    u: np.ndarray
    t: np.ndarray


class BoundModel:
    """The relaxation of the module docstring in a live HiGHS object (cuts can be added)."""

    def __init__(
        self,
        data: ExactData,
        vehicle: Vehicle,
        efficiency_map: EfficiencyMap | None,
        cuts: Sequence[Cut],
        *,
        threads: int | None = None,
        mip_rel_gap: float = BOUND_MIP_GAP,
    ) -> None:
        deadline_max = replace(data, deadline="max")
        self.data = deadline_max
        model = MilpModel("certify")
        add_exact_variables(model, deadline_max)
        add_force_recursion(model, deadline_max)
        grid: ColumnGrid | None = None
        if efficiency_map is None:
            self._split_energy(model, deadline_max)
            self.kind = "lp"
        else:
            rpm_top = vehicle.rpm_per_speed * math.sqrt(2.0 * float(np.max(data.e_upper)))
            grid = column_grid(cell_table(efficiency_map, vehicle, rpm_top), vehicle, deadline_max)
            add_column_energy_bound(model, deadline_max, grid)
            self.kind = "milp"
        add_deadline(model, deadline_max)
        add_comfort_terms(model, deadline_max)
        self.model = model
        self.h = model.to_highs()
        configure(
            self.h,
            threads=threads,
            mip_rel_gap=mip_rel_gap,
            feasibility_tolerance=FEASIBILITY_TOL,
            tuning=self.kind == "milp",  # an incumbent is handed over (start_from)
        )
        self.grid = grid
        self.n_cuts = 0
        self.add_cuts([c for c in cuts if self._valid(c)])

    @staticmethod
    def _split_energy(model: MilpModel, data: ExactData) -> None:
        add_force_split(model, data)  # the exact model's no-map energy block (exact)

    def _valid(self, cut: Cut) -> bool:
        """A 1-D standstill tangent holds only where this model fixes that node at 0."""
        if not cut.standstill:
            return True
        j = cut.interval if cut.standstill == "start" else cut.interval + 1
        E = self.model.variables["E"]
        lo, hi = self.model.lower[E[j]], self.model.upper[E[j]]
        return bool(lo == hi == 0.0)

    def add_cuts(self, cuts: Sequence[Cut]) -> None:
        """Tangent rows ``t_i − g0 E_i − g1 E_{i+1} ≥ c``."""
        if not cuts:
            return
        E, t = self.model.variables["E"], self.model.variables["t"]
        idx: list[int] = []
        val: list[float] = []
        ptr: list[int] = []
        for c in cuts:
            ptr.append(len(idx))
            idx += [int(t[c.interval]), int(E[c.interval]), int(E[c.interval + 1])]
            val += [1.0, -c.g0, -c.g1]
        self.h.addRows(
            len(cuts),
            np.array([c.c for c in cuts]),
            np.full(len(cuts), INF),
            len(idx),
            np.array(ptr, dtype=np.int32),
            np.array(idx, dtype=np.int32),
            np.array(val),
        )
        self.n_cuts += len(cuts)

    def start_from(self, E: np.ndarray) -> bool:
        """Hand HiGHS the model's point at the node energies ``E`` (a plan that meets the
        cuts and the deadline) as its incumbent: a solve with ``E`` fixed, then ``E`` freed.
        Returns whether such a point exists."""
        h = self.h
        cols = np.asarray(self.model.variables["E"], dtype=np.int32)
        lo, hi = self.model.lower[cols], self.model.upper[cols]
        e = np.clip(np.asarray(E, dtype=float), lo, hi)
        h.changeColsBounds(cols.size, cols, e, e)
        status = status_word(run(h))
        x = np.asarray(h.getSolution().col_value) if status == "optimal" else None
        h.changeColsBounds(cols.size, cols, lo, hi)
        if x is None:
            return False
        h.setSolution(x.size, np.arange(x.size, dtype=np.int32), x)
        return True

    def solve(self, budget: TimeBudget) -> BoundSolution:
        """Run HiGHS within the budget; the dual bound and the point (SI)."""
        h = self.h
        left = budget.remaining()
        if left <= 0.0:
            budget.record("time limit")
            return BoundSolution("time limit", math.nan, math.nan, *(np.zeros(0),) * 3)
        limit = h.getRunTime() + max(left, 1e-3) if math.isfinite(left) else math.inf
        configure(h, time_limit=limit)
        status = status_word(run(h))
        budget.record(status)
        info = h.getInfo()
        if status == "optimal" and self.kind == "lp":
            bound = float(info.objective_function_value) * MJ
        elif status in ("optimal", *EARLY_STOP) and math.isfinite(info.mip_dual_bound):
            bound = float(info.mip_dual_bound) * MJ
        else:
            bound = math.nan
        if not (status == "optimal" or (status in EARLY_STOP and has_point(h))):
            return BoundSolution(status, bound, math.nan, *(np.zeros(0),) * 3)
        x = np.asarray(h.getSolution().col_value)
        var = self.model.variables
        return BoundSolution(
            status,
            bound,
            float(info.objective_function_value) * MJ,
            x[var["E"]],
            self._in_rows(x[var["u"]] * KN, x),
            x[var["t"]],
        )

    def _in_rows(self, u: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Forces moved into the torque row the model chose: rows are closed here, cells
        half-open in the simulator, so a force on an inner upper edge (which the model may
        charge at the lower row's efficiency) is lowered by :data:`~expert.cells.TORQUE_MARGIN`,
        which the true dynamics then charge that row's efficiency."""
        if self.grid is None:
            return u
        rows = x[self.model.variables["row"]].argmax(axis=1)
        top = self.grid.f_hi[rows] - TORQUE_MARGIN
        inner = (rows < self.grid.f_hi.size - 1) & (self.grid.f_hi[rows] > 0.0)
        return np.where(inner & (u > top), np.maximum(top, self.grid.f_lo[rows]), u)

    def violated_cuts(self, sol: BoundSolution) -> list[Cut]:
        """Tangents at the point for the intervals whose exact time exceeds ``t_i``."""
        d = self.data
        times = d.times(sol.E) - np.asarray(d.time_offset)
        n = d.n
        return [
            cut_at(d, i, float(sol.E[i]), float(sol.E[i + 1]), (i == 0, i == n - 1))
            for i in range(n)
            if times[i] > sol.t[i] + CUT_TOL
        ]


def _land(stepper: IntervalStepper, u: np.ndarray, data: ExactData, vehicle: Vehicle) -> np.ndarray:
    """``u`` with the last force re-fitted so that the replay ends at ``E_N`` exactly (a force
    moved into its row changes the node energies by ~1e-3 J/kg, enough to stop short of a
    standstill end)."""
    u = np.array(u, dtype=float)
    e = float(data.e_start)
    for i in range(u.size - 1):
        step = stepper.step(i, e, float(u[i]))
        if step.stalled:
            return u
        e = float(step.E1)
    u[-1] = stepper.force_to(u.size - 1, e, data.e_end, vehicle.u_min, vehicle.u_max)
    return u


def _objective(traj: Trajectory, comfort: float) -> float:
    u = np.asarray(traj.forces, dtype=float)
    return traj.total_battery_energy + comfort * float(np.sum(np.abs(np.diff(u))))


def lower_bound(
    result: ExactResult,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None,
    *,
    arrival_tol: float = ARRIVAL_TOL,
    threads: int | None = None,
    time_limit: float | None = None,
) -> tuple[Certificate | None, ExactResult]:
    """The certificate of a closed-form plan, and the plan to report (the bound model's own
    plan when it is on time and better, module docstring).

    Returns ``(None, result)`` when no bound is available: no model data or cuts, or the
    bound model stopped (time limit) or failed without a dual bound.
    """
    t0 = time.perf_counter()
    data = result.data
    if data is None or not result.cuts:
        return None, result
    cap = max(BOUND_TIME_MIN, BOUND_TIME_FACTOR * result.solve_seconds)
    budget = TimeBudget(cap if time_limit is None else min(cap, time_limit))
    bm = BoundModel(data, vehicle, efficiency_map, result.cuts, threads=threads)
    comfort = data.comfort
    best_obj = _objective(result.trajectory, comfort)
    best = result
    bound = -math.inf
    solves = 0
    improved = False
    stepper = IntervalStepper(result.route, vehicle, efficiency_map) if bm.kind == "milp" else None
    if bm.kind == "milp":
        bm.start_from(np.asarray(result.solution.E, dtype=float))
    for _ in range(MAX_BOUND_ROUNDS):
        sol = bm.solve(budget)
        solves += 1
        if math.isfinite(sol.bound):
            bound = max(bound, sol.bound)
        if sol.status not in ("optimal", *EARLY_STOP) or stepper is None or sol.E.size == 0:
            break
        traj = replay(stepper, _land(stepper, sol.u, data, vehicle), data.e_start)
        late = math.inf if traj.stalled else traj.arrival_time - data.trip_time
        on_time = late <= arrival_tol and (data.deadline != "equal" or late >= -arrival_tol)
        if on_time and not traj.overspeed:
            obj = _objective(traj, comfort)
            if obj < best_obj:
                best_obj, improved = obj, True
                best = _as_result(result, sol, traj, bm, comfort)
            break
        new = bm.violated_cuts(sol)
        if not new or sol.status != "optimal":
            break
        bm.add_cuts(new)
    if not math.isfinite(bound):
        return None, result
    cert = Certificate(
        lower_bound_J=bound,
        objective_J=best_obj,
        model=bm.kind,
        solves=solves,
        seconds=time.perf_counter() - t0,
        improved=improved,
    )
    return cert, best


def _as_result(
    old: ExactResult, sol: BoundSolution, traj: Trajectory, bm: BoundModel, comfort: float
) -> ExactResult:
    """The bound model's plan as an :class:`ExactResult` (forces as replayed)."""
    u = np.asarray(traj.forces, dtype=float)
    cells = [max(c, key=lambda p: p[2])[:2] if c else (0, 0) for c in traj.cells]
    battery = np.asarray(traj.battery_energy, dtype=float)
    comfort_J = comfort * float(np.sum(np.abs(np.diff(u))))
    solution = ExactSolution(
        status="optimal",
        E=np.asarray(sol.E, dtype=float),
        u=u,
        t=np.asarray(sol.t, dtype=float),
        objective=sol.objective,
        comfort=comfort_J,
        cells=[(int(r), int(c)) for r, c in cells],
        mip_gap=0.0,
        battery=battery,
        bound=sol.bound,
    )
    notes = dict(old.notes)
    notes["improved_by_bound_model"] = True
    out = replace(
        old,
        solution=solution,
        trajectory=traj,
        model_energy=sol.objective - comfort_J,
        n_cuts=bm.n_cuts,
        notes=notes,
    )
    out.notes["energy_discrepancy"] = out.discrepancy
    return out


def certified_status(gap: float, tolerance: float) -> str:
    """``"optimal"`` when the certified gap is within ``tolerance`` (the MIP gap tolerance,
    1e-4 = 0.01 % by default), else ``"feasible (certified gap x %)"``."""
    if gap <= tolerance * (1.0 + 1e-9) + 1e-12:
        return "optimal"
    return f"feasible (certified gap {100.0 * gap:.3g} %)"


def certify_result(
    result: ExactResult,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None,
    *,
    arrival_tol: float = ARRIVAL_TOL,
    threads: int | None = None,
    time_limit: float | None = None,
) -> ExactResult:
    """``result`` (or the bound model's better plan) with ``notes["certificate"]``
    (:meth:`Certificate.to_dict`, or ``None`` with ``notes["certificate_note"]`` saying why).

    No certificate for a solve cut short (``notes["stopped"]``), nor when the bound model
    stops. The bound model's plan is only taken for a route without journey windows or stops
    and a vehicle without acceleration limits (the bound model leaves those constraints out,
    which keeps it a relaxation but not a source of plans for them).
    """
    if "stopped" in result.notes:
        result.notes.update(certificate=None, certificate_note="solve stopped: no bound")
        return result
    cert, best = lower_bound(
        result,
        vehicle,
        efficiency_map,
        arrival_tol=arrival_tol,
        threads=threads,
        time_limit=time_limit,
    )
    plain = not getattr(result.route, "has_windows", False) and not _accel_limited(vehicle)
    if cert is not None and cert.improved and not plain:
        assert result.data is not None, "lower_bound returns no certificate without data"
        cert = replace(
            cert, objective_J=_objective(result.trajectory, result.data.comfort), improved=False
        )
        best = result
    if cert is None:
        result.notes.update(certificate=None, certificate_note="bound model gave no bound")
        return result
    best.notes["certificate"] = cert.to_dict()
    return best


def _accel_limited(vehicle: Vehicle) -> bool:
    return any(
        getattr(vehicle, name, None) is not None
        for name in ("max_acceleration", "max_deceleration")
    )
