"""ExpertPolicy: closed loop reproduces the open-loop plan; re-solve speed; SB3 interface."""

from __future__ import annotations

import numpy as np
import pytest

from expert.formulations.exact.closed_form import solve_closed_form
from expert.policy import ExpertPolicy, rollout
from limetime_env import Route, Vehicle

THESIS = Vehicle.preset("thesis")


@pytest.fixture(scope="module")
def plan_and_policy():
    route = Route.preset("thesis-2")
    return solve_closed_form(route, THESIS), ExpertPolicy(route)


def test_mid_route_resolve_has_the_plans_remaining_cost(plan_and_policy) -> None:
    """Bellman: from the plan's own state the remaining optimum costs what the plan's tail
    costs (route 2's optimum is not unique in the forces, so compare costs)."""
    res, policy = plan_and_policy
    traj, u = res.trajectory, res.solution.u
    for k in (5, 10, 15):
        d = policy.solve_from(k, traj.v[k], traj.t[k], u[k - 1])
        tail = traj.battery_energy[k:].sum() + 500 * np.abs(np.diff(u[k - 1 :])).sum()
        assert d.objective == pytest.approx(tail, rel=2e-3)


def test_mid_route_resolve_reproduces_remaining_actions() -> None:
    """On route 4 (hilly: a unique optimum) the forces themselves are reproduced."""
    route = Route.preset("thesis-4")
    res, policy = solve_closed_form(route, THESIS), ExpertPolicy(route)
    traj = res.trajectory
    for k in (5, 10, 15):
        d = policy.solve_from(k, traj.v[k], traj.t[k], res.solution.u[k - 1])
        np.testing.assert_allclose(d.forces, res.solution.u[k:], atol=0.01 * THESIS.u_max)
        assert d.feasible and d.arrival <= route.trip_time + 0.05
        expect = policy.force_to_action(res.solution.u[k], traj.v[k])
        assert d.action == pytest.approx(np.clip(expect, -1, 1), abs=0.01)


def test_closed_loop_rollout_and_speed(plan_and_policy) -> None:
    res, policy = plan_and_policy
    out = rollout(policy)
    assert out["arrival"] <= 600.05
    assert out["battery_energy"] == pytest.approx(res.energy, rel=2e-3)
    out = rollout(policy)  # warm: models and cuts reused
    assert np.median(out["solve_seconds"]) <= 0.05


def test_predict_decodes_observation(plan_and_policy) -> None:
    res, policy = plan_and_policy
    traj = res.trajectory
    k = 7
    obs = np.zeros(22, dtype=np.float32)
    obs[0] = traj.v[k] / THESIS.max_speed
    obs[1] = traj.t[k] / 600.0
    obs[3] = (
        res.solution.u[k - 1] / THESIS.u_max
        if res.solution.u[k - 1] >= 0
        else (res.solution.u[k - 1] / THESIS.max_brake_force)
    )
    obs[4] = res.route.positions[k] / res.route.length
    action, state = policy.predict(obs)
    assert action.shape == (1,) and state is None
    exact = policy.predict_from_info(
        {"interval": k, "E": traj.E[k], "t": traj.t[k], "u": res.solution.u[k - 1]}
    )
    assert action[0] == pytest.approx(exact[0], abs=0.02)
    batch, _ = policy.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1)


def test_general_vehicle_closed_loop_keeps_deadline_and_envelope() -> None:
    from limetime_env import Segment

    veh = Vehicle.preset("gpops-virm6")
    segs = (Segment(500.0, gradient=0.002, speed_limit=30.0),) * 6 + (
        Segment(500.0, gradient=-0.003, speed_limit=25.0),
    ) * 6
    route = Route(name="hilly", segments=segs, trip_time=400.0, v_start=1.0, v_end=1.0)
    policy = ExpertPolicy(route, veh, comfort=0.0)
    out = rollout(policy)
    assert out["arrival"] <= 400.0 + 0.1
    assert out["battery_energy"] == pytest.approx(policy.open_loop.energy, rel=5e-3)
    from expert.formulations.exact.general import envelope_violation
    from limetime_env.simulator import simulate

    traj = simulate(out["forces"], route, veh)
    assert not traj.stalled and not traj.overspeed
    assert envelope_violation(traj, veh) <= 1e-6


def test_policy_rejects_map_for_general_vehicle() -> None:
    with pytest.raises(ValueError, match="constant efficiencies"):
        ExpertPolicy("thesis-1", "gpops-virm6", "thesis-table9")


def test_env_closed_loop_return_is_minus_the_plan_objective() -> None:
    env_mod = pytest.importorskip("limetime_env.envs.limetime_env")
    env = env_mod.LiMETIMEEnv(route="thesis-2", efficiency_map=None)
    policy = ExpertPolicy("thesis-2")
    plan = solve_closed_form(Route.preset("thesis-2"), THESIS)
    for use_obs in (False, True):
        obs, info = env.reset(seed=0)
        total, done = 0.0, False
        while not done:
            if use_obs:
                action, _ = policy.predict(obs)
            else:
                action = policy.predict_from_info(info)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            done = terminated or truncated
        assert info["arrived"] and info["lateness"] <= 0.05
        assert -total == pytest.approx(plan.solution.objective / 1e6, rel=1e-3)


@pytest.mark.slow
def test_policy_with_map_from_mid_route() -> None:
    from limetime_env import EfficiencyMap

    emap = EfficiencyMap.preset("thesis-table9")
    route = Route.preset("thesis-5")
    plan = solve_closed_form(route, THESIS, emap)
    policy = ExpertPolicy(route, THESIS, emap)
    traj, u = plan.trajectory, plan.solution.u
    d = policy.solve_from(10, traj.v[10], traj.t[10], u[9])
    tail = plan.model_energy - plan.solution.battery[:10].sum()
    tail += 500 * np.abs(np.diff(u[9:])).sum()
    assert d.objective == pytest.approx(tail, rel=2e-3)
