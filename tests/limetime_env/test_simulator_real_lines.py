"""The simulator on real lines: stops (rest, dwell, departure), timing points, acceleration
limits (checked against ``solve_ivp``) and the train-length overspeed check; the CLI keys."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from limetime_env import Route, Segment, Vehicle
from limetime_env.cli import main
from limetime_env.physics import interval_coefficients
from limetime_env.profiles import accelerate_cruise_brake
from limetime_env.route import Stop, TimingPoint
from limetime_env.simulator import STOP_POSITION_TOL, IntervalStepper, simulate

THESIS = Vehicle.preset("thesis")


def _flat(n: int, length: float = 100.0, limit: float = 30.0, **kw) -> Route:
    return Route("toy", tuple(Segment(length, 0.0, limit) for _ in range(n)), 500.0, **kw)


def _stop_short(route: Route, i: int, E0: float, short: float) -> float:
    """The constant force under which the thesis train, entering interval ``i`` with ``E0``,
    comes to rest ``short`` metres before its end (closed form, hand-derived)."""
    co = interval_coefficients(route, THESIS)
    eta, ds = co.etas[i], route.lengths[i] - short
    phi = math.expm1(eta * ds) / eta
    b = -E0 / phi - eta * E0  # E(ds) = E0 + (b + η E0) φ = 0
    return b * co.m_rho + co.c0[i]


def _leg_forces(route: Route, stop_node: int, short: float) -> np.ndarray:
    """Traction for one interval, hold the speed, then stop ``short`` before the stop node;
    the same again on the second leg, to rest exactly at the end."""
    co = interval_coefficients(route, THESIS)
    st = IntervalStepper(route, THESIS)
    u = np.zeros(route.n)
    for a, b, gap in ((0, stop_node, short), (stop_node, route.n, 0.0)):
        E = 0.0
        for i in range(a, b):
            if i == a:
                u[i] = 2e5
            elif i < b - 1:
                u[i] = co.c0[i] + co.c2[i] * 2 * E  # hold the speed (flat: c0 + c2 v²)
            else:
                u[i] = _stop_short(route, i, E, gap)
            E = st.step(i, E, u[i]).E1
    return u


# ------------------------------------------------------------------------- stops
def test_stop_rest_dwell_and_departure_from_rest() -> None:
    stop = Stop(1000.0, 30.0, None, None, 200.0, None)
    route = _flat(20, stops=(stop,))
    u = _leg_forces(route, 10, 0.0)
    tr = simulate(u, route, THESIS)
    (visit,) = tr.stops
    assert visit.stopped and visit.node == 10 and tr.E[10] == 0.0
    first = simulate(u[:10], _flat(10), THESIS)
    second = simulate(u[10:], _flat(10), THESIS)
    assert visit.arrival == pytest.approx(first.arrival_time, rel=1e-12)
    assert tr.t[10] == visit.arrival
    # the departure window opens at 200 s, after arrival + 30 s: the train waits for it
    assert first.arrival_time + 30.0 < 200.0
    assert visit.departure == 200.0 and visit.dwell == pytest.approx(200.0 - visit.arrival)
    assert tr.t[11:] == pytest.approx(200.0 + second.t[1:], rel=1e-12)
    assert tr.arrival_time == pytest.approx(200.0 + second.arrival_time, rel=1e-12)
    assert tr.total_battery_energy == pytest.approx(
        first.total_battery_energy + second.total_battery_energy
    )
    d = tr.to_dict()["stops"][0]
    assert {k: d[k] for k in ("position_m", "arrival_s", "departure_s", "dwell_s")} == {
        "position_m": 1000.0,
        "arrival_s": visit.arrival,
        "departure_s": 200.0,
        "dwell_s": visit.dwell,
    }
    assert d["stopped"] and d["departure_violation_s"] == 0.0


def test_minimum_dwell_after_a_late_arrival_and_window_violations() -> None:
    stop = Stop(1000.0, 30.0, 10.0, 20.0, 40.0, 60.0)
    route = _flat(20, stops=(stop,))
    tr = simulate(_leg_forces(route, 10, 0.0), route, THESIS)
    (visit,) = tr.stops
    assert visit.arrival > 60.0  # later than both windows
    assert visit.departure == pytest.approx(visit.arrival + 30.0)
    d = tr.to_dict()["stops"][0]
    assert d["arrival_violation_s"] == pytest.approx(visit.arrival - 20.0)
    assert d["departure_violation_s"] == pytest.approx(visit.arrival + 30.0 - 60.0)
    assert "ARRIVAL OUTSIDE [10, 20]" in tr.table()


def test_rest_within_the_tolerance_short_of_the_stop() -> None:
    route = _flat(20, stops=(Stop(1000.0, 5.0),))
    short = 0.5 * STOP_POSITION_TOL
    tr = simulate(_leg_forces(route, 10, short), route, THESIS)
    assert not tr.stalled and tr.stops[0].stopped and tr.stops[0].arrival_speed == 0.0
    assert tr.E[10] == 0.0


def test_stall_before_the_stop_is_reported() -> None:
    route = _flat(20, stops=(Stop(1000.0, 5.0),))
    tr = simulate(_leg_forces(route, 10, 0.05), route, THESIS)  # 5 cm short
    assert tr.stalled and tr.stall_interval == 9 and tr.stops == ()
    assert tr.stall_position == pytest.approx(999.95)
    assert "0.05 m before the stop at 1000 m" in tr.verdict()


def test_arriving_at_a_stop_moving_is_reported_and_drives_on() -> None:
    route = _flat(20, stops=(Stop(1000.0, 30.0),))
    plain = _flat(20)
    u = np.r_[[2e5] * 3, [2e4] * 17]
    tr, ref = simulate(u, route, THESIS), simulate(u, plain, THESIS)
    (visit,) = tr.stops
    assert not visit.stopped and visit.dwell == 0.0
    assert visit.arrival_speed == pytest.approx(ref.v[10])
    assert tr.t == pytest.approx(ref.t) and tr.E == pytest.approx(ref.E)  # no dwell, no reset
    assert "did not stop at 1000 m" in tr.verdict()
    assert "NOT STOPPED" in tr.table()


def test_slow_arrival_counts_as_rest_only_within_the_tolerance() -> None:
    """At the node with E > 0 and deceleration a, the train stops E/|a| metres after it."""
    route = _flat(20, stops=(Stop(1000.0),))
    st = IntervalStepper(route, THESIS)
    u = _leg_forces(route, 10, 0.0)
    E9 = simulate(u, route, THESIS).E[9]
    for past, stopped in ((0.5 * STOP_POSITION_TOL, True), (2.0 * STOP_POSITION_TOL, False)):
        # aim for E1 = past·|a(E1)| with a = b + η E1 (closed form): E1 (1 + η past) = −b past
        lo, hi = float(u[9]), float(u[9]) + 1e5  # from rest exactly at the node upwards
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            E1 = st.step(9, E9, mid).E1
            a = st.acceleration(9, mid, math.sqrt(2 * E1))
            lo, hi = (mid, hi) if E1 < past * -a else (lo, mid)
        u2 = u.copy()
        u2[9] = lo
        tr = simulate(u2, route, THESIS)
        assert tr.stops[0].stopped is stopped
        assert tr.stops[0].arrival_speed > 0.0


def test_profiles_stop_at_every_stop() -> None:
    for name in ("thesis", "gpops-virm6"):
        vehicle = Vehicle.preset(name)
        route = _flat(30, stops=(Stop(900.0, 20.0), Stop(2000.0, 10.0, None, None, 400.0)))
        tr = simulate(accelerate_cruise_brake(route, vehicle, 15.0), route, vehicle)
        assert not tr.stalled and [v.stopped for v in tr.stops] == [True, True]
        assert tr.stops[1].departure == 400.0
        assert tr.stops[0].dwell == pytest.approx(20.0)


# ------------------------------------------------------------------------- timing points
def test_timing_points_report_time_speed_and_violation() -> None:
    points = (TimingPoint(500.0, 1.0, 2.0), TimingPoint(1500.0, None, None, 100.0))
    route = _flat(20, timing_points=points)
    u = np.r_[[2e5] * 3, [2e4] * 17]
    tr = simulate(u, route, THESIS)
    first, second = tr.to_dict()["timing_points"]
    assert first["time_s"] == tr.t[5] and first["violation_s"] == pytest.approx(tr.t[5] - 2.0)
    assert second["speed_mps"] == tr.v[15] and second["violation_s"] == 0.0
    assert second["speed_violation_mps"] == pytest.approx(100.0 - tr.v[15])
    stalled = simulate(np.r_[[2e5], [-3e5] * 19], route, THESIS)
    assert stalled.to_dict()["timing_points"][0]["time_s"] is None
    json.dumps(stalled.to_dict(), allow_nan=False)


# ------------------------------------------------------------------------- accelerations
def _independent_rhs(vehicle: Vehicle, u: float, c0: float):
    """dv/dt from the vehicle's data alone (traction ``min(u, P/v)``; braking: electric
    ``min(F_e, P_e/v)`` first, friction for the rest)."""

    def rhs(v: float) -> float:
        v = max(v, 1e-12)
        if u >= 0:
            f = u if vehicle.max_traction_power is None else min(u, vehicle.max_traction_power / v)
        else:
            e = vehicle.max_regen_force
            if vehicle.max_regen_power is not None:
                e = min(e, vehicle.max_regen_power / v)
            f = -min(-u, e + vehicle.max_friction_brake_force)
        return (f - c0 - vehicle.r1 * v - vehicle.r2 * v * v) / vehicle.inertial_mass

    return rhs


@pytest.mark.parametrize(
    ("vehicle", "u", "v0"),
    [
        ("thesis", 3e5, 5.0),
        ("thesis", -3e5, 30.0),
        ("gpops-virm6", 213_900.0, 8.0),  # crosses the traction power kink (14.6 m/s)
        ("gpops-virm6", -213_900.0, 28.0),  # crosses the regen power kink: an interior extreme
        ("ttobench:NL_Intercity_VIRM6", -416_000.0, 34.0),  # electric + friction
    ],
)
def test_accelerations_against_solve_ivp(vehicle: str, u: float, v0: float) -> None:
    veh = Vehicle.preset(vehicle)
    route = Route("one", (Segment(600.0, 0.004, 45.0),), 100.0, v_start=min(v0, 45.0))
    tr = simulate([u], route, veh, e0=0.5 * v0 * v0)
    c0 = float(interval_coefficients(route, veh).c0[0])
    rhs = _independent_rhs(veh, u, c0)
    v1 = 0.0 if tr.stalled else float(tr.v[1])
    assert tr.node_accelerations[0] == pytest.approx([rhs(v0), rhs(v1)], rel=1e-9, abs=1e-12)
    # the trajectory in time, sampled densely: its dv/dt never leaves the reported range
    sol = solve_ivp(
        lambda t, y: [y[1], rhs(y[1])],
        (0.0, 1e4),
        [0.0, v0],
        rtol=1e-11,
        atol=1e-9,
        dense_output=True,
        events=[lambda t, y: y[0] - 600.0, lambda t, y: y[1] - 1e-3],
    )
    t_end = min(ev[0] for ev in sol.t_events if len(ev))
    speeds = sol.sol(np.linspace(0.0, t_end, 4001))[1]
    sampled = np.array([rhs(v) for v in speeds])
    lo, hi = tr.acceleration_extremes[0]
    assert lo <= sampled.min() + 1e-9 and hi >= sampled.max() - 1e-9
    assert lo == pytest.approx(sampled.min(), abs=2e-4) and hi == pytest.approx(
        sampled.max(), abs=2e-4
    )
    assert tr.max_deceleration == pytest.approx(-lo) and tr.max_acceleration == pytest.approx(hi)
    mean = tr.mean_accelerations[0]
    assert lo - 1e-12 <= mean <= hi + 1e-12  # the distance mean lies within the range


def test_interior_deceleration_extreme_and_violation_location() -> None:
    """gpops-virm6 braking fully from 28 m/s: the deceleration peaks at the regen power kink
    P/F = 14.63 m/s, inside the interval, above both end nodes."""
    veh = Vehicle.preset("gpops-virm6").replace(max_deceleration=0.5)
    route = Route("one", (Segment(900.0, 0.0, 45.0),), 100.0, v_start=28.0)
    tr = simulate([-213_900.0], route, veh)
    ends = -tr.node_accelerations[0]
    kink = veh.max_regen_power / veh.max_regen_force
    assert tr.v[1] < kink < 28.0
    assert tr.max_deceleration > ends.max() + 1e-3
    rhs = _independent_rhs(veh, -213_900.0, veh.r0)
    assert tr.max_deceleration == pytest.approx(-rhs(kink), rel=1e-12)
    (bad,) = tr.acceleration_violations
    assert bad["kind"] == "deceleration" and bad["interval"] == 0
    assert bad["speed_mps"] == pytest.approx(kink)
    # where the speed is the kink speed: ∫ v dv / a from 28 m/s (independent quadrature)
    from scipy.integrate import quad

    dist = quad(lambda v: v / rhs(v), 28.0, kink)[0]
    assert bad["position_m"] == pytest.approx(dist, rel=1e-7)
    assert tr.to_dict()["acceleration_violation"] is True


def test_no_limits_no_violations_and_json() -> None:
    route = Route.preset("thesis-1")
    tr = simulate(accelerate_cruise_brake(route, THESIS, 15.0), route, THESIS)
    data = tr.to_dict()
    assert data["acceleration_violation"] is False and data["acceleration_violations"] == []
    assert data["max_acceleration_mps2"] == pytest.approx(np.nanmax(tr.acceleration_extremes))
    assert data["stops"] == [] and data["timing_points"] == [] and data["train_length_m"] is None
    strict = THESIS.replace(max_acceleration=0.2)  # the first interval reaches 0.227 m/s²
    flagged = simulate(tr.forces, route, strict)
    assert flagged.acceleration_violations[0]["interval"] == 0
    assert flagged.acceleration_violations[0]["position_m"] == 0.0  # from rest: at the start


# ------------------------------------------------------------------------- train length
def test_train_length_overspeed_is_exact() -> None:
    # 10 m/s up to 500 m, then 20 m/s; a 100 m train keeps 10 m/s until 600 m
    segs = (Segment(500.0, 0.0, 10.0), Segment(500.0, 0.0, 20.0))
    route = Route("rise", segs, 200.0)
    veh = THESIS.replace(length=100.0)
    st = IntervalStepper(route, veh)
    u0 = st.force_to(0, 0.0, 0.5 * 9.5**2, veh.u_min, veh.u_max)
    u = [u0, 2e5]
    head = simulate(u, route, veh, train_length=False)
    assert not head.overspeed
    tail = simulate(u, route, veh)  # on by default for a vehicle with a length
    assert tail.overspeed and tail.overspeed_intervals == (1,) and tail.train_length == 100.0
    # independently: the speed at 600 m from a route cut there
    cut = Route("cut", (segs[0], Segment(100.0, 0.0, 20.0), Segment(400.0, 0.0, 20.0)), 200.0)
    v600 = simulate([u0, 2e5, 2e5], cut, THESIS).v[2]
    assert tail.overspeed_by[1] == pytest.approx(v600 - 10.0, rel=1e-9)
    with pytest.raises(ValueError, match="needs a vehicle with a length"):
        simulate(u, route, THESIS, train_length=True)


# ------------------------------------------------------------------------- CLI
def test_cli_json_reports_stops_and_windows(tmp_path, capsys) -> None:
    route = _flat(
        30,
        stops=(Stop(900.0, 20.0, 0.0, 60.0),),
        timing_points=(TimingPoint(2000.0, None, 10.0),),
    ).with_trip_time(400.0)
    path = tmp_path / "r.json"
    route.save(path)
    args = ["simulate", "--route", str(path), "--vehicle", "ttobench:CH_Stadler_FLIRT_TPF"]
    assert main([*args, "--map", "none", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["train_length_m"] == 58.6
    assert data["stops"][0]["stopped"] and data["stops"][0]["dwell_s"] >= 20.0
    assert data["timing_points"][0]["violation_s"] > 0
    assert {"max_acceleration_mps2", "max_deceleration_mps2", "acceleration_violation"} <= set(data)
    check = data["window_check"]
    assert not check["feasible"] and "timing point 2000 m (latest 10 s)" in check["conflicts"][0]
    assert main([*args, "--map", "none", "--json", "--no-train-length"]) == 0
    assert json.loads(capsys.readouterr().out)["train_length_m"] is None
    assert main([*args, "--map", "none"]) == 0
    out = capsys.readouterr().out
    assert "stop 900 m: stopped" in out and "NOT ALL CAN BE MET" in out
    assert "train length 58.6 m" in out
