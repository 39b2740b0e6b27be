"""One owner per equation: the interval coefficients hold η, φ, the closed-form predicate, the
end energy and the force that reaches a target, in scalar and batched form, and every caller
(simulator, environment, vector environment, expert, drivers' guards) gets the same numbers."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from limetime_env import Route, Segment, Vehicle, physics
from limetime_env.envs import LiMETIMEEnv, rules
from limetime_env.simulator import IntervalStepper

THESIS = Vehicle.preset("thesis")
VIRM6 = Vehicle.preset("gpops-virm6")
BENDS = Route(
    name="bends",
    segments=(
        Segment(length=400.0, gradient=0.006, speed_limit=40.0, curve_radius=350.0),
        Segment(length=600.0, gradient=-0.004, speed_limit=45.0, tunnel_cross_section=60.0),
        Segment(length=500.0, gradient=0.0, speed_limit=30.0, curve_radius=250.0),
    ),
    trip_time=200.0,
)


def test_eta_and_phi_are_the_formulas_of_spec_3() -> None:
    co = physics.interval_coefficients(Route.preset("thesis-2"), THESIS)
    eta = -2.0 * co.c2 / co.m_rho
    np.testing.assert_array_equal(co.eta, eta)
    assert co.eta[0] == pytest.approx(-4.417e-5 / 1.06, rel=1e-12)  # −a2/ρ
    expected = np.expm1(eta * co.lengths) / eta
    np.testing.assert_allclose(co.phi, expected, rtol=1e-15)
    assert co.etas == tuple(co.eta) and co.phis == tuple(co.phi)
    assert physics.phi(0.0, 7.0) == 7.0
    assert physics.phi(-1e-300, 7.0) == pytest.approx(7.0)
    np.testing.assert_array_equal(physics.phi_batch(np.array([0.0, -1e-3]), 2.0)[0], 2.0)
    assert physics.phi_batch(np.array([-1e-3]), 2.0)[0] == pytest.approx(physics.phi(-1e-3, 2.0))


def test_scalar_and_batched_forms_agree_and_force_to_inverts_end_energy() -> None:
    co = physics.interval_coefficients(BENDS, THESIS)
    rng = np.random.default_rng(3)
    i = rng.integers(0, co.n, 64)
    E0 = rng.uniform(0.0, 800.0, 64)
    u = rng.uniform(THESIS.u_min, THESIS.u_max, 64)
    E1 = co.end_energies(i, E0, u)
    scalar = [co.end_energy(int(k), float(e), float(f)) for k, e, f in zip(i, E0, u, strict=True)]
    np.testing.assert_array_equal(E1, scalar)
    back = co.forces_to(i, E0, E1)
    np.testing.assert_allclose(back, u, rtol=0, atol=1e-6)
    assert co.force_to(int(i[0]), float(E0[0]), float(E1[0])) == pytest.approx(u[0], abs=1e-6)


def test_the_closed_form_predicate_has_one_definition() -> None:
    powered = THESIS.replace(max_traction_power=5e6)
    davis = THESIS.replace(r1=50.0)
    for vehicle, expected in ((THESIS, True), (powered, False), (davis, False), (VIRM6, False)):
        co = physics.interval_coefficients(BENDS, vehicle)
        assert physics.closed_form_applies(vehicle) is expected
        assert co.closed_form is expected  # a power envelope counts, not only r1
        assert IntervalStepper(BENDS, vehicle).closed_form is expected
    from expert.formulations.exact.closed_form import is_closed_form

    assert is_closed_form is physics.closed_form_applies
    # Curves and tunnels only change c0 and c2: the closed form still applies there.
    assert physics.interval_coefficients(BENDS, THESIS).closed_form


def test_the_closed_form_step_reads_the_coefficients() -> None:
    stepper = IntervalStepper(BENDS, THESIS)
    co = stepper.coefficients
    for i in range(BENDS.n):
        res = stepper.step(i, 120.0, 1e5)
        assert res.E1 == co.end_energy(i, 120.0, 1e5)  # same bits
    assert stepper.eta is co.etas and stepper.phi is co.phis


@pytest.mark.parametrize("vehicle", [THESIS, VIRM6], ids=["closed form", "general"])
def test_force_to_reaches_the_target_or_the_nearest_bound(vehicle: Vehicle) -> None:
    stepper = IntervalStepper(BENDS, vehicle)
    E0, target = 0.5 * 15.0**2, 0.5 * 12.0**2
    u = stepper.force_to(1, E0, target, vehicle.u_min, vehicle.u_max)
    assert vehicle.u_min < u < vehicle.u_max
    assert stepper.step(1, E0, u).E1 == pytest.approx(target, abs=1e-8)
    assert stepper.force_to(1, E0, 1e6, vehicle.u_min, vehicle.u_max) == vehicle.u_max
    assert stepper.force_to(1, E0, target, 0.9 * vehicle.u_max, vehicle.u_max) == (
        0.9 * vehicle.u_max
    )


def test_protection_guards_and_expert_use_the_same_force() -> None:
    from agents.forces import force_to_reach
    from expert.formulations.exact.general import true_force

    stepper = IntervalStepper(BENDS, THESIS)
    co = stepper.coefficients
    E0, target = 300.0, 200.0
    u = co.force_to(2, E0, target)
    c0, c2, ds = stepper.c0[2], stepper.c2[2], stepper.lengths[2]
    assert rules.closed_form_force(E0, target, c0, c2, stepper.m_rho, ds) == u
    assert force_to_reach(stepper, 2, E0, target, THESIS.u_min, THESIS.u_max) == u
    general = IntervalStepper(BENDS, VIRM6)
    u_g, dt = true_force(general, 2, E0, target, VIRM6.u_min, VIRM6.u_max)
    u_a = force_to_reach(general, 2, E0, target, VIRM6.u_min, VIRM6.u_max)
    assert u_g == pytest.approx(u_a, rel=1e-6)  # one root-finder, to each caller's tolerance
    assert general.step(2, E0, u_a).E1 == pytest.approx(target, abs=1e-9)
    assert math.isfinite(dt) and general.step(2, E0, u_g).E1 == pytest.approx(target, rel=1e-6)


def test_env_protection_lands_on_the_coefficients_force() -> None:
    env = LiMETIMEEnv(route=BENDS, vehicle=THESIS, efficiency_map=None)
    env.reset(options={"speed": 30.0, "interval": 1})
    _, _, _, _, info = env.step(np.array([1.0]))  # ends above the next limit: protected
    assert info["intervention_kind"] == rules.LIMIT
    co = env.course.coefficients
    assert info["u"] == co.force_to(1, 0.5 * 30.0**2, env.course.targets[1])


def test_two_force_classes_have_two_names() -> None:
    from limetime_env import numerical

    assert not hasattr(numerical, "ForceEnvelope")
    assert hasattr(numerical, "AppliedForceLaws") and hasattr(rules, "ForceEnvelope")


def test_two_minimum_running_times_have_two_names() -> None:
    from expert.formulations.exact import closed_form as exact
    from limetime_env.min_time import minimum_running_time

    assert not hasattr(exact, "minimum_running_time")
    route = Route.preset("thesis-1")
    continuous = minimum_running_time(route, THESIS)
    plan = exact.minimum_plan_running_time(route, THESIS)
    assert continuous <= plan <= continuous * 1.2  # one force per interval is never faster


def test_comfort_weight_defaults_name_the_owner() -> None:
    from expert.formulations.exact.closed_form import solve_closed_form
    from expert.formulations.exact.general import solve_general
    from expert.policy import ExpertPolicy
    from limetime_env.constants import COMFORT_LAMBDA

    for fn in (solve_closed_form, solve_general):
        assert inspect.signature(fn).parameters["comfort"].default == COMFORT_LAMBDA
    assert inspect.signature(ExpertPolicy).parameters["comfort"].default is None
