"""The compact ``limetime`` formulation has the optimum of ``limetime-literal`` (same model)."""

from __future__ import annotations

import pytest

from expert import solve
from limetime_env import Route

GAP = 1e-6
"""Both solved to this relative gap, so their objectives agree to about 2·GAP."""


def _pair(route, **kw):
    opts = {"mip_rel_gap": GAP, "threads": 1} | kw
    lit = solve(route, efficiency_map="thesis-table9", formulation="limetime-literal", **opts)
    com = solve(route, efficiency_map="thesis-table9", formulation="limetime", **opts)
    return lit, com


def test_equal_optimum_on_a_short_hilly_route() -> None:
    full = Route.preset("thesis-4")
    route = full.replace(segments=full.segments[:6], trip_time=280.0, name="thesis-4-first-6")
    lit, com = _pair(route)
    assert lit.status == com.status == "optimal"
    assert com.objective_J == pytest.approx(lit.objective_J, rel=3 * GAP)


@pytest.mark.slow
@pytest.mark.parametrize("index", [1, 2, 3, 4, 5, 6])
def test_equal_optimum_on_thesis_routes(index: int) -> None:
    lit, com = _pair(f"thesis-{index}", time_limit=300.0)
    assert lit.optimal and com.optimal, (lit.status_line, com.status_line)
    assert com.objective_J == pytest.approx(lit.objective_J, rel=3 * GAP)


@pytest.mark.parametrize("regions", [None, 5])
def test_valid_cuts_keep_the_literature_optimum(regions) -> None:
    """The valid inequalities only cut fractional points: same optimum as the rows as written."""
    opts = {"mip_rel_gap": GAP, "pwa_regions": regions, "threads": 1}
    cut = solve("thesis-1", **opts)
    raw = solve("thesis-1", valid_cuts=False, **opts)
    assert cut.objective_J == pytest.approx(raw.objective_J, rel=3 * GAP)
    assert cut.n_constraints > raw.n_constraints
