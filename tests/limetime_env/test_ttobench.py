"""Tests of the TTOBench importer (:mod:`limetime_env.ttobench`).

Every file of the TTOBench library (the shared copy and the copy shipped in the package) is
imported; the merge is checked against hand-computed sections on ``00_var_speed_limit_100`` and
on a synthetic track with clothoids, tunnels, three stops and no gradients; unit conversions are
checked against hand-computed values; every invalid input is a ValueError naming the field.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

from limetime_env import ttobench as tb
from limetime_env.constants import KMH
from limetime_env.route import Route, Stop, resolve_route
from limetime_env.vehicle import Vehicle

SHIPPED = Path(str(resources.files("limetime_env").joinpath("data/ttobench")))


def _shared_dir() -> Path | None:
    """The shared TTOBench copy: $LIMETIME_TTOBENCH_DIR, ``shared/`` in or beside the repo."""
    repo = Path(__file__).resolve().parents[2]
    candidates = [os.environ.get("LIMETIME_TTOBENCH_DIR"), repo / "shared/ttobench"]
    candidates.append(repo.parent / "shared/ttobench")
    for c in candidates:
        if c and (Path(c) / "tracks").is_dir():
            return Path(c)
    return None


SHARED = _shared_dir()
LIBRARIES = [SHIPPED] + ([SHARED] if SHARED else [])


def _files(kind: str) -> list[Path]:
    return [p for lib in LIBRARIES for p in sorted((lib / kind).glob("*.json"))]


def _label(path: Path) -> str:
    return ("shipped/" if path.is_relative_to(SHIPPED) else "shared/") + path.stem


def _csv_rows() -> dict[str, dict[str, str]]:
    with open(SHIPPED / "tracks/tracks.csv", newline="") as f:
        return {row["ID"]: row for row in csv.DictReader(f)}


# ---------------------------------------------------------------------------------------- fixtures
def _table(units: dict[str, str], values: list[list[Any]]) -> dict[str, Any]:
    return {"units": units, "values": values}


@pytest.fixture
def synthetic_track() -> dict[str, Any]:
    """3000 m, stops 0/1000/3000, limits 80 → 120 km/h at 1500 m, no gradients, clothoids
    (straight → 1000 m → straight, then a reverse clothoid 500 → −500 m), two tunnels (one
    ending at the track end) and a zero-length tunnel."""
    return {
        "metadata": {"id": "SYN_track", "library version": "TTOBench v1.5"},
        "stops": {"unit": "m", "values": [0.0, 1000.0, 3000.0]},
        "speed limits": _table({"position": "m", "velocity": "km/h"}, [[0, 80], [1500, 120]]),
        "curvatures": _table(
            {"position": "m", "radius at start": "m", "radius at end": "m"},
            [
                [0, "infinity", "infinity"],
                [500, "infinity", 1000],
                [700, 1000, 1000],
                [900, 1000, "Infinity"],
                [1100, "infinity", "infinity"],
                [2000, 500, -500],
            ],
        ),
        "tunnels": _table(
            {"position": "m", "length": "m", "cross section": "m^2"},
            [[1200, 600, 40], [2200, 0, 30], [2600, 400, 50]],
        ),
    }


@pytest.fixture
def synthetic_journey() -> dict[str, Any]:
    """On ``SYN_track``: a stop at 1000 m (arrive 100–130 s, depart 160–200 s), a passing
    point at 2000 m (≥ 30 km/h), arrival at 3000 m with only a lower time bound (300 s)."""
    units = {
        "position": "m",
        "lower time constraint": "s",
        "upper time constraint": "s",
        "lower speed constraint": "km/h",
        "upper speed constraint": "km/h",
    }
    values = [
        [0, 0, 0, 0, 0],
        [1000, 100, 130, 0, 0],
        [1000, 160, 200, 0, 0],
        [2000, None, None, 30, None],
        [3000, 300, None, 0, 0],
    ]
    return {
        "metadata": {
            "id": "SYN_track_Journey_A",
            "associated track": "SYN_track",
            "library version": "TTOBench v1.5",
        },
        "timing points": _table(units, values),
    }


@pytest.fixture
def virm6() -> dict[str, Any]:
    return json.loads((SHIPPED / "trains/NL_Intercity_VIRM6.json").read_text())


# ---------------------------------------------------------------------------------------- library
def test_list_shipped_matches_files_and_ids() -> None:
    shipped = tb.list_shipped()
    assert set(shipped) == {"tracks", "trains", "journeys"}
    for kind, ids in shipped.items():
        assert ids == sorted(p.stem for p in (SHIPPED / kind).glob("*.json"))
        for ident in ids:
            data = json.loads((SHIPPED / kind / f"{ident}.json").read_text())
            assert data["metadata"]["id"] == ident
    assert "NL_Intercity_VIRM6" in shipped["trains"]
    if SHARED:
        for kind, ids in shipped.items():
            assert ids == sorted(p.stem for p in (SHARED / kind).glob("*.json"))


@pytest.mark.parametrize("path", _files("tracks"), ids=_label)
def test_every_track_imports(path: Path) -> None:
    track = tb.load_track(path)
    route = tb.route_from_ttobench(path)
    assert route.name == f"ttobench:{track.id}"
    assert route.length == pytest.approx(track.length, abs=1e-6)
    assert sum(s.length for s in route.segments) == pytest.approx(track.length, abs=1e-6)
    assert all(s.length > tb.EPS_POSITION for s in route.segments)
    assert route.metadata["source_file"] == str(path)
    json.dumps(route.to_dict())  # metadata is JSON-serialisable
    # The library's own summary table: length, number of raw pieces, minimum |radius|.
    row = _csv_rows()[track.id]
    assert track.length == pytest.approx(float(row["Length [m]"]))
    pieces = sorted(set(track.change_points()) | {0.0, track.length})  # stops not counted
    assert len(pieces) - 1 == int(row["Num intervals [-]"])
    assert route.n <= len(pieces) - 1  # equal neighbours are joined
    assert min(s.curve_radius for s in route.segments) == pytest.approx(
        float(row["Min (abs) radius [m]"])
    )
    assert min(route.speed_limits) == pytest.approx(float(row["Min speed limit [km/h]"]) * KMH)
    assert max(route.gradients) * 1000 == pytest.approx(float(row["Max gradient [permil]"]))


@pytest.mark.parametrize("path", _files("trains"), ids=_label)
def test_every_train_imports(path: Path) -> None:
    vehicle = tb.vehicle_from_ttobench(path)
    data = json.loads(path.read_text())
    assert vehicle.name == data["metadata"]["id"]
    assert vehicle.mass == data["mass"]["value"]
    assert "ETCS" in vehicle.description and "r2" in vehicle.description


@pytest.mark.parametrize("path", _files("journeys"), ids=_label)
def test_every_journey_imports_with_its_track(path: Path) -> None:
    journey = tb.load_journey(path)
    track = path.parent.parent / "tracks" / f"{journey.associated_track}.json"
    route = tb.route_from_ttobench(track, path)
    assert route.metadata["journey_id"] == journey.id
    # the journey is honoured: its arrival window at the end, a node at every point
    assert route.timing_points[-1].position == pytest.approx(route.length)
    inner = [p for p in journey.points[1:-1]]
    n_stop_points = sum(p.is_stop for p in inner)
    assert len(route.stops) * 2 == n_stop_points
    assert len(route.timing_points) == len(inner) - n_stop_points + 1
    for p in (*route.timing_points, *route.stops):
        assert route.positions[route.node_index(p.position)] == pytest.approx(p.position, abs=1e-6)
    assert tb.route_from_ttobench(path) == route  # the journey file alone finds its track


# ---------------------------------------------------------------------------------------- merging
def test_var_speed_limit_100_sections() -> None:
    route = Route.from_ttobench("00_var_speed_limit_100")
    assert route.lengths.tolist() == [25_000.0, 10_000.0, 13_531.0]
    assert route.speed_limits.tolist() == pytest.approx([140 * KMH, 100 * KMH, 140 * KMH])
    assert route.gradients.tolist() == [0.0, 0.0, 0.0]
    assert route.length == 48_531.0
    assert all(
        math.isinf(s.curve_radius) and s.tunnel_cross_section is None for s in route.segments
    )
    assert (route.v_start, route.v_end) == (0.0, 0.0)
    assert route.metadata["has_curvatures"] is False and route.metadata["has_tunnels"] is False
    split = tb.route_from_ttobench("00_var_speed_limit_100", max_interval=1000)
    assert split.n == 25 + 10 + 14
    assert split.length == pytest.approx(48_531.0)


def test_synthetic_merge(synthetic_track: dict[str, Any]) -> None:
    route = tb.route_from_ttobench(synthetic_track, trip_time=200.0)
    # Hand-computed: the stop at 1000 m is passed; mean |κ| on the clothoids.
    expected = [  # (start, end, limit km/h, radius, tunnel)
        (0, 500, 80, math.inf, None),
        (500, 700, 80, 2000.0, None),  # κ 0 → 1/1000: mean 1/2000
        (700, 900, 80, 1000.0, None),
        (900, 1100, 80, 2000.0, None),
        (1100, 1200, 80, math.inf, None),
        (1200, 1500, 80, math.inf, 40.0),
        (1500, 1800, 120, math.inf, 40.0),
        (1800, 2000, 120, math.inf, None),
        (2000, 2600, 120, 600 / 0.52, None),  # κ 1/500 → −1/2500: ∫|κ| = 0.5 + 0.02
        (2600, 3000, 120, 1 / 0.0012, 50.0),  # κ −1/2500 → −1/500
    ]
    assert route.positions.tolist() == pytest.approx([e[0] for e in expected] + [3000])
    assert route.speed_limits.tolist() == pytest.approx([e[2] * KMH for e in expected])
    assert [s.curve_radius for s in route.segments] == pytest.approx([e[3] for e in expected])
    assert [s.tunnel_cross_section for s in route.segments] == [e[4] for e in expected]
    assert route.gradients.tolist() == [0.0] * len(expected)
    meta = route.metadata
    assert meta["has_gradients"] is False and meta["has_curvatures"] and meta["has_tunnels"]
    assert meta["passed_stops_m"] == [1000.0]
    assert meta["trip_time_source"] == "trip_time argument"


def test_synthetic_stop_selection_and_split(synthetic_track: dict[str, Any]) -> None:
    part = tb.route_from_ttobench(synthetic_track, from_stop=1, to_stop=2, trip_time=100.0)
    assert part.name == "ttobench:SYN_track[1-2]"
    assert part.length == 2000.0
    assert part.segments[0].length == 100.0
    assert part.segments[0].curve_radius == pytest.approx(4000.0)  # κ 1/2000 → 0 on 1000–1100
    assert part == tb.route_from_ttobench(synthetic_track, None, -2, -1, trip_time=100.0)
    fine = tb.route_from_ttobench(synthetic_track, trip_time=200.0, max_interval=100)
    assert fine.n == 30
    assert fine.length == pytest.approx(3000.0)
    # Each interval of the 500–700 m clothoid keeps the mean curvature over itself.
    assert [s.curve_radius for s in fine.segments[5:7]] == pytest.approx([4000.0, 4000.0 / 3])


def test_default_trip_time_is_documented(synthetic_track: dict[str, Any]) -> None:
    route = tb.route_from_ttobench(synthetic_track)
    mean_limit = (1500 * 80 + 1500 * 120) / 3000 * KMH
    assert route.trip_time == pytest.approx(3000 / (0.75 * mean_limit))
    assert route.metadata["trip_time_source"].startswith("default")
    assert route.with_trip_time(250.0).trip_time == 250.0


def test_reference_track_stop_selection() -> None:
    route = tb.route_from_ttobench("ttobench:00_reference", None, 1, 3, v_end=1.0)
    assert route.name == "ttobench:00_reference[1-3]"
    assert route.lengths.tolist() == [48_531.0 - 8_500.0]
    assert route.metadata["passed_stops_m"] == [13_710.0 - 8_500.0]
    assert (route.metadata["from_stop"], route.metadata["to_stop"]) == (1, 3)
    assert route.v_end == 1.0
    assert resolve_route("ttobench:00_reference").name == "ttobench:00_reference"
    assert resolve_route(route.name) == route.replace(v_end=0.0)  # names round-trip
    with pytest.raises(ValueError, match="names its stops"):
        tb.route_from_ttobench("00_reference[1-3]", None, 0, 2)


# ---------------------------------------------------------------------------------------- journeys
def test_st_gallen_wil_journey() -> None:
    route = Route.from_ttobench("CH_StGallen_Wil", "CH_StGallen_Wil_Journey_01")
    assert route.trip_time == 1450.0
    assert route.length == pytest.approx(29_556.1)
    points = route.timing_points
    assert [p.position for p in points] == pytest.approx([12500, 20000, 29556.1])
    assert points[0].earliest == 480.0 and points[0].latest == 540.0
    assert points[0].v_min == pytest.approx(10 * KMH) and points[0].v_max is None
    assert (points[1].earliest, points[1].latest, points[1].v_min) == (1200.0, 1250.0, None)
    assert (points[2].earliest, points[2].latest, points[2].v_max) == (1400.0, 1450.0, None)
    # the two stopping points at 15 km are one stop: arrival 620–680 s, departure 800–840 s
    (stop,) = route.stops
    assert stop == Stop(15000.0, 120.0, 620.0, 680.0, 800.0, 840.0)
    assert route.positions[route.stop_nodes[0]] == pytest.approx(15000.0, abs=1e-6)
    assert route.metadata["journey_stops_m"] == [15000.0]
    assert route.metadata["journey_id"] == "CH_StGallen_Wil_Journey_01"
    assert route.metadata["trip_time_source"].startswith("journey: upper")
    assert resolve_route("ttobench:CH_StGallen_Wil_Journey_01") == route
    assert tb.route_from_ttobench("CH_StGallen_Wil", "CH_StGallen_Wil_Journey_01", trip_time=1500)
    split = tb.route_from_ttobench("CH_StGallen_Wil_Journey_01", max_interval=100)
    assert split.length == pytest.approx(route.length)
    assert max(split.lengths) <= 100 + 1e-9
    assert min(s.curve_radius for s in split.segments) >= 340.1 - 1e-9


def test_synthetic_journey_windows(
    synthetic_track: dict[str, Any], synthetic_journey: dict[str, Any]
) -> None:
    whole = tb.route_from_ttobench(synthetic_track, synthetic_journey)
    assert whole.trip_time == 300.0  # only a lower bound at the end
    assert "lower time constraint" in whole.metadata["trip_time_source"]
    assert [p.position for p in whole.timing_points] == [2000.0, 3000.0]
    assert whole.stops == (Stop(1000.0, 30.0, 100.0, 130.0, 160.0, 200.0),)
    first = tb.route_from_ttobench(synthetic_track, synthetic_journey, 0, 1)
    assert first.trip_time == 130.0
    assert first.stops == ()
    # the arrival window at the destination, not the departure
    assert [(p.position, p.earliest, p.latest) for p in first.timing_points] == [
        (1000.0, 100.0, 130.0)
    ]
    second = tb.route_from_ttobench(synthetic_track, synthetic_journey, 1, 2)
    assert second.trip_time == 140.0  # 300 − earliest departure 160
    points = second.timing_points
    assert [p.position for p in points] == [1000.0, 2000.0]  # the departure is the time origin
    assert points[0].v_min == pytest.approx(30 * KMH) and points[0].earliest is None
    assert points[1].earliest == 140.0 and points[1].latest is None
    override = tb.route_from_ttobench(synthetic_track, synthetic_journey, 1, 2, trip_time=99)
    assert (
        override.trip_time == 99 and override.metadata["trip_time_source"] == "trip_time argument"
    )


# ---------------------------------------------------------------------------------------- trains
def test_virm6_units() -> None:
    v = Vehicle.from_ttobench("NL_Intercity_VIRM6")
    assert v == Vehicle.preset("ttobench:NL_Intercity_VIRM6")
    assert v.name == "NL_Intercity_VIRM6"
    assert v.mass == 391_000.0 and v.rho == pytest.approx(1.06)
    assert v.r0 == pytest.approx(5854.0)
    assert v.r1 == pytest.approx(74.16)  # 0.0206 kN/(km/h) × 1000 × 3.6
    assert v.r2 == pytest.approx(12.96)  # 0.001 kN/(km/h)² × 1000 × 3.6²
    assert v.max_traction_power == 2_157_000.0 and v.max_regen_power == 3_616_000.0
    assert v.max_traction_force == 213_900.0 and v.max_regen_force == 142_500.0
    assert v.max_friction_brake_force == 273_500.0
    assert v.max_speed == pytest.approx(140 * KMH)
    assert v.max_acceleration is None and v.max_deceleration == 0.66
    assert (v.traction_efficiency, v.regen_efficiency) == pytest.approx((0.875, 0.70))
    assert v.tunnel_resistance == ()


def test_flirt_tunnel_table() -> None:
    v = tb.vehicle_from_ttobench("CH_Stadler_FLIRT_TPF")
    assert [a for a, _ in v.tunnel_resistance] == [24.0, 40.0]
    assert [c for _, c in v.tunnel_resistance] == pytest.approx(
        [0.0011698 * 12_960, 0.0005579 * 12_960]
    )
    assert v.tunnel_r2(32.0) == pytest.approx(0.5 * (0.0011698 + 0.0005579) * 12_960)
    assert v.rho == pytest.approx(1.10) and v.max_acceleration == 1.1


def test_unit_variants_and_assumptions(virm6: dict[str, Any]) -> None:
    data = copy.deepcopy(virm6)
    data["rolling resistance r2"]["unit"] = "kN / (km/h)²"
    data["rolling resistance r1"] = {"unit": "N/(m/s)", "value": 74.16}
    data["rho"] = {"unit": "-", "value": 1.06}
    data["efficiency traction"] = {"unit": "%", "value": 0.9}
    del data["efficiency reg brake"], data["max pn braking force"]
    v = tb.vehicle_from_ttobench(data)
    assert v.r1 == pytest.approx(74.16) and v.r2 == pytest.approx(12.96)
    assert v.rho == 1.06
    assert v.traction_efficiency == 0.9 and "read as the fraction" in v.description
    assert v.regen_efficiency == 1.0 and "'efficiency reg brake' absent" in v.description
    assert v.max_friction_brake_force == 0.0


# ---------------------------------------------------------------------------------------- errors
def _mutated(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A deep copy with ``a/b/0`` set to ``value`` (deleted if value is ``...``)."""
    out = copy.deepcopy(data)
    *head, last = path.split("/")
    target: Any = out
    for key in head:
        target = target[int(key)] if isinstance(target, list) else target[key]
    key: Any = int(last) if isinstance(target, list) else last
    if value is ...:
        del target[key]
    else:
        target[key] = value
    return out


TRACK_ERRORS = [
    ("metadata/id", ..., r"metadata\.id"),
    ("metadata/library version", ..., r"metadata\.library version"),
    ("stops", ..., r"'stops'"),
    ("stops/values", [0.0, 2000.0, 1000.0], r"'stops' must be strictly increasing"),
    ("stops/values/0", 5.0, r"'stops'.*starting with 0"),
    ("stops/unit", "ft", r"'stops'.*unknown unit 'ft'"),
    ("speed limits", ..., r"'speed limits'"),
    ("speed limits/values/0/0", 10, r"'speed limits': the first position must be 0"),
    ("speed limits/values/1/0", 0, r"'speed limits': positions must be strictly increasing"),
    ("speed limits/values/1/0", 3000, r"'speed limits'.*smaller than the track length"),
    ("speed limits/values/1/1", 0, r"'speed limits' values\[1\] must be > 0"),
    ("speed limits/values/1/1", "fast", r"'speed limits' values\[1\]\[1\].*must be a number"),
    ("speed limits/values/1/1", True, r"'speed limits'.*must be a number"),
    ("speed limits/values/1", [1500], r"'speed limits' values\[1\] must be \[position, veloc"),
    ("speed limits/units/velocity", "mph", r"'speed limits'.*'mph'; accepted units: km/h"),
    ("speed limits/units", ..., r"'speed limits': missing 'units'"),
    ("curvatures/values/2/1", 0, r"'curvatures'.*nonzero radius"),
    ("curvatures/values/2/1", "straight", r"'curvatures'.*must be a number"),
    ("curvatures/values/3/0", 600, r"'curvatures': positions must be strictly increasing"),
    ("tunnels/values/0/1", -5, r"'tunnels' values\[0\].*length >= 0"),
    ("tunnels/values/0/2", 0, r"'tunnels' values\[0\].*cross section > 0"),
    ("tunnels/values/2/1", 500, r"'tunnels' values\[2\].*beyond the track end"),
    ("tunnels/values/1/0", 1700, r"'tunnels' values\[1\].*overlaps"),
    ("tunnels/values/1/0", 1200, r"'tunnels': positions must be strictly increasing"),
]


@pytest.mark.parametrize(("path", "value", "match"), TRACK_ERRORS)
def test_bad_track(synthetic_track: dict[str, Any], path: str, value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        tb.route_from_ttobench(_mutated(synthetic_track, path, value), trip_time=100)


def test_bad_gradients(synthetic_track: dict[str, Any]) -> None:
    grads = _table({"position": "m", "slope": "permil"}, [[0, 1.0], [0, 2.0]])
    with pytest.raises(ValueError, match=r"'gradients': positions must be strictly increasing"):
        tb.load_track(synthetic_track | {"gradients": grads})
    grads["units"]["slope"] = "degrees"
    with pytest.raises(ValueError, match=r"'gradients' 'slope': unknown unit 'degrees'"):
        tb.load_track(synthetic_track | {"gradients": grads})


@pytest.mark.parametrize(
    ("from_stop", "to_stop", "match"),
    [(3, -1, "from_stop"), (0, 3, "to_stop"), (-4, 2, "from_stop"), (1, 1, "to_stop"),
     (2, 0, "to_stop"), ("0", 2, "from_stop"), (0, 1.0, "to_stop")],
)  # fmt: skip
def test_bad_stop_indices(
    synthetic_track: dict[str, Any], from_stop: Any, to_stop: Any, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        tb.route_from_ttobench(synthetic_track, None, from_stop, to_stop, trip_time=100)


TRAIN_ERRORS = [
    ("mass", ..., r"missing required field 'mass'"),
    ("rolling resistance r1", ..., r"missing required field 'rolling resistance r1'"),
    ("max traction power", ..., r"missing required field 'max traction power'"),
    ("mass/value", "heavy", r"'mass' value must be a number"),
    ("mass/unit", "lb", r"'mass': unknown unit 'lb'; accepted units: kg, t"),
    ("rolling resistance r2/unit", "kN/kmh", r"'rolling resistance r2'.*'kN/kmh'.*accepted"),
    ("rolling resistance r0/value", -1.0, r"'rolling resistance r0' must be >= 0"),
    ("max speed/value", 0, r"'max speed' must be > 0"),
    ("max speed", 140, r"'max speed' must be \{\"unit\""),
    ("efficiency traction/unit", "x", r"'efficiency traction': unknown unit 'x'"),
    ("efficiency traction/value", 120.0, r"traction_efficiency"),
    ("rho/value", -2, r"'rho' must be >= 0"),
    ("metadata/id", ..., r"metadata\.id"),
    ("metadata", ..., r"'metadata'"),
]


@pytest.mark.parametrize(("path", "value", "match"), TRAIN_ERRORS)
def test_bad_train(virm6: dict[str, Any], path: str, value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        tb.vehicle_from_ttobench(_mutated(virm6, path, value))


def test_bad_tunnel_table() -> None:
    flirt = json.loads((SHIPPED / "trains/CH_Stadler_FLIRT_TPF.json").read_text())
    bad = _mutated(flirt, "tunnel resistance/units/coefficient", "kN/(km/h)^3")
    with pytest.raises(ValueError, match=r"'tunnel resistance' 'coefficient': unknown unit"):
        tb.vehicle_from_ttobench(bad)
    bad = _mutated(flirt, "tunnel resistance/values/0/0", -24)
    with pytest.raises(ValueError, match=r"'tunnel resistance' values\[0\].*cross section > 0"):
        tb.vehicle_from_ttobench(bad)


def test_errors_name_the_file(tmp_path: Path, virm6: dict[str, Any]) -> None:
    train = tmp_path / "my_train.json"
    train.write_text(json.dumps(_mutated(virm6, "max traction force", ...)))
    with pytest.raises(ValueError, match=r"my_train\.json: missing required field 'max traction"):
        tb.vehicle_from_ttobench(train)
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(ValueError, match=r"broken\.json: not valid JSON"):
        tb.load_track(broken)
    with pytest.raises(ValueError, match=r"unknown TTOBench track 'no_such_track'.*00_reference"):
        tb.route_from_ttobench("no_such_track")
    with pytest.raises(ValueError, match=r"unknown TTOBench train"):
        Vehicle.preset("ttobench:no_such_train")
    with pytest.raises(ValueError, match=r"must be a path, a shipped id or a dict"):
        tb.load_track(42)  # type: ignore[arg-type]


JOURNEY_ERRORS = [
    ("metadata/associated track", "OTHER", r"'metadata\.id'.*must start with the 'associated"),
    ("metadata/associated track", ..., r"metadata\.associated track"),
    ("timing points/values", [[0, 0, 0, 0, 0]], r"'timing points' must hold at least two"),
    ("timing points/values/3/0", 900, r"'timing points': positions must be non-decreasing"),
    ("timing points/values/1/1", 150, r"'timing points' values\[1\]: lower time constraint"),
    ("timing points/values/3/3", 50, None),  # lower speed 50 > upper null: fine
    ("timing points/values/3/4", 10, r"'timing points' values\[3\]: lower speed constraint"),
    ("timing points/values/0/4", 5, r"'timing points' values\[0\] must be a stopping point"),
    ("timing points/values/2/4", 5, r"values\[2\]: equal positions .* only allowed"),
    ("timing points/values/4/0", 3500, r"'timing points' reach 3500.0 m, beyond the end"),
    ("timing points/units/upper time constraint", "days", r"'upper time constraint': unknown"),
]


@pytest.mark.parametrize(("path", "value", "match"), JOURNEY_ERRORS)
def test_bad_journey(
    synthetic_track: dict[str, Any],
    synthetic_journey: dict[str, Any],
    path: str,
    value: Any,
    match: str | None,
) -> None:
    journey = _mutated(synthetic_journey, path, value)
    if match is None:
        tb.route_from_ttobench(synthetic_track, journey)
        return
    with pytest.raises(ValueError, match=match):
        tb.route_from_ttobench(synthetic_track, journey)


def test_journey_for_another_track(synthetic_journey: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match=r"'metadata\.associated track' is 'SYN_track'"):
        tb.route_from_ttobench("00_reference", synthetic_journey)
    with pytest.raises(ValueError, match=r"associated track.*CH_StGallen_Wil"):
        tb.route_from_ttobench("00_reference", "CH_StGallen_Wil_Journey_01")


def test_journey_without_times_needs_trip_time(
    synthetic_track: dict[str, Any], synthetic_journey: dict[str, Any]
) -> None:
    no_end_time = _mutated(synthetic_journey, "timing points/values/4/1", None)
    with pytest.raises(ValueError, match=r"a trip time is needed: pass trip_time="):
        tb.route_from_ttobench(synthetic_track, no_end_time)
    assert tb.route_from_ttobench(synthetic_track, no_end_time, trip_time=300).trip_time == 300
    no_point = _mutated(synthetic_journey, "timing points/values/4/0", 2500)
    with pytest.raises(ValueError, match=r"no timing point at the destination.*trip time is need"):
        tb.route_from_ttobench(synthetic_track, no_point)
    route = tb.route_from_ttobench(synthetic_track, no_point, trip_time=300)
    assert len(route.timing_points) == 1 and len(route.stops) == 2  # 2500 m: a stop
    moved = _mutated(synthetic_journey, "timing points/values/1/0", 900)
    moved = _mutated(moved, "timing points/values/2/0", 900)
    with pytest.raises(ValueError, match=r"no timing point at the origin stop \(1000 m\)"):
        tb.route_from_ttobench(synthetic_track, moved, 1, 2, trip_time=100)
