"""Error paths: infeasible deadlines, unknown names, limited solves never shown as optimal."""

from __future__ import annotations

import dataclasses

import pytest

from expert import FORMULATIONS, InfeasiblePlanError, NoSolutionError, solve

ROUTE1_MIN_TIME = 313.84
"""Minimum running time of thesis-1 under Tables 7/8 [s] (min-time solve, full traction)."""


def test_deadline_below_minimum_running_time() -> None:
    with pytest.raises(InfeasiblePlanError, match=r"below the minimum running time 313\.84 s") as e:
        solve("thesis-1", trip_time=300.0)
    assert e.value.min_time == pytest.approx(ROUTE1_MIN_TIME, abs=0.01)
    assert isinstance(e.value, ValueError)


def test_infeasible_map_formulation_reports_the_same_minimum() -> None:
    with pytest.raises(InfeasiblePlanError, match=r"313\.84 s"):
        solve("thesis-1", efficiency_map="thesis-table9", formulation="limetime", trip_time=300)


def test_equal_deadline_beyond_pwa_maximum() -> None:
    with pytest.raises(InfeasiblePlanError, match="deadline='max'") as e:
        solve("thesis-1", trip_time=2000.0, deadline="equal")
    assert e.value.max_time == pytest.approx(1492.0, abs=0.01)
    # beyond that time the "max" optimum stands still (E = 0 at every node): never a plan
    with pytest.raises(InfeasiblePlanError, match="stands still"):
        solve("thesis-1", trip_time=2000.0, deadline="max")


def test_infeasible_without_deadline_names_the_conflict(toy) -> None:
    """Entering at 50 m/s and stopping within 1 km needs 1.25 MJ/t·… more braking than toy has."""
    from limetime_env import Route, Segment

    route = Route("stop", (Segment(100.0, speed_limit=50.0),), trip_time=10.0, v_start=50.0)
    with pytest.raises(InfeasiblePlanError, match="no feasible trajectory even without a dead"):
        solve(route, toy)


def test_unknown_formulation_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="valid formulations: .*limetime-literal.*literature"):
        solve("thesis-1", formulation="lp")
    assert {"literature", "limetime-literal", "limetime"} <= set(FORMULATIONS)


def test_unknown_option_lists_valid_options() -> None:
    with pytest.raises(ValueError, match=r"unknown solve options \['speed'\]; valid options"):
        solve("thesis-1", speed=3)


def test_map_formulation_needs_a_map() -> None:
    with pytest.raises(ValueError, match="needs an efficiency map"):
        solve("thesis-1", formulation="limetime")


def test_time_limited_solve_is_not_optimal() -> None:
    """The warm start (the literature plan) guarantees an incumbent even at tiny limits."""
    try:
        plan = solve(
            "thesis-3",
            efficiency_map="thesis-table9",
            formulation="limetime",
            time_limit=0.05,
            threads=1,
        )
    except NoSolutionError:  # a very slow machine may not finish the warm start in 0.05 s
        pytest.skip("no incumbent within 0.05 s on this machine")
    assert plan.status == "time limit" and not plan.optimal
    assert "NOT PROVEN OPTIMAL" in plan.summary()


def test_gap_limited_solve_is_not_optimal() -> None:
    plan = solve(
        "thesis-2",
        efficiency_map="thesis-table9",
        formulation="limetime",
        mip_rel_gap=0.5,
        warm_start=False,
    )
    if plan.mip_gap is not None and plan.mip_gap <= 1e-4:
        pytest.skip("HiGHS proved optimality before stopping at the 50 % gap")
    assert plan.status == "gap limit" and not plan.optimal


def test_plan_refuses_optimal_with_other_status() -> None:
    plan = solve("thesis-1")
    with pytest.raises(ValueError, match="optimal is True but status"):
        dataclasses.replace(plan, status="time limit")
