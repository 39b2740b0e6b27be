"""Integration of the thesis expert and the exact-time expert: package API, the vehicle's
default comfort weight, the PWA range check (thesis formulations only) and the exact table of
``limetime reproduce``."""

from __future__ import annotations

import dataclasses
import json

import pytest

import expert
from expert import solve
from expert.problem import THESIS_COMFORT, default_comfort, make_problem
from expert.report import reproduce
from limetime_env import Route, Vehicle
from limetime_env.cli import main

PARITY = [
    "solve",
    "--route",
    "ttobench:00_var_speed_limit_100",
    "--vehicle",
    "gpops-virm6",
    "--trip-time",
    "1541",
    "--v0",
    "1",
    "--v-end",
    "1",
    "--formulation",
    "exact",
    "--json",
]
"""Issue 5's TTOBench parity command (SPEC §7: GPOPS-II 440.14 kWh, target ≤ 442.3 kWh)."""

KWH = 3.6e6
"""Joules per kWh."""


def test_expert_policy_is_exported() -> None:
    from expert.policy import ExpertPolicy

    assert expert.ExpertPolicy is ExpertPolicy
    assert "ExpertPolicy" in expert.__all__
    assert "exact" in expert.FORMULATIONS


def test_default_comfort_is_the_vehicles_convention() -> None:
    thesis = Vehicle.preset("thesis")
    assert THESIS_COMFORT == 500.0
    assert default_comfort(thesis) == 500.0
    assert default_comfort(Vehicle.preset("gpops-virm6")) == 0.0
    built = Vehicle.from_thesis(
        mass=7e5, rho=1.06, a1=0.02, a2=4.417e-5, u_max=4e5, u_min=-3e5, v_max=50.0
    )
    assert default_comfort(built) == 500.0  # from_thesis: the thesis's convention
    assert default_comfort(thesis.replace(comfort_weight=0.0)) == 0.0  # a field, not the name


def test_make_problem_resolves_comfort_and_explicit_wins() -> None:
    assert make_problem("thesis-1")[0].comfort == 500.0
    assert make_problem("thesis-1", comfort=0.0)[0].comfort == 0.0
    assert make_problem("thesis-1", comfort=None)[0].comfort == 500.0
    assert make_problem("thesis-1", "gpops-virm6")[0].comfort == 0.0
    assert make_problem("thesis-1", "gpops-virm6", comfort=250)[0].comfort == 250.0
    with pytest.raises(ValueError, match="comfort"):
        make_problem("thesis-1", comfort=-1.0)


def test_plan_stores_and_shows_lambda() -> None:
    plan = solve("thesis-1")
    assert plan.comfort_weight == 500.0
    assert "λ = 500 J/N" in plan.summary()
    assert plan.objective_MJ == pytest.approx(266.79, abs=0.005)  # SPEC §7, Table 11
    plan0 = solve("thesis-1", comfort=0)
    assert plan0.comfort_weight == 0.0 and plan0.comfort_J == 0.0
    assert "λ = 0 J/N" in plan0.summary()


def test_json_has_comfort_lambda(capsys) -> None:
    assert main(["solve", "--route", "thesis-1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["comfort_lambda"] == 500.0
    assert data["objective_MJ"] == pytest.approx(266.79, abs=0.01)
    assert main(["solve", "--route", "thesis-1", "--comfort", "0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["comfort_lambda"] == 0.0 and data["comfort_MJ"] == 0.0


def test_parity_command_minimises_energy_only(capsys) -> None:
    """gpops-virm6 defaults to λ = 0 (the GPOPS-II objective is energy only): on time within
    0.5 s and at most 442.3 kWh under the simulator (issue 5)."""
    assert main(PARITY) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["comfort_lambda"] == 0.0 and data["comfort_MJ"] == 0.0
    assert abs(data["exact_arrival_s"] - 1541.0) <= 0.5
    assert data["exact_energy_MJ"] * 1e6 / KWH <= 442.3


def _fast_route_and_vehicle() -> tuple[Route, Vehicle]:
    """Thesis route 1 with 60 m/s limits and a thesis vehicle allowed 60 m/s: beyond the
    thesis PWA tables (E ≤ 1250 J/kg, v ≤ 50 m/s)."""
    rt = Route.preset("thesis-1")
    rt = rt.replace(
        segments=tuple(dataclasses.replace(s, speed_limit=60.0) for s in rt.segments),
        name="thesis-1-fast",
    )
    return rt, Vehicle.preset("thesis").replace(max_speed=60.0)


def test_pwa_range_check_blocks_thesis_formulations_only() -> None:
    rt, veh = _fast_route_and_vehicle()
    with pytest.raises(ValueError, match="PWA tables"):
        solve(rt, veh, formulation="literature")
    with pytest.raises(ValueError, match="PWA tables"):
        solve(rt, veh, "thesis-table9", formulation="limetime")
    plan = solve(rt, veh, formulation="exact")
    assert plan.formulation == "exact"
    check = expert.validate(plan)
    assert check.on_time
    assert plan.comfort_weight == 500.0


def test_reproduce_has_the_exact_table(tmp_path) -> None:
    """Route 5 (fastest map solves), no figures: the exact table and the contrast with the
    thesis-model plans, which arrive late."""
    path = reproduce(tmp_path, routes=[5], literal=False, figures=False)
    text = path.read_text()
    for needle in (
        "## Exact-time expert (plans true under the exact dynamics)",
        "Exact-time plans vs the thesis-model plans replayed exactly",
        "2 of 2 thesis-model plans",
        "2 of 2 exact-time plans arrive on time",
        "(LATE)",
        "(on time)",
        "| 5 | none | optimal |",
        "| 5 | thesis-table9 |",
        "| 5 | exact | optimal |",
    ):
        assert needle in text, needle
    skipped = reproduce(tmp_path / "x", routes=[5], literal=False, exact=False, figures=False)
    assert "Exact-time expert" not in skipped.read_text()
