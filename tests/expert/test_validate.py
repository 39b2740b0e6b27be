"""Plans replayed under the exact dynamics: the route-1 literature plan arrives late."""

from __future__ import annotations

import numpy as np
import pytest

from expert import solve, validate


def test_route1_literature_arrives_late() -> None:
    plan = solve("thesis-1")
    check = validate(plan)
    # the recursion is exact: node speeds agree; the PWA time is what fails
    np.testing.assert_allclose(check.exact_speed, plan.model_speed, atol=1e-9)
    assert plan.predicted_arrival == pytest.approx(600.0, abs=1e-6)
    assert check.exact_arrival > 700.0  # 735.6 s: the plan is 135.6 s late
    assert not check.on_time
    assert check.summary().splitlines()[0].startswith("ARRIVES 135.6 s LATE")
    assert check.arrival_error == pytest.approx(check.exact_arrival - 600.0)
    # energies agree without a map (wheel energy is exact for constant forces)
    assert check.exact_energy == pytest.approx(check.model_energy, rel=1e-12)


def test_interval_times_sum_to_arrival(toy, two_segments) -> None:
    check = validate(solve(two_segments, toy, "thesis-table9", formulation="limetime"))
    assert check.exact_interval_time.sum() == pytest.approx(check.exact_arrival)
    assert check.model_interval_time.sum() == pytest.approx(check.predicted_arrival)
    assert "LATE" in check.verdict() or "EARLY" in check.verdict() or "on time" in check.verdict()
    table = check.table()
    assert table.count("\n") > 5 and "batt exact MJ" in table
