"""Regression against the thesis: Table 11 (route 1 and calibrated routes 2–6), Table 1, 12."""

from __future__ import annotations

import numpy as np
import pytest

from expert import solve, validate
from limetime_env import Route
from limetime_env.thesis_data import TABLE1_SPEEDS, TABLE11_NO_EFF_MJ, TABLE12

OBJECTIVE_TOL_MJ = 0.01
"""Route 1 reproduces Table 11 to 266.7898 MJ (printed 266.79)."""

SPEED_TOL = 0.005
"""Table 1 prints speeds to two decimals: ours must round to them."""

CALIBRATION_TOL_MJ = 0.05
"""SPEC §6: calibrated routes reproduce Table 11 "No Eff." to 0.05 MJ."""


@pytest.fixture(scope="module")
def route1():
    return solve("thesis-1", formulation="literature", deadline="equal", comfort=500.0)


def test_route1_objective_table11(route1) -> None:
    assert route1.optimal
    assert route1.objective_MJ == pytest.approx(266.79, abs=OBJECTIVE_TOL_MJ)


def test_route1_speed_profile_table1(route1) -> None:
    np.testing.assert_allclose(route1.model_speed, TABLE1_SPEEDS, atol=SPEED_TOL)


def test_route1_table12(route1) -> None:
    exact, pwa, diff = validate(route1).table12()
    assert (round(exact, 2), round(pwa, 2), round(diff, 2)) == TABLE12[1]


@pytest.mark.parametrize("index", [2, 3, 4, 5, 6])
def test_calibrated_routes_table11(index: int) -> None:
    route = Route.preset(f"thesis-{index}")
    meta = route.metadata
    assert meta["reconstructed"] and meta["calibrated"], "run python -m expert.calibrate"
    plan = solve(route, mip_rel_gap=1e-7)
    assert plan.objective_MJ == pytest.approx(TABLE11_NO_EFF_MJ[index], abs=CALIBRATION_TOL_MJ)
