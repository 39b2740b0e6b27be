"""An efficiency map with a power-limited vehicle in formulation 'exact' (sequential
linearisation with map cells, expert.formulations.exact.general)."""

from __future__ import annotations

import numpy as np
import pytest

from expert.formulations.exact.closed_form import replay
from expert.formulations.exact.general import envelope_violation, solve_general
from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env.simulator import IntervalStepper

pytestmark = pytest.mark.slow


def test_gpops_virm6_with_table9_map_beats_the_no_map_plan_priced_with_the_map():
    route = Route.preset("thesis-1")
    veh = Vehicle.preset("gpops-virm6")
    emap = EfficiencyMap.preset("thesis-table9")
    base = solve_general(route, veh, comfort=0.0, deadline="max")
    baseline = replay(IntervalStepper(route, veh, emap), base.solution.u, 0.0)
    res = solve_general(route, veh, efficiency_map=emap, comfort=0.0, deadline="max")
    traj = res.trajectory
    assert not traj.stalled and not traj.overspeed
    assert traj.arrival_time <= route.trip_time + 0.05  # on time under the true dynamics
    assert envelope_violation(traj, veh) <= 1e-6  # the power envelope holds on the replay
    assert res.solution.cells is not None  # the map's cells were in the model
    assert res.discrepancy < 0.02  # model vs simulator battery energy, reported and small
    assert res.notes["energy_discrepancy"] == pytest.approx(res.discrepancy)
    assert res.energy < baseline.total_battery_energy  # better than the simple baseline
    assert np.isfinite(res.energy)
