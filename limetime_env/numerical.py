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

Distance and time are one-dimensional integrals over speed, ``s(v) = ∫ m ρ v dv / F(v)`` and
``t(v) = ∫ m ρ dv / F(v)``, taken in closed form on each smooth branch of ``F`` by
:mod:`limetime_env.arcs` (:class:`~limetime_env.arcs.ForceLaw`, :class:`~limetime_env.arcs.Arc`:
partial fractions over the roots of the force law, and the end speed by a Newton solve
regularised at an equilibrium; accuracy and known limits are stated there).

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

from limetime_env.arcs import Arc, ForceLaw, balanced, guess_speed, power_law
from limetime_env.dynamics import E_TOL, IntervalResult

if TYPE_CHECKING:
    from limetime_env.simulator import IntervalStepper
    from limetime_env.vehicle import Vehicle

_INF = math.inf

# ---------------------------------------------------------------------------------- vehicle


class AppliedForceLaws:
    """The applied and electric force laws of a vehicle as functions of the command.

    Not the environment's :class:`~limetime_env.envs.rules.ForceEnvelope` (the force available
    at a speed, which scales the actions): this splits one command into its force laws.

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
        out: list[tuple[float, float, float, float, float, float]] = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=False):
            vm = 0.5 * (lo + hi) if hi < _INF else 2.0 * lo + 1.0
            p_lim = pr if pr is not None and pr / vm < re else None  # the binding power limit
            elim = p_lim / vm if p_lim is not None else re
            # applied braking = min(B, e_lim + F_f); electric = min(B, e_lim)
            if b <= elim + ff:
                alpha, beta = -b, 0.0
            elif p_lim is not None:
                alpha, beta = -ff, -p_lim
            else:
                alpha, beta = -(re + ff), 0.0
            if b <= elim:
                ae, be = -b, 0.0
            elif p_lim is not None:
                ae, be = 0.0, -p_lim
            else:
                ae, be = -re, 0.0
            if out and out[-1][2:] == (alpha, beta, ae, be):
                out[-1] = (out[-1][0], hi, alpha, beta, ae, be)
            else:
                out.append((lo, hi, alpha, beta, ae, be))
        return out


class _Context:
    """Per-stepper constants and caches of the numerical path."""

    def __init__(self, stepper: IntervalStepper) -> None:
        veh = stepper.vehicle
        self.vehicle = veh
        self.envelope = AppliedForceLaws(veh)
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
        branches of a command are rebuilt (cheaper than a cache that grows with every new
        command).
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
    ctx: _Context | None = stepper.__dict__.get("_numerical_context")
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
