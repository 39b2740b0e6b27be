"""Certified optimality (expert.formulations.exact.certify): the bound is a relaxation of the true
problem.

The property pinned: the lower bound never exceeds the replayed objective of any feasible
constant-force plan on the same intervals (random routes and random force profiles, with and
without the Table 9 map), nor that of the expert's own plan.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import expert
from expert.formulations.exact.certify import BoundModel, TimeBudget, certified_status
from expert.formulations.exact.closed_form import exact_data
from expert.formulations.exact.cuts import bundle_cuts, initial_cuts
from limetime_env import EfficiencyMap, Route, Segment, Vehicle
from limetime_env.simulator import IntervalStepper, run_stepper

THESIS = Vehicle.preset("thesis")
TABLE9 = EfficiencyMap.preset("thesis-table9")


def _bound(route: Route, emap: EfficiencyMap | None, E_plan: np.ndarray) -> float:
    data = exact_data(route, THESIS, comfort=500.0, deadline="max")
    cuts = initial_cuts(data) + bundle_cuts(data, E_plan, (0.8, 0.95, 1.05, 1.25))
    bm = BoundModel(data, THESIS, emap, cuts)
    sol = bm.solve(TimeBudget(30.0))
    assert sol.status == "optimal", sol.status
    return sol.bound


def _bound_at(route: Route, emap: EfficiencyMap | None, E: np.ndarray) -> float:
    """The bound model's optimum with the node energies fixed to ``E`` (deadline free)."""
    data = exact_data(route, THESIS, comfort=500.0, deadline="max")
    bm = BoundModel(data, THESIS, emap, initial_cuts(data))
    cols = np.asarray(bm.model.variables["E"], dtype=np.int32)
    e = np.clip(E, bm.model.lower[cols], bm.model.upper[cols])
    bm.h.changeColsBounds(cols.size, cols, e - 1e-9, e + 1e-9)
    bm.h.changeRowBounds(bm.model.row_blocks["deadline"].start, -np.inf, np.inf)
    sol = bm.solve(TimeBudget(30.0))
    assert sol.status == "optimal", sol.status
    return sol.bound


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(
    n=st.integers(3, 5),
    grades=st.lists(st.floats(-8.0, 8.0), min_size=5, max_size=5),
    lengths=st.lists(st.floats(150.0, 600.0), min_size=5, max_size=5),
    forces=st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
    with_map=st.booleans(),
)
def test_bound_never_exceeds_a_replayed_feasible_plan(n, grades, lengths, forces, with_map):
    segs = tuple(
        Segment(lengths[i], gradient=grades[i] / 1000.0, speed_limit=50.0) for i in range(n)
    )
    u = np.array(forces[:n]) * 0.0
    # accelerate first (a plan must leave standstill), then random forces
    u[0] = 0.3 * THESIS.u_max + 0.7 * THESIS.u_max * abs(forces[0])
    for i in range(1, n):
        u[i] = forces[i] * (THESIS.u_max if forces[i] > 0 else -THESIS.u_min)
    emap = TABLE9 if with_map else None
    probe = Route(name="probe", segments=segs, trip_time=1e4, v_start=0.0, v_end=0.0)
    traj = run_stepper(IntervalStepper(probe, THESIS, emap), u, 0.0)
    if traj.stalled or traj.E[-1] <= 1e-6 or not math.isfinite(traj.arrival_time):
        return  # not a plan of any route: it never arrives
    route = probe.replace(
        trip_time=float(traj.arrival_time), v_end=float(math.sqrt(2.0 * traj.E[-1]))
    )
    objective = traj.total_battery_energy + 500.0 * float(np.sum(np.abs(np.diff(u))))
    bound = _bound(route, emap, np.asarray(traj.E))
    assert bound <= objective + 1e-7 * abs(objective) + 1.0
    # sharper: the relaxation's value at this very plan is not above its true objective
    at_plan = _bound_at(route, emap, np.asarray(traj.E))
    assert at_plan <= objective + 1e-7 * abs(objective) + 1.0
    assert at_plan >= bound - 1e-7 * abs(objective) - 1.0


def test_no_map_plan_is_certified_optimal():
    plan = expert.solve("thesis-1", formulation="exact", efficiency_map=None)
    assert plan.lower_bound_J is not None and plan.certified_gap is not None
    assert plan.lower_bound_J <= plan.objective_J * (1 + 1e-9)
    assert plan.certified_gap <= 1e-4
    assert plan.status == "optimal" and plan.optimal
    assert plan.extra["certificate"]["bound_model"] == "lp"


@pytest.mark.slow
def test_map_plan_bound_below_its_objective_and_status_states_the_gap():
    plan = expert.solve("thesis-1", formulation="exact", efficiency_map="thesis-table9")
    cert = plan.extra["certificate"]
    assert cert["bound_model"] == "milp"
    assert plan.lower_bound_J is not None and plan.lower_bound_J <= plan.objective_J
    assert plan.certified_gap is not None and plan.certified_gap <= 5e-4
    assert plan.status == certified_status(plan.certified_gap, 1e-4)


def test_map_plan_without_a_certificate_is_not_called_optimal(monkeypatch):
    """The map model's own optimum is no proof (its cells are not the true battery energy):
    when the bound model gives no certificate the status says so."""
    import expert.formulations.exact.plan as exact_plan

    def no_bound(result, *args, **kwargs):
        result.notes.update(certificate=None, certificate_note="bound model gave no bound")
        return result

    monkeypatch.setattr(exact_plan, "certify_result", no_bound)
    route = Route.preset("thesis-5")
    plan = expert.solve(route, formulation="exact", efficiency_map="thesis-table9")
    assert plan.status == exact_plan.UNCERTIFIED and not plan.optimal
    assert plan.lower_bound_J is None and plan.certified_gap is None


def test_certified_status_words():
    assert certified_status(5e-5, 1e-4) == "optimal"
    assert certified_status(3e-4, 1e-4) == "feasible (certified gap 0.03 %)"


def test_plan_file_round_trips_the_certificate(tmp_path):
    plan = expert.solve("thesis-1", formulation="exact", efficiency_map=None)
    path = tmp_path / "plan.json"
    plan.save(path)
    back = expert.Plan.load(path)
    assert back.lower_bound_J == pytest.approx(plan.lower_bound_J)
    assert back.certified_gap == pytest.approx(plan.certified_gap)
