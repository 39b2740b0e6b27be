"""General vehicles (Davis r1, power envelope): replay feasibility and GPOPS-II parity."""

from __future__ import annotations

import numpy as np
import pytest

from expert.formulations.exact.general import (
    envelope_violation,
    solve_general,
    solve_general_refined,
)
from limetime_env import Route, Segment, Vehicle
from limetime_env.constants import KWH
from limetime_env.simulator import simulate

VIRM = Vehicle.preset("gpops-virm6")


def test_general_vehicle_plan_is_feasible_in_the_simulator() -> None:
    segs = (Segment(500.0, gradient=0.002, speed_limit=30.0),) * 6 + (
        Segment(500.0, gradient=-0.003, speed_limit=25.0),
    ) * 6
    route = Route(name="hilly", segments=segs, trip_time=400.0, v_start=1.0, v_end=1.0)
    res = solve_general(route, VIRM, comfort=0.0)
    traj = simulate(res.solution.u, route, VIRM)
    assert not traj.stalled and not traj.overspeed
    assert traj.arrival_time <= 400.0 + 0.05
    assert envelope_violation(traj, VIRM) <= 1e-6
    assert res.energy == pytest.approx(traj.total_battery_energy, rel=1e-12)
    assert np.max(np.abs(traj.E - res.solution.E)) <= 1e-3


def test_parity_with_gpops2() -> None:
    route = Route.from_ttobench("00_var_speed_limit_100", trip_time=1541, v_start=1, v_end=1)
    res = solve_general_refined(route, VIRM, comfort=0.0)
    traj = simulate(res.solution.u, res.route, VIRM, e0=0.5)
    assert abs(traj.arrival_time - 1541.0) <= 0.5
    assert traj.total_battery_energy / KWH <= 442.3
    assert envelope_violation(traj, VIRM) <= 1e-6 and not traj.overspeed


@pytest.mark.slow
@pytest.mark.parametrize("train", ["NL_Intercity_VIRM6", "CH_Stadler_FLIRT_TPF"])
def test_every_ttobench_track_is_solved_feasibly(train: str) -> None:
    from limetime_env.min_time import minimum_running_time
    from limetime_env.ttobench import sources

    veh = Vehicle.preset(f"ttobench:{train}")
    for track in sources.list_shipped()["tracks"]:
        route = Route.from_ttobench(track)
        route = route.with_trip_time(round(1.15 * minimum_running_time(route, veh), 1))
        res = solve_general_refined(route, veh, comfort=0.0)
        traj = simulate(res.solution.u, res.route, veh)
        assert traj.arrival_time <= route.trip_time + 0.05, track
        assert not traj.overspeed and not traj.stalled, track
        assert envelope_violation(traj, veh) <= 1e-6, track


def test_solve_api_parity_with_comfort_zero() -> None:
    import expert

    plan = expert.solve(
        "ttobench:00_var_speed_limit_100",
        "gpops-virm6",
        formulation="exact",
        trip_time=1541,
        v0=1,
        v_end=1,
        comfort=0.0,
        deadline="max",
    )
    assert plan.energy_J / KWH <= 442.3
    assert abs(plan.extra["exact_arrival_s"] - 1541.0) <= 0.5
