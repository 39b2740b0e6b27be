"""Numpy-vectorised twin of the closed-form interval step, over many trains at once.

Everything in :mod:`limetime_env.dynamics` and :meth:`limetime_env.energy.EnergyModel.
constant_force` works on one train and one control interval with Python floats. This module does
the same arithmetic on arrays: one entry per train, each train with its own start energy ``E0``,
force ``u`` and interval data (``c0``, ``c2``, ``ds``; shared inertial mass ``mρ``). It is the
engine of the native vector environment (:mod:`limetime_env.envs.vector`) and of
:func:`simulate_batch`, which replays K force profiles at once.

Same model, same branches (SPEC §3, §4):

* end energy ``E1 = E0 + d0 φ(η, Δs)``, ``d0 = b + η E0``, ``b = (u − c0)/(mρ)``,
  ``η = −2 c2/(mρ)``, ``φ = expm1(η s)/η``;
* stall when ``E1 < −E_TOL`` (stop distance ``log1p(−η E0/d0)/η``) or when the train stands
  still and cannot start (``E0 ≤ 0`` and ``d0 ≤ 0``: distance 0, time ``inf``);
* exact time by the cancellation-free branches of :func:`limetime_env.dynamics.interval_time`,
  each evaluated for all trains and picked with ``np.where`` (warnings of the branches not
  taken are silenced with ``np.errstate``; a branch no train takes is skipped);
* wheel energy ``u · distance``; battery energy from the map: the torque is constant, so one
  row; the RPM columns are crossed where the closed-form trajectory meets the column edges,
  ``s(e) = log1p(η (e − E0)/d0)/η`` clamped to the interval, and the metres-weighted sum of
  the cells' factors is taken by parts over those crossing points (a loop over the w − 1
  edges as one array axis, never over trains). Braking beyond the regenerative force limit is
  friction and recovers nothing.

Speed: ``benchmarks/bench_env.py`` and ``benchmarks/bench_simulator.py`` measure the batched
step and ``simulate_batch``.

Only thesis-type vehicles are covered (no linear resistance ``r1``, no power envelope): for
others there is no closed form and :func:`check_closed_form` raises ``ValueError`` naming the
field. The scalar code stays the reference; the tests hold both equal to 1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from limetime_env.dynamics import E_TOL
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.physics import closed_form_applies, end_energy, interval_coefficients
from limetime_env.physics import eta as eta_of
from limetime_env.physics import phi_batch as phi
from limetime_env.route import Route
from limetime_env.vehicle import Vehicle

NEAR_CONSTANT = 1e-7
"""Relative speed change below which the time is the trapezoid ``s (1/y0 + 1/y1)/2``
(the first branch of :func:`limetime_env.dynamics.interval_time`)."""

ATAN_SERIES = 1e-8
"""``|x|`` below which ``atan(x)/x`` is evaluated as ``1 − x²/3``."""


def check_closed_form(vehicle: Vehicle) -> None:
    """Raise ``ValueError`` unless the closed form covers ``vehicle``
    (:func:`~limetime_env.physics.closed_form_applies`: r1 = 0, no power limit).

    Args:
        vehicle: The vehicle to check.

    Raises:
        ValueError: Naming the field (``Vehicle.r1``, ``Vehicle.max_traction_power`` or
            ``Vehicle.max_regen_power``) and its value.
    """
    if closed_form_applies(vehicle):
        return
    if vehicle.r1 != 0.0:
        raise ValueError(
            f"the batched closed form needs Vehicle.r1 == 0 (no linear resistance), got "
            f"Vehicle.r1 = {vehicle.r1!r} N/(m/s) for vehicle {vehicle.name!r}; use "
            "limetime_env.simulator.simulate (numerical integration) for this vehicle"
        )
    for name in ("max_traction_power", "max_regen_power"):
        value = getattr(vehicle, name)
        if value is not None:
            raise ValueError(
                f"the batched closed form needs no power envelope, got Vehicle.{name} = "
                f"{value!r} W for vehicle {vehicle.name!r}; use "
                "limetime_env.simulator.simulate (numerical integration) for this vehicle"
            )


# ---------------------------------------------------------------------- elementary pieces
# Every formula is evaluated for all trains and the right one picked with np.where, so the
# branches not taken may divide by zero or take the log of a negative: those warnings are
# silenced. A branch that no train takes is skipped (a cheap ``any`` test), which changes
# nothing in the result. ``phi`` is :func:`limetime_env.physics.phi_batch`.


def distance_to_energy(
    E0: np.ndarray, E: np.ndarray | float, b: np.ndarray, eta: np.ndarray | float
) -> np.ndarray:
    """Distance [m] at which the trajectory from ``E0`` reaches ``E`` (between E0 and E∞).

    Elementwise twin of :func:`limetime_env.dynamics.distance_to_energy`; broadcasts.
    """
    eta = np.asarray(eta, dtype=float)
    flat = eta == 0.0
    d0 = b + eta * E0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.log1p(eta * (E - E0) / d0) / eta
        return np.where(flat, (E - E0) / d0, out) if flat.any() else out


def interval_time(
    y0: np.ndarray, y1: np.ndarray, b: np.ndarray, eta: np.ndarray | float, s: np.ndarray
) -> np.ndarray:
    """Exact time [s] from speed ``y0`` to ``y1`` over ``s`` metres, elementwise.

    The branches of :func:`limetime_env.dynamics.interval_time` (see there for the formulas),
    picked with ``np.where`` in the same order: near-constant speed, ``η = 0``, ``E∞ > 0``
    (log form, or the log-difference form when decelerating from above twice the asymptotic
    speed ``a``) and ``E∞ ≤ 0`` (arctan difference form).
    """
    eta = np.asarray(eta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        dy = y1 - y0
        e_inf = -b / eta
        positive = e_inf > 0.0
        # √(2|E∞|) is a = √(2E∞) where E∞ > 0 and c = √(−2E∞) elsewhere (the same bits);
        # one root for both branches, and no NaN in either.
        root = np.sqrt(2.0 * np.abs(e_inf))
        any_positive = positive.any()
        if any_positive:
            a = root
            a_eta = a * eta
            t = s / a - 2.0 * np.log1p(dy / (y0 + a)) / a_eta
            # (y1 at the terminal speed a within rounding: the first form, as in
            # limetime_env.dynamics.interval_time)
            logdiff = positive & (y1 < y0) & (a < 0.5 * y0) & (y1 > a * (1.0 + 1e-12))
            if logdiff.any():  # rare: evaluated for those trains only
                k = np.flatnonzero(logdiff)
                ak, ae = a[k], a_eta[k]
                t[k] = (
                    np.log1p(-2.0 * ak / (y1[k] + ak)) - np.log1p(-2.0 * ak / (y0[k] + ak))
                ) / ae
        if not positive.all():
            c = root
            q = dy / (c * c + y0 * y1)
            x = c * q
            series = np.abs(x) <= ATAN_SERIES
            atanc = np.arctan(x) / x
            if series.any():
                atanc = np.where(series, 1.0 - x * x / 3.0, atanc)
            t_atan = 2.0 / eta * q * atanc
            t = np.where(positive, t, t_atan) if any_positive else t_atan
        flat = eta == 0.0
        if flat.any():
            t = np.where(flat, dy / b, t)
        near = np.abs(dy) <= NEAR_CONSTANT * np.maximum(y0, y1)
        if near.any():
            k = np.flatnonzero(near)
            sk = np.broadcast_to(s, t.shape)[k]
            t[k] = 0.5 * sk * (1.0 / y0[k] + 1.0 / y1[k])
        return t


class Motion(NamedTuple):
    """Outcome of one control interval for every train (arrays of shape (N,)).

    Attributes:
        E1: Kinetic energy per unit mass at the end [J/kg] (0 after a stall).
        v1: Speed at the end, ``√(2 E1)`` [m/s].
        dt: Time spent [s] (``inf`` for a train that cannot leave standstill).
        distance: Distance covered [m]: the interval length, or the stop point of a stall.
        stalled: Whether the train came to a standstill before the end of the interval.
        b: ODE constant term ``(u − c0)/(mρ)`` [J/kg/m].
        eta: ODE coefficient ``−2 c2/(mρ)`` [1/m].
    """

    E1: np.ndarray
    v1: np.ndarray
    dt: np.ndarray
    distance: np.ndarray
    stalled: np.ndarray
    b: np.ndarray
    eta: np.ndarray


def linear_motion(
    E0: np.ndarray,
    u: np.ndarray,
    c0: np.ndarray | float,
    c2: np.ndarray | float,
    m_rho: float,
    ds: np.ndarray | float,
    *,
    eta: np.ndarray | None = None,
    phi_ds: np.ndarray | None = None,
) -> Motion:
    """End energy, time, distance and stall flag of N trains over one interval each.

    Elementwise twin of :func:`limetime_env.dynamics.linear_motion`.

    Args:
        E0: Kinetic energy per unit mass at the start [J/kg], ≥ 0, shape (N,).
        u: Force per train, constant over its interval [N], shape (N,).
        c0: Constant resistance per train's interval (rolling + grade + curve) [N].
        c2: Quadratic resistance coefficient per train's interval [N/(m/s)²].
        m_rho: Inertial mass mρ [kg], shared.
        ds: Interval length per train [m].
        eta: ``−2 c2/(mρ)`` per train, if already known (a route's intervals reuse it).
        phi_ds: ``φ(η, Δs)`` per train, if already known.

    Returns:
        A :class:`Motion`; ``b`` and ``eta`` are returned for :class:`BatchEnergy`.
    """
    E0 = np.asarray(E0, dtype=float)
    shape = E0.shape
    b = (u - c0) / m_rho
    if eta is None:
        eta = np.broadcast_to(eta_of(np.asarray(c2, dtype=float), m_rho), shape)
    d0 = b + eta * E0
    stuck = (E0 <= 0.0) & (d0 <= 0.0)
    E_end = end_energy(E0, u, c0, m_rho, eta, phi(eta, ds) if phi_ds is None else phi_ds)
    stalled = E_end < -E_TOL
    E1 = np.maximum(E_end, 0.0)
    distance = np.array(np.broadcast_to(ds, shape), dtype=float)
    # Stalls are few: their stop distance and the stuck trains' values are set by index.
    if stalled.any():
        k = np.flatnonzero(stalled)
        distance[k] = distance_to_energy(E0[k], 0.0, b[k], eta[k])
    stuck_k = np.flatnonzero(stuck) if stuck.any() else None
    if stuck_k is not None:
        stalled = stalled | stuck
        distance[stuck_k] = 0.0
        E1[stuck_k] = 0.0
    v1 = np.sqrt(2.0 * E1)
    dt = interval_time(np.sqrt(2.0 * E0), v1, b, eta, distance)
    if stuck_k is not None:
        dt[stuck_k] = np.inf
    return Motion(E1, v1, dt, distance, stalled, b, eta)


# ---------------------------------------------------------------------- battery energy
@dataclass(frozen=True)
class BatchEnergy:
    """Battery energy of constant-force intervals, vectorised over trains.

    Twin of :meth:`limetime_env.energy.EnergyModel.constant_force`: one map row (the torque
    is constant), the metres in each RPM column from the closed-form crossing distances.

    Attributes:
        vehicle: The vehicle (its regen force limit, drive train and constant efficiencies).
        efficiency_map: The map, or ``None`` for the vehicle's constant efficiencies.
        torque_per_force: ``r_w / i_g`` [N·m/N].
        rpm_per_speed: ``60 i_g / (2π r_w)`` [rpm/(m/s)].
        max_regen_force: Electric braking force limit [N]; braking beyond it is friction.
        q: Number of torque rows of the map (0 without a map).
        factors: ``(2q, w)`` cell factors: rows ``0…q−1`` traction ``1/η``, rows ``q…2q−1``
            braking ``η`` (the map's scalar regen efficiency if it has no regeneration rows).
        by_row: ``(w + 1, 2q)``, one column per factor row: the first and the last column's
            factor, then the steps ``f_k − f_{k−1}`` across each interior edge ``k``.
        torque_inner: Interior torque edges [N·m].
        speed_edges_E: Interior RPM edges as kinetic energies ``(rpm_b / k)²/2`` [J/kg].
    """

    vehicle: Vehicle
    efficiency_map: EfficiencyMap | None = None
    torque_per_force: float = field(init=False)
    rpm_per_speed: float = field(init=False)
    max_regen_force: float = field(init=False)
    q: int = field(init=False, default=0)
    factors: np.ndarray = field(init=False, repr=False, compare=False)
    by_row: np.ndarray = field(init=False, repr=False, compare=False)
    torque_inner: np.ndarray = field(init=False, repr=False, compare=False)
    speed_edges_E: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        v = self.vehicle
        m = self.efficiency_map
        set_ = object.__setattr__
        set_(self, "torque_per_force", v.torque_per_force)
        set_(self, "rpm_per_speed", v.rpm_per_speed)
        set_(self, "max_regen_force", v.max_regen_force)
        if m is None:
            return
        q, w = m.shape
        table = m.table
        regen = table if m.has_regen_rows else np.full((q, w), m.regen_efficiency)
        factors = _frozen(np.concatenate([1.0 / table, regen]))
        by_row = np.concatenate([factors[:, [0, -1]], np.diff(factors, axis=1)], axis=1).T
        inner_rpm = np.asarray(m.rpm_edges[1:-1], dtype=float)
        set_(self, "q", q)
        set_(self, "factors", factors)
        set_(self, "by_row", _frozen(np.ascontiguousarray(by_row)))
        set_(self, "torque_inner", _frozen(np.asarray(m.torque_edges[1:-1], dtype=float)))
        set_(self, "speed_edges_E", _frozen(0.5 * (inner_rpm / v.rpm_per_speed) ** 2))

    def rows(self, u: np.ndarray) -> np.ndarray:
        """Map row of the electric torque of each force (clamped), as in ``EnergyModel.row``."""
        electric = np.maximum(u, -self.max_regen_force)
        trq = electric * self.torque_per_force
        return np.searchsorted(self.torque_inner, trq, side="right")

    def edge_distances(
        self,
        E0: np.ndarray,
        E1: np.ndarray,
        b: np.ndarray,
        eta: np.ndarray,
        distance: np.ndarray,
    ) -> np.ndarray:
        """Where each train's trajectory meets each interior RPM edge [m], shape (w − 1, N).

        The closed-form crossing distance ``s(e) = log1p(η (e − E0)/d0)/η`` clamped to
        ``[0, distance]``. An edge inside the swept range gets its crossing point; an edge
        outside it lands on the end the trajectory is nearest to it — 0 for an edge behind
        the start (``s < 0``), ``distance`` for one beyond the end (``s > distance``, or the
        argument of log1p at or below −1 for an edge beyond the asymptote E∞, clamped to −1
        so that ``s = +∞``). An edge exactly at the start gives 0. A steady train
        (``E1 == E0``) is given ``d0 = +0``, so that edges below it land on 0, those above on
        ``distance``, and one exactly at its energy (``0/0``) on 0. Column ``c`` (edges ``c − 1``
        and ``c``, the outer columns unbounded) then holds the metres between its edges'
        distances, which is ``EnergyModel.start_column``'s convention: a train starting on an
        edge is in the column above it when rising or steady, in the one below when falling.
        Edges run along the first axis, so that each operation is a contiguous loop over
        trains.
        """
        edges = self.speed_edges_E[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            if (eta != 0.0).all():
                # A steady train (E1 == E0 after rounding) counts as rising, whatever the
                # sign of a vanishing slope d0: edges above it are ahead.
                d0 = np.where(E1 == E0, 0.0, b + eta * E0)
                x = np.maximum(eta * (edges - E0) / d0, -1.0)
                s = np.log1p(x) / eta
            else:
                s = _edge_distances_general(E0, E1, b, eta, distance, edges)
        return np.fmin(np.fmax(s, 0.0), distance)

    def column_metres(
        self,
        E0: np.ndarray,
        E1: np.ndarray,
        b: np.ndarray,
        eta: np.ndarray,
        distance: np.ndarray,
    ) -> np.ndarray:
        """Metres spent in each RPM column, shape (N, w), rows summing to ``distance``.

        Differences of :meth:`edge_distances`, with 0 and ``distance`` at the two ends.
        """
        s_lo = np.where(E1 >= E0, 0.0, distance)
        inner = self.edge_distances(E0, E1, b, eta, distance)
        bounds = np.vstack([s_lo, inner, distance - s_lo])
        return np.abs(np.diff(bounds, axis=0)).T

    def constant_force(
        self,
        u: np.ndarray,
        E0: np.ndarray,
        E1: np.ndarray,
        b: np.ndarray,
        eta: np.ndarray,
        distance: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Wheel energy and battery energy [J] of each train's interval.

        With a map the metres-weighted sum of the cell factors (``1/η`` in traction, ``η_regen``
        when braking) is taken by parts over the edge distances ``P_k`` of
        :meth:`edge_distances`: rising, ``Σ_c m_c f_c = d f_last − Σ_k P_k (f_k − f_{k−1})``;
        falling, ``d f_first + Σ_k P_k (f_k − f_{k−1})`` — the same sum as cell by cell,
        without forming the per-column metres.

        Args:
            u: Force per train [N] (braking negative).
            E0, E1: Energies at the start and the end of the distance travelled [J/kg].
            b, eta: ODE coefficients (from :func:`linear_motion`).
            distance: Distance travelled [m] (the stop distance after a stall).

        Returns:
            ``(wheel, battery)``: ``u · distance``, and the battery energy (drawn > 0,
            returned < 0); zero battery energy when coasting or not moving.
        """
        wheel = u * distance
        braking = u < 0.0
        electric = np.maximum(u, -self.max_regen_force)
        v = self.vehicle
        if self.efficiency_map is None:
            battery = np.where(
                braking,
                electric * distance * v.regen_efficiency,
                wheel / v.traction_efficiency,
            )
            return wheel, np.where(distance == 0.0, 0.0, battery)
        trq = electric * self.torque_per_force
        row = np.searchsorted(self.torque_inner, trq, side="right")
        row += braking * self.q
        g = np.take(self.by_row, row, axis=1)
        rising = E1 >= E0
        edge_s = self.edge_distances(E0, E1, b, eta, distance)
        by_parts = np.einsum("kn,kn->n", edge_s, g[2:])
        # Every term is finite and vanishes with u (electric = 0) or the distance (P = 0).
        battery = electric * np.where(
            rising, distance * g[1] - by_parts, distance * g[0] + by_parts
        )
        return wheel, battery


def _edge_distances_general(
    E0: np.ndarray,
    E1: np.ndarray,
    b: np.ndarray,
    eta: np.ndarray,
    distance: np.ndarray,
    edges: np.ndarray,
) -> np.ndarray:
    """:meth:`BatchEnergy.edge_distances` when some ``η = 0`` (no quadratic resistance):
    the crossing distance by :func:`distance_to_energy`, edges outside the swept range put
    explicitly on the near end."""
    s_lo = np.where(E1 >= E0, 0.0, distance)
    s = np.fmin(np.fmax(distance_to_energy(E0, edges, b, eta), 0.0), distance)
    s = np.where(edges >= np.maximum(E0, E1), distance - s_lo, s)
    return np.where(edges <= np.minimum(E0, E1), s_lo, s)


# ---------------------------------------------------------------------- stepping a route
class StepResult(NamedTuple):
    """One control interval for every train (arrays of shape (N,)).

    Attributes:
        E1: End energy [J/kg] (0 after a stall).
        dt: Time [s] (``inf`` when a train cannot leave standstill).
        distance: Distance covered [m].
        stalled: Stall flags.
        wheel: Work of the applied force [J].
        battery: Battery energy [J].
    """

    E1: np.ndarray
    dt: np.ndarray
    distance: np.ndarray
    stalled: np.ndarray
    wheel: np.ndarray
    battery: np.ndarray


class BatchStepper:
    """Steps N trains, each in its own control interval of one route, through the closed form.

    Vectorised twin of :class:`limetime_env.simulator.IntervalStepper` (closed-form path).

    Args:
        route: The route.
        vehicle: A thesis-type vehicle (see :func:`check_closed_form`).
        efficiency_map: Map for battery energy, or ``None`` for constant efficiencies.

    Raises:
        ValueError: For a vehicle the closed form does not cover.
    """

    def __init__(
        self, route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None = None
    ) -> None:
        check_closed_form(vehicle)
        self.route = route
        self.vehicle = vehicle
        self.efficiency_map = efficiency_map
        coeffs = interval_coefficients(route, vehicle)
        self.coefficients = coeffs
        self.c0 = np.array(coeffs.c0, dtype=float)
        self.c2 = np.array(coeffs.c2, dtype=float)
        self.eta = coeffs.eta
        self.phi = coeffs.phi
        self.lengths = np.array(route.lengths, dtype=float)
        self.m_rho = float(coeffs.m_rho)
        self.energy = BatchEnergy(vehicle, efficiency_map)

    @property
    def n(self) -> int:
        """Number of control intervals of the route."""
        return len(self.lengths)

    def step(self, i: np.ndarray | int, E0: np.ndarray, u: np.ndarray) -> StepResult:
        """Outcome of interval ``i`` (one index per train, or one for all) from ``E0`` under ``u``.

        Args:
            i: Interval index per train, shape (N,), or a single index.
            E0: Start energy per train [J/kg], shape (N,).
            u: Force per train [N], shape (N,).
        """
        E0 = np.asarray(E0, dtype=float)
        u = np.asarray(u, dtype=float)
        c0, c2, ds = self.c0[i], self.c2[i], self.lengths[i]
        shape = E0.shape
        eta_i = np.broadcast_to(self.eta[i], shape)
        phi_i = np.broadcast_to(self.phi[i], shape)
        mo = linear_motion(E0, u, c0, c2, self.m_rho, ds, eta=eta_i, phi_ds=phi_i)
        wheel, battery = self.energy.constant_force(u, E0, mo.E1, mo.b, mo.eta, mo.distance)
        return StepResult(mo.E1, mo.dt, mo.distance, mo.stalled, wheel, battery)


# ---------------------------------------------------------------------- many profiles
@dataclass(frozen=True)
class BatchTrajectory:
    """K exact trajectories of one route (the batched :class:`~limetime_env.simulator.Trajectory`).

    Node arrays are (K, N+1), NaN after a stall (the stall interval's end node included);
    interval arrays (K, N), zero after the stall interval.

    Attributes:
        E: Kinetic energy per unit mass at the nodes [J/kg].
        v: Speed at the nodes [m/s].
        t: Time at the nodes [s].
        wheel_energy: Work of the applied force per interval [J].
        battery_energy: Battery energy per interval [J] (returned energy negative).
        stall_interval: Interval of the stall per profile, −1 where none, shape (K,).
        stall_position: Where the train stopped [m], NaN where it did not stall, shape (K,).
    """

    E: np.ndarray
    v: np.ndarray
    t: np.ndarray
    wheel_energy: np.ndarray
    battery_energy: np.ndarray
    stall_interval: np.ndarray
    stall_position: np.ndarray

    @property
    def stalled(self) -> np.ndarray:
        """Whether each profile stalled, shape (K,)."""
        return self.stall_interval >= 0

    @property
    def arrival_time(self) -> np.ndarray:
        """Time at the last node [s] per profile (NaN after a stall), shape (K,)."""
        return self.t[:, -1]

    @property
    def total_battery_energy(self) -> np.ndarray:
        """Battery energy over each trajectory [J], shape (K,)."""
        return self.battery_energy.sum(axis=1)

    @property
    def total_wheel_energy(self) -> np.ndarray:
        """Wheel work over each trajectory [J], shape (K,)."""
        return self.wheel_energy.sum(axis=1)


def simulate_batch(
    forces: np.ndarray,
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None = None,
    e0: float | np.ndarray | None = None,
) -> BatchTrajectory:
    """Replay K force profiles exactly at once (K calls of ``simulator.simulate``).

    Args:
        forces: Commanded forces [N], shape (K, route.n).
        route: The route; each segment is one control interval.
        vehicle: A thesis-type vehicle (r1 = 0, no power envelope).
        efficiency_map: Map for battery energy, or ``None`` for the vehicle's constant
            efficiencies (the literature energy for the thesis vehicle).
        e0: Initial kinetic energy per unit mass [J/kg], a scalar or one per profile;
            default ``route.v_start²/2``.

    Returns:
        The :class:`BatchTrajectory`. A stall ends that profile (later nodes NaN); overspeed is
        not checked here (see ``simulate``).

    Raises:
        ValueError: Forces of the wrong shape, non-finite or outside the vehicle's force range
            ``[u_min, u_max]`` (as ``simulate``), a negative or non-finite ``e0``, or a
            vehicle the closed form does not cover.
    """
    u = np.asarray(forces, dtype=float)
    if u.ndim != 2 or u.shape[1] != route.n:
        raise ValueError(
            f"forces must have shape (K, {route.n}) (one row per profile, one force per "
            f"control interval of route {route.name!r}), got shape {u.shape}"
        )
    if not np.isfinite(u).all():
        k, i = (int(x) for x in np.argwhere(~np.isfinite(u))[0])
        raise ValueError(f"forces must be finite, got forces[{k}, {i}] = {u[k, i]!r}")
    tol = 1e-9 * max(vehicle.u_max, vehicle.max_brake_force)  # as simulate
    outside = (u > vehicle.u_max + tol) | (u < vehicle.u_min - tol)
    if outside.any():
        k, i = (int(x) for x in np.argwhere(outside)[0])
        raise ValueError(
            f"forces[{k}, {i}] = {u[k, i]!r} N is outside the vehicle's force range "
            f"[{vehicle.u_min!r}, {vehicle.u_max!r}] N (nothing is clipped silently)"
        )
    k_prof, n = u.shape
    start = 0.5 * route.v_start**2 if e0 is None else e0
    e_start = np.broadcast_to(np.asarray(start, dtype=float), (k_prof,)).copy()
    if not (np.isfinite(e_start).all() and (e_start >= 0.0).all()):
        raise ValueError(f"e0 must be finite and >= 0 J/kg, got {e0!r}")
    stepper = BatchStepper(route, vehicle, efficiency_map)
    E = np.full((k_prof, n + 1), np.nan)
    t = np.full((k_prof, n + 1), np.nan)
    wheel = np.zeros((k_prof, n))
    battery = np.zeros((k_prof, n))
    stall_interval = np.full(k_prof, -1, dtype=np.int64)
    stall_position = np.full(k_prof, np.nan)
    E[:, 0], t[:, 0] = e_start, 0.0
    alive = np.ones(k_prof, dtype=bool)
    positions = route.positions
    for i in range(n):
        E_now = np.where(alive, E[:, i], 0.0)
        res = stepper.step(i, E_now, u[:, i])
        wheel[:, i] = np.where(alive, res.wheel, 0.0)
        battery[:, i] = np.where(alive, res.battery, 0.0)
        new_stall = alive & res.stalled
        stall_interval[new_stall] = i
        stall_position[new_stall] = positions[i] + res.distance[new_stall]
        alive &= ~res.stalled
        E[:, i + 1] = np.where(alive, res.E1, np.nan)
        t[:, i + 1] = np.where(alive, t[:, i] + res.dt, np.nan)
        if not alive.any():
            break
    with np.errstate(invalid="ignore"):
        v = np.sqrt(2.0 * E)
    return BatchTrajectory(
        E=E,
        v=v,
        t=t,
        wheel_energy=wheel,
        battery_energy=battery,
        stall_interval=stall_interval,
        stall_position=stall_position,
    )


def _frozen(arr: np.ndarray) -> np.ndarray:
    """``arr``, made read-only."""
    arr.setflags(write=False)
    return arr
