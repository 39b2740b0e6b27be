"""The batched closed form equals the scalar one (dynamics, energy and simulate) to 1e-12."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from limetime_env import EfficiencyMap, Route, Segment, Vehicle, batch
from limetime_env.dynamics import interval_time as scalar_time
from limetime_env.dynamics import linear_motion as scalar_motion
from limetime_env.energy import EnergyModel
from limetime_env.simulator import IntervalStepper, simulate

RTOL = 1e-12

THESIS = Vehicle.preset("thesis")
TABLE9 = EfficiencyMap.preset("thesis-table9")
TABLE2 = EfficiencyMap.preset("thesis-table2")
# Traction rows only: braking uses the map's scalar regen efficiency.
TRACTION_ONLY = EfficiencyMap(
    name="traction-only",
    torque_edges=(0.0, 20_000.0, 40_000.0, 60_000.0),
    rpm_edges=(0.0, 500.0, 1000.0, 2000.0, 3000.0),
    efficiency=((0.7, 0.8, 0.9, 0.85), (0.75, 0.85, 0.92, 0.9), (0.8, 0.88, 0.95, 0.93)),
    regen_efficiency=0.6,
)
# Uneven regeneration rows and three columns.
REGEN_ROWS = EfficiencyMap(
    name="regen-rows",
    torque_edges=(-45_000.0, -20_000.0, 0.0, 30_000.0, 60_000.0),
    rpm_edges=(0.0, 700.0, 1900.0, 3000.0),
    efficiency=((0.5, 0.7, 0.8), (0.6, 0.75, 0.9), (0.8, 0.9, 0.93), (0.75, 0.88, 0.95)),
)
# Part of the braking force is friction (recovers nothing).
FRICTION = THESIS.replace(max_regen_force=1.8e5, max_friction_brake_force=1.2e5)
NO_DRAG = Vehicle.from_thesis(
    mass=7e5, rho=1.06, a1=0.02, a2=0.0, u_max=4e5, u_min=-3e5, v_max=50.0
)
LOSSY = THESIS.replace(traction_efficiency=0.8, regen_efficiency=0.7)
MIXED = Route(
    name="mixed",
    segments=(
        Segment(length=300.0, gradient=-0.01, speed_limit=40.0),
        Segment(length=650.0, gradient=0.004, speed_limit=45.0, curve_radius=400.0),
        Segment(length=420.0, gradient=0.012, speed_limit=40.0, tunnel_cross_section=60.0),
        Segment(length=800.0, gradient=0.0, speed_limit=50.0, curve_radius=250.0),
        Segment(length=500.0, gradient=-0.02, speed_limit=35.0, tunnel_cross_section=45.0),
        Segment(length=700.0, gradient=0.006, speed_limit=50.0),
        Segment(length=350.0, gradient=0.0, speed_limit=30.0),
    ),
    trip_time=300.0,
)


def close(a: np.ndarray, b: np.ndarray, scale: float = 0.0) -> float:
    """Largest ``|a − b| / max(|a|, scale)`` over finite entries; NaN/inf patterns must match."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.array_equal(np.isnan(a), np.isnan(b)), (a, b)
    assert np.array_equal(np.isinf(a), np.isinf(b)), (a, b)
    fin = np.isfinite(a)
    if not fin.any():
        return 0.0
    den = np.maximum(np.abs(a[fin]), scale)
    with np.errstate(invalid="ignore", divide="ignore"):
        err = np.where(den > 0, np.abs(a[fin] - b[fin]) / den, np.abs(b[fin]))
    return float(err.max())


def profiles(route: Route, vehicle: Vehicle, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """K force profiles that visit every branch, built by stepping the scalar reference.

    Modes per interval: random force, full traction or braking, coasting, cruising (force =
    resistance, near-constant speed), weak traction decelerating towards a low asymptotic
    speed, braking to stop exactly at the interval end, and (at standstill) too little force
    to start. Returns the forces and one start energy per profile.
    """
    rng = np.random.default_rng(seed)
    stepper = IntervalStepper(route, vehicle)
    u_lo, u_hi = vehicle.u_min, vehicle.u_max
    forces = np.empty((k, route.n))
    e_start = np.where(rng.random(k) < 0.3, rng.uniform(0.0, 600.0, k), 0.0)
    for p in range(k):
        E = float(e_start[p])
        for i in range(route.n):
            c0, c2, ds, m_rho = stepper.c0[i], stepper.c2[i], stepper.lengths[i], stepper.m_rho
            eta = -2.0 * c2 / m_rho
            mode = rng.integers(8)
            if mode == 0:
                u = rng.uniform(u_lo, u_hi)
            elif mode == 1:
                u = rng.choice([u_lo, u_hi, 0.5 * u_hi])
            elif mode == 2:
                u = 0.0
            elif mode == 3:
                u = c0 + 2.0 * c2 * E
            elif mode == 4:
                u = c0 + rng.uniform(0.0, 2000.0)
            elif mode == 5:
                ph = math.expm1(eta * ds) / eta if eta != 0.0 else ds
                u = min(max(c0 + m_rho * (-E / ph - eta * E), u_lo), u_hi)
            elif mode == 6:
                u = min(c0 - rng.uniform(0.0, 5e4), 0.0) if E == 0.0 else rng.uniform(u_lo, 0.0)
            else:
                u = rng.uniform(0.2, 1.0) * u_hi
            forces[p, i] = u
            res = stepper.step(i, E, float(u))
            E = 0.0 if res.stalled else res.E1
    return forces, e_start


CASES = [
    ("thesis-1", THESIS, None),
    ("thesis-1", THESIS, TABLE9),
    ("thesis-2", THESIS, TABLE9),
    ("thesis-4", THESIS, TABLE2),
    ("thesis-6", LOSSY, None),
    ("mixed", THESIS, TRACTION_ONLY),
    ("mixed", FRICTION, REGEN_ROWS),
    ("mixed", FRICTION, None),
    ("thesis-3", NO_DRAG, TABLE9),
]


@pytest.mark.parametrize(("route_name", "vehicle", "emap"), CASES)
def test_simulate_batch_equals_simulate(
    route_name: str, vehicle: Vehicle, emap: EfficiencyMap | None
) -> None:
    route = MIXED if route_name == "mixed" else Route.preset(route_name)
    forces, e_start = profiles(route, vehicle, 120, seed=sum(map(ord, route_name)) + len(CASES))
    traj = batch.simulate_batch(forces, route, vehicle, emap, e0=e_start)
    worst = 0.0
    for k in range(len(forces)):
        ref = simulate(forces[k], route, vehicle, emap, e0=float(e_start[k]))
        worst = max(worst, close(ref.E, traj.E[k], scale=1e-6))
        worst = max(worst, close(ref.v, traj.v[k], scale=1e-3))
        worst = max(worst, close(ref.t, traj.t[k], scale=1.0))
        worst = max(worst, close(ref.wheel_energy, traj.wheel_energy[k], scale=1.0))
        worst = max(worst, close(ref.battery_energy, traj.battery_energy[k], scale=1.0))
        assert traj.stall_interval[k] == (ref.stall_interval if ref.stalled else -1)
        if ref.stalled:
            assert traj.stall_position[k] == pytest.approx(ref.stall_position, rel=RTOL)
        else:
            assert math.isnan(traj.stall_position[k])
    assert worst <= RTOL
    # The generator reaches stalls and complete trips alike.
    assert 0 < traj.stalled.sum() < len(forces)


def test_batch_step_covers_every_time_branch() -> None:
    """Each branch of interval_time is selected somewhere and matches the scalar value."""
    route = Route.preset("thesis-2")
    forces, e_start = profiles(route, THESIS, 200, seed=7)
    stepper = batch.BatchStepper(route, THESIS, TABLE9)
    scalar = IntervalStepper(route, THESIS, TABLE9)
    E = e_start.copy()
    seen = set()
    for i in range(route.n):
        res = stepper.step(i, E, forces[:, i])
        for p in range(len(E)):
            ref = scalar.step(i, float(E[p]), float(forces[p, i]))
            assert (
                close(
                    [ref.E1, ref.dt, ref.distance],
                    [res.E1[p], res.dt[p], res.distance[p]],
                    scale=1e-6,
                )
                <= RTOL
            )
            assert close([ref.wheel, ref.battery], [res.wheel[p], res.battery[p]], 1.0) <= RTOL
            assert bool(res.stalled[p]) == ref.stalled
            seen.add(_branch(float(E[p]), ref, scalar, i, float(forces[p, i])))
        E = np.where(res.stalled, 0.0, res.E1)
    assert {"near", "log", "logdiff", "atan", "stuck"} <= seen


def _branch(E0: float, ref, stepper: IntervalStepper, i: int, u: float) -> str:
    """Which interval_time branch the scalar reference took."""
    b = (u - stepper.c0[i]) / stepper.m_rho
    eta = -2.0 * stepper.c2[i] / stepper.m_rho
    if math.isinf(ref.dt) and ref.distance == 0.0:
        return "stuck"
    y0, y1 = math.sqrt(2.0 * E0), math.sqrt(2.0 * ref.E1)
    if abs(y1 - y0) <= 1e-7 * max(y0, y1):
        return "near"
    e_inf = -b / eta
    if e_inf > 0.0:
        a = math.sqrt(2.0 * e_inf)
        return "log" if (y1 >= y0 or a >= 0.5 * y0) else "logdiff"
    return "atan"


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.0, 1300.0),
            st.floats(-3e5, 4e5),
            st.floats(-0.03, 0.03),
            st.floats(10.0, 2000.0),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_linear_motion_and_energy_match_scalar(rows: list[tuple[float, ...]]) -> None:
    E0, u, grad, ds = (np.array(col) for col in zip(*rows, strict=True))
    m_rho = THESIS.inertial_mass
    c0 = THESIS.r0 + THESIS.mass * 9.81 * np.sin(np.arctan(grad))
    c2 = np.full_like(E0, THESIS.r2)
    mo = batch.linear_motion(E0, u, c0, c2, m_rho, ds)
    energy = batch.BatchEnergy(FRICTION, REGEN_ROWS)
    wheel, battery = energy.constant_force(u, E0, mo.E1, mo.b, mo.eta, mo.distance)
    model = EnergyModel(FRICTION, REGEN_ROWS)
    for p in range(len(E0)):
        ref = scalar_motion(
            float(E0[p]), float(u[p]), float(c0[p]), float(c2[p]), m_rho, float(ds[p])
        )
        got = (mo.E1[p], mo.dt[p], mo.distance[p])
        assert close(ref[:3], got, scale=1e-6) <= RTOL
        assert bool(mo.stalled[p]) == ref[3]
        w_ref, b_ref, _ = model.constant_force(
            float(u[p]), float(E0[p]), ref[0], float(mo.b[p]), float(mo.eta[p]), ref[2]
        )
        assert close([w_ref, b_ref], [wheel[p], battery[p]], scale=1.0) <= RTOL


def test_interval_time_near_constant_and_flat_branches() -> None:
    y0 = np.array([10.0, 10.0, 0.0, 5.0])
    y1 = np.array([10.0 + 1e-7, 12.0, 3.0, 2.0])
    b = np.array([1e-9, 0.05, 0.2, -0.01])
    s = np.array([100.0, 440.0, 22.5, 1050.0])
    for eta in (0.0, -6.3e-5):
        got = batch.interval_time(y0, y1, b, eta, s)
        ref = [scalar_time(*args, eta, si) for *args, si in zip(y0, y1, b, s, strict=True)]
        assert close(ref, got) <= RTOL


def test_column_metres_sum_to_distance() -> None:
    route = Route.preset("thesis-1")
    forces, e_start = profiles(route, THESIS, 50, seed=3)
    stepper = batch.BatchStepper(route, THESIS, TABLE9)
    E = e_start
    for i in range(route.n):
        c0 = stepper.c0[i]
        mo = batch.linear_motion(
            E, forces[:, i], c0, stepper.c2[i], stepper.m_rho, np.full_like(E, stepper.lengths[i])
        )
        metres = stepper.energy.column_metres(E, mo.E1, mo.b, mo.eta, mo.distance)
        assert (metres >= 0).all()
        np.testing.assert_allclose(metres.sum(axis=1), mo.distance, rtol=1e-12, atol=1e-9)
        E = np.where(mo.stalled, 0.0, mo.E1)


def test_rejects_vehicles_without_closed_form() -> None:
    route = Route.preset("thesis-1")
    forces = np.zeros((2, route.n))
    with pytest.raises(ValueError, match=r"Vehicle\.r1"):
        batch.simulate_batch(forces, route, THESIS.replace(r1=10.0))
    with pytest.raises(ValueError, match=r"Vehicle\.max_traction_power"):
        batch.simulate_batch(forces, route, THESIS.replace(max_traction_power=3e6))
    with pytest.raises(ValueError, match=r"Vehicle\.max_regen_power"):
        batch.BatchStepper(route, THESIS.replace(max_regen_power=3e6))
    with pytest.raises(ValueError, match="virm6"):
        batch.BatchStepper(route, Vehicle.preset("gpops-virm6"))


def test_rejects_bad_inputs() -> None:
    route = Route.preset("thesis-1")
    with pytest.raises(ValueError, match=r"shape \(K, 20\)"):
        batch.simulate_batch(np.zeros(20), route, THESIS)
    bad = np.zeros((3, route.n))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"forces\[1, 4\]"):
        batch.simulate_batch(bad, route, THESIS)
    too_strong = np.zeros((2, route.n))
    too_strong[1, 3] = 4.5e5
    with pytest.raises(ValueError, match=r"forces\[1, 3\].*force range"):
        batch.simulate_batch(too_strong, route, THESIS)
    with pytest.raises(ValueError, match="e0"):
        batch.simulate_batch(np.zeros((3, route.n)), route, THESIS, e0=-1.0)


def test_single_profile_and_per_train_interval_index() -> None:
    """Trains in different intervals of the route, gathered by index, in one call."""
    route = Route.preset("thesis-2")
    stepper = batch.BatchStepper(route, THESIS, TABLE9)
    scalar = IntervalStepper(route, THESIS, TABLE9)
    idx = np.arange(route.n)
    E0 = np.linspace(0.0, 1200.0, route.n)
    u = np.linspace(-3e5, 4e5, route.n)
    res = stepper.step(idx, E0, u)
    for p in range(route.n):
        ref = scalar.step(p, float(E0[p]), float(u[p]))
        assert (
            close([ref.E1, ref.dt, ref.battery], [res.E1[p], res.dt[p], res.battery[p]], scale=1e-6)
            <= RTOL
        )


@pytest.mark.parametrize("emap", [TABLE9, REGEN_ROWS, TRACTION_ONLY])
def test_energy_at_column_edges(emap: EfficiencyMap) -> None:
    """Starting on, cruising on and ending on an RPM edge picks the scalar model's cells."""
    stepper = IntervalStepper(Route.preset("thesis-1"), FRICTION, emap)
    c0, c2, m_rho, ds = stepper.c0[0], stepper.c2[0], stepper.m_rho, stepper.lengths[0]
    eta = -2.0 * c2 / m_rho
    ph = math.expm1(eta * ds) / eta
    energy = batch.BatchEnergy(FRICTION, emap)
    cases = []
    for e in energy.speed_edges_E:
        cruise = c0 + 2.0 * c2 * e
        for u in (
            cruise,
            cruise + 1e-9,
            cruise - 1e-9,
            cruise + 50.0,
            cruise - 50.0,
            4e5,
            -3e5,
            0.0,
        ):
            cases.append((e, u))
        for E0 in (0.5 * e, 0.9 * e, 1.1 * e, 2.0 * e):  # end exactly on the edge
            cases.append((E0, c0 + m_rho * ((e - E0) / ph - eta * E0)))
    E0 = np.array([c[0] for c in cases])
    u = np.array([c[1] for c in cases])
    mo = batch.linear_motion(E0, u, c0, c2, m_rho, ds)
    wheel, battery = energy.constant_force(u, E0, mo.E1, mo.b, mo.eta, mo.distance)
    for p, (e0, force) in enumerate(cases):
        ref = stepper.step(0, float(e0), float(force))
        assert close([ref.E1, ref.battery], [mo.E1[p], battery[p]], scale=1.0) <= RTOL, p
        assert close([ref.wheel], [wheel[p]], scale=1.0) <= RTOL


def test_simulate_batch_single_profile_and_scalar_start() -> None:
    route = Route.preset("thesis-1")
    forces = np.r_[[4e5] * 6, [2e4] * 11, [-3e5] * 3][None, :]
    traj = batch.simulate_batch(forces, route, THESIS, TABLE9, e0=0.0)
    ref = simulate(forces[0], route, THESIS, TABLE9)
    assert close(ref.t, traj.t[0], scale=1.0) <= RTOL
    assert traj.total_battery_energy[0] == pytest.approx(ref.total_battery_energy, rel=RTOL)
    assert traj.arrival_time[0] == pytest.approx(ref.arrival_time, rel=RTOL)
