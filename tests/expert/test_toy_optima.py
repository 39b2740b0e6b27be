"""Toy instances whose optimum is forced and computed by hand (fixtures in conftest.py)."""

from __future__ import annotations

import numpy as np
import pytest

from expert import solve


def test_one_segment_literature(toy, one_segment) -> None:
    """u = r0 + m (E1 − E0)/L = 16 000 N; energy 16 MJ; no comfort term with one interval."""
    plan = solve(one_segment, toy)
    assert plan.optimal and plan.status == "optimal"
    assert plan.forces[0] == pytest.approx(16_000.0, rel=1e-9)
    assert plan.objective_MJ == pytest.approx(16.0, rel=1e-9)
    assert plan.comfort_J == 0.0


def test_two_segments_literature(toy, two_segments) -> None:
    """E1 = 100 forced by the deadline; u = (11 000, −9000) N; 2 MJ + comfort 10 MJ."""
    plan = solve(two_segments, toy, comfort=500.0)  # λ of the hand computation
    assert plan.E[1] == pytest.approx(100.0, rel=1e-7)
    assert plan.forces == pytest.approx([11_000.0, -9_000.0], rel=1e-7)
    assert plan.energy_MJ == pytest.approx(2.0, rel=1e-6)
    assert plan.comfort_MJ == pytest.approx(10.0, rel=1e-6)
    assert plan.objective_MJ == pytest.approx(12.0, rel=1e-6)
    assert plan.predicted_arrival == pytest.approx(two_segments.trip_time, abs=1e-6)


@pytest.mark.parametrize("formulation", ["limetime-literal", "limetime"])
def test_two_segments_with_table9(toy, two_segments, formulation: str) -> None:
    """Cells by hand: |TRQ| = 0.15 |u| < 15 000 N·m; the mean PWA speed of both segments is
    (g(0) + g(100))/2 = (1.306 + 12.146)/2 = 6.726 m/s → 428 rpm, column 0. Traction row
    [0, 15000) × column 0 has η = 0.85 (battery 11 MJ / 0.85); braking returns 0.85 · 9 MJ."""
    plan = solve(two_segments, toy, "thesis-table9", formulation=formulation, comfort=500.0)
    assert plan.optimal
    assert plan.cell.tolist() == [[1, 0], [0, 0]]
    battery = 11.0 / 0.85 - 9.0 * 0.85
    assert plan.energy_MJ == pytest.approx(battery, rel=1e-6)
    assert plan.objective_MJ == pytest.approx(battery + 10.0, rel=1e-6)
    assert np.allclose(plan.efficiency, [0.85, 0.85])


def test_dummy_map_names_its_cells(toy, two_segments) -> None:
    """Table 2's values 0.90ab name their own cell (row a, column b, counted from 1)."""
    plan = solve(two_segments, toy, "thesis-table2", formulation="limetime-literal")
    for (row, col), eff in zip(plan.cell, plan.efficiency, strict=True):
        assert eff == pytest.approx(0.9 + (row + 1) / 1000 + (col + 1) / 10_000)
