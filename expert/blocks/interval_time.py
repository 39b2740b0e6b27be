"""The exact interval time ``T_i(E_i, E_{i+1})`` of SPEC §3, its gradient and its tangent cuts.

Mathematics. On an interval of length ``L`` with constant force, the thesis dynamics
``dE/ds = b + η E`` (η = −2 c2/(mρ) ≤ 0) give ``E(s) = E0 + (E0' ) φ(s)`` with
``φ(s) = (e^{ηs} − 1)/η``. Eliminating the force with the end value ``E1 = E(L)``::

    E(s) = w0(s) E0 + w1(s) E1,   w1(s) = r(s) = φ(s)/φ(L),   w0(s) = 1 − r(s)

so both weights lie in [0, 1], depend only on η and L, and ``E(s)`` is monotone between the end
values. The force that realises ``(E0, E1)`` is affine in them (the exact recursion)::

    u = (mρ/φ(L)) (E1 − e^{ηL} E0) + c0

The interval time ``T(E0, E1) = ∫_0^L ds / √(2 E(s))`` is the integral of the convex function
``E ↦ (2E)^{-1/2}`` composed with an affine map of ``(E0, E1)``, hence **convex**, and it is
homogeneous of degree −1/2: ``T(λE0, λE1) = λ^{-1/2} T(E0, E1)``. By Euler's identity
``E0 ∂T/∂E0 + E1 ∂T/∂E1 = −T/2``, so the tangent plane at ``(Ē0, Ē1)`` is::

    T(E0, E1) ≥ g0 E0 + g1 E1 + 1.5 T̄,    g = ∇T(Ē0, Ē1)

Quadrature free of the end-point singularity. With ``x = r(s)`` (so ``ds = w(x) dx``,
``w(x) = φ(L)/(1 + η φ(L) x)``, a smooth positive weight) and the speed ``y = √(2E)``
(``x = (y² − y0²)/(y1² − y0²)``)::

    T = (2/(y0 + y1)) ∫_0^1 w(x(z)) dz,    y = y0 + (y1 − y0) z

The integrand is analytic in ``z`` even when an end is at standstill, so Gauss–Legendre is
accurate to rounding. The gradient ``∂T/∂E1 = −∫ w x (2E)^{-3/2} dx`` is evaluated the same way,
or, when the end speeds differ by more than :data:`LOG_RATIO`, in ``τ = log(y / y_low)`` where the
integrand is again analytic.

Standstill (SPEC §3). If ``E0 = 0`` the gradient in ``E0`` diverges, but then the node is fixed
and only ``E1`` varies: ``T(0, E1) = K/√E1`` exactly, so ``dT/dE1 = −T/(2 E1)`` and the 1-D
tangent is ``t ≥ −(T̄/(2Ē1)) E1 + 1.5 T̄``. Symmetrically for ``E1 = 0``. Such a cut is valid
only while that node stays at standstill, which :class:`Cut` records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from limetime_env.physics import phi, phi_batch

GAUSS_NODES = 24
"""Gauss–Legendre points per integral (the integrands are analytic: error ~ rounding)."""

LOG_RATIO = 1.5
"""Above this end-speed ratio the gradient integral is evaluated in log-speed."""

_Z, _W = np.polynomial.legendre.leggauss(GAUSS_NODES)
_Z = 0.5 * (_Z + 1.0)
_W = 0.5 * _W


# φ(L) = (e^{ηL} − 1)/η [m] (= L for η = 0): limetime_env.physics.phi


@dataclass(frozen=True)
class IntervalShape:
    """What the exact time of one interval depends on: its length and η (not u, not grade).

    Attributes:
        length: Interval length L [m].
        eta: ``η = −2 c2/(mρ)`` [1/m], ≤ 0.
    """

    length: float
    eta: float

    @property
    def phi(self) -> float:
        """``φ(L)`` [m]."""
        return phi(self.eta, self.length)

    @property
    def decay(self) -> float:
        """``e^{ηL}``: the coefficient of ``E0`` in the exact recursion."""
        return math.exp(self.eta * self.length)

    def weights(self, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(w0(s), w1(s))`` with ``E(s) = w0 E0 + w1 E1`` (module docstring)."""
        s = np.asarray(s, dtype=float)
        r = s / self.length if self.eta == 0.0 else phi_batch(self.eta, s) / self.phi
        return 1.0 - r, r

    def _w(self, x: np.ndarray) -> np.ndarray:
        p = self.phi
        return p / (1.0 + self.eta * p * x)

    def time(self, E0: float, E1: float) -> float:
        """``T(E0, E1)`` [s]; ``inf`` when both ends are at standstill."""
        y0, y1 = math.sqrt(2.0 * max(E0, 0.0)), math.sqrt(2.0 * max(E1, 0.0))
        if y0 + y1 == 0.0:
            return math.inf
        z = _Z
        x = z * (2.0 * y0 + (y1 - y0) * z) / (y0 + y1)
        return float(2.0 / (y0 + y1) * (_W @ self._w(x)))

    def time_and_gradient(self, E0: float, E1: float) -> tuple[float, float, float]:
        """``(T, ∂T/∂E0, ∂T/∂E1)``. At a standstill end its partial is ``-inf``."""
        T = self.time(E0, E1)
        if E0 <= 0.0 and E1 <= 0.0:
            return math.inf, -math.inf, -math.inf
        if E0 <= 0.0:
            return T, -math.inf, -T / (2.0 * E1)
        if E1 <= 0.0:
            return T, -T / (2.0 * E0), -math.inf
        y0, y1 = math.sqrt(2.0 * E0), math.sqrt(2.0 * E1)
        lo, hi = min(y0, y1), max(y0, y1)
        dE = E1 - E0
        if hi <= LOG_RATIO * lo:
            # y = y0 + (y1 - y0) z:  ∫ f dy / ΔE = (2/(y0+y1)) ∫ f dz.
            z = _Z
            y = y0 + (y1 - y0) * z
            x = z * (2.0 * y0 + (y1 - y0) * z) / (y0 + y1)
            w = self._w(x) / (y * y)
            scale = 2.0 / (y0 + y1)
            g1 = -scale * float(_W @ (w * x))
            g0 = -scale * float(_W @ (w * (1.0 - x)))
            return T, g0, g1
        # y = lo·e^τ, τ ∈ [0, log(hi/lo)]:  dy = y dτ.
        tau_max = math.log(hi / lo)
        tau = tau_max * _Z
        y = lo * np.exp(tau)
        rise = lo * lo * np.expm1(2.0 * tau) / abs(y1 * y1 - y0 * y0)  # distance from the low end
        x = rise if y1 > y0 else 1.0 - rise
        w = self._w(x) / y  # f(y)·y with f = w/y²
        sign = 1.0 if y1 > y0 else -1.0
        g1 = -sign * tau_max * float(_W @ (w * x)) / dE
        g0 = -sign * tau_max * float(_W @ (w * (1.0 - x))) / dE
        return T, g0, g1


@dataclass(frozen=True)
class Cut:
    """A tangent plane ``t_i ≥ g0 E_i + g1 E_{i+1} + c`` of interval ``i``.

    Attributes:
        interval: Interval index ``i``.
        g0: Coefficient of the start energy ``E_i`` [s/(J/kg)] (0 for a standstill start).
        g1: Coefficient of the end energy ``E_{i+1}``.
        c: Constant [s].
        standstill: ``"start"`` or ``"end"`` when the cut holds only while that node is at
            standstill (1-D tangent), else ``""`` (valid for every ``E ≥ 0``).
    """

    interval: int
    g0: float
    g1: float
    c: float
    standstill: str = ""

    def value(self, E0: float, E1: float) -> float:
        """The plane at ``(E0, E1)`` [s]."""
        return self.g0 * E0 + self.g1 * E1 + self.c


def tangent_cut(shape: IntervalShape, interval: int, E0: float, E1: float) -> Cut:
    """The tangent plane of ``T`` at ``(E0, E1)`` (module docstring); 1-D at a standstill end.

    Raises:
        ValueError: Both ends at standstill (the time is infinite there).
    """
    T, g0, g1 = shape.time_and_gradient(E0, E1)
    if not math.isfinite(T):
        raise ValueError(
            f"interval {interval}: no tangent at E0 = E1 = 0 (the train cannot cross it)"
        )
    if E0 <= 0.0:
        return Cut(interval, 0.0, g1, T - g1 * E1, "start")
    if E1 <= 0.0:
        return Cut(interval, g0, 0.0, T - g0 * E0, "end")
    return Cut(interval, g0, g1, T - g0 * E0 - g1 * E1, "")
