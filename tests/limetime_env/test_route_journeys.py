"""Journeys in the model layer: stops, timing points, nodes at every point, route JSON, and the
effective speed limits of a train with a length (``Route.for_train_length``)."""

from __future__ import annotations

import json
import math

import pytest

from limetime_env import Vehicle
from limetime_env.route import NODE_TOL, Route, Segment, Stop, TimingPoint, split_journey_points


def _flat(lengths: list[float], limits: list[float] | None = None, **kw) -> Route:
    limits = limits or [30.0] * len(lengths)
    segs = tuple(Segment(x, 0.0, v) for x, v in zip(lengths, limits, strict=True))
    return Route("toy", segs, 500.0, **kw)


# ------------------------------------------------------------------------- stops and points
def test_stop_dwell_rule_and_violations() -> None:
    stop = Stop(1000.0, 30.0, 40.0, 60.0, 100.0, 120.0)
    assert stop.departure_time(50.0) == 100.0  # waits for the departure window
    assert stop.departure_time(80.0) == 110.0  # the minimum dwell after a late arrival
    assert Stop(5.0, 12.0).departure_time(3.0) == 15.0
    assert stop.arrival_violation(35.0) == 5.0 and stop.arrival_violation(61.5) == 1.5
    assert stop.arrival_violation(50.0) == 0.0
    assert stop.departure_violation(125.0) == 5.0
    point = TimingPoint(10.0, 5.0, None, 2.0, 3.0)
    assert point.time_violation(4.0) == 1.0 and point.time_violation(1e9) == 0.0
    assert point.speed_violation(3.5) == 0.5 and not point.is_stop


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Stop(10.0, -1.0), r"Stop\.min_dwell must be >= 0, got -1"),
        (lambda: Stop(10.0, 0.0, 50.0, 40.0), r"arrival window lower 50 > upper 40"),
        (lambda: Stop(10.0, 0.0, None, None, 9.0, 8.0), r"departure window lower 9 > upper 8"),
        (lambda: Stop(10.0, 30.0, 100.0, None, None, 120.0), r"departure_latest 120 s is before"),
        (lambda: Stop(math.nan), r"Stop\.position must be finite"),
        (lambda: TimingPoint(1.0, 20.0, 10.0), r"time window lower 20 > upper 10"),
        (lambda: TimingPoint(1.0, v_min=5.0, v_max=4.0), r"speed window lower 5 > upper 4"),
        (lambda: TimingPoint(1.0, v_min=-1.0), r"TimingPoint\.v_min must be >= 0"),
    ],
)
def test_bad_points_name_the_field(make, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_points_get_nodes_and_properties_are_kept() -> None:
    route = _flat([400.0, 600.0], [20.0, 30.0], stops=(Stop(250.0, 10.0),))
    route = route.replace(timing_points=(TimingPoint(700.0, 1.0, 2.0), TimingPoint(1000.0)))
    assert route.positions.tolist() == pytest.approx([0, 250, 400, 700, 1000])
    assert route.speed_limits.tolist() == [20.0, 20.0, 30.0, 30.0]
    assert route.stop_nodes == (1,) and route.timing_nodes == (3, 4)
    assert route.node_index(400.0 + NODE_TOL / 2) == 2
    with pytest.raises(ValueError, match="no node at 300 m"):
        route.node_index(300.0)
    # a point within NODE_TOL of a node makes no cut
    assert _flat([400.0, 600.0], timing_points=(TimingPoint(400.0 + 1e-7),)).n == 2
    # split keeps the nodes, and a route without points is unchanged
    assert route.split(100.0).stop_nodes == (3,)
    plain = _flat([400.0, 600.0])
    assert plain.segments == tuple(Segment(x, 0.0, 30.0) for x in (400.0, 600.0))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"stops": (Stop(0.0),)}, r"stops\[0\] position 0 m must be strictly inside"),
        ({"stops": (Stop(1000.0),)}, r"strictly inside the route \(0, 1000\)"),
        ({"stops": (Stop(600.0), Stop(300.0))}, r"stops\[1\] at 300 m comes at or before 600"),
        ({"timing_points": (TimingPoint(1200.0),)}, r"timing_points\[0\] position 1200 m is out"),
        (
            {"timing_points": (TimingPoint(600.0), TimingPoint(300.0))},
            r"ordered by position: timing_points\[1\] at 300 m",
        ),
        (
            {"timing_points": (TimingPoint(300.0, v_min=0.0, v_max=0.0),)},
            r"v_min = v_max = 0, a stop: give it as a Stop",
        ),
        (
            {"timing_points": (TimingPoint(300.0),), "stops": (Stop(300.0),)},
            r"timing_points\[0\] is at the stop at 300 m",
        ),
        ({"stops": [1.0]}, r"Route\.stops\[0\] must be a Stop"),
    ],
)
def test_bad_route_points(kw: dict, match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        _flat([400.0, 600.0], **kw)


# ------------------------------------------------------------------------- JSON
def test_route_json_round_trip_with_stops(tmp_path) -> None:
    route = _flat(
        [400.0, 600.0],
        stops=(Stop(250.0, 10.0, 20.0, 30.0, None, 90.0),),
        timing_points=(TimingPoint(700.0, 50.0, 80.0, 5.0, None),),
    )
    data = route.to_dict()
    assert data["stops"] == [
        {
            "position_m": 250.0,
            "min_dwell_s": 10.0,
            "arrival_earliest_s": 20.0,
            "arrival_latest_s": 30.0,
            "departure_earliest_s": None,
            "departure_latest_s": 90.0,
        }
    ]
    path = tmp_path / "r.json"
    route.save(path)
    again = Route.load(path)
    assert again == route and again.stop_nodes == route.stop_nodes
    # a file without stops loads as before
    plain = _flat([400.0, 600.0]).to_dict()
    del plain["stops"]
    assert Route.from_dict(plain) == _flat([400.0, 600.0])


@pytest.mark.parametrize(
    ("stops", "match"),
    [
        ({"position_m": 250}, None),
        ([{"position_m": 2500}], r"r\.json: Route\.stops\[0\] position 2500 m must be strictly"),
        ([{"min_dwell_s": 3}], r"stops\[0\]: missing required key 'position_m'"),
        ([{"position_m": 1, "dwell": 3}], r"stops\[0\]: unknown keys \['dwell'\]"),
        ([{"position_m": 1, "min_dwell_s": -3}], r"stops\[0\]\.min_dwell_s must be >= 0, got -3"),
        ([{"position_m": 1, "arrival_latest_s": "5"}], r"stops\[0\]\.arrival_latest_s must be a n"),
        (
            [{"position_m": 1, "arrival_earliest_s": 9, "arrival_latest_s": 5}],
            r"stops\[0\]: Stop at 1 m: arrival window lower 9 > upper 5",
        ),
        ([7], r"stops\[0\] must be an object"),
    ],
)
def test_route_json_bad_stops(stops, match: str | None) -> None:
    data = _flat([400.0, 600.0]).to_dict()
    data["stops"] = stops
    if match is None:
        with pytest.raises(ValueError, match=r"r\.json: 'stops' must be a list"):
            Route.from_dict(data, source="r.json")
        return
    with pytest.raises(ValueError, match=match):
        Route.from_dict(data, source="r.json")


def test_route_json_bad_timing_point_window() -> None:
    data = _flat([400.0, 600.0]).to_dict()
    data["timing_points"] = [[300.0, 50.0, 40.0, None, None]]
    with pytest.raises(ValueError, match=r"r\.json: timing_points\[0\]: .*lower 50 > upper 40"):
        Route.from_dict(data, source="r.json")


def test_ttobench_style_points_in_route_json() -> None:
    """Stopping points among the timing points (the form older files were saved in)."""
    data = _flat([400.0, 600.0]).to_dict()
    del data["stops"]
    data["timing_points"] = [
        [0, 0, 0, 0, 0],
        [250, 20, 30, 0, 0],
        [250, 60, 90, 0, 0],
        [700, 100, 120, 1.0, None],
        [1000, 200, 220, 0, 0],
    ]
    route = Route.from_dict(json.loads(json.dumps(data)))
    assert route.stops == (Stop(250.0, 30.0, 20.0, 30.0, 60.0, 90.0),)
    assert route.timing_points == (
        TimingPoint(700.0, 100.0, 120.0, 1.0, None),
        TimingPoint(1000.0, 200.0, 220.0),
    )


def test_split_journey_points_single_stop_point() -> None:
    points = [
        TimingPoint(0, 0, 0, 0, 0),
        TimingPoint(40, 5, 9, 0, 0),
        TimingPoint(90, 30, 40, 0, 0),
    ]
    passing, stops = split_journey_points(points, 90.0)
    assert stops == [Stop(40.0, 0.0, 5.0, 9.0)]
    assert passing == [TimingPoint(90.0, 30.0, 40.0)]


# ------------------------------------------------------------------------- train length
def test_for_train_length_hand_made() -> None:
    # limits 20 | 10 (50 m) | 30 | 15 m/s; a 100 m train
    route = _flat([500.0, 50.0, 950.0, 500.0], [20.0, 10.0, 30.0, 15.0])
    eff = route.for_train_length(100.0)
    # the 10 m/s section holds until 650 m; the drop to 15 at 1500 m takes effect at once
    assert eff.positions.tolist() == pytest.approx([0, 500, 550, 650, 1500, 2000])
    assert eff.speed_limits.tolist() == [20.0, 10.0, 10.0, 30.0, 15.0]
    assert eff.metadata["train_length_m"] == 100.0
    assert eff.for_train_length(100.0) is eff
    with pytest.raises(ValueError, match="already has the speed limits of a 100 m train"):
        eff.for_train_length(50.0)
    assert route.for_train_length(0.0) is route
    # a train longer than a section: the whole window counts (min over [s − L, s])
    long = route.for_train_length(600.0)
    assert long.positions.tolist() == pytest.approx([0, 500, 550, 1150, 1500, 2000])
    assert long.speed_limits.tolist() == [20.0, 10.0, 10.0, 30.0, 15.0]


def test_for_train_length_matches_brute_force() -> None:
    limits = [25.0, 12.0, 30.0, 18.0, 22.0, 9.0, 27.0]
    lengths = [300.0, 40.0, 700.0, 120.0, 260.0, 80.0, 500.0]
    route = _flat(lengths, limits)
    for length in (35.0, 100.0, 250.0, 1000.0):
        eff = route.for_train_length(length)
        pos = route.positions
        for k in range(1, 2000):
            s = (k + 0.37) * route.length / 2001  # off the breakpoints
            window = [
                limits[i]
                for i in range(route.n)
                if pos[i] < s and pos[i + 1] > s - length  # segments under the train
            ]
            j = int((eff.positions < s).sum()) - 1
            assert eff.speed_limits[j] == min(window), (length, s)
        # every original node is kept
        assert all(any(abs(x - y) < 1e-6 for y in eff.positions) for x in pos)


def test_for_train_length_keeps_points_and_refuses_bad_length() -> None:
    route = _flat([500.0, 500.0], [10.0, 20.0], stops=(Stop(800.0, 5.0),))
    eff = route.for_train_length(50.0)
    assert eff.stops == route.stops and eff.positions[eff.stop_nodes[0]] == pytest.approx(800.0)
    with pytest.raises(ValueError, match="train length must be >= 0, got -1"):
        route.for_train_length(-1.0)


def test_vehicle_length() -> None:
    flirt = Vehicle.preset("ttobench:CH_Stadler_FLIRT_TPF")
    assert flirt.length == 58.6
    assert Vehicle.preset("ttobench:NL_Intercity_VIRM6").length is None
    assert Vehicle.preset("thesis").length is None
    with pytest.raises(ValueError, match=r"Vehicle\.length must be > 0"):
        flirt.replace(length=0.0)
