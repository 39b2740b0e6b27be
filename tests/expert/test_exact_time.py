"""The exact interval time T_i(E_i, E_{i+1}): quadrature, simulator, gradient, convexity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from expert.blocks.interval_time import IntervalShape, tangent_cut
from limetime_env import Route, Vehicle
from limetime_env.dynamics import interval_time, linear_motion
from limetime_env.physics import interval_coefficients

THESIS_ETA = -4.417e-5 / 1.06
POINTS = [
    (145.0, 145.0),
    (100.0, 150.0),
    (150.0, 100.0),
    (0.0, 50.0),
    (50.0, 0.0),
    (0.5, 800.0),
    (800.0, 0.5),
    (1e-4, 300.0),
    (200.0, 200.0001),
]


def quad_time(shape: IntervalShape, E0: float, E1: float) -> float:
    """Independent quadrature of ∫ ds / √(2 E(s)) with E(s) = w0 E0 + w1 E1."""

    def f(s: float) -> float:
        w0, w1 = shape.weights(s)
        return 1.0 / math.sqrt(2.0 * (float(w0) * E0 + float(w1) * E1))

    return quad(f, 0.0, shape.length, limit=400, epsabs=0.0, epsrel=1e-12)[0]


@pytest.mark.parametrize("E0,E1", POINTS)
def test_time_matches_quadrature_and_closed_form(E0: float, E1: float) -> None:
    shape = IntervalShape(500.0, THESIS_ETA)
    T = shape.time(E0, E1)
    assert T == pytest.approx(quad_time(shape, E0, E1), rel=1e-9)
    b = (E1 - E0) / shape.phi - shape.eta * E0
    closed = interval_time(math.sqrt(2 * E0), math.sqrt(2 * E1), b, shape.eta, shape.length)
    assert T == pytest.approx(closed, rel=1e-12)


def test_time_matches_simulator_step() -> None:
    veh = Vehicle.preset("thesis")
    route = Route.preset("thesis-3")
    co = interval_coefficients(route, veh)
    rng = np.random.default_rng(0)
    for _ in range(20):
        E0, E1 = rng.uniform(5.0, 1000.0, size=2)
        i = int(rng.integers(route.n))
        eta = -2.0 * co.c2[i] / co.m_rho
        shape = IntervalShape(float(route.lengths[i]), float(eta))
        u = co.m_rho / shape.phi * (E1 - shape.decay * E0) + co.c0[i]  # the exact recursion
        E_end, dt, _, stalled = linear_motion(E0, u, co.c0[i], co.c2[i], co.m_rho, shape.length)
        assert not stalled
        assert E_end == pytest.approx(E1, rel=1e-10)
        assert shape.time(E0, E1) == pytest.approx(dt, rel=1e-10)


def test_weights_are_nonnegative_and_sum_to_one() -> None:
    shape = IntervalShape(750.0, THESIS_ETA)
    s = np.linspace(0.0, 750.0, 31)
    w0, w1 = shape.weights(s)
    assert (w0 >= -1e-15).all() and (w1 >= -1e-15).all()
    np.testing.assert_allclose(w0 + w1, 1.0, atol=1e-14)


@pytest.mark.parametrize("E0,E1", [p for p in POINTS if min(p) > 1e-3])
def test_gradient_matches_finite_differences(E0: float, E1: float) -> None:
    shape = IntervalShape(500.0, THESIS_ETA)
    T, g0, g1 = shape.time_and_gradient(E0, E1)
    h = 1e-6
    fd0 = (shape.time(E0 * (1 + h), E1) - shape.time(E0 * (1 - h), E1)) / (2 * h * E0)
    fd1 = (shape.time(E0, E1 * (1 + h)) - shape.time(E0, E1 * (1 - h))) / (2 * h * E1)
    assert g0 == pytest.approx(fd0, rel=1e-6)
    assert g1 == pytest.approx(fd1, rel=1e-6)
    assert E0 * g0 + E1 * g1 == pytest.approx(-T / 2, rel=1e-9)  # homogeneity −1/2


def test_standstill_tangent_is_exact_1d() -> None:
    shape = IntervalShape(500.0, THESIS_ETA)
    cut = tangent_cut(shape, 0, 0.0, 200.0)
    assert cut.standstill == "start" and cut.g0 == 0.0
    for E1 in (20.0, 100.0, 200.0, 600.0):
        assert cut.value(0.0, E1) <= shape.time(0.0, E1) + 1e-12
    assert cut.value(0.0, 200.0) == pytest.approx(shape.time(0.0, 200.0), rel=1e-14)
    # T(0, E1) = K / sqrt(E1): the 1-D tangent slope is −T/(2 E1)
    assert shape.time(0.0, 50.0) * math.sqrt(50.0) == pytest.approx(
        shape.time(0.0, 800.0) * math.sqrt(800.0), rel=1e-12
    )


def test_tangent_cuts_are_lower_bounds_at_random_points() -> None:
    rng = np.random.default_rng(1)
    shape = IntervalShape(600.0, THESIS_ETA)
    for _ in range(50):
        a = rng.uniform(0.5, 1200.0, size=2)
        cut = tangent_cut(shape, 0, float(a[0]), float(a[1]))
        for b in rng.uniform(0.0, 1250.0, size=(20, 2)):
            if b.max() <= 0:
                continue
            assert cut.value(*b) <= shape.time(*b) * (1 + 1e-10) + 1e-10
