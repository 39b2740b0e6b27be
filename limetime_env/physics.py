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
``γ_i = −c0_i/(mρ) = −(a1 + 9.81 sin(atan g_i))/ρ`` — the closed form of SPEC §3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


@dataclass(frozen=True)
class IntervalCoefficients:
    """Resistance coefficients of each control interval of a route for one vehicle.

    Attributes:
        c0: Constant part [N] per interval (rolling + grade + curve), shape (N,).
        c1: Linear coefficient [N/(m/s)] (the vehicle's r1).
        c2: Quadratic coefficient [N/(m/s)²] per interval (aerodynamic + tunnel), shape (N,).
        m_rho: Inertial mass ``m ρ`` [kg].
        lengths: Interval lengths [m], shape (N,).
    """

    c0: np.ndarray
    c1: float
    c2: np.ndarray
    m_rho: float
    lengths: np.ndarray

    @property
    def closed_form(self) -> bool:
        """Whether the linear closed form applies (no linear resistance term)."""
        return self.c1 == 0.0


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
        c0=c0, c1=vehicle.r1, c2=c2, m_rho=vehicle.inertial_mass, lengths=route.lengths
    )
