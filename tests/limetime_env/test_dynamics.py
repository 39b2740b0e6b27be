"""The closed-form interval dynamics (thesis vehicle, SPEC §3) against analytic cases and solve_ivp.

Analytic cases use the thesis's own constants (``ζ = 1/(mρ)``, ``η = −a2/ρ``,
``γ = −(a1 + g sin α)/ρ``), not the code's coefficients. The cross-check integrates the motion in
**time** (``ds/dt = v``, ``m ρ dv/dt = u − R(v)``) with ``solve_ivp`` (DOP853, rtol 1e-13) and
events for the interval end and the stop — an independent formulation of the same physics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from limetime_env import EfficiencyMap, Route, Segment, Vehicle
from limetime_env.constants import GRAVITY
from limetime_env.dynamics import E_TOL, linear_motion
from limetime_env.simulator import IntervalStepper

TOL = 1e-8
THESIS = Vehicle.preset("thesis")
TABLE9 = EfficiencyMap.preset("thesis-table9")
A1, A2, RHO, M = 0.02, 4.417e-5, 1.06, 7e5  # Table 6


def stepper(length: float, gradient: float = 0.0, **seg) -> IntervalStepper:
    s = Segment(length=length, gradient=gradient, speed_limit=50.0, **seg)
    return IntervalStepper(Route(name="t", segments=(s,), trip_time=1e4), THESIS, TABLE9)


def thesis_coefficients(u: float, gradient: float) -> tuple[float, float]:
    """``(b, η)`` of ``dE/ds = b + η E`` from the thesis's notation."""
    zeta, eta = 1.0 / (M * RHO), -A2 / RHO
    gamma = -(A1 + GRAVITY * math.sin(math.atan(gradient))) / RHO
    return zeta * u + gamma, eta


def ivp(c0: float, c2: float, length: float, E0: float, u: float) -> tuple:
    """(E1, dt, distance, stalled, resistance work) by time stepping (module docstring)."""
    m_rho = THESIS.inertial_mass
    v0 = math.sqrt(2.0 * E0)
    if v0 == 0.0 and u - c0 <= 0.0:
        return 0.0, math.inf, 0.0, True, 0.0

    def rhs(t: float, y: np.ndarray) -> list[float]:
        v = y[1]
        return [v, (u - c0 - c2 * v * v) / m_rho, (c0 + c2 * v * v) * v]

    end = lambda t, y: y[0] - length  # noqa: E731
    stop = lambda t, y: y[1]  # noqa: E731
    end.terminal = stop.terminal = True
    end.direction, stop.direction = 1, -1
    sol = solve_ivp(
        rhs, (0.0, 1e6), [0.0, v0, 0.0], method="DOP853", rtol=1e-13,
        atol=[1e-12 * length, 1e-13, 1e-6], events=[end, stop],
    )  # fmt: skip
    if sol.t_events[0].size:
        y = sol.y_events[0][0]
        return 0.5 * y[1] ** 2, sol.t_events[0][0], length, False, y[2]
    y = sol.y_events[1][0]
    return 0.0, sol.t_events[1][0], y[0], True, y[2]


# ---------------------------------------------------------------------------------- analytic


@pytest.mark.parametrize("length", [10.0, 500.0, 3000.0])
def test_coasting_on_flat_track_matches_the_thesis_closed_form(length: float) -> None:
    """E(s) = E∞ + (E0 − E∞) e^{ηs}, E∞ = −(ζu + γ)/η, with u = 0 (thesis §2.1)."""
    step = stepper(length)
    E0 = 0.5 * 30.0**2
    b, eta = thesis_coefficients(0.0, 0.0)
    e_inf = -b / eta
    E1, dt, dist, stalled = linear_motion(E0, 0.0, step.c0[0], step.c2[0], step.m_rho, length)
    assert not stalled and dist == length
    assert E1 == pytest.approx(e_inf + (E0 - e_inf) * math.exp(eta * length), rel=1e-13)
    t, _ = quad(
        lambda s: 1.0 / math.sqrt(2.0 * (e_inf + (E0 - e_inf) * math.exp(eta * s))),
        0.0, length, epsabs=0.0, epsrel=1e-13,
    )  # fmt: skip
    assert dt == pytest.approx(t, rel=1e-12)


@pytest.mark.parametrize("v", [1.0, 17.03, 49.0])
@pytest.mark.parametrize("gradient", [0.0, 0.01, -0.02])
def test_constant_speed_cruise(v: float, gradient: float) -> None:
    """u = m (a1 + g sin α) + m a2 v²/2 holds the speed: t = Δs/v, E unchanged."""
    step = stepper(500.0, gradient)
    u = M * (A1 + GRAVITY * math.sin(math.atan(gradient))) + M * A2 * v * v / 2.0
    E1, dt, _, _ = linear_motion(0.5 * v * v, u, step.c0[0], step.c2[0], step.m_rho, 500.0)
    assert E1 == pytest.approx(0.5 * v * v, rel=1e-12)
    assert dt == pytest.approx(500.0 / v, rel=1e-10)


def test_start_from_standstill_has_finite_exact_time() -> None:
    """t = ∫ ds/√(2E(s)) with E(0) = 0: integrable s^{-1/2} at the start (substitute s = w²)."""
    step = stepper(500.0)
    b, eta = thesis_coefficients(4e5, 0.0)
    E1, dt, _, _ = linear_motion(0.0, 4e5, step.c0[0], step.c2[0], step.m_rho, 500.0)

    def E(s: float) -> float:
        return b * math.expm1(eta * s) / eta

    assert E1 == pytest.approx(E(500.0), rel=1e-13)
    t, _ = quad(lambda w: 2.0 * w / math.sqrt(2.0 * E(w * w)), 0.0, math.sqrt(500.0), epsrel=1e-13)
    assert dt == pytest.approx(t, rel=1e-12)


def test_braking_to_a_stall_and_stopping_exactly_at_the_end() -> None:
    step = stepper(1000.0)
    E0 = 0.5 * 20.0**2
    b, eta = thesis_coefficients(-3e5, 0.0)
    e_inf = -b / eta
    s_stop = math.log(e_inf / (e_inf - E0)) / eta  # E(s_stop) = 0
    E1, dt, dist, stalled = linear_motion(E0, -3e5, step.c0[0], step.c2[0], step.m_rho, 1000.0)
    assert stalled and E1 == 0.0 and dist == pytest.approx(s_stop, rel=1e-12)
    ref = ivp(step.c0[0], step.c2[0], 1000.0, E0, -3e5)
    assert dt == pytest.approx(ref[1], rel=TOL)
    # an interval exactly as long as the stop distance ends at standstill, not in a stall
    E1, dt2, dist, stalled = linear_motion(E0, -3e5, step.c0[0], step.c2[0], step.m_rho, s_stop)
    assert not stalled and 0.0 <= E1 <= E_TOL and dist == s_stop
    # E(s_stop) is zero only to rounding (~1e-12 J/kg) and near standstill t varies like √E
    assert dt2 == pytest.approx(dt, rel=1e-7)


def test_standstill_without_enough_force_cannot_move() -> None:
    step = stepper(500.0, 0.03)  # 3 % climb: grade force 206 kN + 14 kN rolling
    E1, dt, dist, stalled = linear_motion(0.0, 2e5, step.c0[0], step.c2[0], step.m_rho, 500.0)
    assert stalled and math.isinf(dt) and dist == 0.0 and E1 == 0.0


# ---------------------------------------------------------------------------------- cross-check

closed_cases = st.fixed_dictionaries(
    {
        "length": st.sampled_from([1.0, 25.0, 500.0, 2000.0, 8000.0]),
        "gradient": st.floats(-0.04, 0.04),
        "v0": st.one_of(st.just(0.0), st.floats(0.5, 50.0), st.floats(5.0, 50.0)),
        "u": st.one_of(st.floats(-3e5, 4e5), st.floats(0.0, 4e5), st.sampled_from([4e5, -3e5, 0])),
        "curve": st.sampled_from([math.inf, math.inf, 350.0]),
        "tunnel": st.sampled_from([None, None, 50.0]),
    }
)


def closed_case(c: dict) -> tuple:
    step = stepper(
        c["length"], c["gradient"], curve_radius=c["curve"], tunnel_cross_section=c["tunnel"]
    )
    E0 = 0.5 * c["v0"] ** 2
    res = step.step(0, E0, float(c["u"]))
    ref = ivp(step.c0[0], step.c2[0], c["length"], E0, float(c["u"]))
    assume(not (ref[3] and ref[2] > c["length"] * (1 - 1e-6)))  # tie: stop at the very end
    assume(not (not ref[3] and ref[0] < 1e-9))
    event("stall" if ref[3] else "through")
    event("standstill start" if E0 == 0.0 else "moving start")
    return step, res, ref, E0


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(closed_cases)
def test_closed_form_matches_solve_ivp(c: dict) -> None:
    """Node time and kinetic energy to 1e-8 over standstill starts, ±40 ‰, braking to a stop,
    stalls, curves and tunnels."""
    _, res, ref, E0 = closed_case(c)
    assert res.stalled == ref[3]
    assert abs(res.E1 - ref[0]) <= TOL * max(E0, ref[0], 1e-6)
    if math.isinf(ref[1]):
        assert math.isinf(res.dt)
    else:
        assert abs(res.dt - ref[1]) <= TOL * ref[1] + 1e-12
    assert res.distance == pytest.approx(ref[2], rel=TOL)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(closed_cases)
def test_closed_form_energy_balance(c: dict) -> None:
    """Wheel work u·Δs = mρ ΔE + resistance work (quadrature along the solve_ivp trajectory) +
    potential energy."""
    step, res, ref, E0 = closed_case(c)
    potential = M * GRAVITY * math.sin(math.atan(c["gradient"])) * res.distance
    resistance = ref[4] - potential
    balance = step.m_rho * (res.E1 - E0) + resistance + potential
    scale = max(abs(res.wheel), step.m_rho * max(E0, res.E1), abs(resistance), 1.0)
    assert res.wheel == pytest.approx(float(c["u"]) * res.distance, rel=1e-12, abs=1e-9)
    assert abs(res.wheel - balance) <= TOL * scale


@settings(max_examples=80, deadline=None)
@given(
    st.floats(0.0, 50.0),
    st.one_of(st.floats(-3e5, -1e3), st.floats(1e3, 4e5)),
    st.floats(-0.02, 0.02),
)
def test_map_battery_energy_matches_fine_quadrature(v0: float, u: float, gradient: float) -> None:
    """∫ u / η(TRQ, RPM(v(s))) ds (traction) and ∫ u η ds (braking) by a fine composite
    midpoint rule in s along the closed-form E(s), with the map looked up at every point."""
    length = 800.0
    step = stepper(length, gradient)
    res = step.step(0, 0.5 * v0 * v0, u)
    assume(not res.stalled)
    b, eta = (u - step.c0[0]) / step.m_rho, -2.0 * step.c2[0] / step.m_rho
    n = 200_000
    s = (np.arange(n) + 0.5) * (length / n)
    E = 0.5 * v0 * v0 + (b + eta * 0.5 * v0 * v0) * np.expm1(eta * s) / eta
    rpm = np.sqrt(2.0 * np.maximum(E, 0.0)) * THESIS.rpm_per_speed
    eff = TABLE9.lookup(np.full(n, u * THESIS.torque_per_force), rpm)
    battery = (u * eff if u < 0 else u / eff).sum() * (length / n)
    # a column edge falls inside one of the n cells at most once per edge: error <= edges·Δs·|u|
    assert res.battery == pytest.approx(battery, abs=4 * abs(u) * length / n)


@pytest.mark.slow
@settings(max_examples=4000, deadline=None, suppress_health_check=list(HealthCheck))
@given(closed_cases)
def test_closed_form_long_sweep(c: dict) -> None:
    """The closed-form cross-check over thousands of cases (``pytest -m slow``)."""
    test_closed_form_matches_solve_ivp.hypothesis.inner_test(c)
