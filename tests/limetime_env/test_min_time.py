"""Minimum running time: analytic cases, profile invariants and the lower-bound property."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq

from limetime_env import Route, Segment, Vehicle
from limetime_env.min_time import minimum_running_time, minimum_time_profile
from limetime_env.simulator import IntervalStepper, simulate

THESIS = Vehicle.preset("thesis")
VIRM6 = Vehicle.preset("gpops-virm6")
M, RHO, A1, A2 = 7e5, 1.06, 0.02, 4.417e-5  # thesis Table 6


def flat(length: float, limit: float = 50.0) -> Route:
    return Route(name="flat", segments=(Segment(length, 0.0, limit),), trip_time=1e4)


def thesis_E(u: float, s: np.ndarray | float, s_ref: float) -> np.ndarray | float:
    """Closed form E(s) of the thesis ODE dE/ds = ζu + γ + η E with E(s_ref) = 0."""
    b, eta = u / (M * RHO) - A1 / RHO, -A2 / RHO
    return b * np.expm1(eta * (np.asarray(s) - s_ref)) / eta


def test_single_flat_segment_accelerate_then_brake_analytic() -> None:
    """Flat out from rest, full braking to rest: crossing of the two closed-form curves, time by
    quadrature with the √ endpoint singularities substituted away."""
    L = 3000.0
    s_x = brentq(lambda s: thesis_E(4e5, s, 0.0) - thesis_E(-3e5, s, L), 1.0, L - 1.0, xtol=1e-13)
    t_acc, _ = quad(lambda w: 2 * w / math.sqrt(2 * thesis_E(4e5, w * w, 0.0)), 0, math.sqrt(s_x))
    t_brk, _ = quad(
        lambda w: 2 * w / math.sqrt(2 * thesis_E(-3e5, L - w * w, L)), 0, math.sqrt(L - s_x)
    )
    prof = minimum_time_profile(flat(L), THESIS)
    assert prof.feasible and prof.issues == ()
    assert prof.running_time == pytest.approx(t_acc + t_brk, rel=1e-10)
    v_peak = math.sqrt(2 * thesis_E(4e5, s_x, 0.0))
    assert prof.speeds.max() == pytest.approx(v_peak, rel=1e-9)
    assert prof.positions[np.argmax(prof.speeds)] == pytest.approx(s_x, rel=1e-9)


def test_single_segment_with_a_cruise_at_the_limit() -> None:
    """Accelerate to V, cruise, brake: t = t_acc + (L − s_acc − s_brk)/V + t_brk."""
    L, V = 20_000.0, 30.0
    b_a, b_b, eta = 4e5 / (M * RHO) - A1 / RHO, -3e5 / (M * RHO) - A1 / RHO, -A2 / RHO
    E_v = V * V / 2
    s_acc = math.log1p(eta * E_v / b_a) / eta  # E_a(s_acc) = E_v
    s_brk = -math.log1p(eta * E_v / b_b) / eta  # braking distance from V to rest
    t_acc, _ = quad(lambda w: 2 * w / math.sqrt(2 * thesis_E(4e5, w * w, 0.0)), 0, s_acc**0.5)
    t_brk, _ = quad(lambda w: 2 * w / math.sqrt(2 * thesis_E(-3e5, -w * w, 0.0)), 0, s_brk**0.5)
    expected = t_acc + (L - s_acc - s_brk) / V + t_brk
    assert minimum_running_time(flat(L, V), THESIS) == pytest.approx(expected, rel=1e-10)


# ---------------------------------------------------------------------------------- invariants

ROUTES = {
    "drops": Route(
        name="drops",
        segments=(Segment(500, 0.0, 30.0),) * 4
        + (Segment(500, 0.01, 15.0),) * 3
        + (Segment(500, -0.02, 40.0),) * 5
        + (Segment(500, 0.0, 20.0),) * 2,
        trip_time=1e4,
    ),
    "thesis-2": Route.preset("thesis-2"),
    "moving-ends": Route.preset("thesis-4").replace(v_start=5.0, v_end=3.0),
}


@pytest.mark.parametrize("vehicle", [THESIS, VIRM6], ids=lambda v: v.name)
@pytest.mark.parametrize("name", sorted(ROUTES))
def test_profile_invariants(vehicle: Vehicle, name: str) -> None:
    route = ROUTES[name]
    prof = minimum_time_profile(route, vehicle)
    assert prof.feasible, prof.issues
    assert np.all(np.diff(prof.positions) >= 0) and np.all(np.diff(prof.times) >= 0)
    assert prof.positions[0] == 0 and prof.positions[-1] == pytest.approx(route.length)
    assert prof.speeds[0] == pytest.approx(route.v_start)
    assert prof.speeds[-1] == pytest.approx(route.v_end, abs=1e-9)
    assert prof.running_time == prof.times[-1] == prof.node_times[-1]
    assert prof.node_speeds == pytest.approx(
        np.interp(route.positions, prof.positions, prof.speeds)
    )
    # never above the limit of the segment it is in (nor the node limits)
    seg = np.clip(
        np.searchsorted(route.positions, prof.positions, side="right") - 1, 0, route.n - 1
    )
    limit = np.minimum(route.speed_limits[seg], vehicle.max_speed)
    assert (prof.speeds <= limit * (1 + 1e-9)).all()
    node_lim = np.minimum(route.node_speed_limits, vehicle.max_speed)
    assert (prof.node_speeds <= node_lim * (1 + 1e-9)).all()
    # the time agrees with a trapezoid rule over the samples (a coarse, independent check)
    v = prof.speeds
    dt = 2 * np.diff(prof.positions) / np.maximum(v[:-1] + v[1:], 1e-300)
    assert dt.sum() == pytest.approx(prof.running_time, rel=2e-3)


@pytest.mark.parametrize("vehicle", [THESIS, VIRM6], ids=lambda v: v.name)
def test_splitting_into_control_intervals_does_not_change_the_minimum(vehicle: Vehicle) -> None:
    for route in ROUTES.values():
        base = minimum_running_time(route, vehicle)
        assert minimum_running_time(route.split(77.0), vehicle) == pytest.approx(base, rel=1e-12)


def test_ttobench_speed_limit_track_with_virm6() -> None:
    """The SPEC §7 GPOPS-II run (48.5 km, 1541 s, v0 = vN = 1 m/s) must be above the minimum."""
    route = Route.from_ttobench("00_var_speed_limit_100").replace(v_start=1.0, v_end=1.0)
    prof = minimum_time_profile(route, VIRM6)
    assert prof.feasible, prof.issues
    assert route.length / VIRM6.max_speed < prof.running_time < 1541.0
    assert minimum_running_time(route.split(100.0), VIRM6) == pytest.approx(
        prof.running_time, rel=1e-12
    )


# ---------------------------------------------------------------------------------- lower bound


def limits_ok(tr, route: Route, vehicle: Vehicle) -> bool:
    return not tr.stalled and not tr.overspeed and tr.v[-1] <= route.v_end + 1e-9


def safe_driver(
    route: Route, vehicle: Vehicle, picks: list[float] | None = None, grid: int = 21
) -> np.ndarray:
    """A piecewise-constant driver choosing, in each interval, among the forces on a grid after
    which full braking still respects every later limit and the end speed (checked with the
    simulator): the largest (greedy, ``picks=None``) or the one at fraction ``picks[i]`` of the
    admissible list."""
    step = IntervalStepper(route, vehicle)
    lim = np.minimum(route.speed_limits, vehicle.max_speed)
    choices = np.linspace(vehicle.u_max, vehicle.u_min, grid)
    forces, E = [], 0.5 * route.v_start**2

    def safe(i: int, E0: float, u: float) -> float | None:
        res = step.step(i, E0, u)
        if res.stalled or max(math.sqrt(2 * E0), math.sqrt(2 * res.E1)) > lim[i] + 1e-9:
            return None
        Ek = res.E1
        for k in range(i + 1, route.n):  # full braking from here on
            if math.sqrt(2 * Ek) > lim[k] + 1e-9:
                return None
            r = step.step(k, Ek, vehicle.u_min)
            if r.stalled:
                return res.E1
            Ek = r.E1
        return res.E1 if math.sqrt(2 * Ek) <= route.v_end + 1e-9 else None

    for i in range(route.n):
        ok = []
        for u in choices:
            E1 = safe(i, E, float(u))
            if E1 is not None:
                ok.append((float(u), E1))
                if picks is None:
                    break
        if not ok:
            return np.array(forces + [vehicle.u_min] * (route.n - i))
        u, E = ok[0] if picks is None else ok[min(int(picks[i] * len(ok)), len(ok) - 1)]
        forces.append(u)
    return np.array(forces)


@pytest.mark.parametrize("vehicle", [THESIS, VIRM6], ids=lambda v: v.name)
def test_a_good_piecewise_constant_driver_is_slower_but_close(vehicle: Vehicle) -> None:
    route = ROUTES["drops"].replace(v_end=20.0).split(100.0)
    t_min = minimum_running_time(route, vehicle)
    tr = simulate(safe_driver(route, vehicle), route, vehicle)
    assert limits_ok(tr, route, vehicle)
    assert t_min <= tr.arrival_time <= 1.02 * t_min


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=14, max_size=14),
    st.sampled_from(["thesis", "gpops-virm6"]),
)
def test_no_limit_respecting_driver_beats_the_minimum(picks: list[float], name: str) -> None:
    """Random admissible piecewise-constant drivers are never faster than the minimum."""
    vehicle = Vehicle.preset(name)
    route = ROUTES["drops"].replace(v_end=20.0)
    tr = simulate(safe_driver(route, vehicle, picks), route, vehicle)
    if limits_ok(tr, route, vehicle):
        event("admissible")
        assert tr.arrival_time >= minimum_running_time(route, vehicle) * (1 - 1e-12)


@pytest.mark.parametrize("vehicle", [THESIS, VIRM6], ids=lambda v: v.name)
def test_flat_out_switching_profiles_are_never_faster(vehicle: Vehicle) -> None:
    """Full traction to interval k, hold (the force balancing 29.5 m/s) to j, full braking to the
    limit drop at interval 12, then hold 14.9 m/s: every such profile that keeps the limits and
    the end speed takes at least T_min, and the best is within a few per cent of it."""
    route = Route(
        name="one-drop",
        segments=(Segment(250.0, 0.0, 30.0),) * 12 + (Segment(250.0, 0.0, 15.0),) * 4,
        trip_time=1e4,
        v_end=15.0,
    )
    t_min = minimum_running_time(route, vehicle)
    admissible = []
    idx = np.arange(route.n)
    for k in range(6):
        for j in range(k, 13):
            u = np.where(idx < k, vehicle.u_max, vehicle.resistance(29.5))
            u[j:12] = vehicle.u_min
            u[12:] = vehicle.resistance(14.9)
            tr = simulate(u, route, vehicle)
            if limits_ok(tr, route, vehicle):
                admissible.append(tr.arrival_time)
    assert len(admissible) > 3
    assert min(admissible) >= t_min * (1 - 1e-12)
    assert min(admissible) <= 1.25 * t_min


# ---------------------------------------------------------------------------------- infeasible


def test_a_climb_beyond_the_traction_is_infinite_and_explained() -> None:
    steep = Route(
        name="steep",
        segments=(Segment(500.0, 0.0, 30.0), Segment(3000.0, 0.1, 30.0), Segment(500, 0.0, 30.0)),
        trip_time=1e4,
    )
    prof = minimum_time_profile(steep, VIRM6)
    assert math.isinf(prof.running_time) and not prof.feasible
    assert any("stalls" in msg for msg in prof.issues)


def test_a_start_faster_than_the_braking_envelope_is_reported() -> None:
    route = Route(
        name="late-brake",
        segments=(Segment(100.0, 0.0, 40.0), Segment(500.0, 0.0, 5.0)),
        trip_time=1e3,
        v_start=40.0,
        v_end=0.0,
    )
    prof = minimum_time_profile(route, THESIS)
    assert not prof.feasible and any("braking envelope" in msg for msg in prof.issues)
