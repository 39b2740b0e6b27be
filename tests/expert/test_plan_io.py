"""Plans save to and load from JSON without loss; the LP file is readable."""

from __future__ import annotations

import numpy as np

from expert import Plan, solve
from expert.formulations.limetime import build_limetime
from expert.problem import make_problem


def test_json_round_trip(tmp_path, toy, two_segments) -> None:
    plan = solve(two_segments, toy, "thesis-table9", formulation="limetime")
    path = tmp_path / "plan.json"
    plan.save(path)
    back = Plan.load(path)
    assert back.route == plan.route and back.vehicle == plan.vehicle
    assert back.efficiency_map == plan.efficiency_map and back.pwa == plan.pwa
    for name in ("forces", "E", "time", "pwa_speed", "region", "torque", "rpm", "efficiency"):
        np.testing.assert_array_equal(getattr(back, name), getattr(plan, name))
    np.testing.assert_array_equal(back.cell, plan.cell)
    for name in ("status", "optimal", "mip_gap", "objective_J", "energy_J", "comfort_J", "notes"):
        assert getattr(back, name) == getattr(plan, name)
    assert back.to_dict() == plan.to_dict()


def test_round_trip_without_map(tmp_path) -> None:
    plan = solve("thesis-1")
    plan.save(tmp_path / "p.json")
    back = Plan.load(tmp_path / "p.json")
    assert back.efficiency_map is None and back.cell is None
    assert back.objective_MJ == plan.objective_MJ


def test_lp_file_names_every_block(tmp_path, toy, two_segments) -> None:
    problem, _ = make_problem(two_segments, toy, "thesis-table9", comfort=500.0)
    h = build_limetime(problem).model.to_highs()
    h.writeModel(str(tmp_path / "plan.lp"))
    text = (tmp_path / "plan.lp").read_text()
    for name in (
        "energy_dynamics(0)",
        "pwa_time(1)",
        "time_budget(arrival)",
        "comfort_up(0)",
        "one_cell(0)",
        "cell_torque_to(1,3)",
        "E(2)",
        "u(1)",
        "cell(0,4)",
    ):
        assert name in text, name
