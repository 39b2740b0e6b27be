"""How finely the exact expert cuts a route, and how far its energy is from the converged one.

The exact formulation holds one constant force per control interval, so its optimum depends on
the mesh: the energy ``J(h)`` falls towards the continuous optimum ``J*`` as the intervals
shrink. This module estimates ``J(h) − J*`` from one solved plan, per interval, and refines
where that pays.

**Split gain of one interval.** Cut interval ``i`` (length ``L``, node energies ``E_i``,
``E_{i+1}`` of the plan) in two halves with their own constant forces, and let the energy
``E_m`` at the cut be free. With the neighbours held fixed, the change is priced by the plan's
Lagrangian: battery energy, plus the comfort term, plus ``μ`` times the interval time, where
``μ = −∂J/∂T`` [J/s] is the price of time (the dual of the deadline row of the plan's LP,
:func:`time_price`; the same LP at the plan's tangents has the plan as optimum). The split gain

    Δ_i = ℒ_i(one force) − min over E_m of ℒ_i(two forces)

is ≥ 0 (``E_m`` at the one-force trajectory's mid energy gives the same plan) and is, to first
order, the energy saved by splitting interval ``i`` in the whole problem: the time it saves or
costs is traded at ``μ`` elsewhere on the route. The two-piece problem uses the model's own
exact interval dynamics (:class:`~expert.blocks.exact.ExactData`: exact for thesis-type
vehicles, the converged surrogate for general ones), its force limits, the power envelope at the
pieces' ends, the speed limit of the segment and, where the vehicle has them, the acceleration
limits at the pieces' ends and on their mean. ``min`` is a grid search over the ``E_m`` the force
limits allow, refined once around the best point: all intervals at once, in numpy (a few
milliseconds per hundred intervals, plus one LP solve for ``μ``).

**Distance to the converged energy.** With constant forces the local error of an interval of
length ``h`` is ``O(h²)`` relative to its energy — inside a regime change (the control switches
inside the interval) and on smooth arcs alike — so halving removes 3/4 of it: ``Δ_i = ¾ e_i``
with ``e_i`` the interval's own error, and ``e_i = (4/3) Δ_i`` (the Richardson extrapolation of
the local halving). :func:`estimate` reports ``Σ e_i`` as ``discretisation_error_pct``, the
estimated ``(J(h) − J*)/J`` in per cent.

**Adaptive default** (:func:`solve_adaptive`): start on intervals of at most ``coarse_length``
(1000 m; halved while that mesh cannot meet the deadline), solve, estimate; while the estimate
exceeds ``tol_pct`` (0.2 %), cut every interval into the fewest ``k_i`` equal parts with
``e_i/k_i² + f_i/k_i ≤ ε`` (``e`` the second-order, ``f`` the first-order error below; at most
:data:`MAX_PARTS`, none shorter than :data:`MIN_LENGTH`), with the largest ``ε`` whose predicted
remainder is at most :data:`TARGET_SHARE` of the tolerance (error equidistribution), and solve
again (warm for thesis-type vehicles). Intervals with small gains stay long, so regime changes
and power-limited arcs get short intervals and cruising or coasting stretches keep long ones.

Which mesh a solve uses (:func:`resolve_mesh`; the ``max_interval_length`` option of
``formulation="exact"``, ``--max-interval-length`` on the command line): a length in metres
(every segment cut into equal intervals no longer than it), ``"adaptive"``, or ``"route"`` (the
route's intervals as given). The default is ``"adaptive"`` for general vehicles (Davis ``r1``,
power limits: the TTOBench trains) and ``"route"`` for thesis-type vehicles, whose route
intervals are the thesis formulation's control intervals (the thesis routes' objectives are
those of their 20 intervals); every plan without a map reports the estimate of its mesh.
With an efficiency map there is no estimate (the map loop of
:mod:`expert.formulations.exact.closed_form` refines at the RPM column edges instead) and
``"adaptive"`` is refused.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from limetime_env import Route, Vehicle
from limetime_env.cliutil import show

DEFAULT_TOL_PCT = 0.2
"""Stop refining when the estimated distance to the converged energy is at most this [%]."""

COARSE_LENGTH = 1000.0
"""Longest interval of the adaptive default's first mesh [m]."""

MIN_COARSE_LENGTH = 50.0
"""Shortest first mesh the adaptive default tries when a coarser one cannot meet the deadline
(each try halves the length) [m]."""

MAX_PARTS = 8
"""Most pieces one interval is cut into per refinement (the estimate is a local one)."""

MIN_LENGTH = 5.0
"""Shortest interval the adaptive refinement creates [m]."""

MAX_LEVELS = 6
"""Most solves of the adaptive default."""

TARGET_SHARE = 0.5
"""Each refinement aims at this share of the tolerance (the estimate of the next mesh is
rarely as small as predicted: interactions between intervals, new regime changes)."""
"""Most solves of the adaptive default."""

RICHARDSON = 4.0 / 3.0
"""``e_i / Δ_i`` for a local error of order ``h²`` (module docstring)."""

MESH_WORDS = ("adaptive", "route")
"""The words ``max_interval_length`` takes besides a length."""

_GOLDEN_STEPS = 60
_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_Z, _W = np.polynomial.legendre.leggauss(24)
_Z = 0.5 * (_Z + 1.0)
_W = 0.5 * _W


def resolve_mesh(value: Any, closed_form: bool) -> float | str:
    """The mesh of a solve: a length [m], ``"adaptive"`` or ``"route"`` (module docstring).

    ``None`` gives the default: ``"route"`` for a thesis-type vehicle (``closed_form``),
    ``"adaptive"`` otherwise.

    Raises:
        ValueError: Not a positive finite length nor one of :data:`MESH_WORDS`.
    """
    if value is None:
        return "route" if closed_form else "adaptive"
    if isinstance(value, str) and value in MESH_WORDS:
        return value
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0.0):
        raise ValueError(
            f"max_interval_length must be a positive length [m], 'adaptive' or 'route', "
            f"got {show(value)}"
        )
    return number


@dataclass(frozen=True)
class Estimate:
    """The a-posteriori discretisation estimate of one plan (module docstring).

    Attributes:
        gains: Split gain ``Δ_i`` per interval with its neighbours fixed [J] (≥ 0).
        errors: Its second-order error ``e_i = (4/3) Δ_i`` per interval [J].
        first_order: The first-order error of the power rows per interval, twice their
            relaxation gain (:func:`relaxation_gains`) [J].
        time_price: ``μ`` [J/s] used to price interval time.
        reference: Objective the per cent figure is relative to [J].
    """

    gains: np.ndarray
    errors: np.ndarray
    first_order: np.ndarray
    time_price: float
    reference: float

    @property
    def error_J(self) -> float:
        """Estimated ``J(h) − J*`` [J]."""
        return float(np.sum(self.errors) + np.sum(self.first_order))

    def remainder(self, parts: np.ndarray) -> float:
        """Predicted error [J] after cutting interval ``i`` into ``parts[i]`` pieces."""
        k = np.asarray(parts, dtype=float)
        return float(np.sum(self.errors / k**2) + np.sum(self.first_order / k))

    @property
    def error_pct(self) -> float:
        """Estimated ``(J(h) − J*)/J`` [%]."""
        return 100.0 * self.error_J / max(abs(self.reference), 1.0)


def _times(E0: np.ndarray, E1: np.ndarray, phi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Exact interval time of the linear model
    (:meth:`expert.blocks.interval_time.IntervalShape.time`) elementwise on broadcast arrays;
    ``inf`` where both ends are at standstill."""
    y0 = np.sqrt(2.0 * np.maximum(E0, 0.0))
    y1 = np.sqrt(2.0 * np.maximum(E1, 0.0))
    s = y0 + y1
    safe = np.where(s > 0.0, s, 1.0)
    z = _Z
    x = z * (2.0 * y0[..., None] + (y1 - y0)[..., None] * z) / safe[..., None]
    w = phi[..., None] / (1.0 + eta[..., None] * phi[..., None] * x)
    out = 2.0 / safe * (w @ _W)
    return np.where(s > 0.0, out, np.inf)


def _battery(
    u: np.ndarray, length: np.ndarray, e_hi: np.ndarray, regen_max: np.ndarray, d: Any
) -> np.ndarray:
    """Battery energy [J] of a constant force ``u`` over ``length`` whose top energy is
    ``e_hi`` (the electric braking force is limited by ``regen_max`` and ``P_regen/v``)."""
    regen = np.broadcast_to(regen_max, np.broadcast(u, regen_max).shape)
    if d.regen_power is not None:
        v = np.sqrt(2.0 * np.maximum(e_hi, 1e-12))
        regen = np.minimum(regen, d.regen_power / v)
    electric = np.minimum(np.maximum(-u, 0.0), regen)
    return length * (np.maximum(u, 0.0) * d.traction_factor - d.regen_factor * electric)


def split_gains(
    data: Any,
    E: np.ndarray,
    u: np.ndarray,
    mu: float,
    segment_e_upper: np.ndarray,
    *,
    max_acceleration: float | None = None,
    max_deceleration: float | None = None,
) -> np.ndarray:
    """Split gain ``Δ_i`` [J] of every interval of a plan (module docstring).

    Args:
        data: The plan's :class:`~expert.blocks.exact.ExactData`.
        E: The plan's node energies [J/kg], (N+1,).
        u: The plan's forces [N], (N,).
        mu: Price of time [J/s].
        segment_e_upper: Largest energy inside each interval (its speed limit) [J/kg], (N,).
        max_acceleration, max_deceleration: Limits on ``dv/dt`` [m/s²] (positive) or ``None``.
    """
    E = np.asarray(E, dtype=float)
    u = np.asarray(u, dtype=float)
    n = data.n
    L = np.asarray(data.lengths, dtype=float)
    eta = np.asarray(data.eta, dtype=float) * np.ones(n)
    c0 = np.asarray(data.c0, dtype=float)
    m_rho = float(data.m_rho)
    half = 0.5 * L
    phi_h = np.where(eta != 0.0, np.expm1(eta * half) / np.where(eta != 0.0, eta, 1.0), half)
    a_h = np.exp(eta * half)
    k_h = m_rho / phi_h
    u_hi = np.asarray(data.traction_max, dtype=float) * np.ones(n)
    r_max = np.asarray(data.regen_max, dtype=float) * np.ones(n)
    u_lo = -(r_max + data.friction_max)
    E0, E1 = E[:-1], E[1:]
    lam = float(data.comfort)
    u_prev = np.r_[np.nan, u[:-1]]
    u_next = np.r_[u[1:], np.nan]

    def comfort(*forces: np.ndarray) -> np.ndarray:
        total = np.zeros(np.broadcast(*forces).shape)
        for f0, f1 in zip(forces[:-1], forces[1:], strict=True):
            total = total + np.nan_to_num(np.abs(f1 - f0), nan=0.0)
        return lam * total

    # the plan as it is, by the same formulas (one force; its time split at the mid energy)
    e_mid1 = a_h * E0 + (u - c0) / k_h
    one = (
        _battery(u, L, np.fmax(E0, E1), r_max, data)
        + mu * (_times(E0, e_mid1, phi_h, eta) + _times(e_mid1, E1, phi_h, eta))
        + comfort(u_prev, u, u_next)
    )

    # E_m that the force limits allow for both halves, within the segment's speed limit
    lo = np.maximum.reduce(
        [a_h * E0 + (u_lo - c0) / k_h, (E1 - (u_hi - c0) / k_h) / a_h, np.zeros(n)]
    )
    hi = np.minimum.reduce(
        [a_h * E0 + (u_hi - c0) / k_h, (E1 - (u_lo - c0) / k_h) / a_h, segment_e_upper]
    )
    hi = np.maximum(hi, lo)

    def cost(Em: np.ndarray) -> np.ndarray:
        col = (slice(None), None)
        e0, e1 = E0[col], E1[col]
        ua = k_h[col] * (Em - a_h[col] * e0) + c0[col]
        ub = k_h[col] * (e1 - a_h[col] * Em) + c0[col]
        # the parent's power rows (at both its nodes) bound both halves, and the new node's
        # own: what splitting relaxes is priced separately (relaxation_gains)
        top_a = top_b = np.fmax(np.fmax(e0, e1), Em)
        ta = _times(e0, Em, phi_h[col], eta[col])
        tb = _times(Em, e1, phi_h[col], eta[col])
        h = half[col]
        total = (
            _battery(ua, h, top_a, r_max[col], data)
            + _battery(ub, h, top_b, r_max[col], data)
            + mu * (ta + tb)
            + comfort(u_prev[col], ua, ub, u_next[col])
        )
        bad = ~np.isfinite(total)
        if data.traction_power is not None:
            P = data.traction_power * (1.0 + 1e-9)
            bad |= ua * np.sqrt(2.0 * top_a) > P
            bad |= ub * np.sqrt(2.0 * top_b) > P
        for lim, sign in ((max_acceleration, 1.0), (max_deceleration, -1.0)):
            if lim is None:
                continue
            # dv/dt = dE/ds = (u − c0)/(mρ) + η E at both ends of each piece, and the mean
            for f, x0, x1, t in ((ua, e0, Em, ta), (ub, Em, e1, tb)):
                for x in (x0, x1):
                    bad |= sign * ((f - c0[col]) / m_rho + eta[col] * x) > lim * (1 + 1e-6)
                dv = np.sqrt(2.0 * np.maximum(x1, 0.0)) - np.sqrt(2.0 * np.maximum(x0, 0.0))
                bad |= sign * dv / np.where(t > 0, t, np.inf) > lim * (1 + 1e-6)
        return np.where(bad, np.inf, total)

    # convex in E_m on the interval of E_m that the limits allow, which holds the plan's own
    # mid energy: a golden-section search on each side of it
    start = np.clip(e_mid1, lo, hi)
    two = cost(start[:, None])[:, 0]
    for a0, b0, towards_b in ((lo, start, True), (start, hi, False)):
        a, b = a0.copy(), b0.copy()
        for _ in range(_GOLDEN_STEPS):
            x1 = b - _PHI * (b - a)
            x2 = a + _PHI * (b - a)
            f = cost(np.stack([x1, x2], axis=1))
            left = f[:, 0] <= f[:, 1]  # the minimum is in [a, x2]
            # both infeasible: the feasible part is on the plan's side
            left = np.where(np.isinf(f[:, 0]) & np.isinf(f[:, 1]), not towards_b, left)
            b = np.where(left, x2, b)
            a = np.where(left, a, x1)
        two = np.minimum(two, cost(np.stack([a, 0.5 * (a + b), b], axis=1)).min(axis=1))
    gain = np.where(np.isfinite(one) & np.isfinite(two), one - two, 0.0)
    return np.maximum(gain, 0.0)


@dataclass(frozen=True)
class Prices:
    """Duals of the plan's LP (:func:`lp_prices`).

    Attributes:
        time: ``μ = −∂J/∂T`` [J/s].
        traction: ``−∂J/∂(bound)`` of the traction power row at each interval's two nodes
            [J/N], (N, 2) (0 without a power limit).
        regen: The same for the regenerative power rows [J/N], (N, 2).
    """

    time: float
    traction: np.ndarray
    regen: np.ndarray


def lp_prices(result: Any, route: Route, vehicle: Vehicle) -> Prices:
    """The plan's prices: duals of the deadline row and of the power-envelope rows in the
    plan's LP rebuilt with tangents of every interval time at the plan's node energies (and
    the power tangents at the plan, :func:`expert.formulations.exact.general.tangent_refs`); that LP
    is convex with the plan as its optimum, so its duals are the plan's prices. Zeros when the LP
    does not solve."""
    from expert.blocks.exact import KN, MJ
    from expert.formulations.exact.closed_form import build_lp
    from expert.formulations.exact.cuts import cut_at

    data = result.data
    n = data.n
    E = np.asarray(result.solution.E, dtype=float)
    zero = Prices(0.0, np.zeros((n, 2)), np.zeros((n, 2)))
    lp = build_lp(route, vehicle, None, data)
    lp.add_exact_time_cuts(
        [cut_at(data, i, E[i], E[i + 1], (i == 0, i == n - 1)) for i in range(n)]
    )
    if data.traction_power is not None or data.regen_power is not None:
        from expert.formulations.exact.general import tangent_refs

        lp.set_power_tangents(tangent_refs(data, E, np.asarray(result.solution.u), vehicle))
    sol = lp.solve()
    if sol.status != "optimal":
        return zero
    duals = np.asarray(lp.h.getSolution().row_dual, dtype=float)
    scale = MJ / KN  # rows in kN, objective in MJ
    power = {"traction": np.zeros((n, 2)), "regen": np.zeros((n, 2))}
    for (kind, i, side), row in getattr(lp, "_power_rows", {}).items():
        if kind in power:
            power[kind][i, side] = abs(float(duals[row])) * scale
    mu = abs(float(duals[lp.rows["deadline"].start])) * MJ  # times in s
    return Prices(mu, power["traction"], power["regen"])


def relaxation_gains(
    data: Any, E: np.ndarray, u: np.ndarray, prices: Prices, segment_e_upper: np.ndarray
) -> np.ndarray:
    """First-order gain [J] of splitting each interval from its power-envelope rows: a half
    with a lower top speed ``v`` may use ``min(F, P/v)`` instead of the row's ``P/v_node``,
    worth the row's dual times the relaxation, over half the interval (module docstring)."""
    E = np.asarray(E, dtype=float)
    n = data.n
    L = np.asarray(data.lengths, dtype=float)
    eta = np.asarray(data.eta, dtype=float) * np.ones(n)
    c0 = np.asarray(data.c0, dtype=float)
    half = 0.5 * L
    phi_h = np.where(eta != 0.0, np.expm1(eta * half) / np.where(eta != 0.0, eta, 1.0), half)
    e_mid = np.exp(eta * half) * E[:-1] + (np.asarray(u) - c0) * phi_h / data.m_rho
    e_mid = np.clip(e_mid, 0.0, segment_e_upper)
    tops = (np.fmax(E[:-1], e_mid), np.fmax(e_mid, E[1:]))
    gain = np.zeros(n)
    for power, force, nu in (
        (data.traction_power, np.asarray(data.traction_max) * np.ones(n), prices.traction),
        (data.regen_power, np.asarray(data.regen_max) * np.ones(n), prices.regen),
    ):
        if power is None:
            continue
        for side, node in ((0, E[:-1]), (1, E[1:])):
            bound = power / np.sqrt(2.0 * np.maximum(node, 1e-12))
            for top in tops:
                relaxed = np.minimum(force, power / np.sqrt(2.0 * np.maximum(top, 1e-12)))
                gain += 0.5 * nu[:, side] * np.maximum(relaxed - bound, 0.0)
    return gain


def segment_energy_limits(route: Route, vehicle: Vehicle, margin: float = 0.0) -> np.ndarray:
    """Largest kinetic energy inside each interval [J/kg]: its own speed limit (and
    ``V_max``), less the relative ``margin`` the model's node bounds carry."""
    v = np.minimum(np.asarray(route.speed_limits, dtype=float), vehicle.max_speed)
    return 0.5 * v * v * (1.0 - margin)


def estimate(result: Any, vehicle: Vehicle) -> Estimate | None:
    """The discretisation estimate of an exact result (module docstring); ``None`` with an
    efficiency map (no constant efficiencies to price a split with) or without model data."""
    data = result.data
    if data is None or result.solution.cells is not None or not result.solution.has_values:
        return None
    route = result.route
    margin = 0.0 if not np.any(np.asarray(data.time_offset)) else 1e-5
    prices = lp_prices(result, route, vehicle)
    E = np.asarray(result.solution.E, dtype=float)
    u = np.asarray(data.forces(E))
    e_up = segment_energy_limits(route, vehicle, margin)
    local = split_gains(
        data,
        E,
        u,
        prices.time,
        e_up,
        max_acceleration=getattr(vehicle, "max_acceleration", None),
        max_deceleration=getattr(vehicle, "max_deceleration", None),
    )
    first = relaxation_gains(data, E, u, prices, e_up)
    reference = float(result.energy + result.solution.comfort)
    return Estimate(local, RICHARDSON * local, 2.0 * first, prices.time, reference)


def parts_to_cut(est: Estimate, route: Route, tol_pct: float) -> np.ndarray:
    """Pieces per interval for the next mesh: ``k_i`` with ``e_i/k_i² + f_i/k_i ≤ ε``
    (1 … :data:`MAX_PARTS`, none shorter than :data:`MIN_LENGTH`; ``e`` second-, ``f``
    first-order errors) for the largest ``ε`` whose predicted remainder is at most half of
    ``tol_pct`` (module docstring)."""
    e = np.asarray(est.errors, dtype=float)
    f = np.asarray(est.first_order, dtype=float)
    lengths = np.asarray(route.lengths, dtype=float)
    cap = np.clip(np.floor(lengths / MIN_LENGTH), 1, MAX_PARTS)
    target = TARGET_SHARE * tol_pct / 100.0 * max(abs(est.reference), 1.0)

    def parts(eps: float) -> np.ndarray:
        # the smallest k with e/k² + f/k ≤ eps: the positive root of eps k² − f k − e = 0
        k = np.ceil((f + np.sqrt(f * f + 4.0 * eps * e)) / (2.0 * eps) - 1e-9)
        return np.clip(k, 1, cap)

    top = float(np.max(e + f)) if e.size else 0.0
    if top <= 0.0 or est.remainder(parts(top)) <= target:
        return np.ones(e.size, dtype=int)
    lo, hi = top * 1e-9, top
    if est.remainder(parts(lo)) > target:  # the caps bind: cut as far as allowed
        return parts(lo).astype(int)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if est.remainder(parts(mid)) <= target:
            lo = mid
        else:
            hi = mid
    return parts(lo).astype(int)


def cut(route: Route, parts: np.ndarray) -> Route:
    """``route`` with interval ``i`` cut into ``parts[i]`` equal intervals."""
    segs = []
    for seg, k in zip(route.segments, parts, strict=True):
        segs.extend([replace(seg, length=seg.length / int(k))] * int(k))
    return route.replace(segments=tuple(segs))


def attach(result: Any, vehicle: Vehicle, mode: str, levels: list[dict[str, Any]]) -> Any:
    """Record the mesh and its estimate in ``result.notes``: ``n_intervals``,
    ``discretisation_error_pct`` (``None`` without an estimate) and ``discretisation``
    (the mode and, for the adaptive default, each level)."""
    est = None
    if "stopped" not in result.notes:
        est = estimate(result, vehicle)
    pct = None if est is None else est.error_pct
    result.notes["n_intervals"] = result.route.n
    result.notes["discretisation_error_pct"] = pct
    result.notes["discretisation"] = {
        "mesh": mode,
        "n_intervals": result.route.n,
        "error_pct": pct,
        "time_price_J_per_s": None if est is None else est.time_price,
        "levels": levels,
    }
    return result


def solve_adaptive(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: Any = None,
    *,
    tol_pct: float = DEFAULT_TOL_PCT,
    coarse_length: float = COARSE_LENGTH,
    max_levels: int = MAX_LEVELS,
    **options: Any,
) -> Any:
    """The adaptive default (module docstring): an
    :class:`~expert.formulations.exact.closed_form.ExactResult` whose notes hold ``n_intervals``,
    ``discretisation_error_pct`` and each level.

    ``options`` are those of :func:`expert.formulations.exact.closed_form.solve_thesis_type`
    (thesis-type vehicles) or :func:`expert.formulations.exact.general.solve_general`;
    ``time_limit`` bounds all levels together, and when it runs out the last finished level's plan
    is returned, marked ``notes["stopped"]``.

    Raises:
        ValueError: With an efficiency map (no estimate to refine by).
    """
    from expert.errors import InfeasiblePlanError, SolveStopped
    from expert.formulations.exact.closed_form import (
        expand_forces,
        is_closed_form,
        replay,
        solve_thesis_type,
    )
    from expert.formulations.exact.general import solve_general
    from expert.formulations.exact.model import TimeBudget
    from limetime_env.simulator import IntervalStepper

    if efficiency_map is not None:
        raise ValueError(
            "max_interval_length 'adaptive' needs constant efficiencies (with an efficiency map "
            "the solve refines at the map's RPM columns); give a length in metres or 'route'"
        )
    t0 = time.perf_counter()
    if options.get("budget") is None:
        options["budget"] = TimeBudget(options.get("time_limit"))
    closed = is_closed_form(vehicle)
    if not closed:
        options.pop("mip_rel_gap", None)

    def solve_on(mesh: Route, warm: Any = None) -> Any:
        if not closed:
            return solve_general(mesh, vehicle, **options)
        if warm is None:
            return solve_thesis_type(mesh, vehicle, **options)
        return solve_thesis_type(mesh, vehicle, warm_E=warm[0], warm_u=warm[1], **options)

    length = coarse_length
    while True:  # a coarse mesh may not reach the deadline: halve it until it does
        try:
            result = solve_on(route.split(length))
            break
        except InfeasiblePlanError:
            if length / 2.0 < MIN_COARSE_LENGTH:
                raise
            length /= 2.0
    levels: list[dict[str, Any]] = []
    while True:
        est = estimate(result, vehicle) if "stopped" not in result.notes else None
        levels.append(
            {
                "n_intervals": result.route.n,
                "energy_J": result.energy,
                "error_pct": None if est is None else est.error_pct,
                "seconds": time.perf_counter() - t0,
            }
        )
        if est is None or est.error_pct <= tol_pct or len(levels) >= max_levels:
            break
        parts = parts_to_cut(est, result.route, tol_pct)
        if np.all(parts == 1):
            break
        finer = cut(result.route, parts)
        warm = None
        if closed:
            warm_u = expand_forces(result.route, finer, np.asarray(result.solution.u))
            warm_E = replay(IntervalStepper(finer, vehicle), warm_u, 0.5 * route.v_start**2).E
            warm = (warm_E, warm_u)
        try:
            result = solve_on(finer, warm)
        except SolveStopped as stop:
            result.notes.update(stopped=stop.status, stopped_gap=None)
            break
    result = attach(result, vehicle, "adaptive", levels)
    result.notes["discretisation"]["coarse_length_m"] = length
    result.solve_seconds = time.perf_counter() - t0
    return result


def solve_mesh(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: Any,
    max_interval_length: Any,
    *,
    tol_pct: float | None = None,
    **options: Any,
) -> Any:
    """The exact result on the mesh that ``max_interval_length`` names (:func:`resolve_mesh`),
    with :func:`attach`'s notes; ``tol_pct`` the adaptive mesh's tolerance
    (:data:`DEFAULT_TOL_PCT` when ``None``; only an adaptive mesh takes one), ``options`` as
    for :func:`solve_adaptive`."""
    from expert.formulations.exact.closed_form import is_closed_form, solve_thesis_type
    from expert.formulations.exact.general import solve_general

    closed = is_closed_form(vehicle)
    mesh = resolve_mesh(max_interval_length, closed)
    if mesh == "adaptive":
        tol = DEFAULT_TOL_PCT if tol_pct is None else float(tol_pct)
        return solve_adaptive(route, vehicle, efficiency_map, tol_pct=tol, **options)
    if tol_pct is not None:
        raise ValueError(
            f"discretisation_tol {tol_pct!r}: only the adaptive mesh refines to a tolerance, "
            f"and max_interval_length {max_interval_length!r} gives mesh {mesh!r}; use "
            "max_interval_length='adaptive' (--max-interval-length adaptive)"
        )
    mesh_route = route if mesh == "route" else route.split(float(mesh))
    if closed:
        result = solve_thesis_type(mesh_route, vehicle, efficiency_map, **options)
    else:
        options.pop("mip_rel_gap", None)
        result = solve_general(mesh_route, vehicle, **options)
    label = "route" if mesh == "route" else f"uniform {float(mesh):g} m"
    return attach(result, vehicle, label, [])
