"""Acceleration and deceleration limits and the train length in formulation "exact": the
replay of the plan (the simulator's ``acceleration_violations``, overspeed with the train's
length) is the judge."""

from __future__ import annotations

import json

import pytest

import expert
from limetime_env import Route, Vehicle

LIMIT_TOL = 1e-6  # the simulator's ACCEL_TOL


def solve(route, vehicle, **options):
    plan = expert.solve(route, vehicle, None, formulation="exact", deadline="max", **options)
    return plan, expert.validate(plan).to_dict()


def thesis_limited() -> Vehicle:
    return Vehicle.preset("thesis").replace(max_acceleration=0.1, max_deceleration=0.11)


def test_closed_form_limits_hold_exactly_on_the_replay() -> None:
    route = Route.preset("thesis-1").replace(trip_time=640.0)
    plan, d = solve(route, thesis_limited())
    assert not d["acceleration_violations"]
    # the end-node rows are exact for a closed-form vehicle: the limits are reached
    assert d["max_acceleration_mps2"] == pytest.approx(0.1, abs=1e-6)
    assert d["max_deceleration_mps2"] == pytest.approx(0.11, abs=1e-6)
    assert plan.extra["acceleration_limits"] is True
    # without them the same trip is cheaper and breaks both limits
    free, d_free = solve(route, thesis_limited(), acceleration_limits=False)
    assert free.objective_MJ < plan.objective_MJ
    kinds = {v["kind"] for v in d_free["acceleration_violations"]}
    assert kinds == {"acceleration", "deceleration"}
    assert free.extra["acceleration_limits"] is False


def test_vehicle_without_limits_is_unchanged() -> None:
    route = Route.preset("thesis-2")
    plan, d = solve(route, "thesis")
    off, _ = solve(route, "thesis", acceleration_limits=False)
    assert plan.objective_MJ == off.objective_MJ
    assert plan.extra["acceleration_limits"] is False
    assert not d["acceleration_violation"]


@pytest.mark.slow
def test_power_limited_regeneration_stays_within_the_limits() -> None:
    """gpops-virm6 regenerates under a power limit: the applied braking force, and with it the
    deceleration, peaks at the kink speed inside an interval; bounding the command at the
    nodes bounds it there too."""
    vehicle = Vehicle.preset("gpops-virm6").replace(max_acceleration=0.45, max_deceleration=0.35)
    route = Route.preset("thesis-1").replace(trip_time=500.0)
    route = route.replace(
        segments=tuple(s.__class__(**{**s.__dict__, "speed_limit": 30.0}) for s in route.segments)
    )
    plan, d = solve(route, vehicle)
    assert not d["acceleration_violations"]
    assert d["max_acceleration_mps2"] <= 0.45 + LIMIT_TOL
    assert d["max_deceleration_mps2"] <= 0.35 + LIMIT_TOL
    assert d["exact_arrival_s"] <= 500.05
    _, d_free = solve(route, vehicle, acceleration_limits=False)
    assert d_free["acceleration_violations"]


@pytest.mark.slow
def test_ttobench_flirt_limits_and_length() -> None:
    """FLIRT (1.1 m/s² both ways, 58.6 m): no violation on the replay, the limits of a train
    of its length; without both options the plan breaks the limits."""
    route = "ttobench:00_var_speed_limit_100"
    plan, d = solve(route, "ttobench:CH_Stadler_FLIRT_TPF")
    assert not d["acceleration_violations"] and not d["overspeed"]
    assert d["train_length_m"] == 58.6 and plan.extra["train_length_m"] == 58.6
    assert plan.route.metadata["train_length_m"] == 58.6
    free, d_free = solve(
        route, "ttobench:CH_Stadler_FLIRT_TPF", acceleration_limits=False, train_length=False
    )
    assert d_free["acceleration_violations"]
    assert free.extra["train_length_m"] is None and d_free["train_length_m"] is None


def test_train_length_moves_a_rise_by_the_length() -> None:
    """A rise of the limit takes effect one train length after its change point: the plan's
    route has the train's limits, and the replay checks the same ones."""
    base = Route.preset("thesis-1")
    segs = [
        s.__class__(**{**s.__dict__, "speed_limit": 15.0 if i < 10 else 30.0})
        for i, s in enumerate(base.segments)
    ]
    route = base.replace(segments=tuple(segs), trip_time=620.0)
    vehicle = Vehicle.preset("thesis").replace(length=200.0)
    plan, d = solve(route, vehicle)
    assert plan.route.metadata["train_length_m"] == 200.0
    j = int(plan.route.node_index(5200.0))
    assert plan.route.speed_limits[j - 1] == 15.0 and plan.route.speed_limits[j] == 30.0
    assert not d["overspeed"] and d["train_length_m"] == 200.0
    short, d_short = solve(route, vehicle, train_length=False)
    assert short.route.n == route.n and short.objective_MJ < plan.objective_MJ
    assert d_short["train_length_m"] is None
    with pytest.raises(ValueError, match=r"train_length=True needs a vehicle with a length"):
        solve(route, "thesis", train_length=True)


def test_cli_flags_and_json_keys(capsys) -> None:
    from limetime_env.cli import main

    args = [
        "solve",
        "--route",
        "thesis-1",
        "--formulation",
        "exact",
        "--deadline",
        "max",
        "--vehicle",
        "thesis",
        "--json",
    ]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["max_acceleration_mps2"] > 0 and out["max_deceleration_mps2"] > 0
    assert out["acceleration_violation"] is False and out["stops"] == []
    assert main(args + ["--no-acceleration-limits", "--no-train-length"]) == 0
    assert json.loads(capsys.readouterr().out)["objective_MJ"] == out["objective_MJ"]
