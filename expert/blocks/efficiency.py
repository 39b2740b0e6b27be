"""Constraint blocks of the efficiency map (thesis §2.2): literal and compact.

Both count battery energy per interval as ``E_batt,i = Δs_i · k_cell · u_i`` with
``k = 1/η`` on traction rows and ``k = η`` on regeneration rows (SPEC §4,
:mod:`expert.cells`). Motor torque ``TRQ_i = (r_w/i_g) u_i``; motor speed from the PWA speed
``g`` (Table 8) at the interval's two nodes, ``RPM_i = c_rpm · (g(E_i) + g(E_{i+1}))/2`` with
``c_rpm = 60 i_g/(2π r_w)`` (thesis eq. 8 with ``v_PWA``; the thesis does not say which speed of
a segment it uses, we take the mean of its two nodes and both formulations share the choice).

**Literal** (``limetime-literal``): the thesis's torque and RPM threshold binaries (eqs. 9, 10),
the revised binaries ``dr``, the product binaries ``d_chosen`` and the per-segment efficiency,
plus two things the thesis leaves open:

* *exactly one cell per segment*, ``Σ_ab d_chosen_iab = 1``. As written, at ``TRQ = trq_max``
  every torque binary may be 0, so no cell is chosen, the efficiency is 0 and — with energy
  ``u Δs / η`` linearised as below — traction would cost nothing;
* the bilinear energy ``u_i Δs_i / η_i`` (a continuous force times a variable efficiency) is
  linearised exactly with one force copy per cell, ``w_iab = d_chosen_iab · u_i`` (McCormick
  inequalities, exact because ``d_chosen`` is binary), so ``E_batt,i = Δs_i Σ_ab k_ab w_iab``.

The thesis's rounding step (eq. 11) is left out: HiGHS returns integral binaries, and eq. 11 as
printed gives ``dr_round = 1 − dr`` (for ``dr = 1``: ``0.5 dr_round ≤ 0``), not a rounding.

**Compact** (``limetime``): one binary ``x_ic`` per interval and *merged* cell (neighbouring
cells of a row with equal efficiency are one cell, :func:`expert.cells.merge_cells`) with
``Σ_c x_ic = 1``, the force split over the cells (``u_i = Σ_c w_ic``,
``trq_lo_c/k · x_ic ≤ w_ic ≤ trq_hi_c/k · x_ic``) and the mean PWA speed bounded by the chosen
cell's RPM range (``Σ_c v_lo_c x_ic ≤ v̄_i ≤ Σ_c v_hi_c x_ic``). Cell edges are closed in both
forms and merging keeps every (torque, RPM, efficiency) choice, so both forms have the same
feasible set in ``(u, E, t)`` and cost, hence the same optimum.

Why the compact form is still not trivial to solve: its LP relaxation can put an interval's
whole force into the most efficient cell with a fraction of its binary and park the rest of the
binary in a zero-force cell at another speed; that point lies in the convex hull of every
single interval's disjunction, so only branching (or coupling across intervals) removes it.
"""

from __future__ import annotations

import numpy as np

from expert.blocks.mld import NodeExpr
from expert.cells import CellTable, MergedCells
from expert.milp.model import MilpModel
from expert.problem import Problem


def _labels(*dims: int) -> list[str]:
    return [",".join(map(str, k)) for k in np.ndindex(*dims)]


# ---------------------------------------------------------------------------- literal
def add_pwa_speed(model: MilpModel, problem: Problem, speed: NodeExpr) -> np.ndarray:
    """PWA speed at every node (Table 8, same regions as the time PWA): ``v_i − g(E_i) = 0``."""
    v = model.add_variables("v_pwa", problem.n + 1, lb=-np.inf, ub=np.inf)
    model.add_constraints(
        "pwa_speed",
        [(v, 1.0)] + speed.rows(slice(None), -1.0),
        lo=speed.constant,
        hi=speed.constant,
    )
    return v


def add_torque(model: MilpModel, problem: Problem, cells: CellTable) -> np.ndarray:
    """Motor torque ``TRQ_i − (r_w/i_g) u_i = 0`` (§2.2.1; the thesis's ≤ and ≥ pair as one row)."""
    trq = model.add_variables("TRQ", problem.n, lb=cells.trq_lo[0], ub=cells.trq_hi[-1])
    k = problem.vehicle.torque_per_force
    model.add_constraints("torque", [(trq, 1.0), (model.variables["u"], -k)], lo=0.0, hi=0.0)
    return trq


def add_rpm(model: MilpModel, problem: Problem, cells: CellTable, v_pwa: np.ndarray) -> np.ndarray:
    """Motor speed ``RPM_i − c_rpm (v_i + v_{i+1})/2 = 0`` (thesis eq. 8 with the PWA speed)."""
    rpm = model.add_variables("RPM", problem.n, lb=-np.inf, ub=np.inf)
    half = 0.5 * problem.vehicle.rpm_per_speed
    model.add_constraints(
        "rpm", [(rpm, 1.0), (v_pwa[:-1], -half), (v_pwa[1:], -half)], lo=0.0, hi=0.0
    )
    return rpm


def _threshold_binaries(
    model: MilpModel, name: str, value: np.ndarray, edges: np.ndarray, v_min: float, v_max: float
) -> np.ndarray:
    """``d_a = 1 ⇔ value ≤ edge_a`` for every upper edge (eqs. 9, 10)::

    (v_max − edge_a) d_a ≤ v_max − value,   (v_min − edge_a) d_a ≤ value − edge_a
    """
    n, q = value.size, edges.size
    d = model.add_variables(f"d_{name}", (n, q), binary=True)
    vv = np.repeat(value, q)
    labels = _labels(n, q)
    model.add_constraints(
        f"{name}_below_edge",
        [(vv, 1.0), (d.ravel(), np.tile(v_max - edges, n))],
        hi=v_max,
        labels=labels,
    )
    model.add_constraints(
        f"{name}_above_edge",
        [(vv, 1.0), (d.ravel(), -np.tile(v_min - edges, n))],
        lo=np.tile(edges, n),
        labels=labels,
    )
    return d


def add_torque_binaries(
    model: MilpModel, problem: Problem, cells: CellTable, trq: np.ndarray
) -> np.ndarray:
    """Torque threshold binaries, thesis eq. (9): ``d_trq_a = 1 ⇔ TRQ ≤ trq_a``."""
    return _threshold_binaries(
        model, "trq", trq, cells.trq_hi, float(cells.trq_lo[0]), float(cells.trq_hi[-1])
    )


def add_rpm_binaries(
    model: MilpModel, problem: Problem, cells: CellTable, rpm: np.ndarray
) -> np.ndarray:
    """RPM threshold binaries, thesis eq. (10): ``d_rpm_b = 1 ⇔ RPM ≤ rpm_b`` (``rpm_min = 0``)."""
    return _threshold_binaries(model, "rpm", rpm, cells.rpm_hi, 0.0, float(cells.rpm_hi[-1]))


def add_revised_binaries(model: MilpModel, name: str, d: np.ndarray) -> np.ndarray:
    """Revised binaries (§2.2.2): ``dr_1 = d_1``, ``dr_a = d_a − d_{a−1}`` (one ``=`` row each)."""
    n, q = d.shape
    dr = model.add_variables(f"dr_{name}", (n, q), binary=True)
    model.add_constraints(
        f"revised_{name}_first", [(dr[:, 0], 1.0), (d[:, 0], -1.0)], lo=0.0, hi=0.0
    )
    if q > 1:
        terms = [(dr[:, 1:].ravel(), 1.0), (d[:, 1:].ravel(), -1.0), (d[:, :-1].ravel(), 1.0)]
        labels = [f"{i},{a}" for i in range(n) for a in range(1, q)]
        model.add_constraints(f"revised_{name}", terms, lo=0.0, hi=0.0, labels=labels)
    return dr


def add_product_binaries(model: MilpModel, dr_trq: np.ndarray, dr_rpm: np.ndarray) -> np.ndarray:
    """``d_chosen_iab = dr_trq_ia · dr_rpm_ib`` (§2.2.2)::

    d_chosen ≤ dr_trq,   d_chosen ≤ dr_rpm,   dr_trq + dr_rpm − d_chosen ≤ 1
    """
    n, q = dr_trq.shape
    w = dr_rpm.shape[1]
    dc = model.add_variables("d_chosen", (n, q, w), binary=True)
    dt = np.repeat(dr_trq[:, :, None], w, axis=2)
    drr = np.repeat(dr_rpm[:, None, :], q, axis=1)
    labels = _labels(n, q, w)
    flat = dc.ravel(), dt.ravel(), drr.ravel()
    model.add_constraints("chosen_le_trq", [(flat[0], 1.0), (flat[1], -1.0)], hi=0.0, labels=labels)
    model.add_constraints("chosen_le_rpm", [(flat[0], 1.0), (flat[2], -1.0)], hi=0.0, labels=labels)
    model.add_constraints(
        "chosen_ge_both", [(flat[1], 1.0), (flat[2], 1.0), (flat[0], -1.0)], hi=1.0, labels=labels
    )
    return dc


def add_one_cell(model: MilpModel, chosen: np.ndarray) -> None:
    """Exactly one map cell per segment: ``Σ_ab d_chosen_iab = 1`` (added to the thesis)."""
    n = chosen.shape[0]
    model.add_constraints("one_cell", [(chosen.reshape(n, -1), 1.0)], lo=1.0, hi=1.0)


def add_segment_efficiency(model: MilpModel, cells: CellTable, chosen: np.ndarray) -> np.ndarray:
    """Per-segment efficiency ``η_i = Σ_ab η_ab d_chosen_iab`` (Table 5's sum of products)."""
    n = chosen.shape[0]
    eta = model.add_variables("eta", n, lb=0.0, ub=1.0)
    model.add_constraints(
        "segment_efficiency",
        [(eta, 1.0), (chosen.reshape(n, -1), -cells.efficiency.ravel())],
        lo=0.0,
        hi=0.0,
    )
    return eta


def add_battery_energy_literal(
    model: MilpModel, problem: Problem, cells: CellTable, chosen: np.ndarray
) -> np.ndarray:
    """Exact linearisation of ``u_i Δs_i / η_i`` (see the module docstring).

    McCormick for ``w = d·u`` with binary ``d`` and ``u_min ≤ u ≤ u_max``::

        u_min d ≤ w ≤ u_max d,   u − u_max (1 − d) ≤ w ≤ u − u_min (1 − d)

    ``E_batt,i − Δs_i Σ_ab k_ab w_iab = 0``; the objective counts ``Σ_i E_batt,i``.
    """
    n, q, wn = chosen.shape
    veh = problem.vehicle
    umin, umax = veh.u_min, veh.u_max
    w = model.add_variables("u_cell", (n, q, wn), lb=umin, ub=umax)
    uu = np.repeat(model.variables["u"], q * wn)
    labels = _labels(n, q, wn)
    wf, df = w.ravel(), chosen.ravel()
    model.add_constraints("u_cell_max", [(wf, 1.0), (df, -umax)], hi=0.0, labels=labels)
    model.add_constraints("u_cell_min", [(wf, 1.0), (df, -umin)], lo=0.0, labels=labels)
    model.add_constraints(
        "u_cell_ge_u", [(wf, 1.0), (uu, -1.0), (df, -umax)], lo=-umax, labels=labels
    )
    model.add_constraints(
        "u_cell_le_u", [(wf, 1.0), (uu, -1.0), (df, -umin)], hi=-umin, labels=labels
    )
    batt = model.add_variables("E_batt", n, lb=-np.inf, ub=np.inf)
    ds = np.asarray(problem.route.lengths)
    coef = -ds[:, None] * cells.factor.ravel()[None, :]
    model.add_constraints("battery_energy", [(batt, 1.0), (w.reshape(n, -1), coef)], lo=0.0, hi=0.0)
    model.add_objective(batt, 1.0)
    return batt


def add_cell_cuts(
    model: MilpModel, problem: Problem, cells: CellTable, chosen: np.ndarray, rpm: np.ndarray
) -> None:
    """Valid inequalities for the literal cell selection (``valid_cuts=True``, the default).

    ``d_chosen_iab = 1`` implies ``dr_trq_ia = dr_rpm_ib = 1``, i.e. torque in row a and RPM in
    column b (eqs. 9, 10 and the revised binaries), and exactly one cell is chosen, so at every
    binary point::

        Σ_ab u_cell_iab = u_i
        trq_lo_a/k · d_chosen_iab ≤ u_cell_iab ≤ trq_hi_a/k · d_chosen_iab
        Σ_ab rpm_lo_b d_chosen_iab ≤ RPM_i ≤ Σ_ab rpm_hi_b d_chosen_iab

    They remove only fractional points; with them the LP relaxation is at least as tight as the
    compact formulation's, so the literal form can be solved to proven optimality.
    """
    n, q, wn = chosen.shape
    k = problem.vehicle.torque_per_force
    w = model.variables["u_cell"]
    labels = _labels(n, q, wn)
    lo_u = np.broadcast_to((cells.trq_lo / k)[None, :, None], (n, q, wn)).ravel()
    hi_u = np.broadcast_to((cells.trq_hi / k)[None, :, None], (n, q, wn)).ravel()
    wf, df = w.ravel(), chosen.ravel()
    u = model.variables["u"]
    model.add_constraints("cut_force_split", [(u, 1.0), (w.reshape(n, -1), -1.0)], lo=0.0, hi=0.0)
    model.add_constraints("cut_cell_torque_from", [(wf, 1.0), (df, -lo_u)], lo=0.0, labels=labels)
    model.add_constraints("cut_cell_torque_to", [(wf, 1.0), (df, -hi_u)], hi=0.0, labels=labels)
    flat = chosen.reshape(n, -1)
    r_lo = np.broadcast_to(cells.rpm_lo[None, None, :], (n, q, wn)).reshape(n, -1)
    r_hi = np.broadcast_to(cells.rpm_hi[None, None, :], (n, q, wn)).reshape(n, -1)
    model.add_constraints("cut_cell_rpm_from", [(rpm, 1.0), (flat, -r_lo)], lo=0.0)
    model.add_constraints("cut_cell_rpm_to", [(rpm, 1.0), (flat, -r_hi)], hi=0.0)


# ---------------------------------------------------------------------------- compact
def add_efficiency_cells(
    model: MilpModel, problem: Problem, cells: MergedCells, speed: NodeExpr
) -> np.ndarray:
    """One binary per interval and (merged) cell, the force split over the cells.

    ``Σ_c x_ic = 1``; ``u_i = Σ_c w_ic`` with ``trq_lo_c/k · x_ic ≤ w_ic ≤ trq_hi_c/k · x_ic``
    (the convex hull of the torque disjunction); the mean PWA speed
    ``v̄_i = (g(E_i) + g(E_{i+1}))/2`` lies in the chosen cell's RPM range,
    ``Σ_c rpm_lo_c/c_rpm · x_ic ≤ v̄_i ≤ Σ_c rpm_hi_c/c_rpm · x_ic``; objective
    ``Σ_i Δs_i Σ_c k_c w_ic`` (battery energy, SPEC §4).
    """
    n, nc = problem.n, len(cells)
    veh = problem.vehicle
    k, c_rpm = veh.torque_per_force, veh.rpm_per_speed
    x = model.add_variables("cell", (n, nc), binary=True)
    w = model.add_variables("u_cell", (n, nc), lb=veh.u_min, ub=veh.u_max)
    labels = _labels(n, nc)
    model.add_constraints("one_cell", [(x, 1.0)], lo=1.0, hi=1.0)
    model.add_constraints("force_split", [(model.variables["u"], 1.0), (w, -1.0)], lo=0.0, hi=0.0)
    model.add_constraints(
        "cell_torque_from",
        [(w.ravel(), 1.0), (x.ravel(), -np.tile(cells.trq_lo / k, n))],
        lo=0.0,
        labels=labels,
    )
    model.add_constraints(
        "cell_torque_to",
        [(w.ravel(), 1.0), (x.ravel(), -np.tile(cells.trq_hi / k, n))],
        hi=0.0,
        labels=labels,
    )
    vbar = speed.rows(slice(0, -1), 0.5) + speed.rows(slice(1, None), 0.5)
    const = 0.5 * (speed.constant[:-1] + speed.constant[1:])
    v_lo = np.broadcast_to(cells.rpm_lo / c_rpm, (n, nc))
    v_hi = np.broadcast_to(cells.rpm_hi / c_rpm, (n, nc))
    model.add_constraints("cell_rpm_from", vbar + [(x, -v_lo)], lo=-const)
    model.add_constraints("cell_rpm_to", vbar + [(x, -v_hi)], hi=-const)
    ds = np.asarray(problem.route.lengths)
    model.add_objective(w, ds[:, None] * cells.factor[None, :])
    return x
