"""Motion over one control interval for general vehicles: Davis ``r1 ≠ 0``, power envelopes.

Within a control interval the commanded force ``u`` is constant, so the equation of motion
(:mod:`limetime_env.physics`) is autonomous in the speed ``v``::

    m ρ v dv/ds = F(v) = f(u, v) − (c0 + c1 v + c2 v²)

where the applied force ``f`` is piecewise of the form ``α + β/v``:

* traction ``u > 0``: ``f = min(u, P/v)`` — ``u`` below the kink ``v_k = P/u``, ``P/v`` above;
* braking ``u = −B < 0``: electric part ``min(B, e(v))`` with ``e(v) = min(R_e, P_r/v)`` and
  friction ``min(B − electric, F_f)``, so ``f = −min(B, e(v) + F_f)``; without a friction brake
  the applied braking force itself is limited by the regenerative envelope.

A traction command above ``u_max`` is not clipped (as in the closed form; the environment clips
actions), while a braking command beyond the brakes' envelope is, by the rule above.

Distance and time are therefore one-dimensional integrals over speed::

    s(v) = ∫ m ρ v dv / F(v),        t(v) = ∫ m ρ dv / F(v).

On each branch ``F = N(v)/v^k`` with ``N`` a polynomial of degree ≤ 3 (``k = 1`` where
``β ≠ 0``), so both integrands are rational. They are integrated **in closed form** by partial
fractions over the real roots and the complex pair of ``N`` (roots found once per branch by
safeguarded Newton and deflation)::

    ∫ p/N dv = P(v) + Σ_j A_j log((v − r_j)/(v_a − r_j))
                    + (B/2) log(Q(v)/Q(v_a)) + (C + B c) ∫ dv/Q,     Q = (v − c)² + e,

with ``A_j = p(r_j)/N'(r_j)``, every logarithm as ``log1p`` of a small ratio and ``∫ dv/Q`` in an
arctangent difference form, free of cancellation; the speed increment ``v − v_a`` is formed from
the solve variable directly (``expm1``), never by subtracting two speeds. Accuracy is that of a
few elementary functions, not of a quadrature rule: ~1e-15 against 30-digit mpmath integrals,
and within the ~1e-11 resolution of a DOP853 ``solve_ivp`` reference (tests). A Gauss–Legendre
rule was the alternative considered; the closed form is exact on every branch shape
(including the logarithmic end-point behaviour at an equilibrium, which a fixed rule only
resolves after a substitution) and costs a few ``log1p``/``atan`` per evaluation.

Known limit: when two roots of ``N`` nearly coincide *on* the path (regenerative braking on the
one descent whose gradient makes the runaway and the holding speed merge), the residues grow
like ``1/gap`` and relative accuracy degrades in proportion; the physical problem is equally
ill-conditioned there.

The end speed of an interval solves ``s(v1) = Δs`` by safeguarded Newton. Near an equilibrium
speed ``v_r`` (``F(v_r) = 0``, e.g. cruising at the balancing speed) ``s`` diverges
logarithmically and ``v1`` cannot be resolved from ``v_r`` in floating point. The solve is
therefore carried out in the regularising variable ``σ`` with ``v = v_r − (v_r − v_a) e^{−σ}``
(``dv = (v_r − v) dσ``), in which the log term is exactly ``−A σ`` and the rest is smooth; an
unstable root behind the start (regenerative braking on a steep descent) gets the mirrored
variable, and both together a logistic one. The time then follows from the same ``σ`` and is as
accurate as the distance.

Splitting: the speed axis is cut at the force kinks and, for battery energy with a map, where
the RPM crosses a column edge (fixed speeds) and, on ``P/v`` branches, where the torque
``TRQ = (P/v) r_w/i_g`` crosses a row edge (speed ``P r_w/(i_g TRQ_edge)``). Between cuts the
force law and the map cell are fixed, so ``∫ f ds = α Δs + β Δt`` exactly and the battery
energy is exact for the piecewise-constant map.

Special cases: start at standstill (``t`` finite; the integrands are regular at ``v = 0``),
end at standstill, stall (the train stops inside the interval: ``stalled=True``, the stop
distance, ``E1 = 0``), a train at standstill that cannot move (``dt = inf``, distance 0) and
exact cruise (``F(v0) = 0``: constant speed).
"""

from __future__ import annotations

import bisect
import math
from typing import TYPE_CHECKING

from limetime_env.dynamics import E_TOL, IntervalResult

if TYPE_CHECKING:
    from limetime_env.simulator import IntervalStepper
    from limetime_env.vehicle import Vehicle

_INF = math.inf

# ---------------------------------------------------------------------------------- helpers


def _softplus(z: float) -> float:
    """``log(1 + e^z)`` without overflow."""
    if z > 0.0:
        return z + math.log1p(math.exp(-z))
    return math.log1p(math.exp(z))


def _sigmoid(z: float) -> float:
    """``1/(1 + e^{−z})`` without overflow."""
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    ez = math.exp(z)
    return ez / (1.0 + ez)


def _atanc(z: float) -> float:
    """``atan(z)/z``, 1 at 0."""
    if abs(z) < 1e-5:
        return 1.0 - z * z / 3.0
    return math.atan(z) / z


def _inv_quadratic_integral(x0: float, d: float, e: float) -> float:
    """``∫_{x0}^{x0+d} dx / (x² + e)`` for ``e ≥ 0`` and a path that avoids ``x = 0`` if ``e = 0``.

    With ``D = e + x0 x1`` and ``Δ = x1 − x0`` the arctangent difference is
    ``atan(√e Δ / D)/√e = (Δ/D) · atanc(√e Δ/D)`` for ``D > 0`` (no cancellation, and the limit
    ``Δ/D`` for ``e → 0``); for ``D ≤ 0`` (the path passes the real part of the pair) the
    two-argument ``atan2(√e Δ, D)/√e``.
    """
    den = e + x0 * (x0 + d)
    if e > 0.0:
        h = math.sqrt(e)
        if den > 0.0:
            return d / den * _atanc(h * d / den)
        return math.atan2(h * d, den) / h
    if den == 0.0:  # reaching a double root: diverges
        return math.copysign(_INF, d)
    return d / den


def _polyval(c: list[float], x: float) -> float:
    """``Σ c_j x^j`` (coefficients low → high)."""
    acc = 0.0
    for coef in reversed(c):
        acc = acc * x + coef
    return acc


def _polysub(a: list[float], b: list[float]) -> list[float]:
    """``a − b`` (coefficients low → high)."""
    n = max(len(a), len(b))
    return [(a[i] if i < len(a) else 0.0) - (b[i] if i < len(b) else 0.0) for i in range(n)]


def _polydivmod(p: list[float], n: list[float]) -> tuple[list[float], list[float]]:
    """Quotient and remainder of ``p / n`` (coefficients low → high, ``n[-1] ≠ 0``)."""
    rem = list(p)
    d = len(n) - 1
    if len(rem) - 1 < d:
        return [], rem
    quo = [0.0] * (len(rem) - d)
    for k in range(len(rem) - 1 - d, -1, -1):
        coef = rem[k + d] / n[d]
        quo[k] = coef
        for j in range(d + 1):
            rem[k + j] -= coef * n[j]
    return quo, rem[:d]


def _quadratic_roots(n0: float, n1: float, n2: float) -> tuple[list[float], tuple | None]:
    """Real roots (sorted) or the complex pair ``(c, e)``, ``Q = (v − c)² + e``, of
    ``n2 v² + n1 v + n0`` (stable formulas)."""
    disc = n1 * n1 - 4.0 * n2 * n0
    if disc > 0.0:
        q = -0.5 * (n1 + math.copysign(math.sqrt(disc), n1))
        r1, r2 = q / n2, n0 / q
        return sorted((r1, r2)), None
    c = -n1 / (2.0 * n2)
    return [], (c, max(-disc / (4.0 * n2 * n2), 0.0))


def _cubic_real_root(e2: float, e1: float, e0: float) -> float:
    """A real root of the monic cubic ``v³ + e2 v² + e1 v + e0`` (safeguarded Newton)."""

    def f(x: float) -> float:
        return ((x + e2) * x + e1) * x + e0

    if e0 == 0.0:
        return 0.0
    # Fujiwara's bound on the root moduli: f(−bound) < 0 < f(bound)
    bound = 2.0 * max(abs(e2), math.sqrt(abs(e1)), (0.5 * abs(e0)) ** (1.0 / 3.0))
    bound *= 1.0 + 1e-12
    lo, hi = -bound, bound
    x = hi
    for _ in range(200):
        fx = f(x)
        if fx == 0.0:
            return x
        if fx > 0.0:
            hi = x
        else:
            lo = x
        d = (3.0 * x + 2.0 * e2) * x + e1
        x_new = x - fx / d if d != 0.0 else 0.5 * (lo + hi)
        if not lo < x_new < hi:
            x_new = 0.5 * (lo + hi)
        if abs(x_new - x) <= 4e-16 * abs(x) or hi - lo <= 4e-16 * max(abs(lo), abs(hi)):
            return x_new
        x = x_new
    return x


def _polish(n: list[float], r: float) -> float:
    """Two Newton steps on ``N`` at a real root estimate."""
    dn = [j * n[j] for j in range(1, len(n))]
    for _ in range(2):
        d = _polyval(dn, r)
        if d == 0.0:
            break
        step = _polyval(n, r) / d
        r -= step
    return r


# ---------------------------------------------------------------------------------- force law


class ForceLaw:
    """One smooth branch of the net force ``F(v) = a + β/v − c1 v − c2 v²`` [N], factored.

    ``N(v) = v^k F(v)`` (``k = 1`` if ``β ≠ 0``) is factored as
    ``lead · Π_j (v − r_j) · Q(v)`` (real roots ``r_j``, optional complex pair
    ``Q = (v − c)² + e``), and the integrands of distance ``m ρ v^{k+1}/N`` and time
    ``m ρ v^k/N`` are split into partial fractions (module docstring).

    The coefficients are free of sign conditions, so the reversed motion (``−F``, used to
    integrate braking curves backwards in :mod:`limetime_env.min_time`) is the law of
    ``(−a, −β, −c1, −c2)``.

    Args:
        a: Constant part [N] (applied ``α`` minus ``c0``).
        beta: Power term [W] (``P`` in traction, ``−P_regen`` in regenerative braking, or 0).
        c1: Linear resistance [N/(m/s)].
        c2: Quadratic resistance [N/(m/s)²].
        m_rho: Inertial mass ``m ρ`` [kg].
    """

    __slots__ = (
        "a",
        "beta",
        "c1",
        "c2",
        "m_rho",
        "k",
        "lead",
        "roots",
        "pair",
        "res_s",
        "res_t",
        "pair_s",
        "pair_t",
        "poly_s",
        "poly_t",
    )

    def __init__(self, a: float, beta: float, c1: float, c2: float, m_rho: float) -> None:
        self.a, self.beta, self.c1, self.c2, self.m_rho = a, beta, c1, c2, m_rho
        if beta == 0.0 and c2 != 0.0:
            self._init_quadratic()
            return
        k = 1 if beta != 0.0 else 0
        self.k = k
        n = [beta, a, -c1, -c2] if k else [a, -c1, -c2]
        while len(n) > 1 and n[-1] == 0.0:
            n.pop()
        d = len(n) - 1
        self.lead = n[-1]
        roots: list[float] = []
        pair: tuple | None = None
        if d == 1:
            roots = [-n[0] / n[1]]
        elif d == 2:
            roots, pair = _quadratic_roots(n[0], n[1], n[2])
        elif d == 3:
            e2, e1, e0 = n[2] / n[3], n[1] / n[3], n[0] / n[3]
            m = _polish(n, _cubic_real_root(e2, e1, e0))
            # deflate by (v − m): forward is stable for the smaller root, backward for the larger
            b1 = e2 + m
            b0 = e1 + m * b1
            if m != 0.0 and m * m > abs(b0):
                b0 = -e0 / m
                b1 = (b0 - e1) / m
            rest, pair = _quadratic_roots(b0, b1, 1.0)
            roots = sorted([m] + [_polish(n, r) for r in rest])
        self.roots = roots
        self.pair = pair
        p_s = [0.0] * (k + 1) + [m_rho]
        p_t = [0.0] * k + [m_rho]
        self.poly_s, self.res_s, self.pair_s = self._partial_fractions(p_s, n)
        self.poly_t, self.res_t, self.pair_t = self._partial_fractions(p_t, n)

    def _init_quadratic(self) -> None:
        """Fast path of the common branch ``F = a − c1 v − c2 v²`` (``N = F``, ``k = 0``).

        Real roots ``r_{1,2}``: ``A_j = m ρ r_j / N'(r_j)`` (distance) and ``m ρ / N'(r_j)``
        (time), ``N'(r_j) = −c2 (r_j − r_other)``. Complex pair: ``N = −c2 Q`` with
        ``c = −c1/(2 c2)``, ``e = −disc/(4 c2²)``; the numerators ``m ρ v`` and ``m ρ`` are
        already the pair terms ``(B, C) = (m ρ, 0)`` and ``(0, m ρ)``.
        """
        a, c1, c2, m_rho = self.a, self.c1, self.c2, self.m_rho
        self.k = 0
        self.lead = lead = -c2
        self.poly_s = self.poly_t = []
        disc = c1 * c1 + 4.0 * a * c2
        if disc > 0.0:
            q = 0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
            r1, r2 = q / lead, a / q
            if r1 > r2:
                r1, r2 = r2, r1
            d1 = lead * (r1 - r2)
            self.roots = [r1, r2]
            self.pair = None
            self.res_s = [m_rho * r1 / d1, -m_rho * r2 / d1]
            self.res_t = [m_rho / d1, -m_rho / d1]
            self.pair_s = self.pair_t = None
        else:
            self.roots = []
            self.res_s = self.res_t = []
            self.pair = (-c1 / (2.0 * c2), -disc / (4.0 * c2 * c2))
            self.pair_s = (m_rho, 0.0)
            self.pair_t = (0.0, m_rho)

    def _dN(self, j: int) -> float:
        """``N'(r_j)`` from the factored form."""
        r = self.roots[j]
        acc = self.lead
        for i, ri in enumerate(self.roots):
            if i != j:
                acc *= r - ri
        if self.pair is not None:
            c, e = self.pair
            acc *= (r - c) ** 2 + e
        return acc

    def _partial_fractions(
        self, p: list[float], n: list[float]
    ) -> tuple[list[float], list[float], tuple[float, float] | None]:
        """Polynomial part, residues at the real roots and ``(B, C)`` of the pair term
        ``(B v + C)/(lead · Q)`` of ``p/N``."""
        if len(n) == 1:  # constant force (F ≡ 0 never reaches an arc: it is a cruise)
            return ([x / n[0] for x in p] if n[0] != 0.0 else []), [], None
        quo, rem = _polydivmod(p, n)
        res = [_polyval(p, r) / self._dN(j) for j, r in enumerate(self.roots)]
        pair_bc = None
        if self.pair is not None:
            c, e = self.pair
            q = [c * c + e, -2.0 * c, 1.0]
            if not self.roots:  # N = lead · Q: the remainder is B v + C
                rem = rem + [0.0] * (2 - len(rem))
                pair_bc = (rem[1], rem[0])
            else:  # N = lead (v − m) Q: (rem − A lead Q) = (v − m)(B v + C)
                m = self.roots[0]
                w = _polysub(rem, [res[0] * self.lead * x for x in q])
                w = w + [0.0] * (3 - len(w))
                b = w[2]
                pair_bc = (b, w[1] + m * b)
        return quo, res, pair_bc

    def force(self, v: float) -> float:
        """Net force ``F(v)`` [N]."""
        f = self.a - v * (self.c1 + self.c2 * v)
        if self.beta != 0.0:
            f += self.beta / v
        return f

    def reversed(self) -> ForceLaw:
        """The law of ``−F`` (motion integrated backwards in distance)."""
        return ForceLaw(-self.a, -self.beta, -self.c1, -self.c2, self.m_rho)


# ---------------------------------------------------------------------------------- arcs

_MODE_V, _MODE_R, _MODE_L, _MODE_LR = 0, 1, 2, 3


class Arc:
    """Monotone motion under one :class:`ForceLaw` from speed ``va`` (``F(va) ≠ 0``).

    The arc is parametrised by a variable ``x ≥ 0`` increasing along the motion
    (module docstring): ``σ`` towards an equilibrium ``R`` ahead (``v = R − (R − va) e^{−σ}``),
    ``σ`` away from an unstable root ``L`` behind (``v = L + (va − L) e^{σ}``), the logistic
    ``τ − τ_a`` with both (``(v − L)/(R − v) = e^τ``), or ``x = |v − va|`` without either.
    :meth:`distance_time` gives ``s(x)`` and ``t(x)`` from the start in closed form.

    Attributes:
        law: The force law.
        va: Start speed [m/s].
        direction: +1 accelerating, −1 decelerating.
        ahead: The equilibrium speed approached asymptotically (``> 0``), or ``None``.
        x_max: Supremum of ``x`` (``inf`` unless the motion reaches ``v = 0`` first).
    """

    __slots__ = (
        "law",
        "va",
        "direction",
        "mode",
        "ahead",
        "behind",
        "x_max",
        "_terms_s",
        "_terms_t",
        "_pair",
        "_tau_a",
        "_sp_a",
        "_sp_ma",
        "_gap",
    )

    def __init__(self, law: ForceLaw, va: float, direction: int) -> None:
        self.law = law
        self.va = va
        self.direction = direction
        ahead = behind = None
        ia = ib = -1
        for j, r in enumerate(law.roots):
            if r <= 0.0:
                continue
            dist = (r - va) * direction
            if dist > 0.0:
                if ahead is None or dist < (ahead - va) * direction:
                    ahead, ia = r, j
            elif dist < 0.0:
                if behind is None or -dist < (va - behind) * direction:
                    behind, ib = r, j
        self.ahead, self.behind = ahead, behind
        if ahead is not None and behind is not None:
            self.mode = _MODE_LR
            self._gap = ahead - behind
            self._tau_a = math.log((va - behind) / (ahead - va))
            self._sp_a = _softplus(self._tau_a)
            self._sp_ma = _softplus(-self._tau_a)
        elif ahead is not None:
            self.mode = _MODE_R
        elif behind is not None:
            self.mode = _MODE_L
        else:
            self.mode = _MODE_V
        self.x_max = va if (self.mode == _MODE_V and direction < 0) else _INF
        # per root: (kind, coefficient, va − r) with kind 1 = ahead, 2 = behind, 0 = other
        terms_s, terms_t = [], []
        for j, r in enumerate(law.roots):
            kind = 1 if j == ia else (2 if j == ib else 0)
            inv = va - r if kind == 0 else 0.0  # the denominator of the log ratio
            if law.res_s[j] != 0.0:
                terms_s.append((kind, law.res_s[j], inv))
            if law.res_t[j] != 0.0:
                terms_t.append((kind, law.res_t[j], inv))
        self._terms_s, self._terms_t = terms_s, terms_t
        if law.pair is not None:
            c, e = law.pair
            xa = va - c
            lead = law.lead
            bs, cs = law.pair_s
            bt, ct = law.pair_t
            self._pair = (
                c,
                e,
                xa,
                xa * xa + e,
                0.5 * bs / lead,
                (cs + bs * c) / lead,
                0.5 * bt / lead,
                (ct + bt * c) / lead,
            )
        else:
            self._pair = None

    # ------------------------------------------------------------------ parametrisation
    def speed(self, x: float) -> tuple[float, float]:
        """``(v, v − va)`` at parameter ``x``; the increment is formed from ``x`` directly
        (``expm1``), so it keeps full relative accuracy on short arcs."""
        mode = self.mode
        va = self.va
        if mode == _MODE_R:
            dv = -(self.ahead - va) * math.expm1(-x)
            return (va + dv if x < 1.0 else self.ahead - (self.ahead - va) * math.exp(-x)), dv
        if mode == _MODE_V:
            dv = self.direction * x
            return va + dv, dv
        if mode == _MODE_L:
            dv = (va - self.behind) * math.expm1(x)
            return va + dv, dv
        tau = self._tau_a + x
        dv = self._gap * _sigmoid(tau) * _sigmoid(-self._tau_a) * -math.expm1(-x)
        if tau > 0.0:
            return self.ahead - self._gap * _sigmoid(-tau), dv
        return self.behind + self._gap * _sigmoid(tau), dv

    def parameter(self, v: float) -> float:
        """Parameter ``x`` of speed ``v`` (between ``va`` and the asymptote)."""
        mode = self.mode
        va = self.va
        if mode == _MODE_R:
            return -math.log1p((va - v) / (self.ahead - va))
        if mode == _MODE_V:
            return (v - va) * self.direction
        if mode == _MODE_L:
            return math.log1p((v - va) / (va - self.behind))
        return math.log1p((v - va) / (va - self.behind)) - math.log1p((va - v) / (self.ahead - va))

    def inside(self, v: float) -> bool:
        """Whether speed ``v`` lies on the arc (from ``va`` towards the asymptote or 0)."""
        d = self.direction
        if (v - self.va) * d < 0.0 or v < 0.0:
            return False
        if self.ahead is not None and (self.ahead - v) * d <= 0.0:
            return False
        return True

    # ------------------------------------------------------------------ integrals
    def distance_time(self, x: float) -> tuple[float, float, float]:
        """``(s, t, v)``: distance [m] and time [s] from the start, and the speed, at ``x``."""
        v, dv = self.speed(x)
        va = self.va
        mode = self.mode
        if mode == _MODE_R:
            l_ahead, l_behind = -x, 0.0
        elif mode == _MODE_L:
            l_ahead, l_behind = 0.0, x
        elif mode == _MODE_LR:
            tau = self._tau_a + x
            l_ahead = self._sp_a - _softplus(tau)
            l_behind = self._sp_ma - _softplus(-tau)
        else:
            l_ahead = l_behind = 0.0
        s = 0.0
        for kind, coef, inv in self._terms_s:
            if kind == 0:
                z = dv / inv
                s += coef * (math.log1p(z) if z > -1.0 else -_INF)
            else:
                s += coef * (l_ahead if kind == 1 else l_behind)
        t = 0.0
        for kind, coef, inv in self._terms_t:
            if kind == 0:
                z = dv / inv
                t += coef * (math.log1p(z) if z > -1.0 else -_INF)
            else:
                t += coef * (l_ahead if kind == 1 else l_behind)
        pr = self._pair
        if pr is not None:
            c, e, xa, qa, ks1, ks2, kt1, kt2 = pr
            lq = math.log1p(dv * (2.0 * xa + dv) / qa)
            iq = _inv_quadratic_integral(xa, dv, e)
            s += ks1 * lq + ks2 * iq
            t += kt1 * lq + kt2 * iq
        law = self.law
        if law.poly_s:
            s += _poly_integral(law.poly_s, va, dv)
        if law.poly_t:
            t += _poly_integral(law.poly_t, va, dv)
        return s, t, v

    def rate(self, x: float) -> float:
        """``ds/dx`` [m] (regular at the asymptote), for Newton steps."""
        v = self.speed(x)[0]
        law = self.law
        mode = self.mode
        # (dv/dx) / N(v) from the factored N without the regularised factors
        g = law.lead
        if mode == _MODE_V:
            return self.direction * v * law.m_rho / law.force(v)
        for r in law.roots:
            if (mode in (_MODE_R, _MODE_LR) and r == self.ahead) or (
                mode in (_MODE_L, _MODE_LR) and r == self.behind
            ):
                continue
            g *= v - r
        if law.pair is not None:
            c, e = law.pair
            g *= (v - c) ** 2 + e
        if mode == _MODE_R:
            g = -g
        elif mode == _MODE_LR:
            g = -g * self._gap
        p = law.m_rho * v ** (law.k + 1)
        return p / g

    def solve(
        self, target: float, x_lo: float, x_hi: float, guess_speed: float
    ) -> tuple[float, float, float]:
        """``(s, t, v)`` where the distance from the start equals ``target``.

        The solution lies in ``[x_lo, x_hi]`` with ``s(x_lo) ≤ target ≤ s(x_hi)`` (``x_hi`` may
        be ``inf``). Newton on ``s(x) − target`` with ``ds/dx`` from :meth:`rate`, kept inside
        the shrinking bracket (bisection or expansion when a step would leave it), started at
        the parameter of ``guess_speed``; stops at ``|s − target| ≤ 1e-14 target`` or when the
        step no longer changes ``x``. ``s`` is smooth and strictly increasing in ``x``.
        """
        x = self.parameter(guess_speed) if self.inside(guess_speed) else math.nan
        lo, hi = x_lo, x_hi
        if not (lo < x < hi) or x != x:
            x = 0.5 * (lo + hi) if hi < _INF else lo + 1.0 + abs(lo)
        tol = 1e-14 * target
        best = None
        for _ in range(60):
            s, t, v = self.distance_time(x)
            r = s - target
            best = (s, t, v)
            if abs(r) <= tol:
                break
            if r < 0.0:
                lo = x
            else:
                hi = x
            d = self.rate(x)
            x_new = x - r / d if d > 0.0 else x
            if not (lo < x_new < hi):
                x_new = 0.5 * (lo + hi) if hi < _INF else lo + 2.0 * (x - lo) + 1.0
            if abs(x_new - x) <= 1e-15 * abs(x) + 1e-300:
                x = x_new
                best = self.distance_time(x)
                break
            x = x_new
        return best  # type: ignore[return-value]


def _poly_integral(c: list[float], a: float, d: float) -> float:
    """``∫_a^{a+d} Σ c_j v^j dv``, with ``b^n − a^n = d Σ_k b^k a^{n−1−k}`` (no cancellation)."""
    b = a + d
    total = 0.0
    for j, cj in enumerate(c):
        n = j + 1
        total += cj * d * sum(b**k * a ** (n - 1 - k) for k in range(n)) / n
    return total


def guess_speed(law: ForceLaw, v: float, distance: float) -> float:
    """End speed after ``distance`` [m] by one RK4 step in ``E = v²/2`` (Newton's start)."""
    h = distance / law.m_rho

    def slope(e: float) -> float:
        vv = math.sqrt(2.0 * e) if e > 0.0 else 0.0
        if vv == 0.0 and law.beta != 0.0:
            vv = 1e-9
        return h * law.force(vv)

    e0 = 0.5 * v * v
    k1 = slope(e0)
    k2 = slope(e0 + 0.5 * k1)
    k3 = slope(e0 + 0.5 * k2)
    k4 = slope(e0 + k3)
    e1 = e0 + (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    return math.sqrt(2.0 * e1) if e1 > 0.0 else 0.0


# ---------------------------------------------------------------------------------- vehicle


class ForceEnvelope:
    """The applied and electric force laws of a vehicle as functions of the command.

    :meth:`ranges` cuts the speed axis ``[0, ∞)`` for a command ``u`` into ranges where the
    applied force ``α + β/v`` and the electric (motor) force ``α_e + β_e/v`` keep one formula
    (module docstring for the envelope).
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.p_trac = vehicle.max_traction_power
        self.f_regen = vehicle.max_regen_force
        self.p_regen = vehicle.max_regen_power
        self.f_fric = vehicle.max_friction_brake_force
        self._cache: dict[float, tuple] = {}

    def ranges(self, u: float) -> tuple[tuple[float, float, float, float, float, float], ...]:
        """``((lo, hi, α, β, α_e, β_e), ...)`` covering ``[0, ∞)`` in increasing speed."""
        got = self._cache.get(u)
        if got is not None:
            return got
        out: list[tuple[float, float, float, float, float, float]]
        if u > 0.0:
            p = self.p_trac
            if p is None:
                out = [(0.0, _INF, u, 0.0, u, 0.0)]
            else:
                vk = p / u
                out = [(0.0, vk, u, 0.0, u, 0.0), (vk, _INF, 0.0, p, 0.0, p)]
        elif u == 0.0:
            out = [(0.0, _INF, 0.0, 0.0, 0.0, 0.0)]
        else:
            out = self._braking(-u)
        result = tuple(out)
        if len(self._cache) < 4096:
            self._cache[u] = result
        return result

    def _braking(self, b: float) -> list[tuple[float, float, float, float, float, float]]:
        re, pr, ff = self.f_regen, self.p_regen, self.f_fric
        cuts = []
        if pr is not None and re > 0.0:
            cuts.append(pr / re)
            if b < re:
                cuts.append(pr / b)
            if ff < b < re + ff:
                cuts.append(pr / (b - ff))
        cuts = sorted(set(c for c in cuts if 0.0 < c < _INF))
        edges = [0.0] + cuts + [_INF]
        out = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=False):
            vm = 0.5 * (lo + hi) if hi < _INF else 2.0 * lo + 1.0
            power_limited = pr is not None and pr / vm < re
            elim = pr / vm if power_limited else re
            # applied braking = min(B, e_lim + F_f); electric = min(B, e_lim)
            if b <= elim + ff:
                alpha, beta = -b, 0.0
            elif power_limited:
                alpha, beta = -ff, -pr
            else:
                alpha, beta = -(re + ff), 0.0
            if b <= elim:
                ae, be = -b, 0.0
            elif power_limited:
                ae, be = 0.0, -pr
            else:
                ae, be = -re, 0.0
            if out and out[-1][2:] == (alpha, beta, ae, be):
                out[-1] = (out[-1][0], hi, alpha, beta, ae, be)
            else:
                out.append((lo, hi, alpha, beta, ae, be))
        return out


_POWER_LAWS: dict[tuple[float, float, float, float, float], ForceLaw] = {}


def power_law(a: float, beta: float, c1: float, c2: float, m_rho: float) -> ForceLaw:
    """A :class:`ForceLaw` with a power term, from a bounded module-level cache.

    The ``P/v`` branches depend only on the vehicle and the interval (not on the command), so
    the cubic factorisation is shared by every simulation of the same route and vehicle.
    """
    key = (a, beta, c1, c2, m_rho)
    law = _POWER_LAWS.get(key)
    if law is None:
        if len(_POWER_LAWS) >= 8192:
            _POWER_LAWS.clear()
        law = _POWER_LAWS[key] = ForceLaw(a, beta, c1, c2, m_rho)
    return law


class _Context:
    """Per-stepper constants and caches of the numerical path."""

    def __init__(self, stepper: IntervalStepper) -> None:
        veh = stepper.vehicle
        self.vehicle = veh
        self.envelope = ForceEnvelope(veh)
        self.c0, self.c2, self.lengths = stepper.c0, stepper.c2, stepper.lengths
        self.c1 = stepper.c1
        self.m_rho = stepper.m_rho
        self.energy = stepper.energy
        self.kt = stepper.energy.torque_per_force
        self.k_rpm = stepper.energy.rpm_per_speed
        self.has_map = stepper.efficiency_map is not None
        self.eff_trac = veh.traction_efficiency
        self.eff_regen = veh.regen_efficiency
        self._laws: dict[tuple[int, float, float], ForceLaw] = {}
        # map cuts (speeds) for constant torque and for the two P/v branches
        self.cuts_const: list[float] = []
        self.cuts_trac: list[float] = []
        self.cuts_regen: list[float] = []
        if self.has_map:
            rpm_speeds = [r / self.k_rpm for r in stepper.energy.rpm_inner if r > 0.0]
            self.cuts_const = sorted(rpm_speeds)
            trq = stepper.energy.torque_inner
            if veh.max_traction_power is not None:
                p = veh.max_traction_power * self.kt
                self.cuts_trac = sorted(rpm_speeds + [p / q for q in trq if q > 0.0])
            if veh.max_regen_power is not None:
                p = veh.max_regen_power * self.kt
                self.cuts_regen = sorted(rpm_speeds + [p / -q for q in trq if q < 0.0])

    def law(self, i: int, alpha: float, beta: float) -> ForceLaw:
        """The factored law of interval ``i`` for applied force ``α + β/v``.

        Power branches (``β ≠ 0``) do not depend on the command and are cached; the quadratic
        branches of a command are rebuilt (about 1.5 µs, cheaper than a cache that grows with
        every new command).
        """
        if beta == 0.0:
            return ForceLaw(alpha - self.c0[i], 0.0, self.c1, self.c2[i], self.m_rho)
        key = (i, alpha, beta)
        law = self._laws.get(key)
        if law is None:
            law = power_law(alpha - self.c0[i], beta, self.c1, self.c2[i], self.m_rho)
            self._laws[key] = law
        return law

    def cuts(self, beta_e: float) -> list[float]:
        """Map cut speeds for an electric force with power term ``β_e``."""
        if beta_e > 0.0:
            return self.cuts_trac
        if beta_e < 0.0:
            return self.cuts_regen
        return self.cuts_const

    def efficiency(self, ae: float, be: float, v_mid: float, braking: bool) -> tuple:
        """``(eff, row, col)`` for electric force ``ae + be/v`` around speed ``v_mid``."""
        if not self.has_map:
            return (self.eff_regen if braking else self.eff_trac), -1, -1
        force = ae + (be / v_mid if be != 0.0 else 0.0)
        en = self.energy
        row = en.row(force * self.kt)
        col = en.column(self.k_rpm * v_mid)
        return en.cell_efficiency(row, col, braking), row, col


def _context(stepper: IntervalStepper) -> _Context:
    """The numerical constants of a stepper, built on first use and kept on it."""
    ctx = stepper.__dict__.get("_numerical_context")
    if ctx is None:
        ctx = _Context(stepper)
        stepper._numerical_context = ctx
    return ctx


# ---------------------------------------------------------------------------------- interval


class _Tally:
    """Accumulates wheel and battery energy, map cells and motor torque over the sub-ranges.

    A sub-range has one applied law ``α + β/v`` and one electric law ``α_e + β_e/v`` and one
    map cell, so ``∫ f ds = α Δs + β Δt`` and ``∫ f_e ds = α_e Δs + β_e Δt`` exactly.
    """

    __slots__ = ("wheel", "battery", "cells", "tmin", "tmax", "braking", "ctx")

    def __init__(self, ctx: _Context, braking: bool) -> None:
        self.ctx = ctx
        self.braking = braking
        self.wheel = 0.0
        self.battery = 0.0
        self.cells: list[tuple[int, int, float]] = []
        self.tmin = _INF
        self.tmax = -_INF

    def add(self, rng: tuple, v0: float, v1: float, ds: float, dt: float) -> None:
        """Add the sub-range ``v0 → v1`` of speed range ``rng`` covering ``ds`` m in ``dt`` s."""
        alpha, beta, ae, be = rng[2], rng[3], rng[4], rng[5]
        ctx = self.ctx
        if be != 0.0:  # torque varies along P/v
            self.wheel += alpha * ds + beta * dt
            electric = ae * ds + be * dt
            f0 = ae + be / v0
            f1 = ae + be / v1
            lo, hi = (f0, f1) if f0 < f1 else (f1, f0)
        else:
            self.wheel += alpha * ds + beta * dt
            electric = ae * ds
            lo = hi = ae
        kt = ctx.kt
        if lo * kt < self.tmin:
            self.tmin = lo * kt
        if hi * kt > self.tmax:
            self.tmax = hi * kt
        if ae == 0.0 and be == 0.0:
            return
        if not ctx.has_map:
            if self.braking:
                self.battery += electric * ctx.eff_regen
            else:
                self.battery += electric / ctx.eff_trac
            return
        eff, row, col = ctx.efficiency(ae, be, 0.5 * (v0 + v1), self.braking)
        self.battery += electric * eff if self.braking else electric / eff
        if ds > 0.0:
            cells = self.cells
            if cells and cells[-1][0] == row and cells[-1][1] == col:
                cells[-1] = (row, col, cells[-1][2] + ds)
            else:
                cells.append((row, col, ds))

    def result(self, E1: float, dt: float, dist: float, stalled: bool) -> IntervalResult:
        """The interval's :class:`IntervalResult`."""
        tq = (self.tmin, self.tmax) if self.tmin <= self.tmax else (0.0, 0.0)
        return IntervalResult(
            E1, dt, dist, stalled, self.wheel, self.battery, tuple(self.cells), tq
        )


def balanced(law: ForceLaw, v: float, f: float) -> bool:
    """Whether ``F(v) = f`` is zero to rounding (exact cruise): ``|F| ≤ 1e-12 Σ |terms|``."""
    scale = abs(law.a) + v * (abs(law.c1) + abs(law.c2) * v)
    if law.beta != 0.0:
        scale += abs(law.beta) / v
    return abs(f) <= 1e-12 * scale


def numerical_interval(stepper: IntervalStepper, i: int, E0: float, u: float) -> IntervalResult:
    """Outcome of interval ``i`` entered with ``E0`` [J/kg] under command ``u``, exact to rounding.

    Args:
        stepper: The :class:`~limetime_env.simulator.IntervalStepper` (route, vehicle, map).
        i: Interval index.
        E0: Kinetic energy per unit mass at the start [J/kg], ≥ 0.
        u: Commanded force [N]; the applied force follows the vehicle's envelope
            (module docstring).

    Returns:
        The :class:`~limetime_env.dynamics.IntervalResult`: end energy, time, distance, stall
        flag, wheel work ``∫ f ds``, battery energy (map or constant efficiencies along the
        true speed; friction braking recovers nothing), map cells and motor torque range.
    """
    ctx = stepper.__dict__.get("_numerical_context") or _context(stepper)
    ds = ctx.lengths[i]
    ranges = ctx.envelope.ranges(u)
    tally = _Tally(ctx, u < 0.0)
    v = math.sqrt(2.0 * E0) if E0 > 0.0 else 0.0
    j = 0
    while v >= ranges[j][1]:
        j += 1
    rng = ranges[j]
    law = ctx.law(i, rng[2], rng[3])
    f = law.force(v) if v > 0.0 else law.a
    if v == 0.0 and f <= 0.0:  # at standstill and cannot move
        tally.add(rng, 0.0, 0.0, 0.0, 0.0)
        return tally.result(0.0, _INF, 0.0, True)
    if v > 0.0 and balanced(law, v, f):  # exact cruise
        tally.add(rng, v, v, ds, ds / v)
        return tally.result(E0, ds / v, ds, False)
    direction = 1 if f > 0.0 else -1
    if direction < 0 and v == rng[0]:  # decelerating from a kink: the range below
        j -= 1
        rng = ranges[j]
        law = ctx.law(i, rng[2], rng[3])
    arc = Arc(law, v, direction)
    key = (rng[2], rng[3])
    t_total = 0.0
    goal = ds  # distance along the current arc at which the interval ends
    x_prev = s_prev = t_prev = 0.0
    has_map = ctx.has_map
    while True:
        v_end = rng[1] if direction > 0 else rng[0]
        asym = arc.ahead
        reachable = asym is None or (asym - v_end) * direction > 0.0
        targets: list[float] = []
        if has_map:
            cut_list = ctx.cuts(rng[5])
            stop = v_end if reachable else asym
            if direction > 0:
                targets = cut_list[
                    bisect.bisect_right(cut_list, v) : bisect.bisect_left(cut_list, stop)
                ]
            else:
                targets = cut_list[
                    bisect.bisect_left(cut_list, stop) : bisect.bisect_left(cut_list, v)
                ]
                targets.reverse()
        if reachable and v_end < _INF:
            targets.append(v_end)
        for vb in targets:
            xb = arc.parameter(vb)
            sb, tb, _ = arc.distance_time(xb)
            if sb >= goal:
                break
            tally.add(rng, v, vb, sb - s_prev, tb - t_prev)
            t_total += tb - t_prev
            if vb == 0.0:  # standstill: stop exactly at the end, or a stall
                # the closed form's rule: a stop within E_TOL of the end is not a stall; with
                # F(0) = 0 the train creeps to its stop (infinite time) and there is no slack
                tol = E_TOL * ctx.m_rho / abs(law.a) if law.a != 0.0 else 0.0
                if goal - sb <= tol:
                    return tally.result(0.0, t_total, ds, False)
                return tally.result(0.0, t_total, ds - (goal - sb), True)
            x_prev, s_prev, t_prev, v = xb, sb, tb, vb
        else:
            if reachable and v_end < _INF:  # leave this range at v_end
                j += direction
                rng = ranges[j]
                new_key = (rng[2], rng[3])
                if new_key != key:  # the applied law changes: a new arc from v
                    law = ctx.law(i, rng[2], rng[3])
                    f = law.force(v)
                    if f * direction <= 0.0 or balanced(law, v, f):  # equilibrium at a kink
                        s_left = goal - s_prev
                        tally.add(rng, v, v, s_left, s_left / v)
                        return tally.result(0.5 * v * v, t_total + s_left / v, ds, False)
                    arc = Arc(law, v, direction)
                    key = new_key
                    goal -= s_prev
                    x_prev = s_prev = t_prev = 0.0
                continue
            xb = arc.x_max
        # the interval ends on this arc between x_prev and xb
        s1, t1, v1 = arc.solve(goal, x_prev, xb, guess_speed(law, v, goal - s_prev))
        tally.add(rng, v, v1, s1 - s_prev, t1 - t_prev)
        return tally.result(0.5 * v1 * v1, t_total + t1 - t_prev, ds, False)
