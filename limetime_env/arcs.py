"""Exact distance and time under one smooth force law: partial fractions over its roots.

Under a constant command the equation of motion (:mod:`limetime_env.physics`) is autonomous in
the speed ``v``::

    m ρ v dv/ds = F(v) = a + β/v − c1 v − c2 v²

on each smooth branch of the applied force ``α + β/v`` (``a = α − c0``; the branches of the
vehicle's force envelope, and the interval driver that strings arcs together, are in
:mod:`limetime_env.numerical`).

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
"""

from __future__ import annotations

import math

_INF = math.inf
_NAN = math.nan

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


def _quadratic_roots(
    n0: float, n1: float, n2: float
) -> tuple[list[float], tuple[float, float] | None]:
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
        pair: tuple[float, float] | None = None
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


def balanced(law: ForceLaw, v: float, f: float) -> bool:
    """Whether ``F(v) = f`` is zero to rounding (exact cruise): ``|F| ≤ 1e-12 Σ |terms|``."""
    scale = abs(law.a) + v * (abs(law.c1) + abs(law.c2) * v)
    if law.beta != 0.0:
        scale += abs(law.beta) / v
    return abs(f) <= 1e-12 * scale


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
        "_ra",
        "_rb",
    )

    _pair: tuple[float, float, float, float, float, float, float, float] | None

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
        # the same roots as floats (NaN when absent) for the formulas of the modes that have them
        self._ra = _NAN if ahead is None else ahead
        self._rb = _NAN if behind is None else behind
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
            assert law.pair_s is not None and law.pair_t is not None  # present with the pair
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
            dv = -(self._ra - va) * math.expm1(-x)
            return (va + dv if x < 1.0 else self._ra - (self._ra - va) * math.exp(-x)), dv
        if mode == _MODE_V:
            dv = self.direction * x
            return va + dv, dv
        if mode == _MODE_L:
            dv = (va - self._rb) * math.expm1(x)
            return va + dv, dv
        tau = self._tau_a + x
        dv = self._gap * _sigmoid(tau) * _sigmoid(-self._tau_a) * -math.expm1(-x)
        if tau > 0.0:
            return self._ra - self._gap * _sigmoid(-tau), dv
        return self._rb + self._gap * _sigmoid(tau), dv

    def parameter(self, v: float) -> float:
        """Parameter ``x`` of speed ``v`` (between ``va`` and the asymptote)."""
        mode = self.mode
        va = self.va
        if mode == _MODE_R:
            return -math.log1p((va - v) / (self._ra - va))
        if mode == _MODE_V:
            return (v - va) * self.direction
        if mode == _MODE_L:
            return math.log1p((v - va) / (va - self._rb))
        return math.log1p((v - va) / (va - self._rb)) - math.log1p((va - v) / (self._ra - va))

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
        best: tuple[float, float, float]  # set by the first iteration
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
        return best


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
