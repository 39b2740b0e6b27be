"""A plan is ``optimal`` only when it is proven so: time limits, tiny limits, absurd deadlines.

The time budget of formulation ``exact`` is driven deterministically through an injected clock
(:class:`expert.formulations.exact.model.TimeBudget`): every look at the clock advances it by
``1/k`` s, so a 1 s budget runs out after ``k`` looks, at the same point of the loop on every
machine.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

import expert
import expert.formulations.exact.closed_form as exact_module
from expert.errors import InfeasiblePlanError, NoSolutionError
from expert.formulations.exact.model import TimeBudget
from expert.plan import Plan


def _ticking_budget(monkeypatch: pytest.MonkeyPatch, k: int, limit: float = 1.0) -> None:
    """Every budget of the next solves (of ``limit`` seconds) runs out after ``k`` looks at its
    clock. With a large ``limit`` HiGHS's own (real-time) limit never binds, so where the loop
    stops depends on the count of looks alone."""
    ticks = itertools.count()
    monkeypatch.setattr(
        exact_module,
        "TimeBudget",
        lambda lim: TimeBudget(lim, clock=lambda: next(ticks) * limit / k),
    )


def _solve(route: str, emap: str | None, **kw: Any) -> Plan:
    return expert.solve(route, efficiency_map=emap, formulation="exact", threads=1, **kw)


def test_budget_counts_down_and_keeps_the_first_stop() -> None:
    now = [0.0]
    budget = TimeBudget(2.0, clock=lambda: now[0])
    now[0] = 0.5
    assert budget.remaining() == pytest.approx(1.5)
    assert budget.remaining(reserve=budget.milp_reserve) == pytest.approx(0.7)
    budget.record("optimal")
    assert budget.stopped is None and budget.word is None
    budget.record("time limit")
    budget.record("interrupted")
    assert budget.word == "time limit"
    assert TimeBudget(None).remaining() == math.inf


def test_cut_loop_stopped_by_the_budget_is_no_plan_or_the_proven_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Without a map: a stop before the cut loop converged gives no plan (NoSolutionError);
    when the budget lasts, the plan is the unlimited optimum."""
    ref = _solve("thesis-4", None)
    assert ref.optimal
    outcomes = []
    for k in (1, 2, 4, 6, 8, 12, 20):
        _ticking_budget(monkeypatch, k)
        try:
            plan = _solve("thesis-4", None, time_limit=1.0)
        except NoSolutionError as err:
            assert "time limit 1 s" in str(err) and "give at least" in str(err)
            outcomes.append("none")
            continue
        if plan.optimal:
            assert plan.objective_J == pytest.approx(ref.objective_J, rel=1e-9)
        else:
            assert plan.status == "time limit" and plan.mip_gap is None
        outcomes.append(plan.status)
    assert outcomes[0] == "none" and outcomes[-1] == "optimal"


def test_map_loop_stopped_by_the_budget_reports_time_limit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With a map the loop stops after its first MILP: the plan found so far is returned as
    ``time limit``, never optimal, with the real gap to the MILP bound or ``None``."""
    statuses = []
    for k in (16, 20):
        _ticking_budget(monkeypatch, k, limit=1000.0)
        plan = _solve("thesis-5", "thesis-table9", time_limit=1000.0)
        assert plan.status == "time limit" and not plan.optimal
        assert plan.mip_gap is None or (math.isfinite(plan.mip_gap) and plan.mip_gap >= 0)
        assert "NOT PROVEN OPTIMAL" in plan.status_line
        json.dumps(plan.to_dict(), allow_nan=False)
        statuses.append(plan.mip_gap)
    assert any(gap is not None and gap > 0 for gap in statuses)


@pytest.mark.slow
@pytest.mark.parametrize("route", ["thesis-1", "thesis-4"])
def test_real_time_limits_never_claim_a_worse_plan_optimal(route: str) -> None:
    ref = _solve(route, "thesis-table9")
    seen = []
    for limit in (0.05, 0.2, 0.5, 1.0):
        try:
            plan = _solve(route, "thesis-table9", time_limit=limit)
        except NoSolutionError:
            seen.append("none")
            continue
        if plan.optimal:
            assert plan.objective_J == pytest.approx(ref.objective_J, rel=1e-4)
        seen.append(plan.status)
    assert any(s != "optimal" for s in seen)


@pytest.mark.parametrize(
    ("route", "kw"),
    [
        ("thesis-1", {}),
        ("thesis-4", {"efficiency_map": "thesis-table9"}),
        (
            "ttobench:00_var_speed_limit_100",
            {"vehicle": "gpops-virm6", "trip_time": 1541, "v0": 1, "v_end": 1},
        ),
    ],
)
def test_tiny_time_limit_says_no_plan_was_found(route: str, kw: dict[str, Any]) -> None:
    with pytest.raises(
        NoSolutionError, match=r"no feasible plan .* within the time limit 0\.001 s"
    ):
        expert.solve(route, formulation="exact", time_limit=0.001, **kw)


@pytest.mark.parametrize("deadline", ["equal", "max"])
def test_exact_refuses_a_deadline_it_cannot_time(deadline: str) -> None:
    with pytest.raises(InfeasiblePlanError, match=r"at most 100000 s") as err:
        expert.solve("thesis-1", formulation="exact", trip_time=1e9, deadline=deadline)
    assert err.value.max_time == pytest.approx(1e5)


def test_exact_plan_at_its_slowest_supported_deadline_moves() -> None:
    plan = _solve("thesis-1", None, trip_time=1e5, deadline="max")
    assert plan.optimal and np.all(np.isfinite(plan.E))
    assert abs(plan.extra["exact_arrival_s"] - 1e5) <= 0.05


def test_standing_still_is_no_plan() -> None:
    """The PWA model counts E = 0 as moving at g(0) > 0: with deadline "max" beyond its
    longest running time the literature optimum stands still, and is refused."""
    with pytest.raises(InfeasiblePlanError, match=r"stands still .* at most 1492\.00 s") as err:
        expert.solve("thesis-1", formulation="literature", trip_time=1e9, deadline="max")
    assert err.value.max_time == pytest.approx(1492.0, abs=0.01)
    with pytest.raises(InfeasiblePlanError, match=r"at most 1491\.99 s"):
        expert.solve("thesis-1", formulation="literature", trip_time=1e9, deadline="equal")
    moving = expert.solve("thesis-1", formulation="literature", trip_time=1400, deadline="max")
    assert moving.optimal and moving.E[1:-1].min() > 0


@pytest.mark.parametrize("value", [-5, 0, math.nan, math.inf, "abc"])
def test_python_api_rejects_a_bad_trip_time(value: Any) -> None:
    with pytest.raises(ValueError, match="trip_time"):
        expert.solve("thesis-1", formulation="exact", trip_time=value)


def test_plan_json_has_no_nan(tmp_path: Any) -> None:
    plan = expert.solve("thesis-1", formulation="literature")
    odd = replace(
        plan,
        objective_J=math.nan,
        mip_gap=math.inf,
        extra={"lower_bound_J": -math.inf, "nested": [np.float64(math.nan), 1.0]},
    )
    text = json.dumps(odd.to_dict(), allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text
    path = tmp_path / "plan.json"
    path.write_text("old")
    odd.save(path)
    back = Plan.load(path)
    assert math.isnan(back.objective_J) and back.mip_gap is None
    assert back.extra == {"lower_bound_J": None, "nested": [None, 1.0]}
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
