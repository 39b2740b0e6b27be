"""Vehicle, EfficiencyMap and Route: presets, conversions, round trips and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from limetime_env import EfficiencyMap, Route, Segment, Vehicle, resolve_route
from limetime_env.physics import curve_resistance_permil, interval_coefficients


# ----------------------------------------------------------------------------- vehicle
def test_thesis_vehicle_matches_table6_convention():
    v = Vehicle.preset("thesis")
    m = 7e5
    assert v.r0 == pytest.approx(m * 0.02)
    assert v.r1 == 0.0
    # SPEC §3: resistance m (a1 + a2 E) with E = v²/2, i.e. r2 = m a2 / 2
    speed = 17.0
    assert v.resistance(speed) == pytest.approx(m * (0.02 + 4.417e-5 * speed**2 / 2))
    assert v.u_max == 4e5 and v.u_min == -3e5
    assert v.torque_per_force * v.u_max == pytest.approx(60_000.0)  # top of the torque axis
    assert v.rpm_max == pytest.approx(3183.1, abs=0.1)  # SPEC §4


def test_gpops_vehicle_envelope():
    v = Vehicle.preset("gpops-virm6")
    assert v.traction_force_limit(1.0) == pytest.approx(213_900.0)
    assert v.traction_force_limit(30.0) == pytest.approx(3_129_277.0 / 30.0)
    assert v.brake_force_limit(30.0) == pytest.approx(3_129_277.0 / 30.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass", -1.0),
        ("mass", math.nan),
        ("rho", 0.5),
        ("r2", -1.0),
        ("max_traction_force", 0.0),
        ("max_speed", math.inf),
        ("traction_efficiency", 1.2),
        ("regen_efficiency", -0.1),
        ("max_traction_power", 0.0),
    ],
)
def test_vehicle_rejects_bad_fields(field, value):
    with pytest.raises(ValueError, match=field):
        Vehicle.preset("thesis").replace(**{field: value})


def test_unknown_presets_list_valid_names():
    with pytest.raises(ValueError, match="thesis"):
        Vehicle.preset("nope")
    with pytest.raises(ValueError, match="thesis-table9"):
        EfficiencyMap.preset("nope")
    with pytest.raises(ValueError, match="thesis-1"):
        Route.preset("thesis-9")
    with pytest.raises(ValueError, match="ttobench"):
        resolve_route("nowhere")


# ----------------------------------------------------------------------------- map
def test_table9_lookup_cells():
    m = EfficiencyMap.preset("thesis-table9")
    assert m.shape == (5, 5)
    assert m.lookup(-1000.0, 100.0) == 0.85  # regeneration row
    assert m.lookup(14_999.0, 599.0) == 0.85
    assert m.lookup(15_000.0, 600.0) == 0.89  # lower edges belong to the cell
    assert m.lookup(60_000.0, 3183.0) == 0.90  # top edge and rpm_max clamp to the last cell
    np.testing.assert_allclose(
        m.lookup(np.array([20_000.0, 50_000.0]), np.array([2500.0, 100.0])), [0.93, 0.74]
    )


def test_table2_names_its_cells():
    m = EfficiencyMap.preset("thesis-table2")
    for a in range(5):
        for b in range(5):
            trq = m.torque_edges[a] + 1.0
            rpm = m.rpm_edges[b] + 1.0
            assert m.lookup(trq, rpm) == pytest.approx(0.9 + (a + 1) / 1000 + (b + 1) / 10000)


def test_map_csv_round_trip(tmp_path):
    m = EfficiencyMap(
        name="odd",
        torque_edges=(0.0, 10.0, 30.0),
        rpm_edges=(0.0, 100.0, 200.0, 400.0),
        efficiency=((0.5, 0.6, 0.7), (0.8, 0.9, 1.0)),
        regen_efficiency=0.4,
        description="a 2 x 3 map",
    )
    path = tmp_path / "odd.csv"
    m.to_csv(path)
    back = EfficiencyMap.from_csv(path)
    assert back == m
    assert back.lookup(-5.0, 50.0) == 0.4  # no regen rows: the scalar applies
    assert EfficiencyMap.load(path) == m


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"torque_edges": (0.0, 0.0, 1.0)}, "torque_edges"),
        ({"rpm_edges": (0.0, 2.0, 1.0, 3.0)}, "rpm_edges"),
        ({"efficiency": ((0.5, 0.6), (0.8, 0.9))}, "shape"),
        ({"efficiency": ((0.5, 0.6, 1.5), (0.8, 0.9, 1.0))}, r"efficiency\[0\]\[2\]"),
        ({"efficiency": ((0.5, 0.6, math.nan), (0.8, 0.9, 1.0))}, "finite"),
        ({"torque_edges": (-5.0, 10.0, 30.0)}, "straddles zero"),
    ],
)
def test_map_rejects_bad_input(kwargs, match):
    base = {
        "name": "x",
        "torque_edges": (0.0, 10.0, 30.0),
        "rpm_edges": (0.0, 100.0, 200.0, 400.0),
        "efficiency": ((0.5, 0.6, 0.7), (0.8, 0.9, 1.0)),
    }
    with pytest.raises(ValueError, match=match):
        EfficiencyMap(**(base | kwargs))


def test_map_csv_errors_name_the_row(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("torque_lo_Nm,torque_hi_Nm,0-100\n0,10,0.9\n20,30,0.9\n")
    with pytest.raises(ValueError, match="torque row 1 starts at 20"):
        EfficiencyMap.from_csv(path)
    path.write_text("torque_lo_Nm,torque_hi_Nm,0-100\n0,10,abc\n")
    with pytest.raises(ValueError, match=r"efficiency\[0\]\[0\]"):
        EfficiencyMap.from_csv(path)


# ----------------------------------------------------------------------------- route
def test_thesis_route_1():
    r = Route.preset("thesis-1")
    assert r.n == 20 and r.length == 10_000.0 and r.trip_time == 600.0
    assert np.all(r.gradients == 0) and np.all(r.speed_limits == 50.0)
    assert r.v_start == 0.0 and r.v_end == 0.0


@pytest.mark.parametrize("i", range(2, 7))
def test_reconstructed_routes_are_marked(i):
    r = Route.preset(f"thesis-{i}")
    assert r.metadata["reconstructed"] is True
    assert "calibrated" in r.metadata
    assert "RECONSTRUCTED" in r.description


def test_route_split_keeps_properties():
    r = Route.preset("thesis-2").split(120.0)
    assert r.n == 20 * 5
    assert r.length == pytest.approx(10_000.0)
    assert r.lengths.max() <= 120.0
    assert r.gradients[10] == Route.preset("thesis-2").gradients[2]


def test_route_json_round_trip(tmp_path):
    r = Route(
        name="custom",
        segments=(
            Segment(100.0, 0.01, 20.0, curve_radius=500.0),
            Segment(50.0, -0.02, 10.0, tunnel_cross_section=40.0),
        ),
        trip_time=30.0,
        v_start=2.0,
        v_end=1.0,
        metadata={"source": "test"},
    )
    path = tmp_path / "r.json"
    r.save(path)
    back = Route.load(path)
    assert back == r and back.metadata == {"source": "test"}
    assert resolve_route(str(path)) == r
    raw = json.loads(path.read_text())
    assert raw["segments"][0]["gradient_permil"] == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("segment", "match"),
    [
        ({"length_m": 0.0, "speed_limit_kmh": 80}, "length"),
        ({"length_m": -5.0, "speed_limit_kmh": 80}, "length"),
        ({"length_m": 10.0, "speed_limit_kmh": 0}, "speed_limit"),
        ({"length_m": 10.0, "speed_limit_kmh": 80, "gradient_permil": "nan"}, "gradient"),
        ({"length_m": 10.0}, "speed_limit"),
        ({"length_m": 10.0, "speed_limit_kmh": 80, "slope": 1}, "unknown keys"),
    ],
)
def test_route_file_rejects_bad_segments(segment, match):
    data = {"name": "bad", "trip_time_s": 10.0, "segments": [segment]}
    with pytest.raises(ValueError, match=match):
        Route.from_dict(data)


def test_route_rejects_bad_deadline_and_speeds():
    seg = (Segment(100.0, 0.0, 10.0),)
    with pytest.raises(ValueError, match="trip_time"):
        Route("r", seg, trip_time=-1.0)
    with pytest.raises(ValueError, match="v_start"):
        Route("r", seg, trip_time=10.0, v_start=20.0)
    with pytest.raises(ValueError, match="segments"):
        Route("r", (), trip_time=10.0)


# ----------------------------------------------------------------------------- physics
def test_interval_coefficients_match_thesis_gamma():
    v = Vehicle.preset("thesis")
    r = Route.preset("thesis-3")
    c = interval_coefficients(r, v)
    # γ_i = −(a1 + 9.81 sin(atan g_i))/ρ  ⇔  c0_i = m (a1 + 9.81 sin(atan g_i))
    gamma = -(0.02 + 9.81 * np.sin(np.arctan(r.gradients))) / 1.06
    np.testing.assert_allclose(-c.c0 / c.m_rho, gamma, rtol=1e-14)
    np.testing.assert_allclose(-2 * c.c2 / c.m_rho, -4.417e-5 / 1.06, rtol=1e-14)


def test_curve_resistance_roeckl():
    assert curve_resistance_permil(math.inf) == 0.0
    assert curve_resistance_permil(355.0) == pytest.approx(650.0 / 300.0)
    assert curve_resistance_permil(130.0) == pytest.approx(500.0 / 100.0)
    with pytest.raises(ValueError, match="radius"):
        curve_resistance_permil(20.0)


def test_simulate_rejects_forces_outside_the_vehicle_range():
    from limetime_env import simulate

    route, vehicle = Route.preset("thesis-1"), Vehicle.preset("thesis")
    forces = np.zeros(route.n)
    forces[3] = 5e5
    with pytest.raises(ValueError, match=r"forces\[3\].*outside"):
        simulate(forces, route, vehicle)


def test_start_a_rounding_error_below_a_column_edge():
    """Regression: a node one ulp below an RPM edge used to count that edge twice."""
    from limetime_env.simulator import IntervalStepper

    st = IntervalStepper(
        Route.preset("thesis-1"), Vehicle.preset("thesis"), EfficiencyMap.preset("thesis-table9")
    )
    res = st.step(0, 710.6115168784337, 3.9e5)
    assert sum(m for _, _, m in res.cells) == pytest.approx(500.0)
    assert all(0 <= col < 5 for _, col, _ in res.cells)
