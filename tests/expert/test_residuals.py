"""Residual checks: recompute every constraint of solved plans with independent numpy code.

Nothing from the model builder is reused: the dynamics come from the thesis's numbers
(Table 6, §2.1), the PWA tables are typed from Tables 7/8, and cells are located with
``EfficiencyMap.lookup``-style searches on the map's own edges.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from expert import solve

# Thesis Table 6 and §2.1, typed independently of limetime_env.
M, RHO, A1, A2, G = 7e5, 1.06, 0.02, 4.417e-5, 9.81
U_MIN, U_MAX, V_MAX = -3e5, 4e5, 50.0
BORDERS = np.array([0.0, 145.0, 800.0, 1250.0])
TIME_A = np.array([-0.3525e-3, -0.0184e-3, -0.0031e-3])
TIME_B = np.array([0.0746, 0.0262, 0.0140])
SPEED_A = np.array([0.1084, 0.0351, 0.0197])
SPEED_B = np.array([1.306, 11.944, 24.259])
TABLE9 = np.array(
    [
        [0.85] * 5,
        [0.85, 0.90, 0.92, 0.92, 0.92],
        [0.82, 0.89, 0.90, 0.93, 0.93],
        [0.78, 0.88, 0.88, 0.92, 0.93],
        [0.74, 0.85, 0.85, 0.90, 0.90],
    ]
)
TRQ_EDGES = np.array([-45_000.0, 0.0, 15_000.0, 30_000.0, 45_000.0, 60_000.0])
RPM_EDGES = np.array([0.0, 600.0, 1200.0, 1800.0, 2400.0, 3000.0])
TOL = 1e-6


@pytest.fixture(scope="module")
def plans():
    out = {"literature": solve("thesis-2", threads=1)}
    out["limetime"] = solve("thesis-2", efficiency_map="thesis-table9", formulation="limetime")
    return out


def _check_common(plan) -> None:
    route = plan.route
    ds, grad = np.asarray(route.lengths), np.asarray(route.gradients)
    E, u, t = plan.E, plan.forces, plan.time
    # bounds and boundary conditions
    assert E[0] == pytest.approx(0.0, abs=TOL) and E[-1] == pytest.approx(0.0, abs=TOL)
    assert (E >= -TOL).all() and (E <= 0.5 * V_MAX**2 + TOL).all()
    assert (u >= U_MIN - TOL).all() and (u <= U_MAX + TOL).all()
    # exact energy recursion (thesis §2.1)
    eta, zeta = -A2 / RHO, 1.0 / (M * RHO)
    gamma = -(A1 + G * np.sin(np.arctan(grad))) / RHO
    ex = np.exp(eta * ds)
    expected = ex * E[:-1] + (ex - 1) * zeta / eta * u + (ex - 1) * gamma / eta
    np.testing.assert_allclose(E[1:], expected, atol=1e-6)
    # PWA regions: E lies in its region, and the PWA time/speed use that region
    r = plan.region
    assert ((E >= BORDERS[r] - 1e-6) & (E <= BORDERS[r + 1] + 1e-6)).all()
    f = TIME_A[r] * E + TIME_B[r]
    np.testing.assert_allclose(np.diff(t), ds * (f[:-1] + f[1:]), atol=1e-6)
    np.testing.assert_allclose(plan.pwa_speed, SPEED_A[r] * E + SPEED_B[r], atol=1e-9)
    # deadline t_N = T_max, t_0 = 0
    assert t[0] == pytest.approx(0.0, abs=TOL)
    assert t[-1] == pytest.approx(route.trip_time, abs=1e-6)
    # comfort and objective split
    assert plan.comfort_J == pytest.approx(500.0 * np.abs(np.diff(u)).sum(), rel=1e-12)
    assert plan.objective_J == pytest.approx(plan.energy_J + plan.comfort_J, rel=1e-6)
    np.testing.assert_allclose(plan.wheel_energy, u * ds)


def test_literature_residuals(plans) -> None:
    plan = plans["literature"]
    _check_common(plan)
    assert plan.energy_J == pytest.approx(float((plan.forces * plan.route.lengths).sum()))


def test_limetime_residuals_and_cells(plans) -> None:
    plan = plans["limetime"]
    _check_common(plan)
    trq = plan.forces * 0.45 / 3.0
    v_mean = 0.5 * (plan.pwa_speed[:-1] + plan.pwa_speed[1:])
    rpm = 60 * 3.0 * v_mean / (2 * math.pi * 0.45)
    np.testing.assert_allclose(plan.torque, trq)
    np.testing.assert_allclose(plan.rpm, rpm)
    a, b = plan.cell[:, 0], plan.cell[:, 1]
    # the chosen cell holds the torque and the RPM (edges closed, outer edges open-ended)
    lo_t, hi_t = TRQ_EDGES[a], TRQ_EDGES[a + 1]
    assert ((trq >= lo_t - 1e-3) & (trq <= hi_t + 1e-3)).all()
    lo_r = np.where(b == 0, -np.inf, RPM_EDGES[b])
    hi_r = np.where(b == 4, np.inf, RPM_EDGES[b + 1])
    assert ((rpm >= lo_r - 1e-3) & (rpm <= hi_r + 1e-3)).all()
    eff = TABLE9[a, b]
    np.testing.assert_allclose(plan.efficiency, eff)
    wheel = plan.forces * plan.route.lengths
    battery = np.where(a == 0, wheel * eff, wheel / eff)
    np.testing.assert_allclose(plan.battery_energy, battery, rtol=1e-9)
    assert plan.energy_J == pytest.approx(battery.sum(), rel=1e-9)


def test_every_model_row_holds_at_the_solution() -> None:
    """Row activities read back from HiGHS (``constrValue``) lie within their bounds."""
    from expert.problem import SolverOptions, make_problem
    from expert.registry import get_formulation
    from expert.solver import run_highs
    from limetime_env import Route

    full = Route.preset("thesis-4")
    route = full.replace(segments=full.segments[:6], trip_time=280.0)
    problem, _ = make_problem(route, efficiency_map="thesis-table9")
    for name in ("literature", "limetime-literal", "limetime"):
        model = get_formulation(name).build(problem).model
        run = run_highs(model, SolverOptions(threads=1))
        lo, hi = model.row_bounds
        for block in model.row_blocks.values():
            act = run.row_values(model, block.name)
            assert (act >= lo[block.rows] - 1e-5).all(), (name, block.name)
            assert (act <= hi[block.rows] + 1e-5).all(), (name, block.name)
        assert run.row_values(model, "time_budget")[0] == pytest.approx(problem.trip_time)
