"""formulation="exact": toy optimum, replays in the simulator, map discrepancy, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from expert.formulations.exact.closed_form import solve_closed_form, solve_thesis_type
from expert.formulations.exact.cuts import InfeasibleError
from limetime_env import EfficiencyMap, Route, Segment, Vehicle
from limetime_env.simulator import simulate

THESIS = Vehicle.preset("thesis")


def test_toy_instance_hand_computed_optimum() -> None:
    """No resistance (η = 0), two intervals of L, standstill at both ends, λ = 0, regen 0.5.

    E is affine in s, so T(0, E1) = T(E1, 0) = 2L/√(2E1); the deadline binds:
    √(2E1) = 4L/T. Energy mρE1 (traction) − 0.5 mρE1 (regen) = 0.5 mρ E1.
    """
    veh = Vehicle(
        name="toy",
        mass=1000.0,
        rho=1.0,
        r0=0.0,
        r1=0.0,
        r2=0.0,
        max_traction_force=1e5,
        max_regen_force=1e5,
        max_friction_brake_force=0.0,
        max_speed=100.0,
        regen_efficiency=0.5,
    )
    L, T = 1000.0, 100.0
    route = Route(name="toy", segments=(Segment(L, speed_limit=100.0),) * 2, trip_time=T)
    res = solve_closed_form(route, veh, comfort=0.0, arrival_tol=1e-4)
    E1 = 0.5 * (4 * L / T) ** 2
    assert res.solution.E[1] == pytest.approx(E1, rel=1e-4)
    assert res.energy == pytest.approx(0.5 * 1000.0 * E1, rel=1e-4)
    assert res.trajectory.arrival_time == pytest.approx(T, abs=1e-4)


@pytest.mark.parametrize("index", range(1, 7))
def test_thesis_plans_replay_on_time_and_within_limits(index: int) -> None:
    route = Route.preset(f"thesis-{index}")
    res = solve_closed_form(route, THESIS)
    traj = simulate(res.solution.u, route, THESIS)  # independent replay
    assert not traj.stalled and not traj.overspeed
    assert traj.arrival_time <= route.trip_time + 0.05
    assert traj.arrival_time >= route.trip_time - 0.05  # the deadline binds
    assert traj.total_battery_energy == pytest.approx(res.model_energy, rel=1e-9)
    assert res.solve_seconds < 1.0
    u = res.solution.u
    assert (u <= THESIS.u_max + 1e-6).all() and (u >= THESIS.u_min - 1e-6).all()
    # residual check of the comfort term with independent code
    assert res.solution.comfort == pytest.approx(500 * np.abs(np.diff(u)).sum(), rel=1e-6)


def test_exact_beats_what_the_pwa_plan_needs() -> None:
    """The exact plan is feasible; its objective is above the literature's 266.79 MJ, whose
    plan arrives late under the exact dynamics (SPEC §7)."""
    res = solve_closed_form(Route.preset("thesis-1"), THESIS)
    assert res.solution.objective / 1e6 > 266.79


def test_infeasible_deadline_names_the_minimum_running_time() -> None:
    route = Route.preset("thesis-1").with_trip_time(200.0)
    with pytest.raises(InfeasibleError, match=r"minimum running time \d+\.\d s"):
        solve_closed_form(route, THESIS)


def test_equal_deadline_arrives_on_time_when_max_would_be_early() -> None:
    # a downhill route where the train could coast in early
    seg = Segment(500.0, gradient=-0.004, speed_limit=50.0)
    route = Route(name="downhill", segments=(seg,) * 10, trip_time=600.0)
    res = solve_closed_form(route, THESIS, deadline="equal")
    assert abs(res.trajectory.arrival_time - 600.0) <= 0.05


def test_map_energy_discrepancy_below_half_percent() -> None:
    emap = EfficiencyMap.preset("thesis-table9")
    route = Route.preset("thesis-4")
    res = solve_thesis_type(route, THESIS, emap)
    traj = simulate(res.solution.u, res.route, THESIS, emap)
    assert abs(traj.total_battery_energy - res.model_energy) <= 0.005 * traj.total_battery_energy
    assert traj.arrival_time <= route.trip_time + 0.05
    assert not traj.overspeed and not traj.stalled


def test_registered_and_plan_round_trip(tmp_path) -> None:
    import expert

    plan = expert.solve("thesis-1", formulation="exact", deadline="max")
    assert plan.formulation == "exact"
    assert abs(plan.extra["exact_arrival_s"] - 600.0) <= 0.05
    path = tmp_path / "plan.json"
    plan.save(path)
    again = expert.Plan.load(path)
    np.testing.assert_allclose(again.forces, plan.forces)
    assert math.isclose(again.energy_J, plan.energy_J)


@pytest.mark.slow
@pytest.mark.parametrize("index", range(1, 7))
def test_all_map_routes_discrepancy_and_replay(index: int) -> None:
    emap = EfficiencyMap.preset("thesis-table9")
    route = Route.preset(f"thesis-{index}")
    res = solve_thesis_type(route, THESIS, emap)
    traj = simulate(res.solution.u, res.route, THESIS, emap)
    assert abs(traj.total_battery_energy - res.model_energy) <= 0.005 * traj.total_battery_energy
    assert abs(traj.arrival_time - route.trip_time) <= 0.05
    assert not traj.overspeed and not traj.stalled
    assert res.notes["bound_gap"] <= 1e-3


def test_bundle_cuts_are_lower_bounds_and_fixed_nodes_stay_put() -> None:
    """Tangent bundles (warm starts) lie below the exact time everywhere; a fixed standstill
    node replayed as 1e-9 still gives the 1-D standstill tangent (no 1e7 slope on E_N)."""
    from expert.formulations.exact.closed_form import exact_data
    from expert.formulations.exact.cuts import bundle_cuts

    route = Route.preset("thesis-6")
    data = exact_data(route, THESIS, comfort=500.0, deadline="max")
    rng = np.random.default_rng(5)
    E = rng.uniform(50.0, 900.0, route.n + 1)
    E[0], E[-1] = 0.0, 1e-9
    cuts = bundle_cuts(data, E, (0.8, 0.96, 1.04, 1.25))
    last = [c for c in cuts if c.interval == route.n - 1]
    assert last and all(c.g1 == 0.0 and c.standstill == "end" for c in last)
    assert len({(c.g0, c.g1, c.c) for c in last}) == len(last)  # no duplicates
    for c in cuts:
        i = c.interval
        for _ in range(5):
            e0 = 0.0 if i == 0 else rng.uniform(1.0, 1200.0)
            e1 = 0.0 if i == route.n - 1 else rng.uniform(1.0, 1200.0)
            assert c.value(e0, e1) <= data.shapes[i].time(e0, e1) + 1e-9
