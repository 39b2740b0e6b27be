"""General vehicles (Davis r1, power envelope): replay feasibility and GPOPS-II parity."""

from __future__ import annotations

import numpy as np
import pytest

from expert.exact_general import envelope_violation, solve_general, solve_general_refined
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
