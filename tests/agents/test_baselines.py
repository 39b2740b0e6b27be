"""Baselines: the rule-based driver keeps the deadline; a replayed plan is exact."""

from __future__ import annotations

import numpy as np
import pytest

from agents.baselines import PlanDriver, RuleBasedDriver, tune_rule_based
from agents.envs import EnvConfig
from agents.evaluate import evaluate_policy, run_episode
from agents.forces import braking_curve, end_energy
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.route import Route
from limetime_env.simulator import IntervalStepper, simulate
from limetime_env.vehicle import Vehicle

VEHICLE = Vehicle.preset("thesis")
MAP = EfficiencyMap.preset("thesis-table9")


@pytest.mark.parametrize("name", ["thesis-1", "thesis-4", "thesis-5"])
def test_rule_based_driver_meets_the_deadline(name: str) -> None:
    route = Route.preset(name)
    driver = tune_rule_based(route, VEHICLE, MAP, n_speeds=6, bisection_steps=16)
    config = EnvConfig(name, "thesis", "thesis-table9")
    result = evaluate_policy(driver, config.make(), n_episodes=1).episodes[0]
    assert result.on_time and not result.failed
    assert result.arrival_s <= route.trip_time + 1e-6
    assert result.interventions == 0  # it keeps the limits and stops by itself
    # The environment's numbers are the driver's own exact rollout (up to the float32
    # rounding of the action, ~1e-7 of the force).
    rollout = driver.rollout()
    assert result.energy_MJ == pytest.approx(rollout.energy_J / 1e6, rel=1e-6)
    assert result.arrival_s == pytest.approx(rollout.arrival_s, abs=1e-3)


def test_bisection_finds_the_latest_on_time_coasting_point() -> None:
    route = Route.preset("thesis-1")
    driver = tune_rule_based(route, VEHICLE, None, n_speeds=3, bisection_steps=20)
    late = RuleBasedDriver(route, VEHICLE, driver.cruise_speed, driver.coast_point - 50.0)
    assert driver.rollout().arrival_s <= route.trip_time
    assert late.rollout().arrival_s > route.trip_time  # coasting earlier would be late


def test_impossible_deadline_is_explained() -> None:
    route = Route.preset("thesis-1").with_trip_time(150.0)
    with pytest.raises(ValueError, match="no rule-based driver meets the deadline 150.0 s"):
        tune_rule_based(route, VEHICLE, None, n_speeds=2, bisection_steps=2)


def test_replayed_plan_reproduces_its_exact_energy() -> None:
    route = Route.preset("thesis-2")
    forces = tune_rule_based(route, VEHICLE, None, n_speeds=3, bisection_steps=12).rollout().forces
    forces = forces.copy()
    forces[-1] = 0.0  # coasting into the stop: the env's stop protection brakes (reported)
    config = EnvConfig("thesis-2", "thesis", "thesis-table9")
    result, _ = run_episode(PlanDriver(forces, VEHICLE), config.make())
    sim = simulate(np.asarray(result.forces_N), route, VEHICLE, MAP)
    assert np.allclose(result.forces_N[:-1], forces[:-1], rtol=1e-6, atol=1e-3)
    assert result.interventions == 1 and not result.failed
    assert result.energy_MJ == pytest.approx(sim.total_battery_energy / 1e6, rel=1e-12)
    assert result.arrival_s == pytest.approx(sim.arrival_time, abs=1e-9)


def test_expert_plan_replay_matches_the_simulator() -> None:
    pytest.importorskip("expert.policy")
    from agents.drivers import solve_exact_plan

    route = Route.preset("thesis-1")
    forces = solve_exact_plan(route, VEHICLE, None)
    config = EnvConfig("thesis-1", "thesis", None)
    result, _ = run_episode(PlanDriver(forces, VEHICLE), config.make())
    sim = simulate(forces, route, VEHICLE, None)
    assert result.energy_MJ == pytest.approx(sim.total_battery_energy / 1e6, rel=1e-6)
    assert result.on_time  # float32 actions: the arrival agrees to ~1e-5 s
    assert result.arrival_s == pytest.approx(sim.arrival_time, abs=1e-3)


def test_braking_curve_is_reachable_with_full_braking() -> None:
    route = Route.preset("thesis-3")
    stepper = IntervalStepper(route, VEHICLE, None)
    cap = braking_curve(stepper, 0.0)
    assert cap[-1] == 0.0 and np.all(cap[:-1] <= 0.5 * np.minimum(50.0, 50.0) ** 2)
    for k in range(route.n - 1):
        if cap[k] < 0.5 * 50.0**2:  # the curve binds here: full braking lands at or below
            assert end_energy(stepper, k, cap[k], -VEHICLE.max_regen_force) <= cap[k + 1] + 1e-9
