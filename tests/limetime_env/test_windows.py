"""Which windows a vehicle can meet (``limetime_env.windows.check_windows``): a hand-computed
toy and the TTOBench journey ``CH_StGallen_Wil_Journey_01``."""

from __future__ import annotations

import json

import pytest

from limetime_env import Route, Segment, Vehicle
from limetime_env.constants import KMH
from limetime_env.route import Stop, TimingPoint
from limetime_env.windows import check_windows

# No resistance, 1 m/s² both ways, 10 m/s limit: a 200 m leg from rest to rest is 50 m of
# acceleration (10 s), 100 m at 10 m/s (10 s) and 50 m of braking (10 s).
BOX = Vehicle(
    name="box",
    mass=1000.0,
    rho=1.0,
    r0=0.0,
    r1=0.0,
    r2=0.0,
    max_traction_force=1000.0,
    max_regen_force=1000.0,
    max_friction_brake_force=0.0,
    max_speed=50.0,
)


def _toy(points: tuple[TimingPoint, ...], stop: Stop, trip_time: float = 200.0) -> Route:
    segs = tuple(Segment(100.0, 0.0, 10.0) for _ in range(4))
    return Route("toy", segs, trip_time, timing_points=points, stops=(stop,))


def test_hand_computed_bounds_and_conflict() -> None:
    stop = Stop(200.0, 20.0, None, None, 60.0, None)
    route = _toy((TimingPoint(100.0, 12.0, None), TimingPoint(300.0, None, 70.0)), stop)
    check = check_windows(route, BOX)
    labels = [e.label for e in check.events]
    assert labels == [
        "start",
        "timing point 100 m",
        "arrival at stop 200 m",
        "departure from stop 200 m",
        "timing point 300 m",
        "end",
    ]
    gaps = [e.gap_before for e in check.events]
    assert gaps == pytest.approx([0.0, 15.0, 15.0, 20.0, 15.0, 15.0], rel=1e-9)
    lo = [e.earliest_possible for e in check.events]
    # 100 m no earlier than 12 s but reachable at 15 s; dwell 20 s, then the window at 60 s
    assert lo == pytest.approx([0.0, 15.0, 30.0, 60.0, 75.0, 90.0], rel=1e-9)
    assert check.minimum_trip_time == pytest.approx(90.0)
    assert check.leg_times == pytest.approx((30.0, 30.0))
    bad = [e.label for e in check.events if not e.feasible]
    assert "timing point 300 m" in bad
    (conflict,) = check.conflicts
    assert conflict.startswith(
        "timing point 300 m (latest 70 s) cannot be reached from departure from stop 200 m "
        "(earliest 60 s): the minimum running time between them is 15.0 s, the windows allow 10 s"
    )
    assert not check.feasible
    json.dumps(check.to_dict(), allow_nan=False)


def test_feasible_windows_and_speed_window() -> None:
    stop = Stop(200.0, 5.0, 25.0, 40.0, None, 60.0)
    route = _toy((TimingPoint(300.0, None, 80.0),), stop)
    check = check_windows(route, BOX)
    assert check.feasible and check.conflicts == ()
    arrival = check.events[1]
    assert (arrival.earliest_possible, arrival.latest_possible) == pytest.approx((30.0, 40.0))
    fast = _toy((TimingPoint(100.0, v_min=12.0),), stop)
    (conflict,) = check_windows(fast, BOX).conflicts
    assert "fastest possible speed there is 10.00 m/s, below the window's v_min 12.00" in conflict


def test_deadline_alone_and_train_length() -> None:
    stop = Stop(200.0, 0.0)
    check = check_windows(_toy((), stop, trip_time=55.0), BOX)
    (conflict,) = check.conflicts
    assert conflict.startswith("end (latest 55 s) cannot be reached from start (earliest 0 s)")
    # a 100 m train keeps the 5 m/s of the first section until 200 m
    segs = (Segment(100.0, 0.0, 5.0), Segment(300.0, 0.0, 10.0))
    route = Route("len", segs, 500.0, timing_points=(TimingPoint(400.0),))
    short = check_windows(route, BOX.replace(length=1.0))
    long = check_windows(route, BOX.replace(length=100.0))
    assert long.train_length == 100.0
    assert long.minimum_trip_time > short.minimum_trip_time + 5.0
    assert check_windows(route, BOX.replace(length=100.0), train_length=False).train_length is None


def test_st_gallen_wil_journey_windows_are_not_all_reachable() -> None:
    """The journey's passing window at 20 km (1200–1250 s) and its arrival at 29.6 km
    (1400–1450 s) are 9556.1 m apart; the VIRM6 needs at least 358 s for them."""
    route = Route.from_ttobench("CH_StGallen_Wil_Journey_01")
    virm6 = Vehicle.preset("ttobench:NL_Intercity_VIRM6")
    check = check_windows(route, virm6)
    assert not check.feasible
    (conflict,) = check.conflicts
    assert conflict.startswith(
        "timing point 29556.1 m (latest 1450 s) cannot be reached from timing point 20000 m "
        "(earliest 1200 s): the minimum running time between them is 358.1 s, the windows "
        "allow 250 s"
    )
    # independent lower bound: the distance at the highest limit on that stretch
    top = max(
        s.speed_limit for s, x in zip(route.segments, route.positions, strict=False) if x >= 20000
    )
    assert top == pytest.approx(105 * KMH)
    assert (route.length - 20000.0) / top > 250.0
    feasible = {e.label: e.feasible for e in check.events}
    assert feasible["timing point 12500 m"] and feasible["arrival at stop 15000 m"]
    assert feasible["departure from stop 15000 m"]
    assert not feasible["timing point 20000 m"]
