"""Constraint blocks of the mixed logical dynamical model (thesis §2.1, after Wang et al. 2013).

Each function adds one named block to a :class:`~expert.milp.model.MilpModel`; its docstring
states the mathematics first. Index conventions: intervals ``i = 0 … N−1`` (force ``u_i``),
nodes ``i = 0 … N`` (kinetic energy ``E_i`` per unit mass, time ``t_i``).

PWA expressions (``f(E_i)``, ``g(E_i)``) are returned as :class:`NodeExpr`, a linear
expression per node in the region variables, so the time, speed and RPM blocks can use either
region formulation (the thesis's δ/z, or the compact disaggregated one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from expert.milp.model import MilpModel
from expert.problem import Problem
from expert.pwa import PwaFunction


@dataclass(frozen=True)
class NodeExpr:
    """``expr_i = Σ_terms coef · x[cols_i] + constant_i`` for every node ``i``.

    Attributes:
        terms: ``(cols, coefs)`` with ``cols`` of shape (N+1, k) and ``coefs`` broadcast to it.
        constant: Constant part, shape (N+1,).
    """

    terms: tuple[tuple[np.ndarray, np.ndarray], ...]
    constant: np.ndarray

    def rows(self, nodes: slice, scale: np.ndarray | float = 1.0) -> list[tuple]:
        """Terms of ``scale · expr`` at ``nodes`` (one row per node), for a row block."""
        scale = np.asarray(scale, dtype=float)
        out = []
        for cols, coefs in self.terms:
            c = cols[nodes]
            k = np.broadcast_to(np.asarray(coefs, dtype=float), cols.shape)[nodes]
            out.append((c, k * scale.reshape((-1,) + (1,) * (c.ndim - 1))))
        return out

    def value(self, x: np.ndarray) -> np.ndarray:
        """Value at every node for the solution ``x``."""
        total = self.constant.copy()
        for cols, coefs in self.terms:
            vals = np.asarray(x)[cols] * np.broadcast_to(coefs, cols.shape)
            total += vals.reshape(cols.shape[0], -1).sum(axis=1)
        return total


@dataclass(frozen=True)
class PwaRegions:
    """Region variables of one PWA formulation and how to read them.

    Attributes:
        kind: ``"thesis"`` (δ/z, eqs. 4–6) or ``"compact"`` (one binary per region).
        expression: ``fn -> NodeExpr`` giving ``fn(E_i)`` in the region variables.
        region: ``x -> region index per node``.
    """

    kind: str
    expression: Callable[[PwaFunction], NodeExpr]
    region: Callable[[np.ndarray], np.ndarray]


# ---------------------------------------------------------------------------- variables
def add_state_variables(model: MilpModel, problem: Problem) -> None:
    """Force, kinetic energy and time, with their bounds (thesis §1.1 boundary conditions).

    ``u_min ≤ u_i ≤ u_max``; ``0 ≤ E_i ≤ V_i²/2`` with ``V_i`` the node speed limit (the lower
    of the two adjacent segments' and ``V_max``: SPEC §5's ``E ≤ V_i²/2`` at both nodes of
    segment i, kept as column bounds); ``E_0 = v_start²/2``, ``E_N = v_end²/2``; ``t_0 = 0``,
    ``t_i ≥ 0``.
    """
    n, veh = problem.n, problem.vehicle
    model.add_variables("u", n, lb=veh.u_min, ub=veh.u_max)
    e_lo = np.zeros(n + 1)
    e_hi = problem.e_upper.copy()
    e_lo[0] = e_hi[0] = problem.e_start
    e_lo[-1] = e_hi[-1] = problem.e_end
    model.add_variables("E", n + 1, lb=e_lo, ub=e_hi)
    t_hi = np.full(n + 1, np.inf)
    t_hi[0] = 0.0
    model.add_variables("t", n + 1, lb=0.0, ub=t_hi)


# ---------------------------------------------------------------------------- dynamics
def add_energy_dynamics(model: MilpModel, problem: Problem) -> None:
    """Exact kinetic-energy recursion (thesis §2.1, SPEC §3).

    ``E_{i+1} − A_i E_i − B_i u_i = C_i`` with ``A_i = e^{ηΔs_i}``, ``B_i = ζ φ_i``,
    ``C_i = γ_i φ_i``, ``φ_i = (e^{ηΔs_i} − 1)/η`` (:mod:`expert.problem`).
    """
    A, B, C = problem.dynamics
    E, u = model.variables["E"], model.variables["u"]
    model.add_constraints("energy_dynamics", [(E[1:], 1.0), (E[:-1], -A), (u, -B)], lo=C, hi=C)


# ---------------------------------------------------------------------------- PWA regions
def _indicator_weights(fn: PwaFunction, n_ind: int) -> tuple[np.ndarray, np.ndarray]:
    """Weights of ``z`` and ``δ`` so that ``fn(E) = α_n E + β_n + w_z·z + w_δ·δ``.

    Three regions: the thesis's vectors ``[−α3, α2−α3, α1−α2+α3]`` on ``(z1, z2, z3)`` (and the
    same in β on ``δ``). Otherwise the telescoping form ``w_j = α_j − α_{j+1}`` on the border
    indicators, which equals the thesis's form for three regions because ``δ3 = δ1 δ2 = δ1``.
    """
    a, b = np.asarray(fn.slopes), np.asarray(fn.intercepts)
    if fn.n_regions == 3 and n_ind == 3:
        wz = np.array([-a[2], a[1] - a[2], a[0] - a[1] + a[2]])
        wd = np.array([-b[2], b[1] - b[2], b[0] - b[1] + b[2]])
        return wz, wd
    return a[:-1] - a[1:], b[:-1] - b[1:]


def add_pwa_regions(model: MilpModel, problem: Problem) -> PwaRegions:
    """Region detection of thesis eqs. (4)–(6), shared by the time and speed PWA.

    For every node and inner border ``E_j`` (``E_min = 0``, ``E_max`` the tables' top)::

        (4)  (E_max − E_j) δ_j ≤ E_max − E,    (E_min − E_j) δ_j ≤ E − E_j
             i.e. δ_j = 1 ⇒ E ≤ E_j and δ_j = 0 ⇒ E ≥ E_j
        (5)  three regions only: δ3 = δ1 δ2:  δ3 ≤ δ1,  δ3 ≤ δ2,  δ1 + δ2 − δ3 ≤ 1
        (6)  z_j = δ_j E:  E_min δ_j ≤ z_j ≤ E_max δ_j,
             E − E_max (1 − δ_j) ≤ z_j ≤ E − E_min (1 − δ_j)

    and ``fn(E) = α_n E + β_n + Σ_j w^z_j z_j + w^δ_j δ_j`` (:func:`_indicator_weights`). At a
    border both neighbouring regions are allowed (the thesis's inequalities are not strict).
    """
    pwa = problem.pwa
    n_nodes, borders = problem.n + 1, np.asarray(pwa.borders)
    inner = borders[1:-1]
    e_min, e_max = float(borders[0]), float(borders[-1])
    E = model.variables["E"]
    nb = inner.size
    if nb == 0:
        return PwaRegions(
            "thesis",
            lambda fn: NodeExpr(
                ((E[:, None], np.array([fn.slopes[0]])),), np.full(n_nodes, fn.intercepts[0])
            ),
            lambda x: np.zeros(n_nodes, dtype=int),
        )
    n_ind = 3 if pwa.n_regions == 3 else nb
    delta = model.add_variables("delta", (n_nodes, n_ind), binary=True)
    z = model.add_variables("z", (n_nodes, n_ind), lb=0.0, ub=e_max)
    labels = [f"{i},{j + 1}" for i in range(n_nodes) for j in range(nb)]
    Eb = np.repeat(E, nb).reshape(n_nodes, nb)
    d = delta[:, :nb]
    model.add_constraints(
        "pwa_region_upper",
        [(Eb.ravel(), 1.0), (d.ravel(), np.tile(e_max - inner, n_nodes))],
        hi=e_max,
        labels=labels,
    )
    model.add_constraints(
        "pwa_region_lower",
        [(Eb.ravel(), 1.0), (d.ravel(), -np.tile(e_min - inner, n_nodes))],
        lo=np.tile(inner, n_nodes),
        labels=labels,
    )
    if n_ind == 3:
        d1, d2, d3 = delta[:, 0], delta[:, 1], delta[:, 2]
        model.add_constraints("pwa_product_1", [(d3, 1.0), (d1, -1.0)], hi=0.0)
        model.add_constraints("pwa_product_2", [(d3, 1.0), (d2, -1.0)], hi=0.0)
        model.add_constraints("pwa_product_3", [(d1, 1.0), (d2, 1.0), (d3, -1.0)], hi=1.0)
    labels = [f"{i},{j + 1}" for i in range(n_nodes) for j in range(n_ind)]
    Ez = np.repeat(E, n_ind)
    zf, df = z.ravel(), delta.ravel()
    model.add_constraints("pwa_z_max", [(zf, 1.0), (df, -e_max)], hi=0.0, labels=labels)
    model.add_constraints("pwa_z_min", [(zf, 1.0), (df, -e_min)], lo=0.0, labels=labels)
    model.add_constraints(
        "pwa_z_below_E", [(zf, 1.0), (Ez, -1.0), (df, -e_min)], hi=-e_min, labels=labels
    )
    model.add_constraints(
        "pwa_z_above_E", [(zf, 1.0), (Ez, -1.0), (df, -e_max)], lo=-e_max, labels=labels
    )

    def expression(fn: PwaFunction) -> NodeExpr:
        wz, wd = _indicator_weights(fn, n_ind)
        terms = ((E[:, None], np.array([fn.slopes[-1]])), (z, wz), (delta, wd))
        return NodeExpr(terms, np.full(n_nodes, fn.intercepts[-1]))

    def region(x: np.ndarray) -> np.ndarray:
        dv = np.rint(np.asarray(x)[delta[:, :nb]]).astype(int)
        return nb - dv.sum(axis=1)

    return PwaRegions("thesis", expression, region)


def add_pwa_region_cuts(model: MilpModel, problem: Problem) -> None:
    """Valid inequalities for the δ/z regions (``valid_cuts=True``, the default; speed only).

    With ``δ_0 = 0``, ``δ_n = 1``, ``z_0 = 0``, ``z_n = E`` (n regions, inner borders
    ``δ_1 … δ_{n−1}``), region ``m`` holds ``r_m = δ_m − δ_{m−1}`` and ``e_m = z_m − z_{m−1}``,
    and at every binary point of eqs. (4)–(6) ``e_m = r_m E`` with ``E_{m−1} ≤ E ≤ E_m``, so::

        E_{m−1} (δ_m − δ_{m−1}) ≤ z_m − z_{m−1} ≤ E_m (δ_m − δ_{m−1})      m = 1 … n

    and, with three regions, ``δ3 = δ1`` and ``z3 = z1``. They cut off only fractional points:
    the feasible set and the optimum of the thesis model are unchanged, but the LP relaxation
    becomes that of the compact region formulation (one binary per region).
    """
    if "delta" not in model.variables:
        return
    E, delta, z = model.variables["E"], model.variables["delta"], model.variables["z"]
    borders = np.asarray(problem.pwa.borders)
    n, nb = problem.pwa.n_regions, borders.size - 2
    for m in range(1, n + 1):
        for bound, sense in ((borders[m - 1], "from"), (borders[m], "to")):
            # e_m − bound · r_m, with the constant (from δ_n = 1) moved to the right-hand side
            if m <= nb:
                terms, const = [(z[:, m - 1], 1.0), (delta[:, m - 1], -bound)], 0.0
            else:
                terms, const = [(E, 1.0)], -bound
            if m >= 2:
                terms += [(z[:, m - 2], -1.0), (delta[:, m - 2], bound)]
            name = f"pwa_cut_region{m}_{sense}"
            if sense == "from":
                model.add_constraints(name, terms, lo=-const)
            else:
                model.add_constraints(name, terms, hi=-const)
    if delta.shape[1] == 3:
        d1, d3, z1, z3 = delta[:, 0], delta[:, 2], z[:, 0], z[:, 2]
        model.add_constraints("pwa_cut_delta3", [(d3, 1.0), (d1, -1.0)], lo=0.0, hi=0.0)
        model.add_constraints("pwa_cut_z3", [(z3, 1.0), (z1, -1.0)], lo=0.0, hi=0.0)


def add_pwa_regions_compact(model: MilpModel, problem: Problem) -> PwaRegions:
    """One binary per node and region, with the kinetic energy split by region (convex hull).

    ``Σ_m r_im = 1``; ``E_i = Σ_m e_im``; ``E_{m−1} r_im ≤ e_im ≤ E_m r_im``; then
    ``fn(E_i) = Σ_m α_m e_im + β_m r_im``. Same feasible set in (E, fn(E)) as eqs. (4)–(6) —
    borders closed on both sides — with a tighter LP relaxation.
    """
    pwa = problem.pwa
    n_nodes, nr = problem.n + 1, pwa.n_regions
    borders = np.asarray(pwa.borders)
    lo, hi = borders[:-1], borders[1:]
    E = model.variables["E"]
    r = model.add_variables("region", (n_nodes, nr), binary=True)
    e = model.add_variables(
        "E_region", (n_nodes, nr), lb=0.0, ub=np.broadcast_to(hi, (n_nodes, nr))
    )
    model.add_constraints("pwa_one_region", [(r, 1.0)], lo=1.0, hi=1.0)
    model.add_constraints("pwa_energy_split", [(E, 1.0), (e, -1.0)], lo=0.0, hi=0.0)
    labels = [f"{i},{m}" for i in range(n_nodes) for m in range(nr)]
    model.add_constraints(
        "pwa_region_from",
        [(e.ravel(), 1.0), (r.ravel(), -np.tile(lo, n_nodes))],
        lo=0.0,
        labels=labels,
    )
    model.add_constraints(
        "pwa_region_to",
        [(e.ravel(), 1.0), (r.ravel(), -np.tile(hi, n_nodes))],
        hi=0.0,
        labels=labels,
    )

    def expression(fn: PwaFunction) -> NodeExpr:
        terms = ((e, np.asarray(fn.slopes)), (r, np.asarray(fn.intercepts)))
        return NodeExpr(terms, np.zeros(n_nodes))

    def region(x: np.ndarray) -> np.ndarray:
        return np.argmax(np.asarray(x)[r], axis=1)

    return PwaRegions("compact", expression, region)


# ---------------------------------------------------------------------------- time
def add_pwa_time(model: MilpModel, problem: Problem, regions: PwaRegions) -> None:
    """Trapezoidal running time with the PWA ``f`` (thesis eq. 3 and its PWA form).

    ``t_{i+1} − t_i − Δs_i (f(E_i) + f(E_{i+1})) = 0``, ``f(E) ≈ 1/(2√(2E))`` (Table 7).
    """
    f = regions.expression(problem.pwa.time)
    t = model.variables["t"]
    ds = np.asarray(problem.route.lengths)
    rhs = ds * (f.constant[:-1] + f.constant[1:])
    terms = [(t[1:], 1.0), (t[:-1], -1.0)]
    terms += f.rows(slice(0, -1), -ds) + f.rows(slice(1, None), -ds)
    model.add_constraints("pwa_time", terms, lo=rhs, hi=rhs)


def add_time_budget(model: MilpModel, problem: Problem) -> None:
    """The deadline: ``t_N = T_max`` (``deadline="equal"``, thesis) or ``t_N ≤ T_max``
    (``deadline="max"``)."""
    t = model.variables["t"]
    T = problem.trip_time
    lo = T if problem.deadline == "equal" else -np.inf
    model.add_constraints("time_budget", [(t[-1:], 1.0)], lo=lo, hi=T, labels=["arrival"])


# ---------------------------------------------------------------------------- objective
def add_comfort(model: MilpModel, problem: Problem) -> None:
    """Comfort term ``λ Σ_i |u_{i+1} − u_i|`` through ``Y_i ≥ ±(u_{i+1} − u_i)`` (thesis eq. 7).

    Skipped when λ = 0.
    """
    if problem.comfort == 0.0 or problem.n < 2:
        return
    assert problem.comfort is not None, "Problem.__post_init__ resolves comfort to a float"
    u = model.variables["u"]
    Y = model.add_variables("Y", problem.n - 1, lb=0.0)
    model.add_constraints("comfort_up", [(Y, 1.0), (u[1:], -1.0), (u[:-1], 1.0)], lo=0.0)
    model.add_constraints("comfort_down", [(Y, 1.0), (u[1:], 1.0), (u[:-1], -1.0)], lo=0.0)
    model.add_objective(Y, problem.comfort)


def add_wheel_energy_objective(model: MilpModel, problem: Problem) -> None:
    """Literature energy ``Σ_i u_i Δs_i`` (braking counted negative; thesis eq. 7, n = 1)."""
    model.add_objective(model.variables["u"], np.asarray(problem.route.lengths))


def add_weighted_energy_objective(
    model: MilpModel, problem: Problem, k_plus: np.ndarray, k_minus: np.ndarray
) -> None:
    """Battery energy with fixed per-interval efficiencies (warm-start heuristic only).

    ``u_i = u⁺_i − u⁻_i``, ``u⁺, u⁻ ≥ 0``; objective ``Σ_i Δs_i (k⁺_i u⁺_i − k⁻_i u⁻_i)``,
    convex because ``k⁻_i ≤ 1 ≤ k⁺_i`` (regeneration returns less than traction draws).
    """
    n = problem.n
    up = model.add_variables("u_plus", n, lb=0.0)
    um = model.add_variables("u_minus", n, lb=0.0)
    model.add_constraints(
        "force_sign_split", [(model.variables["u"], 1.0), (up, -1.0), (um, 1.0)], lo=0.0, hi=0.0
    )
    ds = np.asarray(problem.route.lengths)
    model.add_objective(up, ds * np.asarray(k_plus))
    model.add_objective(um, -ds * np.asarray(k_minus))


def add_time_objective(model: MilpModel, problem: Problem) -> None:
    """Feasibility diagnostics: minimise (``min_time``) or maximise (``max_time``) ``t_N``."""
    sign = 1.0 if problem.objective == "min_time" else -1.0
    model.add_objective(model.variables["t"][-1:], sign)
