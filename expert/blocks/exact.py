"""The exact model's data and constraint blocks (SPEC §3, §5).

Index conventions: intervals ``i = 0 … N−1`` (force ``u_i``, time ``t_i``), nodes ``j = 0 … N``
(kinetic energy per unit mass ``E_j``). :class:`ExactData` holds one model's per-interval data in
SI; each block adds one named block to a :class:`~expert.milp.model.MilpModel` with forces in kN
and energies in MJ (better scaling; :data:`KN`, :data:`MJ`).

Blocks: variables (:func:`add_exact_variables`), the exact force recursion
(:func:`add_force_recursion`), traction/braking split or efficiency cells
(:func:`add_force_split`, :func:`add_efficiency_cells`), dwells (:func:`add_dwell`), the deadline
(:func:`add_deadline`), journey windows (:func:`add_windows`), acceleration limits
(:func:`add_acceleration_limits`) and comfort (:func:`add_comfort_terms`). The live model that
solves them, with the tangent cuts of the exact time, is
:class:`expert.formulations.exact.model.ExactLP`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from expert.blocks.interval_time import IntervalShape
from expert.cells import CellBoxes
from expert.milp.model import INF, MilpModel
from limetime_env.journey import Stop

KN = 1e3
"""Model force unit [N]."""

MJ = 1e6
"""Model energy unit [J]."""

WINDOW_WEIGHT_MJ_PER_S = 10.0
"""Price of one second outside a journey window with ``windows="soft"`` [MJ/s] (2.8 kWh per
second, per window bound). It is far above what a second of running time is worth in energy on
a timetable the train can keep (the optimum's marginal energy per second of slack; well below
1 MJ/s on the thesis routes and the TTOBench tracks at 1.15 × their minimum running time), so a
soft plan only leaves a window where the windows cannot all be met, and then by about as little
as the vehicle's limits allow: it buys a second of punctuality for up to 10 MJ."""


@dataclass(frozen=True)
class WindowBound:
    """One bound of a journey window, on a node time of the exact model.

    Attributes:
        label: ``"timing point 12500 m"``, ``"arrival at stop 15000 m"`` or ``"departure from
            stop 15000 m"``.
        position: Where [m].
        node: The node index.
        stop: For a departure bound, the index of the stop (in :attr:`ExactData.stops`);
            ``None`` for a passing or arrival time (the node's time).
        lower: ``True`` for an earliest bound, ``False`` for a latest one.
        value: The bound [s].
    """

    label: str
    position: float
    node: int
    stop: int | None
    lower: bool
    value: float

    def excess(self, time: float) -> float:
        """Seconds by which ``time`` lies on the wrong side of the bound (negative inside)."""
        return self.value - time if self.lower else time - self.value


@dataclass(frozen=True)
class AccelLimits:
    """Acceleration limits of the exact model, with the vehicle's true resistance (SI).

    The acceleration at a node of interval i under force ``u_i`` is ``a = (f − c0_i − c1 v −
    c2_i v²)/(mρ)`` with the applied force ``f``; :func:`add_acceleration_limits` bounds it at
    both end nodes of every interval by linear rows in ``(u_i, E)`` (see there).

    Attributes:
        max_acceleration: ``a ≤`` this [m/s²], or ``None``.
        max_deceleration: ``−a ≤`` this [m/s²] (positive), or ``None``.
        c0: True constant resistance per interval (rolling, grade, curve) [N].
        c1: Linear resistance [N/(m/s)].
        c2: True quadratic resistance per interval [N/(m/s)²].
        m_rho: Inertial mass [kg].
        v_ref: Speed [m/s] of the tangent that bounds ``c1 v`` from above (deceleration rows).
    """

    max_acceleration: float | None
    max_deceleration: float | None
    c0: np.ndarray
    c1: float
    c2: np.ndarray
    m_rho: float
    v_ref: float


@dataclass(frozen=True, eq=False)
class ExactData:
    """Per-interval data of one exact model (all SI); frozen: derive a changed copy with
    :func:`dataclasses.replace` (``shapes`` is recomputed).

    Attributes:
        lengths: Interval lengths ``Δs_i`` [m].
        eta: ``η_i = −2 c2_i/(mρ)`` [1/m] of the linear dynamics (exact for the thesis vehicle,
            a local linearisation for general vehicles).
        c0: Constant resistance ``c0_i`` [N] of the linear dynamics (effective for general
            vehicles: it absorbs the linearised ``r1 v`` term and the defect correction).
        m_rho: Inertial mass ``mρ`` [kg].
        e_upper: Upper bound of ``E_j`` (speed limits, ``V_max``) [J/kg], (N+1,).
        e_start: ``E_0`` [J/kg].
        e_end: ``E_N`` [J/kg].
        traction_max: Traction force limit per interval [N].
        regen_max: Electric braking force limit per interval [N] (positive).
        friction_max: Friction braking force limit [N] (positive).
        traction_factor: Battery per wheel energy in traction without a map (``1/η_t``).
        regen_factor: Battery per wheel energy when braking electrically (``η_r``).
        comfort: ``λ`` [J/N].
        trip_time: Deadline ``T_max`` [s].
        deadline: ``"equal"`` or ``"max"``.
        time_offset: Per-interval time added to the linear model's exact time [s] (the defect
            correction of general vehicles; 0 for the thesis vehicle).
        traction_power: Traction power limit [W] or ``None``.
        regen_power: Regenerative power limit [W] or ``None``.
        stops: The route's stops (the train rests at their nodes: ``E = 0``).
        stop_nodes: Their node indices.
        bounds: Window bounds on node times (:class:`WindowBound`), hard or soft.
        soft_windows: Penalise window violations (:attr:`window_weight`) instead of
            forbidding them.
        window_weight: Price of a second outside a window [J/s] (soft windows).
        e_lower: Lower bound of ``E_j`` (speed windows ``v_min``) [J/kg], or ``None`` (0).
        accel: Acceleration limits (:class:`AccelLimits`), or ``None``.
    """

    lengths: np.ndarray
    eta: np.ndarray
    c0: np.ndarray
    m_rho: float
    e_upper: np.ndarray
    e_start: float
    e_end: float
    traction_max: np.ndarray
    regen_max: np.ndarray
    friction_max: float
    traction_factor: float
    regen_factor: float
    comfort: float
    trip_time: float
    deadline: str = "max"
    time_offset: np.ndarray | None = None
    traction_power: float | None = None
    regen_power: float | None = None
    stops: tuple[Stop, ...] = ()
    stop_nodes: tuple[int, ...] = ()
    bounds: tuple[WindowBound, ...] = ()
    soft_windows: bool = False
    window_weight: float = WINDOW_WEIGHT_MJ_PER_S * MJ
    e_lower: np.ndarray | None = None
    accel: AccelLimits | None = None
    shapes: tuple[IntervalShape, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        shapes = tuple(
            IntervalShape(float(L), float(e)) for L, e in zip(self.lengths, self.eta, strict=True)
        )
        object.__setattr__(self, "shapes", shapes)
        if self.time_offset is None:
            object.__setattr__(self, "time_offset", np.zeros(len(self.lengths)))

    @property
    def n(self) -> int:
        """Number of intervals N."""
        return len(self.lengths)

    @property
    def recursion(self) -> tuple[np.ndarray, np.ndarray]:
        """``(a_i, k_i)`` of the exact recursion ``u_i = k_i (E_{i+1} − a_i E_i) + c0_i``:
        ``a_i = e^{η_i Δs_i}``, ``k_i = mρ/φ_i`` [N/(J/kg)]."""
        a = np.array([s.decay for s in self.shapes])
        k = np.array([self.m_rho / s.phi for s in self.shapes])
        return a, k

    def forces(self, E: np.ndarray) -> np.ndarray:
        """Force [N] per interval that joins the node energies ``E`` exactly."""
        a, k = self.recursion
        return k * (E[1:] - a * E[:-1]) + self.c0

    def times(self, E: np.ndarray) -> np.ndarray:
        """Exact interval times [s] of the linear model at the node energies ``E``."""
        return np.array(
            [s.time(float(E[i]), float(E[i + 1])) for i, s in enumerate(self.shapes)]
        ) + np.asarray(self.time_offset)

    def arrival(self, E: np.ndarray) -> float:
        """Exact arrival [s] of the node energies ``E``: the interval times summed, with the
        dwells of the stops (:meth:`schedule`)."""
        if not self.stops:
            return float(np.sum(self.times(E)))
        return float(self.schedule(E)[0][-1])

    def fixed_energy(self, j: int) -> float | None:
        """The fixed energy of node ``j`` (``E_0``, ``E_N``, 0 at a stop), else ``None``."""
        if j == 0:
            return self.e_start
        if j == self.n:
            return self.e_end
        return 0.0 if j in self.stop_nodes else None

    def fixed_pair(self, i: int) -> tuple[bool, bool]:
        """Whether the start and the end node of interval ``i`` are fixed."""
        return self.fixed_energy(i) is not None, self.fixed_energy(i + 1) is not None

    def schedule(self, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(node times, departures)`` [s] of the node energies ``E`` by the exact interval
        times and the simulator's dwell rule (:meth:`~limetime_env.route.Stop.departure_time`):
        the time of a stop node is its arrival, the departure that of each stop."""
        dt = self.times(E)
        t = np.zeros(self.n + 1)
        dep = np.zeros(len(self.stops))
        at = {j: k for k, j in enumerate(self.stop_nodes)}
        clock = 0.0
        for j in range(1, self.n + 1):
            clock += float(dt[j - 1])
            t[j] = clock
            k = at.get(j)
            if k is not None:
                clock = dep[k] = self.stops[k].departure_time(clock)
        return t, dep

    def bound_times(self, t: np.ndarray, departures: np.ndarray) -> np.ndarray:
        """The time each window bound constrains, from node times and departures [s]."""
        return np.array([t[b.node] if b.stop is None else departures[b.stop] for b in self.bounds])


# ---------------------------------------------------------------------------- blocks
def add_exact_variables(model: MilpModel, data: ExactData) -> None:
    """Node energies, force (kN) and interval times.

    ``0 ≤ E_j ≤ V_j²/2`` with ``V_j`` the node speed limit (both nodes of a segment: as E is
    monotone within an interval, the limit then holds at every point), ``E_0``, ``E_N`` fixed;
    ``−(F_regen + F_friction) ≤ u_i ≤ F_traction``; ``t_i ≥ 0``. At a stop ``E_j = 0``; a
    speed window's ``v_min`` gives ``E_j ≥ v_min²/2`` (:attr:`ExactData.e_lower`).
    """
    n = data.n
    lo, hi = np.zeros(n + 1), np.asarray(data.e_upper, dtype=float).copy()
    if data.e_lower is not None:
        lo = np.minimum(np.asarray(data.e_lower, dtype=float), hi)
    for j in data.stop_nodes:  # the train rests at a stop
        lo[j] = hi[j] = 0.0
    lo[0] = hi[0] = data.e_start
    lo[-1] = hi[-1] = data.e_end
    model.add_variables("E", n + 1, lb=lo, ub=hi)
    model.add_variables(
        "u", n, lb=-(data.regen_max + data.friction_max) / KN, ub=data.traction_max / KN
    )
    model.add_variables("t", n, lb=0.0)


def add_force_recursion(model: MilpModel, data: ExactData) -> None:
    """The force that joins two node energies exactly (SPEC §3 solved for u).

    ``u_i − k_i (E_{i+1} − a_i E_i) = c0_i`` with ``a_i = e^{η_i Δs_i}``, ``k_i = mρ/φ_i``
    (in kN).
    """
    a, k = data.recursion
    E, u = model.variables["E"], model.variables["u"]
    rhs = np.asarray(data.c0) / KN
    model.add_constraints(
        "force_recursion", [(u, 1.0), (E[1:], -k / KN), (E[:-1], k * a / KN)], lo=rhs, hi=rhs
    )


def add_force_split(model: MilpModel, data: ExactData) -> None:
    """Traction and braking parts without a map (convex, no binaries).

    ``u_i = u⁺_i − u^r_i − u^f_i`` with ``0 ≤ u⁺ ≤ F_traction``, ``0 ≤ u^r ≤ F_regen``
    (electric braking), ``0 ≤ u^f ≤ F_friction``; battery energy ``Σ Δs_i (u⁺_i/η_t −
    η_r u^r_i)``. As ``η_r ≤ 1 ≤ 1/η_t`` no optimum uses two parts at once for profit.
    """
    n = data.n
    u = model.variables["u"]
    up = model.add_variables("u_traction", n, lb=0.0, ub=data.traction_max / KN)
    ur = model.add_variables("u_regen", n, lb=0.0, ub=data.regen_max / KN)
    uf = model.add_variables("u_friction", n, lb=0.0, ub=data.friction_max / KN)
    model.add_constraints(
        "force_split", [(u, 1.0), (up, -1.0), (ur, 1.0), (uf, 1.0)], lo=0.0, hi=0.0
    )
    ds = np.asarray(data.lengths)
    model.add_objective(up, ds * data.traction_factor * KN / MJ)
    model.add_objective(ur, -ds * data.regen_factor * KN / MJ)


def add_efficiency_cells(model: MilpModel, data: ExactData, boxes: CellBoxes) -> None:
    """Map cells: one binary per interval and box of equal efficiency
    (:func:`expert.cells.cell_boxes`).

    ``Σ_k z_ik = 1``; electric force ``u^e_i = Σ_k f_ik`` with ``f_lo_k z_ik ≤ f_ik ≤ f_hi_k
    z_ik`` (torque rows; inner upper edges less a margin, as cells are half-open); ``u_i =
    u^e_i − u^f_i``. RPM as kinetic energy: the interval's mid energy lies in the box's
    energy range, ``Σ_k e_lo_k z_ik ≤ (E_i + E_{i+1})/2 ≤ Σ_k e_hi_k z_ik``. Battery energy
    ``Σ_ik Δs_i κ_k f_ik`` (``κ = 1/η`` traction, ``η`` regeneration).

    E is monotone and nearly affine in s within an interval, so the box of the mid energy
    holds most of the interval. The torque row is exact (u is constant); an interval that
    crosses an RPM edge is charged one box's efficiency for all of it — the model–simulator
    discrepancy that :func:`~expert.formulations.exact.closed_form.solve_thesis_type` measures and
    removes by splitting such intervals. (Both nodes in the box would be exact but forces nodes onto
    the column edges, which is costly and infeasible on coarse routes such as thesis route 4.)
    """
    n, K = data.n, boxes.size
    u, E = model.variables["u"], model.variables["E"]
    z = model.add_variables("cell", (n, K), binary=True)
    f = model.add_variables(
        "cell_force",
        (n, K),
        lb=min(0.0, float(boxes.f_lo.min())) / KN,
        ub=max(0.0, float(boxes.f_hi.max())) / KN,
    )
    uf = model.add_variables("u_friction", n, lb=0.0, ub=data.friction_max / KN)
    model.add_constraints("one_cell", [(z, 1.0)], lo=1.0, hi=1.0)
    model.add_constraints("cell_force_sum", [(u, 1.0), (f, -1.0), (uf, 1.0)], lo=0.0, hi=0.0)
    model.add_constraints(
        "cell_torque_low", [(f.ravel(), 1.0), (z.ravel(), -np.tile(boxes.f_lo / KN, n))], lo=0.0
    )
    model.add_constraints(
        "cell_torque_high", [(f.ravel(), 1.0), (z.ravel(), -np.tile(boxes.f_hi / KN, n))], hi=0.0
    )
    mid = [(E[:-1], 0.5), (E[1:], 0.5)]
    model.add_constraints("cell_speed_low", mid + [(z, -boxes.e_lo)], lo=0.0)
    model.add_constraints("cell_speed_high", mid + [(z, -boxes.e_hi)], hi=0.0)
    ds = np.asarray(data.lengths)
    model.add_objective(f, ds[:, None] * boxes.factor[None, :] * KN / MJ)


def add_dwell(model: MilpModel, data: ExactData) -> None:
    """One dwell variable per stop, ``w_k ≥`` the stop's minimum dwell [s].

    The departure from stop k is its arrival plus ``w_k``. The simulator departs at
    ``max(arrival + min_dwell, departure_earliest)``, the earliest the stop allows
    (:meth:`~limetime_env.route.Stop.departure_time`); the model's ``w_k`` may be longer, which
    only makes the model's later times late against the simulator's (a latest bound met by the
    model is met by the replay). Standing longer than needed never saves energy (the time is
    worth more running), and earliest bounds are enforced on the replay's own times (the
    floors of :meth:`~expert.formulations.exact.model.ExactLP.set_window_floor`), never through
    ``w_k``.
    """
    if data.stops:
        model.add_variables(
            "dwell", len(data.stops), lb=np.array([s.min_dwell for s in data.stops])
        )


def _node_time_terms(model: MilpModel, data: ExactData, node: int, stop: int | None) -> list:
    """Terms of the model's time of ``node`` (departure from ``stop`` if given): the interval
    times before it and the dwells of the stops passed."""
    t = model.variables["t"]
    terms: list = [(t[None, :node], 1.0)] if node > 0 else []
    if data.stops:
        if "dwell" not in model.variables:  # a model built without add_dwell
            add_dwell(model, data)
        w = model.variables["dwell"]
        passed = [k for k, j in enumerate(data.stop_nodes) if j < node or k == stop]
        if passed:
            terms.append((w[None, passed], 1.0))
    return terms


def add_deadline(model: MilpModel, data: ExactData) -> None:
    """``Σ_i t_i (+ Σ_k w_k) ≤ T_max − Σ_i δt_i`` (δt: time offsets of general vehicles;
    ``w_k``: dwell at the stops).

    ``deadline="equal"`` adds, only if needed, an inner tangent restriction later
    (:meth:`~expert.formulations.exact.model.ExactLP.set_arrival_floor`).
    """
    assert data.time_offset is not None, "ExactData.__post_init__ fills time_offset"
    rhs = data.trip_time - float(np.sum(data.time_offset))
    terms = _node_time_terms(model, data, data.n, None)
    model.add_constraints("deadline", terms, hi=rhs, labels=["arrival"])


def window_rhs(data: ExactData, b: WindowBound) -> float:
    """Right-hand side of the window row of ``b``: the bound less the time offsets before."""
    assert data.time_offset is not None, "ExactData.__post_init__ fills time_offset"
    return b.value - float(np.sum(np.asarray(data.time_offset)[: b.node]))


def add_windows(model: MilpModel, data: ExactData) -> None:
    """Journey windows as rows on the model's node times (one block ``window(k)`` per bound).

    The time of node j is ``Σ_{i<j} (t_i + δt_i) + Σ`` the dwells of the stops before it (of
    a departure: also its own). Hard: ``time ≥ earliest`` / ``time ≤ latest``. Soft: with a
    violation ``σ_k ≥ 0`` [s], ``time + σ_k ≥ earliest`` / ``time − σ_k ≤ latest``, and
    ``window_weight · σ_k`` in the objective.

    The ``t_i`` lie above the tangents of the exact time, so a latest bound met by the model
    is met by the exact times once the cut loop has closed the gap (as for the deadline); an
    earliest bound is a reversed convex constraint in E and is enforced on the exact times by
    the floors of :meth:`~expert.formulations.exact.model.ExactLP.set_window_floor`.
    """
    if not data.bounds:
        return
    sigma = None
    if data.soft_windows:
        sigma = model.add_variables("window_violation", len(data.bounds), lb=0.0)
        model.add_objective(sigma, data.window_weight / MJ)
    for k, b in enumerate(data.bounds):
        terms = _node_time_terms(model, data, b.node, b.stop)
        if sigma is not None:
            terms.append((sigma[None, [k]], 1.0 if b.lower else -1.0))
        rhs = window_rhs(data, b)
        if not terms:  # a bound at the start (t = 0): a constant
            if b.excess(0.0) > 0.0 and sigma is None:
                raise ValueError(f"{b.label}: window bound {b.value:g} s excludes t = 0")
            continue
        lo, hi = (rhs, INF) if b.lower else (-INF, rhs)
        model.add_constraints(f"window({k})", terms, lo=lo, hi=hi, labels=[b.label])


def add_acceleration_limits(model: MilpModel, data: ExactData) -> None:
    """``−D ≤ a ≤ A`` at both end nodes of every interval, linear in ``(u_i, E_j)``.

    At node j of interval i, ``mρ a = f − c0_i − c1 v − 2 c2_i E_j`` (``v² = 2E``). The rows
    bound the **command** ``u_i`` in place of the applied force ``f``: in traction ``f ≤ u``
    (``min(u, P/v)``), in braking ``f ≥ u`` (power-limited regeneration, then friction), so
    ``(u − R)/mρ ≤ A`` bounds the acceleration and ``(R − u)/mρ ≤ D`` the deceleration wherever
    the command applies. (The model keeps the command inside the power envelope anyway, so
    ``f = u`` for its plans.) Within an interval ``E`` is monotone and the resistance ``R(v) =
    c0 + c1 v + c2 v²`` monotone in ``v``, so with ``u`` constant these bounds at the two end
    nodes hold at every point between them, including the envelope's kinks (where the applied
    braking force, and with it the true deceleration, peaks for power-limited regeneration:
    bounding the command bounds it there too). The ``c1 v`` term is not linear in E; it is
    replaced by a linear bound on the safe side: ``−c1 v ≤ −c1 (v̂_j/Ê_j) E`` (the chord of the
    convex ``−c1√(2E)`` over the node's range ``[0, Ê_j]``) for the acceleration, and ``c1 v ≤
    c1 (v_ref/2 + E/v_ref)`` (its tangent at ``v_ref``) for the deceleration. For ``c1 = 0``
    (the thesis vehicle and every closed-form vehicle) the rows are exact: ``a = (u − c0)/mρ
    + η E`` is affine in the node energies.
    """
    acc = data.accel
    if acc is None or (acc.max_acceleration is None and acc.max_deceleration is None):
        return
    n = data.n
    E, u = model.variables["E"], model.variables["u"]
    c0 = np.asarray(acc.c0, dtype=float)
    c2 = np.asarray(acc.c2, dtype=float)
    e_up = np.maximum(np.asarray(data.e_upper, dtype=float), 1e-9)
    chord = acc.c1 * np.sqrt(2.0 * e_up) / e_up  # −c1 v ≤ −chord_j E on [0, Ê_j]
    for side, name in ((0, "start"), (1, "end")):
        nodes = np.arange(n) + side
        if acc.max_acceleration is not None:
            rhs = (acc.max_acceleration * acc.m_rho + c0) / KN
            coef = -(2.0 * c2 + chord[nodes]) / KN
            model.add_constraints(f"acceleration_{name}", [(u, 1.0), (E[nodes], coef)], hi=rhs)
        if acc.max_deceleration is not None:
            y = max(acc.v_ref, 1e-3)
            rhs = (acc.max_deceleration * acc.m_rho - c0 - 0.5 * acc.c1 * y) / KN
            coef = (2.0 * c2 + acc.c1 / y) / KN
            model.add_constraints(f"deceleration_{name}", [(u, -1.0), (E[nodes], coef)], hi=rhs)


def add_comfort_terms(model: MilpModel, data: ExactData) -> None:
    """``λ Σ_i |u_{i+1} − u_i|`` (thesis eq. 7) and ``λ |u_0 − u_prev|`` for a re-solve.

    ``Y_i ≥ ±(u_{i+1} − u_i)``; ``Y_prev ≥ ±(u_0 − u_prev)`` (rows inactive until
    :meth:`~expert.formulations.exact.model.ExactLP.set_previous_force`).
    """
    u = model.variables["u"]
    n = data.n
    lam = data.comfort * KN / MJ
    if n >= 2:
        Y = model.add_variables("comfort", n - 1, lb=0.0)
        model.add_constraints("comfort_up", [(Y, 1.0), (u[1:], -1.0), (u[:-1], 1.0)], lo=0.0)
        model.add_constraints("comfort_down", [(Y, 1.0), (u[1:], 1.0), (u[:-1], -1.0)], lo=0.0)
        model.add_objective(Y, lam)
    Yp = model.add_variables("comfort_prev", 1, lb=0.0)
    model.add_constraints("comfort_prev_up", [(Yp, 1.0), (u[:1], -1.0)], lo=-INF)
    model.add_constraints("comfort_prev_down", [(Yp, 1.0), (u[:1], 1.0)], lo=-INF)
    model.add_objective(Yp, lam)
