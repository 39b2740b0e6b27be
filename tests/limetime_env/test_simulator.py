"""The contract of :func:`limetime_env.simulator.simulate` (both dynamics paths)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from limetime_env import EfficiencyMap, Route, Segment, Vehicle
from limetime_env.numerical import numerical_interval
from limetime_env.simulator import IntervalStepper, simulate

THESIS = Vehicle.preset("thesis")
VIRM6 = Vehicle.preset("gpops-virm6")
TABLE9 = EfficiencyMap.preset("thesis-table9")
ROUTE1 = Route.preset("thesis-1")
VEHICLES = [THESIS, VIRM6]


def plan(vehicle: Vehicle, route: Route = ROUTE1) -> np.ndarray:
    """Accelerate, hold, brake: a drivable profile for either vehicle on a thesis route."""
    n = route.n
    u = np.full(n, 0.12 * vehicle.u_max)
    u[:3] = vehicle.u_max
    u[-2:] = 0.55 * vehicle.u_min
    return u


# ---------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "forces", [[1.0] * 19, [1.0] * 21, np.ones((20, 1)), [[1.0] * 20]], ids=str
)
def test_forces_of_the_wrong_shape_are_rejected(forces) -> None:
    with pytest.raises(ValueError, match=r"forces must hold one value per control interval"):
        simulate(forces, ROUTE1, THESIS)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_forces_are_rejected_naming_the_field(bad: float) -> None:
    forces = [1e4] * 20
    forces[7] = bad
    with pytest.raises(ValueError, match=r"forces\[7\] must be finite"):
        simulate(forces, ROUTE1, VIRM6)


def test_non_numeric_forces_and_negative_e0_are_rejected() -> None:
    with pytest.raises(ValueError, match="forces must be numeric"):
        simulate(["a"] * 20, ROUTE1, THESIS)
    with pytest.raises(ValueError, match="e0 must be >= 0"):
        simulate([1e4] * 20, ROUTE1, THESIS, e0=-1.0)


# ---------------------------------------------------------------------------------- results


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda v: v.name)
def test_nodes_chain_the_interval_steps(vehicle: Vehicle) -> None:
    """Node times and energies are the running sums of the steps; energies per interval too."""
    u = plan(vehicle)
    tr = simulate(u, ROUTE1, vehicle, TABLE9)
    assert not tr.stalled and tr.stall_interval is None
    step = IntervalStepper(ROUTE1, vehicle, TABLE9)
    E, t = 0.0, 0.0
    for i in range(ROUTE1.n):
        res = step.step(i, E, float(u[i]))
        E, t = res.E1, t + res.dt
        assert tr.E[i + 1] == E and tr.t[i + 1] == t
        assert tr.battery_energy[i] == res.battery and tr.wheel_energy[i] == res.wheel
    assert np.all(np.diff(tr.t) > 0)
    assert tr.v == pytest.approx(np.sqrt(2 * tr.E))
    assert tr.arrival_time == tr.t[-1]
    assert tr.total_battery_energy == pytest.approx(tr.battery_energy.sum())


def test_simulate_uses_the_numerical_path_for_general_vehicles() -> None:
    step = IntervalStepper(ROUTE1, VIRM6)
    assert not step.closed_form and IntervalStepper(ROUTE1, THESIS).closed_form
    u = plan(VIRM6)
    tr = simulate(u, ROUTE1, VIRM6)
    E = 0.0
    for i in range(ROUTE1.n):
        res = numerical_interval(step, i, E, float(u[i]))
        E = res.E1
        assert tr.E[i + 1] == pytest.approx(E, rel=1e-15)


def test_default_start_energy_is_the_routes_start_speed() -> None:
    route = Route.preset("thesis-1").replace(v_start=10.0)
    u = plan(VIRM6, route)
    assert simulate(u, route, VIRM6).E[0] == 50.0
    assert simulate(u, route, VIRM6, e0=8.0).E[0] == 8.0


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda v: v.name)
def test_stall_is_flagged_and_later_nodes_are_nan(vehicle: Vehicle) -> None:
    u = plan(vehicle)
    u[3:] = vehicle.u_min  # full braking from interval 3 on stops the train
    tr = simulate(u, ROUTE1, vehicle)
    k = tr.stall_interval
    assert tr.stalled and k is not None and 3 <= k < ROUTE1.n
    assert ROUTE1.positions[k] < tr.stall_position < ROUTE1.positions[k + 1]
    assert np.isnan(tr.E[k + 1 :]).all() and np.isnan(tr.t[k + 1 :]).all()
    assert np.isnan(tr.v[k + 1 :]).all() and np.isfinite(tr.E[: k + 1]).all()
    assert (tr.E[1 : k + 1] > 0).all()
    assert tr.rpm_range[k, 0] == 0.0  # it reached standstill
    assert math.isnan(tr.arrival_time)
    assert f"failed (stalled at {tr.stall_position:.1f} m in interval {k})" in tr.table()


def test_standstill_that_cannot_move_is_a_stall_at_the_start() -> None:
    climb = Route(
        name="climb", segments=(Segment(500.0, 0.04, 30.0),) * 3, trip_time=100.0, v_start=0.0
    )
    tr = simulate([1e5, 1e5, 1e5], climb, VIRM6)  # 100 kN < 153 kN of grade force
    assert tr.stalled and tr.stall_interval == 0 and tr.stall_position == 0.0


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda v: v.name)
def test_overspeed_is_flagged_where_it_happens(vehicle: Vehicle) -> None:
    limited = Route(
        name="limited",
        segments=(Segment(500.0, 0.0, 40.0),) * 6 + (Segment(500.0, 0.0, 15.0),) * 2,
        trip_time=600.0,
    )
    u = np.full(8, vehicle.u_max)
    tr = simulate(u, limited, vehicle)
    v_hi = np.fmax(tr.v[:-1], tr.v[1:])
    expected = np.flatnonzero(v_hi > np.minimum(limited.speed_limits, vehicle.max_speed) + 1e-6)
    assert tr.overspeed and tr.overspeed_intervals == tuple(expected)
    assert 6 in tr.overspeed_intervals and 7 in tr.overspeed_intervals
    assert tr.overspeed_by[6] == pytest.approx(v_hi[6] - 15.0)
    assert (tr.overspeed_by >= 0).all()
    calm = simulate(plan(vehicle), ROUTE1, vehicle)
    assert not calm.overspeed and calm.overspeed_intervals == ()


def test_battery_energy_and_efficiency_with_the_map() -> None:
    u = plan(VIRM6)
    no_map = simulate(u, ROUTE1, VIRM6)
    with_map = simulate(u, ROUTE1, VIRM6, TABLE9)
    assert with_map.wheel_energy == pytest.approx(no_map.wheel_energy, rel=1e-15)
    traction = no_map.wheel_energy > 0
    assert no_map.efficiency[traction] == pytest.approx(VIRM6.traction_efficiency)
    braking = no_map.wheel_energy < 0
    assert no_map.efficiency[braking] == pytest.approx(VIRM6.regen_efficiency)
    assert all(with_map.cells[i] for i in range(ROUTE1.n))
    assert ((with_map.efficiency > 0.8) & (with_map.efficiency <= 1.0)).all()
    for i in range(ROUTE1.n):
        assert sum(m for _, _, m in with_map.cells[i]) == pytest.approx(ROUTE1.lengths[i])
    data = with_map.to_dict()
    assert data["arrival_s"] == with_map.arrival_time and len(data["speeds_mps"]) == 21


def test_motor_torque_range_follows_the_power_envelope() -> None:
    u = plan(VIRM6)
    tr = simulate(u, ROUTE1, VIRM6)
    kt = VIRM6.torque_per_force
    # interval 2: full traction above P/u_max, torque falls as P/v
    v_end = tr.v[3]
    assert v_end > VIRM6.max_traction_power / VIRM6.u_max
    assert tr.torque_range[2, 0] == pytest.approx(VIRM6.max_traction_power / v_end * kt)
    assert tr.torque_range[2, 1] <= VIRM6.u_max * kt * (1 + 1e-12)
    assert tr.torque_range[5, 0] == tr.torque_range[5, 1] == pytest.approx(u[5] * kt)
