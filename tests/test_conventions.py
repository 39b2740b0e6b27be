"""The objective convention (comfort weight λ, default efficiency map) is data on the vehicle,
and the environment and the expert read the same fields: under the defaults the return of the
exact expert's plan replayed in the environment is minus the plan's exact objective."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import expert
from expert.formulations.exact.cuts import ARRIVAL_TOL
from expert.plan import Plan
from expert.problem import default_comfort, make_problem
from limetime_env import Route, Vehicle
from limetime_env.constants import COMFORT_LAMBDA
from limetime_env.envs import LiMETIMEEnv
from limetime_env.envs.vector import LiMETIMEVectorEnv

TTOBENCH_TRAIN = "ttobench:CH_Stadler_FLIRT_TPF"


def test_each_vehicle_carries_its_objective_convention() -> None:
    thesis = Vehicle.preset("thesis")
    assert (thesis.comfort_weight, thesis.default_map) == (COMFORT_LAMBDA, "thesis-table9")
    for name in ("gpops-virm6", TTOBENCH_TRAIN):
        other = Vehicle.preset(name)
        assert (other.comfort_weight, other.default_map) == (0.0, None), name
    built = Vehicle.from_thesis(
        mass=7e5, rho=1.06, a1=0.02, a2=0.0, u_max=4e5, u_min=-3e5, v_max=50.0, name="x"
    )
    assert built.comfort_weight == COMFORT_LAMBDA  # thesis notation, thesis objective
    assert thesis.replace(name="renamed").comfort_weight == COMFORT_LAMBDA  # not by name


def test_convention_is_validated_and_round_trips_through_the_plan_json() -> None:
    with pytest.raises(ValueError, match="comfort_weight"):
        Vehicle.preset("thesis").replace(comfort_weight=-1.0)
    with pytest.raises(ValueError, match="default_map"):
        Vehicle.preset("thesis").replace(default_map=3)
    plan = expert.solve("thesis-1")
    again = Plan.from_dict(plan.to_dict())
    assert again.vehicle == plan.vehicle
    assert again.vehicle.comfort_weight == COMFORT_LAMBDA
    assert dataclasses.asdict(again.vehicle)["default_map"] == "thesis-table9"


@pytest.mark.parametrize("name", ["thesis", "gpops-virm6", TTOBENCH_TRAIN])
def test_env_and_expert_read_the_same_fields(name: str) -> None:
    vehicle = Vehicle.preset(name)
    route = "thesis-1" if name == "thesis" else "ttobench:00_var_gradient_plus_5"
    env = LiMETIMEEnv(route=route, vehicle=vehicle)
    problem, _ = make_problem(route, vehicle, "auto")
    assert env._comfort_weight == problem.comfort == default_comfort(vehicle)
    assert env.efficiency_map == problem.efficiency_map
    if name == "thesis":
        vec = LiMETIMEVectorEnv(num_envs=2, route=route, vehicle=vehicle)
        assert vec._comfort_weight == problem.comfort
        assert vec.efficiency_map == problem.efficiency_map


def _replay(env: LiMETIMEEnv, forces: np.ndarray) -> tuple[float, dict[str, float], dict]:
    env.reset()
    total, terms, info = 0.0, dict.fromkeys(info_terms(), 0.0), {}
    for u in forces:
        *_, reward, terminated, _, info = env.step(np.array([env.force_to_action(u)]))
        total += reward
        for key, value in info["rewards"].items():
            terms[key] += value
        if terminated:
            break
    return total, terms, info


def info_terms() -> tuple[str, ...]:
    from limetime_env.envs.costs import REWARD_TERMS

    return REWARD_TERMS


CASES = {
    # thesis vehicle (λ = 500, Table 9 map): the first 2 km of thesis route 1
    "thesis": (lambda: _thesis_short(), {}),
    # Davis + power-limited trains (λ = 0, constant efficiencies): a TTOBench track in 4 km
    # intervals (refined by the expert at regime changes)
    "gpops-virm6": (
        lambda: Route.from_ttobench("00_var_gradient_plus_5"),
        {"max_interval_length": 4000.0},
    ),
    TTOBENCH_TRAIN: (
        lambda: Route.from_ttobench("00_var_gradient_plus_5"),
        {"max_interval_length": 4000.0},
    ),
}


def _thesis_short() -> Route:
    r1 = Route.preset("thesis-1")
    return r1.replace(segments=r1.segments[:4], trip_time=160.0)


@pytest.mark.parametrize("name", sorted(CASES))
def test_replayed_exact_plan_returns_minus_its_objective_under_the_defaults(name: str) -> None:
    make_route, options = CASES[name]
    vehicle = Vehicle.preset(name)
    plan = expert.solve(
        make_route(), vehicle, efficiency_map="auto", formulation="exact", deadline="max", **options
    )
    assert plan.comfort_weight == vehicle.comfort_weight
    # The plan keeps the deadline within the exact formulation's arrival tolerance; the
    # environment on that (tolerance-extended) deadline charges no lateness.
    route = plan.route.with_trip_time(plan.route.trip_time + ARRIVAL_TOL)
    env = LiMETIMEEnv(route=route, vehicle=vehicle)  # defaults: map "auto", default weights
    assert env.efficiency_map == plan.efficiency_map
    total, terms, info = _replay(env, plan.forces)
    assert info["arrived"] and not info["stalled"]
    assert terms["lateness"] == terms["overspeed"] == terms["stall"] == terms["overrun"] == 0.0
    assert total == pytest.approx(-plan.objective_MJ, rel=1e-6)
    assert -terms["comfort"] == pytest.approx(plan.comfort_J / 1e6, rel=1e-6, abs=1e-9)
    # On the plan's own deadline the only difference is the lateness within the tolerance.
    env = LiMETIMEEnv(route=plan.route, vehicle=vehicle)
    late_total, late_terms, late_info = _replay(env, plan.forces)
    assert late_info["lateness"] <= ARRIVAL_TOL
    assert late_total - late_terms["lateness"] == pytest.approx(total, rel=1e-12)
