"""The return of an episode that replays a plan equals minus the plan's objective (energy +
comfort, MJ) as the exact simulator scores it, plus penalties."""

from __future__ import annotations

import numpy as np
import pytest

from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env.constants import COMFORT_LAMBDA
from limetime_env.envs import LiMETIMEEnv, costs, rules
from limetime_env.simulator import IntervalStepper, simulate

THESIS = Vehicle.preset("thesis")
TABLE9 = EfficiencyMap.preset("thesis-table9")


def stopping_plan(route: Route, head: list[float], efficiency_map=None) -> np.ndarray:
    """Forces ``head`` for the first intervals, then the exact force that stops at the end."""
    stepper = IntervalStepper(route, THESIS, efficiency_map)
    E = 0.0
    for i, u in enumerate(head):
        E = stepper.step(i, E, u).E1
    last = route.n - 1
    u_stop = rules.closed_form_force(
        E, 0.0, stepper.c0[last], stepper.c2[last], stepper.m_rho, stepper.lengths[last]
    )
    return np.array([*head, u_stop])


def replay(env: LiMETIMEEnv, forces: np.ndarray, **options) -> tuple[float, list[dict]]:
    env.reset(options=options or None)
    total, infos = 0.0, []
    for u in forces:
        *_, reward, terminated, _, info = env.step(np.array([env.force_to_action(u)]))
        total += reward
        infos.append(info)
        if terminated:
            break
    return total, infos


def objective_mj(traj, forces: np.ndarray, previous_force: float | None = None) -> float:
    comfort = np.abs(np.diff(forces)).sum()
    if previous_force is not None:
        comfort += abs(forces[0] - previous_force)
    return (traj.total_battery_energy + COMFORT_LAMBDA * comfort) / 1e6


PLANS = {
    "thesis-1": [4e5, 2.2e5] + [2.0e4] * 8 + [0.0] * 4 + [-5e4, 1e4, 0.0, -2e4, 0.0],
    "thesis-2": [
        4e5,
        3.5e5,
        1.2e5,
        *[6e4] * 5,
        *[1e4] * 4,
        -1e4,
        -1e4,
        -6e4,
        -6e4,
        -1e5,
        0.0,
        -1e5,
    ],
}


@pytest.mark.parametrize("route_name", sorted(PLANS))
@pytest.mark.parametrize("with_map", [True, False])
def test_return_of_a_replayed_plan_is_minus_its_objective(route_name, with_map):
    emap = TABLE9 if with_map else None
    route = Route.preset(route_name)
    forces = stopping_plan(route, PLANS[route_name], emap)
    traj = simulate(forces, route, THESIS, emap)
    assert not traj.stalled and not traj.overspeed and traj.arrival_time <= route.trip_time
    assert abs(traj.v[-1]) < 1e-4 and -3e5 <= forces[-1] < 0.0
    env = LiMETIMEEnv(route=route, efficiency_map=emap)
    total, infos = replay(env, forces)
    assert len(infos) == route.n and infos[-1]["arrived"]
    assert all(x["intervention_kind"] == "" for x in infos)
    assert total == pytest.approx(-objective_mj(traj, forces), rel=1e-12)
    assert infos[-1]["battery_energy"] == pytest.approx(traj.total_battery_energy, rel=1e-12)
    assert infos[-1]["wheel_energy"] == pytest.approx(traj.total_wheel_energy, rel=1e-12)
    # Arriving at standstill, the time is sensitive to the last ulp of the force
    # (dt/dE1 ~ 1/sqrt(E1)): a 1e-13 J/kg end energy moves it by ~1e-6 s.
    assert infos[-1]["arrival_time"] == pytest.approx(traj.arrival_time, rel=1e-12, abs=1e-5)
    for i, info in enumerate(infos):
        assert info["v"] == pytest.approx(traj.v[i + 1], rel=1e-12, abs=1e-6)
        assert info["t"] == pytest.approx(traj.t[i + 1], rel=1e-12, abs=1e-5)
        assert info["u"] == pytest.approx(forces[i], rel=1e-12)
        assert info["rpm"] == pytest.approx(tuple(traj.rpm_range[i]), rel=1e-12, abs=1e-3)
        assert info["torque"] == pytest.approx(tuple(traj.torque_range[i]), rel=1e-12)
        eff = traj.efficiency[i]
        if np.isnan(eff):
            assert info["efficiency"] is None
        else:
            assert info["efficiency"] == pytest.approx(eff, rel=1e-12)


def test_first_step_comfort_uses_the_previous_force_option():
    route = Route.preset("thesis-1")
    forces = stopping_plan(route, PLANS["thesis-1"], TABLE9)
    traj = simulate(forces, route, THESIS, TABLE9)
    env = LiMETIMEEnv(route=route)
    total, infos = replay(env, forces, previous_force=-1e5)
    assert infos[0]["costs"]["comfort"] == pytest.approx(500.0 * 5e5 / 1e6)
    assert total == pytest.approx(-objective_mj(traj, forces, previous_force=-1e5), rel=1e-12)


def test_lateness_penalty_adds_to_the_objective():
    route = Route.preset("thesis-1")
    forces = stopping_plan(route, PLANS["thesis-1"], TABLE9)
    traj = simulate(forces, route, THESIS, TABLE9)
    late_route = route.with_trip_time(traj.arrival_time - 20.0)
    env = LiMETIMEEnv(route=late_route, reward_weights={"lateness": 2.5})
    total, infos = replay(env, forces)
    assert infos[-1]["lateness"] == pytest.approx(20.0, abs=1e-5)
    expected = -objective_mj(traj, forces) - 2.5 * infos[-1]["lateness"]
    assert total == pytest.approx(expected, rel=1e-12)


def test_rewards_are_the_weighted_costs_and_sum_to_the_reward():
    weights = {"energy": 2.0, "comfort": 0.5, "intervention": 3.0}
    env = LiMETIMEEnv(route="thesis-1", reward_weights=weights)
    env.reset()
    full = costs.reward_weights(weights)
    for a in (1.0, 0.2, -0.1, 0.0):
        _, reward, *_, info = env.step(np.array([a], dtype=np.float32))
        assert set(info["rewards"]) == set(costs.REWARD_TERMS) == set(info["costs"])
        assert reward == pytest.approx(sum(info["rewards"].values()), rel=1e-15, abs=1e-12)
        for k, c in info["costs"].items():
            assert info["rewards"][k] == pytest.approx(-full[k] * c)
    assert info["costs"]["comfort"] == pytest.approx(500.0 * abs(info["u"] + 0.1 * 3e5) / 1e6)


def test_zero_weights_disable_terms():
    env = LiMETIMEEnv(route="thesis-1", reward_weights=dict.fromkeys(costs.REWARD_TERMS, 0.0))
    env.reset()
    _, reward, *_, info = env.step(np.array([-1.0]))
    assert info["stalled"] and reward == 0.0
