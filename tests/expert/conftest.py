"""Shared fixtures of the expert tests: toy instances with hand-computed optima."""

from __future__ import annotations

import pytest

from limetime_env import Route, Segment, Vehicle

TOY_VEHICLE = Vehicle(
    name="toy",
    mass=1e5,
    rho=1.0,
    r0=1000.0,
    r1=0.0,
    r2=0.0,
    max_traction_force=1e5,
    max_regen_force=1e5,
    max_friction_brake_force=0.0,
    max_speed=50.0,
)
"""No quadratic resistance (η = 0): ``E_{i+1} = E_i + Δs (u − r0)/m``."""

L = 1000.0
"""Segment length of the toys [m]."""

# Table 7 values used by hand below: f(E) = α E + β per region.
F0 = 0.0746  # f(0), region 1
F50 = -0.3525e-3 * 50 + 0.0746  # region 1
F100 = -0.3525e-3 * 100 + 0.0746  # region 1
F200 = -0.0184e-3 * 200 + 0.0262  # region 2


def _one_segment() -> Route:
    """10 → 20 m/s over one flat segment; the deadline is the PWA time, so all is forced.

    ``u = r0 + m (E1 − E0)/L = 1000 + 1e5 · 150/1000 = 16 000 N``, energy ``u L = 16 MJ``.
    """
    return Route(
        name="toy-1",
        segments=(Segment(L, speed_limit=50.0),),
        trip_time=L * (F50 + F200),
        v_start=10.0,
        v_end=20.0,
    )


def _two_segments() -> Route:
    """Standstill to standstill over two flat segments, deadline forcing ``E_1 = 100``.

    ``T = L (f(0) + f(100)) · 2``; forces ``u0 = r0 + m E1/L = 11 000 N``,
    ``u1 = r0 − m E1/L = −9000 N``; objective ``L (u0 + u1) + λ |u1 − u0|``
    ``= 2 MJ + 500 · 20 000 = 12 MJ`` (λ = 500).
    """
    return Route(
        name="toy-2",
        segments=(Segment(L, speed_limit=50.0),) * 2,
        trip_time=2 * L * (F0 + F100),
    )


@pytest.fixture
def toy() -> Vehicle:
    """The toy vehicle (no quadratic resistance)."""
    return TOY_VEHICLE


@pytest.fixture
def one_segment() -> Route:
    """See :func:`_one_segment`."""
    return _one_segment()


@pytest.fixture
def two_segments() -> Route:
    """See :func:`_two_segments`."""
    return _two_segments()
