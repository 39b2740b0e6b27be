"""Exact motion over one control interval for the linear (closed-form) case.

With the force ``u`` constant over an interval and no linear resistance term (the thesis
vehicle, SPEC §3), kinetic energy per unit mass obeys the linear ODE (thesis §2.1)::

    dE/ds = b + η E,        b = (u − c0)/(mρ),   η = −2 c2/(mρ)   (= ζu + γ_i and −a2/ρ)

whose solution is ``E(s) = E0 + d0 · φ(η, s)`` with ``d0 = b + η E0`` (the slope at the start)
and ``φ(η, s) = (e^{ηs} − 1)/η`` (``= s`` for η = 0), i.e. ``E(s) = E∞ + (E0 − E∞) e^{ηs}``,
``E∞ = −b/η``.

Exact time ``t = ∫ ds / √(2E)``: with ``y = √(2E)`` one has ``dE = y dy`` and
``ds = y dy / (b + η y²/2)``, so ``t = ∫_{y0}^{y1} dy / (b + (η/2) y²)`` — a rational integral
with closed forms (log for E∞ > 0, arctan for E∞ < 0). They are evaluated in forms free of
cancellation (see :func:`interval_time`), finite when the interval starts or ends at
standstill, and the stall (E reaching 0 inside the interval) is detected exactly.

Battery energy with a piecewise-constant map is exact too: the torque is constant, and the
distances spent in each RPM column follow from the closed-form crossing points
``s(E) = log1p(η (E − E0)/d0)/η``.

Everything here is pure: (state, control, parameters) in, numbers out. The coefficient formulas
(``η``, ``φ``, the end energy) are :mod:`limetime_env.physics`'s. :mod:`limetime_env.batch`
holds the numpy-vectorised twin used by the vector environment; tests hold them equal.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from limetime_env.physics import end_energy, eta, phi

__all__ = [
    "E_TOL",
    "IntervalResult",
    "distance_to_energy",
    "interval_time",
    "linear_motion",
    "map_cells_linear",
    "motion",
    "phi",
]

E_TOL = 1e-9
"""An end energy in [−E_TOL, 0) J/kg counts as stopping exactly at the interval end, not a stall."""


class IntervalResult(NamedTuple):
    """Outcome of one control interval.

    Attributes:
        E1: Kinetic energy per unit mass at the end [J/kg] (0 after a stall).
        dt: Time spent [s] (``inf`` for a train that cannot leave standstill).
        distance: Distance covered [m]: the interval length, or the stop point of a stall.
        stalled: Whether the train came to a standstill before the end of the interval.
        wheel: Work of the applied force ``∫ u ds`` [J] (braking negative).
        battery: Battery energy [J]: drawn (> 0) in traction, returned (< 0) when braking.
        cells: ``((row, col, metres), ...)``: efficiency-map cells passed (empty without map).
        torque: ``(min, max)`` motor torque over the interval [N·m].
    """

    E1: float
    dt: float
    distance: float
    stalled: bool
    wheel: float
    battery: float
    cells: tuple[tuple[int, int, float], ...]
    torque: tuple[float, float]


def distance_to_energy(E0: float, E: float, b: float, eta: float) -> float:
    """Distance at which the trajectory from ``E0`` reaches ``E`` (``E`` between E0 and E∞)."""
    d0 = b + eta * E0
    if eta == 0.0:
        return (E - E0) / d0
    return math.log1p(eta * (E - E0) / d0) / eta


def _atanc(x: float) -> float:
    """``atan(x)/x``, 1 at 0."""
    return math.atan(x) / x if abs(x) > 1e-8 else 1.0 - x * x / 3.0


def interval_time(y0: float, y1: float, b: float, eta: float, s: float) -> float:
    """Exact time [s] to go from speed ``y0`` to ``y1`` over distance ``s`` under the linear ODE.

    ``t = ∫ dy / (b + k y²)`` with ``k = η/2``. Branches, each free of cancellation:

    * nearly constant speed (``|y1 − y0| ≤ 1e-7 y``): ``s (1/y0 + 1/y1)/2`` (error O(Δy²/y²));
    * η = 0: ``(y1 − y0)/b``;
    * E∞ > 0, ``a = √(2E∞)``: ``s/a − 2 log1p((y1 − y0)/(y0 + a))/(a η)`` — both terms positive
      when accelerating; decelerating from above ``a`` towards it, with ``a < y0/2``, the
      equivalent ``[log1p(−2a/(y1+a)) − log1p(−2a/(y0+a))]/(a η)``;
    * E∞ ≤ 0, ``c = √(−2E∞)``: ``(2/η) q atan(cq)/(cq)``, ``q = (y1 − y0)/(c² + y0 y1)``
      (the arctan difference formula, valid as y0 y1 ≥ 0).
    """
    ymax = max(y0, y1)
    if abs(y1 - y0) <= 1e-7 * ymax:
        return 0.5 * s * (1.0 / y0 + 1.0 / y1)
    if eta == 0.0:
        return (y1 - y0) / b
    e_inf = -b / eta
    if e_inf > 0.0:
        a = math.sqrt(2.0 * e_inf)
        if y1 >= y0 or a >= 0.5 * y0 or y1 <= a * (1.0 + 1e-12):
            # the last case: decelerated to the terminal speed a within rounding (a long
            # interval); s/a dominates, so the first form has no cancellation there, while
            # the second would take log1p(−1)
            return s / a - 2.0 * math.log1p((y1 - y0) / (y0 + a)) / (a * eta)
        return (math.log1p(-2.0 * a / (y1 + a)) - math.log1p(-2.0 * a / (y0 + a))) / (a * eta)
    c = math.sqrt(-2.0 * e_inf)
    q = (y1 - y0) / (c * c + y0 * y1)
    return 2.0 / eta * q * _atanc(c * q)


def linear_motion(
    E0: float, u: float, c0: float, c2: float, m_rho: float, ds: float
) -> tuple[float, float, float, bool]:
    """End energy, time, distance and stall flag over one interval (closed form).

    Args:
        E0: Kinetic energy per unit mass at the start [J/kg], ≥ 0.
        u: Force, constant over the interval [N].
        c0: Constant resistance of the interval (rolling + grade + curve) [N].
        c2: Quadratic resistance coefficient of the interval [N/(m/s)²].
        m_rho: Inertial mass mρ [kg].
        ds: Interval length [m].

    Returns:
        ``(E1, dt, distance, stalled)``. A stall (the train stops inside the interval, or
        cannot leave standstill) returns the stop distance, the time to it (``inf`` if it
        cannot move at all or creeps to a stop asymptotically) and ``E1 = 0``.
    """
    k = eta(c2, m_rho)
    return motion(E0, u, c0, m_rho, k, phi(k, ds), ds)


def motion(
    E0: float, u: float, c0: float, m_rho: float, eta: float, phi_ds: float, ds: float
) -> tuple[float, float, float, bool]:
    """:func:`linear_motion` with the interval's ``η`` and ``φ(η, Δs)`` already known (the
    precomputed :class:`~limetime_env.physics.IntervalCoefficients`; the simulator's hot path).
    """
    b = (u - c0) / m_rho
    d0 = b + eta * E0
    if E0 <= 0.0 and d0 <= 0.0:
        return 0.0, math.inf, 0.0, True
    E1 = end_energy(E0, u, c0, m_rho, eta, phi_ds)
    distance = ds
    stalled = False
    if E1 < -E_TOL:
        stalled = True
        distance = distance_to_energy(E0, 0.0, b, eta)
        E1 = 0.0
    elif E1 < 0.0:
        E1 = 0.0
    y0, y1 = math.sqrt(2.0 * E0), math.sqrt(2.0 * E1)
    return E1, interval_time(y0, y1, b, eta, distance), distance, stalled


def map_cells_linear(
    E0: float,
    E1: float,
    b: float,
    eta: float,
    distance: float,
    speed_edges_E: tuple[float, ...],
    col0: int,
) -> list[tuple[int, float]]:
    """Split a monotone closed-form trajectory into RPM columns.

    Args:
        E0, E1: Energies at the start and the end (``E1`` after ``distance`` metres).
        b, eta: ODE coefficients of the interval.
        distance: Length travelled [m].
        speed_edges_E: Interior column edges as kinetic energies ``(rpm_b/k)²/2``, increasing.
        col0: Column of the start speed.

    Returns:
        ``[(column, metres), ...]`` in driving order, metres summing to ``distance``.
    """
    lo, hi = (E0, E1) if E1 >= E0 else (E1, E0)
    crossed = [e for e in speed_edges_E if lo < e < hi]
    if not crossed:
        return [(col0, distance)]
    step = 1
    if E1 < E0:
        crossed.reverse()
        step = -1
    pieces = []
    s_prev = 0.0
    col = col0
    for e in crossed:
        s_cross = min(max(distance_to_energy(E0, e, b, eta), s_prev), distance)
        pieces.append((col, s_cross - s_prev))
        s_prev = s_cross
        col += step
    pieces.append((col, distance - s_prev))
    return pieces
