"""Journeys in formulation "exact": stops at rest, dwell, arrival/departure and passing windows
as constraints (or penalised), checked on the simulator's replay of the plan."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import expert
from expert.errors import InfeasiblePlanError
from expert.formulations.exact.closed_form import solve_thesis_type
from expert.formulations.exact.plan import split_rest_intervals
from limetime_env import Route, Vehicle
from limetime_env.constants import MJ
from limetime_env.route import Stop, TimingPoint

TOL = 0.05  # the plan arrival tolerance (PLAN_ARRIVAL_TOL_S)


def toy(stop: Stop | None = None, point: TimingPoint | None = None, trip: float = 720.0) -> Route:
    """Thesis route 1 (10 km, 20 × 500 m) with one stop at 5 km and one passing window at
    2.5 km."""
    stop = stop or Stop(5000.0, min_dwell=30.0, arrival_latest=340.0, departure_earliest=360.0)
    point = point or TimingPoint(2500.0, latest=150.0)
    return Route.preset("thesis-1").replace(stops=(stop,), timing_points=(point,), trip_time=trip)


def solve(route: Route, **options):
    plan = expert.solve(route, "thesis", None, formulation="exact", deadline="max", **options)
    return plan, expert.validate(plan)


def test_stop_dwell_and_windows_hold_on_the_replay() -> None:
    plan, check = solve(toy())
    traj = check.trajectory
    (visit,) = traj.stops
    assert visit.stopped and visit.arrival_speed == 0.0
    assert plan.E[10] == 0.0  # the stop's node is at rest in the plan too
    assert visit.arrival <= 340.0 + TOL
    assert visit.dwell >= 30.0 - 1e-9
    assert visit.departure >= 360.0 - 1e-9
    # the simulator's dwell rule: leave after the minimum dwell or when the window opens
    assert visit.departure == pytest.approx(max(visit.arrival + 30.0, 360.0))
    (tp,) = traj.timing_points
    assert tp.time <= 150.0 + TOL
    assert traj.arrival_time <= 720.0 + TOL
    assert check.on_time
    bounds = plan.extra["window_bounds"]
    assert {b["label"] for b in bounds} == {
        "timing point 2500 m",
        "arrival at stop 5000 m",
        "departure from stop 5000 m",
    }
    assert max(b["violation_s"] for b in bounds) <= TOL
    assert plan.extra["windows"] == "hard"
    # a binding window costs energy against the same trip without it
    free = solve(toy(point=TimingPoint(2500.0)))[0]
    assert free.objective_MJ < plan.objective_MJ


def test_earliest_windows_are_met_by_the_replay_not_by_slack() -> None:
    # the energy optimum would pass 2.5 km and arrive at the stop earlier than allowed
    route = toy(
        Stop(5000.0, min_dwell=20.0, arrival_earliest=330.0, arrival_latest=345.0),
        TimingPoint(2500.0, earliest=170.0, latest=180.0),
        trip=700.0,
    )
    plan, check = solve(route)
    traj = check.trajectory
    assert 170.0 - TOL <= traj.timing_points[0].time <= 180.0 + TOL
    assert 330.0 - TOL <= traj.stops[0].arrival <= 345.0 + TOL
    assert traj.stops[0].dwell == pytest.approx(20.0)
    assert traj.arrival_time <= 700.0 + TOL


def test_equal_deadline_with_a_stop_counts_the_dwell() -> None:
    plan, check = expert.solve(toy(), "thesis", None, formulation="exact", deadline="equal"), None
    check = expert.validate(plan)
    assert abs(check.trajectory.arrival_time - 720.0) <= TOL
    assert check.trajectory.stops[0].dwell >= 30.0


def test_windows_that_cannot_be_met_are_refused_with_the_reason() -> None:
    route = toy(point=TimingPoint(2500.0, latest=60.0))
    with pytest.raises(InfeasiblePlanError) as err:
        solve(route)
    text = str(err.value)
    assert "cannot all be met" in text and "timing point 2500 m (latest 60 s)" in text
    assert "minimum running time between them is 99.0 s" in text and "--windows soft" in text
    assert "\n" not in text


def test_soft_windows_report_the_violation_per_point() -> None:
    route = toy(point=TimingPoint(2500.0, latest=60.0))
    plan, check = solve(route, windows="soft")
    tp = check.trajectory.timing_points[0]
    assert tp.violation > 30.0  # it cannot be reached before 99 s
    (bound,) = [b for b in plan.extra["window_bounds"] if b["label"].startswith("timing")]
    assert bound["violation_s"] == pytest.approx(tp.violation)
    # the penalty is the weight (MJ/s) times the model's violation, and not in the energy
    assert plan.extra["window_penalty_MJ"] == pytest.approx(10.0 * tp.violation, rel=1e-3)
    assert plan.energy_MJ == pytest.approx(check.exact_energy / MJ)
    # the other windows still hold
    assert check.trajectory.stops[0].arrival <= 340.0 + TOL
    assert check.trajectory.arrival_time <= 720.0 + TOL


def test_bad_window_option_names_the_value() -> None:
    with pytest.raises(ValueError, match=r"windows must be one of hard, soft, got 'loose'"):
        solve(toy(), windows="loose")


def test_a_leg_of_one_interval_between_rests_is_split() -> None:
    route = toy(Stop(500.0, min_dwell=10.0), TimingPoint(2500.0))
    split = split_rest_intervals(route)
    assert split.n == route.n + 1 and split.stop_nodes == (2,)
    plan, check = solve(route)
    assert check.trajectory.stops[0].stopped and check.on_time


def test_route_without_a_journey_is_unchanged() -> None:
    """The objective of thesis route 1 without windows, to the printed digits of the
    benchmark before journeys existed (benchmarks/bench_exact.py: obj 304.84 MJ, energy
    215.75 MJ)."""
    res = solve_thesis_type(Route.preset("thesis-1"), Vehicle.preset("thesis"), threads=1)
    assert f"{res.solution.objective / MJ:.2f}" == "304.84"
    assert f"{res.energy / MJ:.2f}" == "215.75"


def test_journey_refusal_on_ch_stgallen_wil() -> None:
    with pytest.raises(InfeasiblePlanError, match=r"timing point 20000 m \(earliest 1200 s\)"):
        expert.solve(
            "ttobench:CH_StGallen_Wil_Journey_01",
            "ttobench:NL_Intercity_VIRM6",
            None,
            formulation="exact",
            deadline="max",
        )


@pytest.mark.slow
def test_ch_stgallen_wil_soft_windows() -> None:
    plan = expert.solve(
        "ttobench:CH_StGallen_Wil_Journey_01",
        "ttobench:NL_Intercity_VIRM6",
        None,
        formulation="exact",
        deadline="max",
        v0=1.0,
        v_end=1.0,
        windows="soft",
    )
    d = expert.validate(plan).to_dict()
    (stop,) = d["stops"]
    assert stop["stopped"] and stop["arrival_violation_s"] <= TOL
    late = {tp["position_m"]: tp["violation_s"] for tp in d["timing_points"]}
    # 20 km → end needs 357.1 s at least, the windows allow 250: the plan passes 20 km early
    assert late[20000.0] > 100.0
    assert late[12500.0] <= TOL and late[29556.1] <= TOL
    assert not d["acceleration_violations"]


def test_solve_json_reports_stops_and_timing_points(tmp_path, capsys) -> None:
    from limetime_env.cli import main

    path = tmp_path / "toy.json"
    toy().save(path)
    rc = main(
        ["solve", "--route", str(path), "--formulation", "exact", "--deadline", "max", "--json"]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    (stop,) = out["stops"]
    assert {"position_m", "arrival_s", "departure_s", "dwell_s"} <= set(stop)
    assert stop["dwell_s"] == pytest.approx(stop["departure_s"] - stop["arrival_s"])
    (tp,) = out["timing_points"]
    assert {"position_m", "time_s", "earliest_s", "latest_s", "violation_s"} <= set(tp)
    assert tp["latest_s"] == 150.0 and tp["violation_s"] <= TOL
    assert out["windows"] == "hard"
    assert math.isfinite(out["max_acceleration_mps2"])


def test_validate_reports_a_plan_that_does_not_stop() -> None:
    """``validate`` replays any force profile: a plan that ignores the stop is reported."""
    flat = expert.solve(Route.preset("thesis-1"), "thesis", None, formulation="literature")
    route = toy()
    moved = flat.__class__(**{**flat.__dict__, "route": route})
    check = expert.validate(moved)
    d = check.to_dict()
    assert d["stops"][0]["stopped"] is False and d["stops"][0]["arrival_speed_mps"] > 1.0
    assert any(line.startswith("stop 5000 m: NOT STOPPED") for line in check.journey_lines())
    assert np.isfinite(d["timing_points"][0]["time_s"])
