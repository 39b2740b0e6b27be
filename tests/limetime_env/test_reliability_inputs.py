"""Bad inputs to ``limetime simulate`` / ``limetime routes`` and to the data-model API: one
clean error line (exit 2) or a clear exception, never a traceback; failed trips look failed;
long routes are refused before any work; the default profile is as cheap as a replay and
gives the profile of the plain bisection it replaced."""

from __future__ import annotations

import json
import math
import time

import gymnasium as gym
import numpy as np
import pytest

import limetime_env
from limetime_env import EfficiencyMap, Route, Segment, Vehicle, simulate
from limetime_env.cli import main
from limetime_env.dynamics import distance_to_energy, interval_time, linear_motion
from limetime_env.profiles import accelerate_cruise_brake, on_time_profile
from limetime_env.simulator import IntervalStepper

ZEROS = ",".join(["0"] * 20)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Route and map files with one mistake each."""
    d = tmp_path_factory.mktemp("docs")
    doc = Route.preset("thesis-1").to_dict()

    def route(name, edit):
        data = json.loads(json.dumps(doc))
        edit(data)
        (d / name).write_text(json.dumps(data))
        return str(d / name)

    out = {
        "bool": route("bool.json", lambda x: x["segments"][0].update(length_m=True)),
        "string": route("string.json", lambda x: x["segments"][3].update(length_m="500")),
        "negative": route("negative.json", lambda x: x["segments"][1].update(length_m=-5)),
        "no_segments": route("none.json", lambda x: x.update(segments=None)),
        "txt": str(d / "route.txt"),
        "folder": str(d),
        "missing": str(d / "missing.json"),
        "broken": str(d / "broken.json"),
        "bad_map": str(d / "bad.csv"),
        "short_map": str(d / "short.csv"),
    }
    (d / "route.txt").write_text(json.dumps(doc))
    (d / "broken.json").write_text('{"segments": [')
    (d / "bad.csv").write_text("torque_lo_Nm,torque_hi_Nm,0-600\n0,abc,0.9\n")
    (d / "short.csv").write_text("torque_lo_Nm,torque_hi_Nm,0-600\n0,100,0.9,0.3\n")
    return out


BAD_SIMULATE = {
    "forces abc": (["--forces", "abc"], "--forces"),
    "forces empty item": (["--forces", "1,,2"], "--forces: value 1 is empty"),
    "forces nan": (["--forces", "nan"], "finite"),
    "forces count": (["--forces", "1,2,3"], "20 control intervals"),
    "forces out of range": (["--forces", ",".join(["9e9"] * 20)], "force range"),
    "forces and profile": (["--forces", ZEROS, "--profile", "flat-out"], "--forces"),
    "cruise negative": (["--cruise-speed", "-5"], "--cruise-speed"),
    "cruise zero": (["--cruise-speed", "0"], "--cruise-speed"),
    "cruise nan": (["--cruise-speed", "nan"], "--cruise-speed"),
    "cruise above vmax": (["--cruise-speed", "80"], "maximum speed 50 m/s"),
    "cruise with flat-out": (["--cruise-speed", "20", "--profile", "flat-out"], "flat-out"),
    "max-interval zero": (["--max-interval", "0"], "--max-interval"),
    "max-interval negative": (["--max-interval", "-1"], "--max-interval"),
    "max-interval tiny": (["--max-interval", "0.01"], "1000000 control intervals"),
    "unknown route": (["--route", "nosuch"], "a route may be"),
    "unknown vehicle": (["--vehicle", "nosuch"], "gpops-virm6, thesis"),
    "unknown ttobench train": (["--vehicle", "ttobench:nosuch"], "NL_Intercity_VIRM6"),
    "unknown ttobench track": (["--route", "ttobench:nosuch"], "00_reference"),
    "unknown map": (["--map", "nosuch"], "thesis-table9"),
    "unknown profile": (["--profile", "nosuch"], "--profile"),
}

BAD_FILES = {
    "bool length": ("--route", "bool", "segments[0].length_m must be a number, got True"),
    "string length": ("--route", "string", "segments[3].length_m must be a number"),
    "negative length": ("--route", "negative", "segments[1]"),
    "null segments": ("--route", "no_segments", "'segments'"),
    "no .json suffix": ("--route", "txt", "not a .json file"),
    "folder": ("--route", "folder", "not a .json file"),
    "missing route": ("--route", "missing", "does not exist"),
    "broken json": ("--route", "broken", "not valid JSON"),
    "bad map cell": ("--map", "bad_map", "torque row 0 upper edge"),
    "bad map row": ("--map", "short_map", "has 4 cells"),
}


def _run(argv):
    """``main(argv)``'s exit status; argparse's own errors leave through SystemExit."""
    try:
        return main(argv)
    except SystemExit as stop:
        return stop.code


def _one_error_line(capsys, argv, command="simulate"):
    code = _run(argv)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, (argv, captured.err)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"limetime {command}: error:"), lines
    assert "Traceback" not in captured.err and "np.float64" not in captured.err
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD_SIMULATE))
def test_bad_simulate_option_is_one_error_line(capsys, case):
    argv, expected = BAD_SIMULATE[case]
    assert expected in _one_error_line(capsys, ["simulate", *argv])


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_is_one_error_line(capsys, files, case):
    option, key, expected = BAD_FILES[case]
    line = _one_error_line(capsys, ["simulate", option, files[key]])
    assert expected in line and option in line


def test_routes_json_is_valid_json(capsys):
    assert main(["routes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {v["name"] for v in data["vehicles"]} >= {"thesis", "gpops-virm6"}


def test_refused_size_costs_no_work(capsys):
    start = time.perf_counter()
    line = _one_error_line(capsys, ["simulate", "--max-interval", "0.001"])
    assert "use a larger --max-interval" in line and "(at most 200000)" in line
    assert time.perf_counter() - start < 2.0


# ----------------------------------------------------------------------------- failed trips
def test_stalled_trip_is_shown_as_failed(capsys):
    assert main(["simulate", "--forces", ZEROS]) == 0
    out = capsys.readouterr().out
    assert "failed (stalled at 0.0 m in interval 0)" in out
    assert "arrival 0.00" not in out and "battery 0.000 MJ" not in out and "nan" not in out


def test_stalled_trip_json_is_valid_with_nulls(capsys):
    forces = ",".join(["4e5"] * 2 + ["2e4"] * 16 + ["-3e5"] * 2)  # full braking stops short
    assert main(["simulate", "--forces", forces, "--json"]) == 0
    text = capsys.readouterr().out
    data = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in JSON"))
    assert data["status"] == "stalled" and data["stalled"] is True
    assert data["arrival_s"] is None and data["battery_energy_MJ"] is None
    assert data["late_s"] is None and 9900.0 < data["stall_position_m"] < 10_000.0
    assert data["times_s"][-1] is None and data["times_s"][19] is not None


def test_arrived_trip_json_has_status_and_lateness(capsys):
    assert main(["simulate", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "arrived" and data["arrival_s"] <= data["trip_time_s"]
    assert data["late_s"] == pytest.approx(data["arrival_s"] - data["trip_time_s"])


def test_single_interval_route_hints_at_splitting(capsys):
    assert main(["simulate", "--route", "ttobench:00_reference"]) == 0
    out = capsys.readouterr().out
    assert "failed (stalled" in out and "--max-interval" in out
    assert main(["simulate", "--route", "ttobench:00_reference", "--max-interval", "1000"]) == 0
    assert "early" in capsys.readouterr().out


# ----------------------------------------------------------------------------- Python API
def test_simulate_accepts_names_like_env_and_expert():
    route, vehicle = Route.preset("thesis-2"), Vehicle.preset("thesis")
    emap = EfficiencyMap.preset("thesis-table9")
    forces = on_time_profile(route, vehicle)
    ref = simulate(forces, route, vehicle, emap)
    by_name = simulate(forces, "thesis-2", "thesis", "thesis-table9")
    assert by_name.total_battery_energy == ref.total_battery_energy
    assert by_name.arrival_time == ref.arrival_time
    no_map = simulate(forces, "thesis-2", "thesis", "none")
    assert no_map.total_battery_energy == simulate(forces, route, vehicle).total_battery_energy
    virm6 = simulate(np.zeros(20), "thesis-2", "ttobench:NL_Intercity_VIRM6")
    assert virm6.stalled


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: simulate([0.0] * 20, "nosuch", "thesis"), ValueError, "a route may be"),
        (lambda: simulate([0.0] * 20, "thesis-1", "nosuch"), ValueError, "vehicle preset"),
        (lambda: simulate([0.0] * 20, "thesis-1", "thesis", "x"), ValueError, "thesis-table9"),
        (lambda: simulate([0.0] * 20, 5, "thesis"), TypeError, "route must be"),
        (lambda: simulate([0.0] * 20, "thesis-1", 5), TypeError, "vehicle must be"),
        (lambda: simulate([0.0] * 20, "thesis-1", "thesis", 5), TypeError, "efficiency_map"),
        (lambda: simulate("abc", "thesis-1", "thesis"), ValueError, "forces must be numeric"),
        (lambda: simulate([True] * 20, "thesis-1", "thesis"), ValueError, "forces"),
        (lambda: Route("r", None, 600.0), TypeError, "Route.segments"),  # type: ignore[arg-type]
        (lambda: Route("r", 5, 600.0), TypeError, "Route.segments"),  # type: ignore[arg-type]
        (lambda: Route("r", [], 600.0), ValueError, "at least one segment"),
        (lambda: Route("r", ["x"], 600.0), ValueError, r"segments\[0\]"),
        (lambda: Route(None, (Segment(100.0, 0, 10),), 60.0), ValueError, "Route.name"),
        (lambda: Segment(True, 0.0, 10.0), ValueError, "Segment.length must be a number"),
        (lambda: Segment(100.0, 0.0, "fast"), ValueError, "Segment.speed_limit"),
        (lambda: Segment(100.0, 0.0, None), ValueError, "Segment.speed_limit"),
        (lambda: Segment(100.0, 0.0, 10.0, None), ValueError, "Segment.curve_radius"),
        (lambda: Vehicle.preset("thesis").replace(mass="heavy"), ValueError, "Vehicle.mass"),
        (lambda: Vehicle.preset("thesis").replace(mass=True), ValueError, "Vehicle.mass"),
        (lambda: Vehicle.preset("thesis").replace(rho=None), ValueError, "Vehicle.rho"),
        (lambda: Vehicle.preset("thesis").replace(name=3), ValueError, "Vehicle.name"),
        (
            lambda: Vehicle.preset("thesis").replace(tunnel_resistance=5),
            TypeError,
            "tunnel_resistance",
        ),
        (
            lambda: Vehicle.preset("thesis").replace(tunnel_resistance=(5,)),
            ValueError,
            r"tunnel_resistance\[0\]",
        ),
        (lambda: Vehicle.preset(5), TypeError, "vehicle preset"),  # type: ignore[arg-type]
        (
            lambda: EfficiencyMap("m", (0, 1), (0, 1, 2), ((0.9,),)),
            ValueError,
            "shape",
        ),
        (
            lambda: EfficiencyMap("m", (0, 1), (0, 1), ((0.9, 0.8), (0.7,))),
            ValueError,
            "EfficiencyMap.efficiency",
        ),
        (lambda: EfficiencyMap("m", None, (0, 1), ((0.9,),)), ValueError, "torque_edges"),
        (lambda: EfficiencyMap("m", (0, 1), "ab", ((0.9,),)), ValueError, "rpm_edges"),
        (lambda: EfficiencyMap("m", (0, 1), (0, 1), ((True,),)), ValueError, "efficiency"),
        (
            lambda: EfficiencyMap("m", (0, 1), (0, 1), ((0.9,),), regen_efficiency=None),
            ValueError,
            "regen_efficiency",
        ),
    ],
)
def test_api_mistakes_raise_clear_errors(call, error, match):
    with pytest.raises(error, match=match) as info:
        call()
    assert "np.float64" not in str(info.value)


@pytest.mark.parametrize("options", [[], "route", 5, [("route", "thesis-1")]])
def test_env_reset_options_must_be_a_dict(options):
    env = gym.make("LiMETIME-v0").unwrapped
    with pytest.raises(TypeError, match="must be a dict.*valid keys.*route"):
        env.reset(options=options)
    env.reset(options={"route": "thesis-2"})  # still usable


# ----------------------------------------------------------------------------- long intervals
def test_decelerating_to_terminal_speed_over_a_long_interval_is_finite():
    """Down a long slope from well above its terminal speed the train reaches that speed to
    rounding; the time is still the closed form (it used to take log1p(−1): "math domain
    error"), and it grows by extra length / terminal speed."""
    route = Route("down", (Segment(1e7, -0.03, 10.0),), trip_time=1e9, v_start=10.0)
    step = IntervalStepper(route, Vehicle.preset("thesis"))
    E0, u = 450.0, -1.9e5
    res = step.step(0, E0, u)
    assert math.isfinite(res.dt) and res.dt > 0 and not res.stalled
    a = math.sqrt(2.0 * res.E1)
    _, dt, _, _ = linear_motion(E0, u, step.c0[0], step.c2[0], step.m_rho, 1e7 - 1e5)
    assert res.dt - dt == pytest.approx(1e5 / a, rel=1e-9)


def test_interval_time_near_terminal_speed_is_continuous():
    b, eta, y0 = 0.5, -1e-3, 80.0
    a = math.sqrt(-2.0 * b / eta)
    E0 = 0.5 * y0 * y0

    def both_forms(y1):
        s = distance_to_energy(E0, 0.5 * y1 * y1, b, eta)
        first = s / a - 2.0 * math.log1p((y1 - y0) / (y0 + a)) / (a * eta)
        return interval_time(y0, y1, b, eta, s), first, s

    t, first, _ = both_forms(a * (1 + 1e-6))  # resolvable: the cancellation-free second form
    assert t == pytest.approx(first, rel=1e-9)
    for y1 in (a, a * (1 - 1e-15)):  # at the terminal speed to rounding
        t = interval_time(y0, y1, b, eta, 1e6)
        assert t == pytest.approx(1e6 / a - 2.0 * math.log1p((y1 - y0) / (y0 + a)) / (a * eta))


def test_huge_segment_simulates_without_error(capsys):
    route = Route.preset("thesis-1").to_dict()
    route["segments"][0]["length_m"] = 1e9
    route["segments"][0]["gradient_permil"] = -30.0
    route["trip_time_s"] = 1e9
    r = Route.from_dict(route)
    traj = simulate(on_time_profile(r, Vehicle.preset("thesis")), r, Vehicle.preset("thesis"))
    assert traj.status == "arrived" and math.isfinite(traj.arrival_time)


# ----------------------------------------------------------------------------- profiles
def _reference_accelerate_cruise_brake(route, vehicle, cruise_speed):
    """The profile as first written: exact stepper, 60/80-step bisections (slow, kept here as
    the reference the fast version must reproduce)."""
    st = IntervalStepper(route, vehicle)
    n = route.n
    allow = [0.0] * (n + 1)
    allow[n] = 0.5 * route.v_end**2
    e_top = 0.5 * vehicle.max_speed**2
    for i in range(n - 1, -1, -1):
        lo, hi = 0.0, e_top
        if st.step(i, hi, vehicle.u_min).E1 <= allow[i + 1]:
            allow[i] = hi
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            res = st.step(i, mid, vehicle.u_min)
            if res.stalled or res.E1 <= allow[i + 1]:
                lo = mid
            else:
                hi = mid
        allow[i] = lo
    e_cruise = 0.5 * cruise_speed**2
    forces, E = [], 0.5 * route.v_start**2
    for i in range(n):
        target = allow[i + 1] if i == n - 1 else min(e_cruise, allow[i + 1])
        u = vehicle.u_max
        if st.step(i, E, u).E1 > target:
            lo, hi = vehicle.u_min, vehicle.u_max
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                res = st.step(i, E, mid)
                if not res.stalled and res.E1 > target:
                    hi = mid
                else:
                    lo = mid
            u = lo
        res = st.step(i, E, u)
        forces.append(u)
        if res.stalled:
            break
        E = res.E1
    return np.array(forces + [0.0] * (n - len(forces)))


def _reference_on_time_profile(route, vehicle):
    def arrival(v):
        forces = _reference_accelerate_cruise_brake(route, vehicle, v)
        t = simulate(forces, route, vehicle).arrival_time
        return t if math.isfinite(t) else math.inf

    lo, hi = 0.5, float(min(vehicle.max_speed, route.speed_limits.max()))
    if arrival(hi) > route.trip_time:
        return _reference_accelerate_cruise_brake(route, vehicle, hi)
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if arrival(mid) > route.trip_time else (lo, mid)
    return _reference_accelerate_cruise_brake(route, vehicle, hi)


@pytest.mark.parametrize("k", range(1, 7))
def test_on_time_profile_matches_the_plain_bisection_on_thesis_routes(k):
    route, vehicle = Route.preset(f"thesis-{k}"), Vehicle.preset("thesis")
    ref = _reference_on_time_profile(route, vehicle)
    fast = on_time_profile(route, vehicle)
    assert np.abs(fast - ref).max() <= 1e-9 * vehicle.u_max
    for v in (10.0, 25.0, 49.0):
        ref = _reference_accelerate_cruise_brake(route, vehicle, v)
        fast = accelerate_cruise_brake(route, vehicle, v)
        assert np.abs(fast - ref).max() <= 1e-9 * vehicle.u_max


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", ["ttobench:NL_Intercity_VIRM6", "gpops-virm6"])
def test_on_time_profile_matches_the_plain_bisection_for_power_limited_trains(vehicle):
    """Davis r1 and power limits (numerical path). Where the power envelope binds over a whole
    interval the commanded force does not change the trip, so trajectories are compared."""
    route, veh = Route.preset("thesis-1"), Vehicle.preset(vehicle)
    ref = simulate(_reference_on_time_profile(route, veh), route, veh)
    fast = simulate(on_time_profile(route, veh), route, veh)
    np.testing.assert_allclose(fast.t, ref.t, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fast.v, ref.v, rtol=1e-9, atol=1e-7)
    assert fast.total_battery_energy == pytest.approx(ref.total_battery_energy, rel=1e-9)


def test_on_time_profile_matches_for_a_ttobench_train_on_a_short_route():
    """The numerical path against the reference, small enough for the default run."""
    route = Route.preset("thesis-5").split(1000.0)
    veh = Vehicle.preset("ttobench:CH_Stadler_FLIRT_TPF")
    ref = _reference_on_time_profile(route, veh)
    fast = on_time_profile(route, veh)
    ref_t, fast_t = simulate(ref, route, veh), simulate(fast, route, veh)
    np.testing.assert_allclose(fast_t.t, ref_t.t, rtol=1e-9)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9 * veh.u_max)


def test_on_time_profile_costs_about_one_replay():
    """The profile search costs a few replays of the route, not hundreds (it was ~1500)."""
    route, vehicle = Route.preset("thesis-1"), Vehicle.preset("thesis")
    emap = EfficiencyMap.preset("thesis-table9")
    forces = on_time_profile(route, vehicle)

    def best(fn):
        times = []
        for _ in range(5):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return min(times)

    t_profile = best(lambda: on_time_profile(route, vehicle))
    t_replay = best(
        lambda: limetime_env.simulator.run_stepper(
            IntervalStepper(route, vehicle, emap), np.asarray(forces), 0.0
        )
    )
    assert t_profile <= 20 * t_replay


def test_timing_point_without_position_is_refused(tmp_path) -> None:
    """A timing point must have a position; the window bounds and speeds may be null."""
    import json

    from limetime_env import Route

    doc = Route.preset("thesis-1").to_dict()
    doc["timing_points"] = [[None, 10.0, 20.0, None, None]]
    path = tmp_path / "route.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"timing_points\[0\]\[0\] \(position\)"):
        Route.load(path)
    doc["timing_points"] = [[500.0, None, 20.0, None, None]]
    path.write_text(json.dumps(doc))
    assert Route.load(path).timing_points[0].position == 500.0
