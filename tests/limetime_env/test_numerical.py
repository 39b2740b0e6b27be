"""The numerical interval path (Davis r1, power envelopes, friction brakes) vs independent code.

Reference: the equation of motion in **time**, ``ds/dt = v``, ``m ρ dv/dt = F(v)``, integrated by
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-13) with the applied force written out here from
the vehicle's limits (not from :mod:`limetime_env.numerical`), restarted at every force kink and
map-cell speed, with wheel work ``∫ f v dt``, electric work ``∫ f_e v dt`` and resistance work as
extra states, and events for the interval end and the stop. It is a different formulation (time
stepping of the ODE) from the closed-form speed integrals under test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from limetime_env import EfficiencyMap, Route, Segment, Vehicle
from limetime_env.constants import GRAVITY
from limetime_env.numerical import ForceLaw, numerical_interval
from limetime_env.simulator import IntervalStepper

TOL = 1e-8  # the accuracy the simulator promises (SPEC §3)
VIRM6 = Vehicle.preset("gpops-virm6")
THESIS = Vehicle.preset("thesis")
TABLE9 = EfficiencyMap.preset("thesis-table9")
VARIANTS = {
    "virm6": VIRM6,
    "friction": VIRM6.replace(name="friction", max_friction_brake_force=150_000.0),
    "weak-regen": VIRM6.replace(
        name="weak-regen", max_regen_power=1.0e6, max_friction_brake_force=60_000.0
    ),
    "no-power-r1": VIRM6.replace(name="no-power-r1", max_traction_power=None, max_regen_power=None),
    "r2-zero": VIRM6.replace(name="r2-zero", r2=0.0),
    "thesis-power": THESIS.replace(name="thesis-power", max_traction_power=8.0e6, r1=500.0),
}


# ---------------------------------------------------------------------------------- reference


@dataclass
class Ref:
    """Reference outcome of one interval."""

    E1: float
    dt: float
    distance: float
    stalled: bool
    wheel: float
    battery: float
    resistance: float


def applied_force(veh: Vehicle, u: float, v: float, at: float | None = None) -> tuple[float, float]:
    """(applied, electric) force [N] at speed v >= 0, written from the vehicle's limits.

    ``at``: take each ``min`` branch that is active at speed ``at`` and evaluate it at ``v``
    (the analytic continuation of one force law across its kink, so that the integrator's step
    that ends on a kink event sees a smooth right-hand side)."""
    at = v if at is None else at
    if u >= 0.0:
        p = veh.max_traction_power
        power = p is not None and at > 0.0 and p / at < u
        f = p / v if power else u
        return f, f
    b = -u
    p = veh.max_regen_power
    power = p is not None and at > 0.0 and p / at < veh.max_regen_force
    e_lim_at = p / at if power else veh.max_regen_force
    e_lim = p / v if power else veh.max_regen_force
    electric = e_lim if e_lim_at < b else b
    electric_at = min(b, e_lim_at)
    friction = (
        veh.max_friction_brake_force
        if b - electric_at > veh.max_friction_brake_force
        else b - electric
    )
    return -(electric + friction), -electric


def cut_speeds(veh: Vehicle, u: float, emap: EfficiencyMap | None) -> list[float]:
    """Speeds where the force law or the map cell may change."""
    cuts = []
    if u > 0 and veh.max_traction_power:
        cuts.append(veh.max_traction_power / u)
    if u < 0 and veh.max_regen_power:
        b, re, ff, pr = -u, veh.max_regen_force, veh.max_friction_brake_force, veh.max_regen_power
        cuts += [pr / re, pr / b] + ([pr / (b - ff)] if b > ff else [])
    if emap is not None:
        cuts += [r / veh.rpm_per_speed for r in emap.rpm_edges[1:-1]]
        for p, sign in ((veh.max_traction_power, 1), (veh.max_regen_power, -1)):
            if p:
                kt = veh.torque_per_force
                cuts += [p * kt / abs(t) for t in emap.torque_edges if t * sign > 0]
    return sorted(c for c in cuts if 0.0 < c < 1e4)


def reference(
    veh: Vehicle,
    c0: float,
    c2: float,
    length: float,
    E0: float,
    u: float,
    emap: EfficiencyMap | None = None,
) -> Ref:
    """Integrate one interval in time (module docstring)."""
    m_rho, c1 = veh.inertial_mass, veh.r1
    cuts = cut_speeds(veh, u, emap)

    law_at: list[float | None] = [None]  # speed inside the current piece: its force law

    def net(v: float) -> float:  # smooth continuation below 0 (the stop event needs it)
        return applied_force(veh, u, max(v, 1e-300), law_at[0])[0] - c0 - c1 * v - c2 * v * v

    def rhs(t: float, y: np.ndarray) -> list[float]:
        v = y[1]
        f, fe = applied_force(veh, u, max(v, 1e-300), law_at[0])
        return [v, net(v) / m_rho, f * v, fe * v, (c0 + c1 * v + c2 * v * v) * v]

    def piece_law(v: float) -> float:
        """A speed strictly inside the piece the motion from ``v`` enters."""
        down = applied_force(veh, u, v)[0] - c0 - c1 * v - c2 * v * v < 0.0
        ahead = [c for c in cuts if (c < v if down else c > v) and abs(c - v) > 1e-12 * c]
        edge = (max(ahead) if ahead else 0.0) if down else (min(ahead) if ahead else 2.0 * v)
        return 0.5 * (v + edge)

    v0 = math.sqrt(2.0 * E0)
    if v0 == 0.0 and net(0.0) <= 0.0:
        return Ref(0.0, math.inf, 0.0, True, 0.0, 0.0, 0.0)
    y = np.array([0.0, v0, 0.0, 0.0, 0.0])
    t = battery = 0.0
    while True:
        law_at[0] = piece_law(y[1]) if y[1] > 0.0 else None
        events = [lambda t, y: y[0] - length, lambda t, y: y[1]]
        events += [lambda t, y, c=c: y[1] - c for c in cuts if abs(c - y[1]) > 1e-12 * c]
        for k, ev in enumerate(events):
            ev.terminal = True
            ev.direction = 1 if k == 0 else (-1 if k == 1 else 0)
        sol = solve_ivp(
            rhs, (t, t + 1e6), y, method="DOP853", rtol=1e-13,
            atol=[1e-12 * length, 1e-13, 1e-6, 1e-6, 1e-6], events=events,
        )  # fmt: skip
        hit = [k for k, te in enumerate(sol.t_events) if te.size]
        assert hit, "reference: no event within 1e6 s"
        k = min(hit, key=lambda k: sol.t_events[k][0])
        t_new, y_new = sol.t_events[k][0], sol.y_events[k][0]
        if k == 1:  # the last stretch to rest by quadrature in v (event location near v = 0
            # is only good to ~1e-7 in time): dt = ∫ dv/|a|, ds = ∫ v dv/|a|, work = ∫ F v dt
            return stop_by_quadrature(veh, u, net, m_rho, (c0, c1, c2), y, t, battery, emap)
        v_mid = 0.5 * (y[1] + max(y_new[1], 0.0))
        electric = y_new[3] - y[3]
        if electric != 0.0:
            f_e = applied_force(veh, u, v_mid)[1]
            if emap is not None:
                eff = emap.lookup(f_e * veh.torque_per_force, v_mid * veh.rpm_per_speed)
            else:
                eff = veh.regen_efficiency if u < 0 else veh.traction_efficiency
            battery += electric * eff if u < 0 else electric / eff
        t, y = t_new, y_new
        if k == 0:
            return Ref(0.5 * y[1] ** 2, t, length, False, y[2], battery, y[4])


def stop_by_quadrature(
    veh: Vehicle,
    u: float,
    net: object,
    m_rho: float,
    c: tuple[float, float, float],
    y: np.ndarray,
    t: float,
    battery: float,
    emap: EfficiencyMap | None,
) -> Ref:
    """The stretch from speed ``y[1]`` to rest (one force law: the pieces are cut at every
    kink), integrated over speed, where the integrands stay finite as v → 0."""
    c0, c1, c2 = c
    v_s = float(y[1])

    def per_v(g):  # ∫ g(v) dt = ∫ g(v) dv / |a(v)|
        return quad(lambda v: g(v) * m_rho / -net(v), 0.0, v_s, epsabs=0.0, epsrel=1e-13)[0]

    dt = per_v(lambda v: 1.0)
    ds = per_v(lambda v: v)
    wheel = per_v(lambda v: applied_force(veh, u, v)[0] * v)
    electric = per_v(lambda v: applied_force(veh, u, v)[1] * v)
    resist = per_v(lambda v: (c0 + c1 * v + c2 * v * v) * v)
    if electric != 0.0:
        f_e = applied_force(veh, u, 0.5 * v_s)[1]
        if emap is not None:
            eff = emap.lookup(f_e * veh.torque_per_force, 0.5 * v_s * veh.rpm_per_speed)
        else:
            eff = veh.regen_efficiency if u < 0 else veh.traction_efficiency
        battery += electric * eff if u < 0 else electric / eff
    return Ref(0.0, t + dt, y[0] + ds, True, y[2] + wheel, battery, y[4] + resist)


def one_interval(
    veh: Vehicle,
    length: float,
    gradient: float,
    curve: float = math.inf,
    tunnel: float | None = None,
    emap: EfficiencyMap | None = None,
) -> IntervalStepper:
    seg = Segment(
        length=length,
        gradient=gradient,
        speed_limit=100.0,
        curve_radius=curve,
        tunnel_cross_section=tunnel,
    )
    return IntervalStepper(Route(name="t", segments=(seg,), trip_time=1e4), veh, emap)


def assert_close(res, ref: Ref, E0: float, energy: bool = False) -> None:
    assert res.stalled == ref.stalled
    scale_E = max(E0, ref.E1, 1e-6)
    assert abs(res.E1 - ref.E1) <= TOL * scale_E, (res, ref)
    if math.isinf(ref.dt):
        assert math.isinf(res.dt)
    else:
        assert abs(res.dt - ref.dt) <= TOL * ref.dt + 1e-12, (res, ref)
    assert abs(res.distance - ref.distance) <= TOL * max(ref.distance, 1e-3), (res, ref)
    if energy:
        scale_W = max(abs(ref.wheel), abs(ref.battery), 1.0)
        assert abs(res.wheel - ref.wheel) <= TOL * scale_W, (res, ref)
        assert abs(res.battery - ref.battery) <= TOL * scale_W, (res, ref)


# ---------------------------------------------------------------------------------- analytic


def test_coasting_with_linear_resistance_matches_quadrature() -> None:
    """u = 0, r1 ≠ 0: s(v) = ∫ mρ v dv / (−R(v)) and t(v) = ∫ mρ dv / (−R(v)) (scipy quad)."""
    step = one_interval(VIRM6.replace(max_traction_power=None, max_regen_power=None), 2000.0, 0.0)
    E0 = 0.5 * 40.0**2
    res = step.step(0, E0, 0.0)
    m_rho, c0, c1, c2 = step.m_rho, step.c0[0], step.c1, step.c2[0]

    def R(v: float) -> float:
        return c0 + c1 * v + c2 * v * v

    v1 = math.sqrt(2.0 * res.E1)
    s, _ = quad(lambda v: m_rho * v / R(v), v1, 40.0, epsabs=0, epsrel=1e-13)
    t, _ = quad(lambda v: m_rho / R(v), v1, 40.0, epsabs=0, epsrel=1e-13)
    assert s == pytest.approx(2000.0, rel=1e-12)
    assert res.dt == pytest.approx(t, rel=1e-12)


@pytest.mark.parametrize("v", [0.5, 12.0, 30.0, 44.0])
def test_cruise_at_the_balancing_force_is_constant_speed(v: float) -> None:
    """u = R(v): t = Δs / v and E unchanged."""
    step = one_interval(VIRM6, 500.0, 0.005)
    u = step.c0[0] + step.c1 * v + step.c2[0] * v * v
    res = step.step(0, 0.5 * v * v, u)
    assert res.E1 == pytest.approx(0.5 * v * v, rel=1e-12)
    assert res.dt == pytest.approx(500.0 / v, rel=1e-12)
    assert not res.stalled


def test_power_limited_equilibrium_is_approached_not_crossed() -> None:
    """Full traction on a long climb: the speed tends to v_r with P/v_r = R(v_r) (never above)."""
    step = one_interval(VIRM6, 200_000.0, 0.01)
    p, c0, c1, c2 = VIRM6.max_traction_power, step.c0[0], step.c1, step.c2[0]
    v_r = ForceLaw(-c0, p, c1, c2, step.m_rho).roots
    v_r = [r for r in v_r if r > 0][0]
    assert p / v_r == pytest.approx(c0 + c1 * v_r + c2 * v_r**2, rel=1e-12)
    res = step.step(0, 0.5 * 10.0**2, VIRM6.max_traction_force)
    v1 = math.sqrt(2.0 * res.E1)
    assert v1 < v_r and v1 == pytest.approx(v_r, rel=1e-9)
    ref = reference(VIRM6, c0, c2, 200_000.0, 50.0, VIRM6.max_traction_force)
    assert_close(res, ref, 50.0)


def test_numerical_path_equals_closed_form_on_the_thesis_vehicle() -> None:
    """With r1 = 0 and no power envelope the closed form applies; both agree to 1e-12."""
    rng = np.random.default_rng(1)
    for _ in range(400):
        L = float(10 ** rng.uniform(-1, 4))
        step = one_interval(THESIS, L, float(rng.uniform(-0.04, 0.04)), tunnel=60.0)
        E0 = float(rng.choice([0.0, 0.5 * rng.uniform(0, 50) ** 2]))
        u = float(rng.uniform(-3e5, 4e5))
        a = numerical_interval(step, 0, E0, u)
        b = step.step(0, E0, u)  # closed form
        assert a.stalled == b.stalled
        assert a.E1 == pytest.approx(b.E1, rel=1e-12, abs=1e-9)
        assert a.distance == pytest.approx(b.distance, rel=1e-12)
        if math.isfinite(b.dt):
            assert a.dt == pytest.approx(b.dt, rel=2e-9)  # the closed form's short-step rounding
        assert a.wheel == pytest.approx(b.wheel, rel=1e-9, abs=1e-6)
        assert a.battery == pytest.approx(b.battery, rel=1e-9, abs=1e-6)


def test_standstill_cases() -> None:
    step = one_interval(VIRM6, 500.0, 0.04)
    # cannot move: braking (or too weak traction) at standstill on a climb
    res = step.step(0, 0.0, -1e5)
    assert res.stalled and math.isinf(res.dt) and res.distance == 0.0 and res.E1 == 0.0
    res = step.step(0, 0.0, 1e5)  # 100 kN < grade 153 kN + r0
    assert res.stalled and math.isinf(res.dt)
    # start from standstill: finite time
    res = step.step(0, 0.0, VIRM6.max_traction_force)
    ref = reference(VIRM6, step.c0[0], step.c2[0], 500.0, 0.0, VIRM6.max_traction_force)
    assert math.isfinite(res.dt) and not res.stalled
    assert_close(res, ref, 0.0, energy=True)


def test_stall_returns_the_stop_distance_and_time() -> None:
    step = one_interval(VIRM6, 2000.0, 0.0)
    E0 = 0.5 * 20.0**2
    res = step.step(0, E0, -VIRM6.max_regen_force)
    ref = reference(VIRM6, step.c0[0], step.c2[0], 2000.0, E0, -VIRM6.max_regen_force)
    assert res.stalled and res.E1 == 0.0 and 0.0 < res.distance < 2000.0
    assert_close(res, ref, E0, energy=True)


def test_stopping_exactly_at_the_end_is_not_a_stall() -> None:
    """An interval as long as the stop distance ends at standstill (E1 = 0, finite time)."""
    E0 = 0.5 * 25.0**2
    stop = one_interval(VIRM6, 5000.0, 0.0).step(0, E0, -VIRM6.max_regen_force)
    assert stop.stalled
    res = one_interval(VIRM6, stop.distance, 0.0).step(0, E0, -VIRM6.max_regen_force)
    assert not res.stalled and res.E1 == 0.0 and res.distance == stop.distance
    assert res.dt == pytest.approx(stop.dt, rel=1e-12)


def test_torque_range_along_the_power_envelope() -> None:
    step = one_interval(VIRM6, 3000.0, 0.0)
    res = step.step(0, 0.5 * 10.0**2, VIRM6.max_traction_force)
    v1 = math.sqrt(2.0 * res.E1)
    kt = VIRM6.torque_per_force
    assert res.torque[1] == pytest.approx(VIRM6.max_traction_force * kt)
    assert res.torque[0] == pytest.approx(VIRM6.max_traction_power / v1 * kt)


# ---------------------------------------------------------------------------------- cross-checks

cases = st.fixed_dictionaries(
    {
        "vehicle": st.sampled_from(sorted(VARIANTS)),
        "length": st.sampled_from([1.0, 50.0, 400.0, 1000.0, 5000.0]),
        "gradient": st.floats(-0.04, 0.04),
        "curve": st.sampled_from([math.inf, math.inf, 400.0]),
        "tunnel": st.sampled_from([None, None, 45.0]),
        "v0": st.one_of(st.floats(0.5, 45.0), st.floats(5.0, 45.0), st.just(0.0), st.floats(0, 2)),
        "u_frac": st.one_of(
            st.floats(0.02, 1.0),
            st.floats(0.02, 1.0),
            st.floats(-1.2, -0.02),
            st.sampled_from([-1.0, 1.0, 0.0, 0.3]),
        ),
    }
)


def run_case(c: dict, emap: EfficiencyMap | None = None) -> tuple:
    veh = VARIANTS[c["vehicle"]]
    step = one_interval(veh, c["length"], c["gradient"], c["curve"], c["tunnel"], emap)
    f = c["u_frac"]
    u = f * veh.max_traction_force if f >= 0 else f * veh.max_brake_force
    E0 = 0.5 * c["v0"] ** 2
    ref = reference(veh, step.c0[0], step.c2[0], c["length"], E0, u, emap)
    # a stop within 1e-6 of the interval end is a tie between "stall" and "stopped at the end"
    assume(not (ref.stalled and ref.distance > c["length"] * (1 - 1e-6)))
    assume(not (not ref.stalled and ref.E1 < 1e-9))
    res = step.step(0, E0, u)
    event("stall" if ref.stalled else ("accelerates" if ref.E1 > E0 else "decelerates"))
    event("standstill start" if E0 == 0.0 else "moving start")
    event("traction" if u > 0 else ("braking" if u < 0 else "coasting"))
    kinks = cut_speeds(veh, u, None)
    v_lo, v_hi = sorted((c["v0"], math.sqrt(2.0 * ref.E1)))
    event("crosses a power kink" if any(v_lo < k < v_hi for k in kinks) else "one force law")
    return res, ref, E0


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(cases)
def test_numerical_interval_matches_solve_ivp(c: dict) -> None:
    """Node time and kinetic energy to 1e-8 (and the stall flag/distance) over random cases:
    standstill starts, ±40 ‰, braking to a stop, stalls, power limits, r1 ≠ 0, curves, tunnels."""
    res, ref, E0 = run_case(c)
    assert_close(res, ref, E0, energy=True)


power_cases = st.fixed_dictionaries(
    {
        "vehicle": st.sampled_from(["virm6", "friction", "weak-regen", "thesis-power"]),
        "length": st.sampled_from([300.0, 1000.0, 3000.0]),
        "gradient": st.floats(-0.02, 0.02),
        "curve": st.just(math.inf),
        "tunnel": st.sampled_from([None, 45.0]),
        "v0": st.floats(3.0, 40.0),
        "u_frac": st.one_of(st.floats(0.5, 1.0), st.floats(-1.0, -0.4)),
    }
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(power_cases)
def test_power_envelope_intervals_match_solve_ivp(c: dict) -> None:
    """Intervals that run along (and across the kink into) the traction or regen power limit."""
    res, ref, E0 = run_case(c)
    assert_close(res, ref, E0, energy=True)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.one_of(cases, power_cases))
def test_battery_energy_with_map_matches_cellwise_quadrature(c: dict) -> None:
    """∫ f_e / η(TRQ, RPM(v)) ds: the reference integrates the electric power in time and applies
    the map cell of each stretch between cell-edge crossings (map lookup, not numerical.py)."""
    res, ref, E0 = run_case(c, TABLE9)
    event(f"{min(len(res.cells), 3)}{'+' if len(res.cells) >= 3 else ''} map cells")
    assert_close(res, ref, E0, energy=True)
    if res.cells:  # the cells passed tile the distance driven
        assert sum(m for _, _, m in res.cells) == pytest.approx(res.distance, rel=1e-9)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(cases)
def test_energy_balance(c: dict) -> None:
    """Wheel work = mρ ΔE + resistance work + potential energy (resistance by quadrature along the
    solve_ivp trajectory)."""
    res, ref, E0 = run_case(c)
    veh = VARIANTS[c["vehicle"]]
    grade = veh.mass * GRAVITY * math.sin(math.atan(c["gradient"]))
    potential = grade * res.distance
    resistance = ref.resistance - potential  # ref integrates c0 (incl. grade) + c1 v + c2 v²
    balance = veh.inertial_mass * (res.E1 - E0) + resistance + potential
    scale = max(abs(res.wheel), veh.inertial_mass * max(E0, res.E1), abs(resistance), 1.0)
    assert abs(res.wheel - balance) <= TOL * scale


def test_regenerative_runaway_on_a_steep_descent() -> None:
    """No friction brake, regen power-limited: on −40 ‰ full braking cannot hold 40 m/s."""
    step = one_interval(VIRM6, 3000.0, -0.04)
    E0 = 0.5 * 40.0**2
    res = step.step(0, E0, -VIRM6.max_regen_force)
    assert res.E1 > E0
    ref = reference(VIRM6, step.c0[0], step.c2[0], 3000.0, E0, -VIRM6.max_regen_force)
    assert_close(res, ref, E0, energy=True)


@pytest.mark.slow
@settings(max_examples=4000, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.one_of(cases, power_cases), st.booleans())
def test_long_sweep_against_solve_ivp(c: dict, with_map: bool) -> None:
    """The same cross-checks over thousands of cases (``pytest -m slow``)."""
    res, ref, E0 = run_case(c, TABLE9 if with_map else None)
    assert_close(res, ref, E0, energy=True)
