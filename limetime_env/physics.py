"""Per-interval force coefficients shared by the exact simulator, the environment and the expert.

In control interval i the equation of motion in kinetic energy per unit mass ``E = v²/2`` is
(thesis §2.1, SPEC §3)::

    m ρ dE/ds = f_i(u, v) − (c0_i + c1 v + c2_i v²)

with ``f_i`` the applied force (the commanded force ``u``, clipped by the power envelope where
the vehicle has one) and the resistance coefficients of the interval

* ``c0_i = r0 + m g sin(atan g_i) + m g w_c(R_i)/1000``  [N] — rolling, grade and curve,
* ``c1   = r1``                                           [N/(m/s)],
* ``c2_i = r2 + r2_tunnel(A_i)``                          [N/(m/s)²] — aerodynamic, tunnel.

Curve resistance follows Röckl's formula for standard gauge (Röckl 1904; as given in Wende,
*Fahrdynamik des Schienenverkehrs*, 2003, §2.3.3, and Brünger & Dahlhaus, *Railway Timetabling
& Operations*, 2014, §4.2): specific resistance ``w_c = 650 / (R − 55)`` ‰ for ``R ≥ 300 m`` and
``w_c = 500 / (R − 30)`` ‰ for ``R < 300 m`` (``R`` the curve radius in metres; valid above
30 m). A TTOBench clothoid (radius changing linearly in curvature) is charged the mean curve
resistance of its section. Tunnel resistance: see :meth:`Vehicle.tunnel_r2`.

For the thesis vehicle (``c1 = 0``, no power limit) this is the linear ODE
``dE/ds = ζ u + η E + γ_i`` with ``ζ = 1/(mρ)``, ``η = −2 c2/(mρ) = −a2/ρ`` and
``γ_i = −c0_i/(mρ) = −(a1 + 9.81 sin(atan g_i))/ρ`` — the closed form of SPEC §3::

    E1 = E0 + (b + η E0) φ(η, Δs),   b = (u − c0)/(mρ),   φ(η, s) = (e^{ηs} − 1)/η  (= s at η = 0)

This module owns those formulas, each once: :func:`eta`, :func:`phi` (scalar) and
:func:`phi_batch` (numpy), :func:`end_energy` and its inverse in the force :func:`force_to`
(plain arithmetic: floats and numpy arrays alike), and the predicate :func:`closed_form_applies`
(the closed form covers a vehicle without linear resistance and without power envelope; curves
and tunnels only change ``c0_i`` and ``c2_i``, so they keep it). :class:`IntervalCoefficients`
holds them per interval of a route, with scalar and batched methods side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np

from limetime_env.constants import GRAVITY
from limetime_env.route import Route
from limetime_env.vehicle import Vehicle


def curve_resistance_permil(radius: float | np.ndarray) -> float | np.ndarray:
    """Röckl's specific curve resistance [‰ of the train's weight] for radius ``R`` [m]."""
    r = np.asarray(radius, dtype=float)
    if (r <= 30.0).any():
        raise ValueError(
            f"curve radius must be > 30 m for Röckl's formula, got {float(r.min())!r} m"
        )
    with np.errstate(divide="ignore"):
        w = np.where(r >= 300.0, 650.0 / (r - 55.0), 500.0 / (r - 30.0))
    w = np.where(np.isinf(r), 0.0, w)
    return float(w) if w.ndim == 0 else w


def grade_force(mass: float, gradient: float | np.ndarray) -> float | np.ndarray:
    """Gravity component along the track ``m g sin(atan g)`` [N], positive uphill."""
    return mass * GRAVITY * np.sin(np.arctan(gradient))


def closed_form_applies(vehicle: Vehicle) -> bool:
    """Whether the linear closed form is exact for ``vehicle``: no linear resistance
    (``r1 = 0``) and no power envelope (SPEC §3). Curve and tunnel resistance do not matter:
    they only change the interval coefficients ``c0_i`` and ``c2_i``."""
    return vehicle.r1 == 0.0 and not vehicle.has_power_limit


@overload
def eta(c2: float, m_rho: float) -> float: ...
@overload
def eta(c2: np.ndarray, m_rho: float) -> np.ndarray: ...
def eta(c2: float | np.ndarray, m_rho: float) -> float | np.ndarray:
    """``η = −2 c2/(mρ)`` [1/m], the coefficient of ``E`` in ``dE/ds`` (``= −a2/ρ`` for the
    thesis vehicle); floats or arrays."""
    return -2.0 * c2 / m_rho


def phi(eta: float, s: float) -> float:
    """``φ(η, s) = (e^{ηs} − 1)/η`` [m], continuous at η = 0 (= s); Python floats."""
    return math.expm1(eta * s) / eta if eta != 0.0 else s


def phi_batch(eta: np.ndarray | float, s: np.ndarray | float) -> np.ndarray:
    """:func:`phi` elementwise on arrays (``s`` where ``η = 0``)."""
    eta = np.asarray(eta, dtype=float)
    flat = eta == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.expm1(eta * s) / eta
    return np.where(flat, s, out) if flat.any() else out


def end_energy(E0: Any, u: Any, c0: Any, m_rho: float, eta: Any, phi: Any) -> Any:
    """Closed-form end energy ``E0 + ((u − c0)/(mρ) + η E0) φ`` [J/kg] of an interval entered
    with ``E0`` under the constant force ``u`` (negative: the train stalls before the end).

    Plain arithmetic: Python floats (the scalar hot paths) and numpy arrays (the batched ones)
    alike. ``phi`` is ``φ(η, Δs)`` (:func:`phi`, :func:`phi_batch`).
    """
    return E0 + ((u - c0) / m_rho + eta * E0) * phi


def force_to(E_target: Any, E0: Any, c0: Any, m_rho: float, eta: Any, phi: Any) -> Any:
    """The constant force [N] whose closed-form trajectory from ``E0`` ends at ``E_target``:
    :func:`end_energy` is affine in ``u``, so ``u = c0 + mρ ((E_target − E0)/φ − η E0)``.
    Floats or numpy arrays; no clipping to the vehicle's force range."""
    return c0 + m_rho * ((E_target - E0) / phi - eta * E0)


@dataclass(frozen=True)
class IntervalCoefficients:
    """Resistance coefficients of each control interval of a route for one vehicle, and the
    closed-form quantities derived from them.

    Scalar methods (:meth:`end_energy`, :meth:`force_to`: one interval, Python floats) and
    batched ones (:meth:`end_energies`, :meth:`forces_to`: numpy arrays, one entry per train)
    compute the same formulas (module docstring). The tuples :attr:`c0s`, :attr:`etas`,
    :attr:`phis` are the per-interval values as Python floats, for hot scalar loops.

    Attributes:
        c0: Constant part [N] per interval (rolling + grade + curve), shape (N,).
        c1: Linear coefficient [N/(m/s)] (the vehicle's r1).
        c2: Quadratic coefficient [N/(m/s)²] per interval (aerodynamic + tunnel), shape (N,).
        m_rho: Inertial mass ``m ρ`` [kg].
        lengths: Interval lengths [m], shape (N,).
        power_limited: Whether the vehicle has a power envelope (``u ≤ P/v``).
        eta: ``η_i = −2 c2_i/(mρ)`` [1/m], shape (N,).
        phi: ``φ(η_i, Δs_i)`` [m], shape (N,).
    """

    c0: np.ndarray
    c1: float
    c2: np.ndarray
    m_rho: float
    lengths: np.ndarray
    power_limited: bool = False
    eta: np.ndarray = field(init=False, repr=False, compare=False)
    phi: np.ndarray = field(init=False, repr=False, compare=False)
    c0s: tuple[float, ...] = field(init=False, repr=False, compare=False)
    etas: tuple[float, ...] = field(init=False, repr=False, compare=False)
    phis: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        c2 = np.asarray(self.c2, dtype=float)
        etas = tuple(float(eta(float(x), self.m_rho)) for x in c2)
        phis = tuple(phi(e, float(ds)) for e, ds in zip(etas, self.lengths, strict=True))
        set_(self, "c0s", tuple(float(x) for x in self.c0))
        set_(self, "etas", etas)
        set_(self, "phis", phis)
        for name, values in (("eta", etas), ("phi", phis)):
            arr = np.array(values, dtype=float)
            arr.setflags(write=False)
            set_(self, name, arr)

    @property
    def n(self) -> int:
        """Number of control intervals N."""
        return len(self.c0s)

    @property
    def closed_form(self) -> bool:
        """Whether the linear closed form applies: no linear resistance term and no power
        envelope (:func:`closed_form_applies`)."""
        return self.c1 == 0.0 and not self.power_limited

    # ---------------------------------------------------------------- scalar (one interval)
    def end_energy(self, i: int, E0: float, u: float) -> float:
        """Closed-form end energy [J/kg] of interval ``i`` from ``E0`` under ``u``
        (:func:`end_energy`)."""
        return end_energy(E0, u, self.c0s[i], self.m_rho, self.etas[i], self.phis[i])

    def force_to(self, i: int, E0: float, E_target: float) -> float:
        """The constant force [N] that ends interval ``i`` at ``E_target`` from ``E0``
        (:func:`force_to`)."""
        return force_to(E_target, E0, self.c0s[i], self.m_rho, self.etas[i], self.phis[i])

    # ---------------------------------------------------------------- batched (numpy)
    def end_energies(self, i: np.ndarray | int, E0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`end_energy` for many trains: interval ``i`` (one index per train, or one for
        all), start energies ``E0`` and forces ``u``, arrays of one shape."""
        return end_energy(E0, u, self.c0[i], self.m_rho, self.eta[i], self.phi[i])

    def forces_to(
        self, i: np.ndarray | int, E0: np.ndarray, E_target: np.ndarray | float
    ) -> np.ndarray:
        """:meth:`force_to` for many trains (arrays as :meth:`end_energies`)."""
        return force_to(E_target, E0, self.c0[i], self.m_rho, self.eta[i], self.phi[i])


def interval_coefficients(route: Route, vehicle: Vehicle) -> IntervalCoefficients:
    """The coefficients ``c0_i, c1, c2_i`` of every control interval (module docstring)."""
    m = vehicle.mass
    c0 = np.empty(route.n)
    c2 = np.empty(route.n)
    for i, seg in enumerate(route.segments):
        curve = 0.0
        if math.isfinite(seg.curve_radius):
            curve = m * GRAVITY * float(curve_resistance_permil(seg.curve_radius)) / 1000.0
        c0[i] = vehicle.r0 + float(grade_force(m, seg.gradient)) + curve
        c2[i] = vehicle.r2 + vehicle.tunnel_r2(seg.tunnel_cross_section)
    for arr in (c0, c2):
        arr.setflags(write=False)
    return IntervalCoefficients(
        c0=c0,
        c1=vehicle.r1,
        c2=c2,
        m_rho=vehicle.inertial_mass,
        lengths=route.lengths,
        power_limited=vehicle.has_power_limit,
    )
