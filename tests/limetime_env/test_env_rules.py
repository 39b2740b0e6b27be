"""Each transition rule of LiMETIME-v0 (speed limit, full brake, final stop, overrun, stall,
deadline), checked against the exact simulator and the closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from limetime_env import Route, Segment, Vehicle
from limetime_env.dynamics import E_TOL
from limetime_env.envs import LiMETIMEEnv, costs, rules
from limetime_env.simulator import IntervalStepper

THESIS = Vehicle.preset("thesis")
ENVELOPE = rules.ForceEnvelope.of(THESIS)


def route_of(specs, trip_time=5_000.0, v_end=0.0, name="test"):
    """Route from ``(length_m, gradient, limit_mps)`` triples."""
    segs = tuple(Segment(length=ds, gradient=g, speed_limit=v) for ds, g, v in specs)
    return Route(name=name, segments=segs, trip_time=trip_time, v_end=v_end)


def act(a):
    return np.array([a], dtype=np.float64)


def drive(env, actions, **reset_kwargs):
    env.reset(**reset_kwargs)
    infos = []
    for a in actions:
        *_, terminated, _, info = env.step(act(a))
        infos.append(info)
        if terminated:
            break
    return infos


# ---------------------------------------------------------------------------- pure rules
def test_action_force_round_trip_with_power_envelope():
    env = rules.ForceEnvelope(4e5, 2e6, 2e5, 1e6, 1e5)
    for v in (0.0, 1.0, 5.0, 30.0):
        for a in (-1.0, -0.3, 0.0, 0.4, 1.0):
            u = rules.action_to_force(a, v, env)
            assert rules.force_to_action(u, v, env) == pytest.approx(a, abs=1e-15)
    assert env.traction(20.0) == 1e5 and env.braking(20.0) == 5e4 + 1e5
    assert env.traction(0.0) == 4e5 and env.braking(0.0) == 3e5
    assert rules.force_to_action(-3e5, 10.0, THESIS) == -1.0


def test_end_bounds_use_next_limit_and_final_stop():
    targets, triggers = rules.end_bounds((20.0, 10.0, 30.0), v_end=1.0)
    assert targets == (50.0, 50.0, 0.5)
    assert all(tr > ta for ta, tr in zip(targets, triggers, strict=True))
    assert triggers[0] == pytest.approx(0.5 * (10.0 + rules.SPEED_TOL) ** 2)
    assert rules.end_bounds((5.0,), 0.0)[1] == (E_TOL,)


@pytest.mark.parametrize("E0, target", [(0.0, 100.0), (200.0, 50.0), (300.0, 0.0), (80.0, 80.0)])
def test_closed_form_force_hits_target_in_the_exact_step(E0, target):
    route = route_of([(500.0, 0.004, 40.0)])
    stepper = IntervalStepper(route, THESIS)
    u = rules.closed_form_force(E0, target, stepper.c0[0], stepper.c2[0], stepper.m_rho, 500.0)
    res = stepper.step(0, E0, u)
    assert not res.stalled
    assert res.E1 == pytest.approx(target, abs=1e-9)


@pytest.mark.parametrize("target", [0.0, 60.0])
def test_bracket_force_matches_the_closed_form(target):
    route = route_of([(400.0, -0.002, 40.0)])
    stepper = IntervalStepper(route, THESIS)
    E0 = 150.0
    exact = rules.closed_form_force(E0, target, stepper.c0[0], stepper.c2[0], stepper.m_rho, 400.0)
    assert -3e5 < exact < 0.0
    trigger = max(target + E_TOL, 0.5 * (math.sqrt(2 * target) + rules.SPEED_TOL) ** 2)

    def end_state(u):
        r = stepper.step(0, E0, u)
        return r.E1, r.stalled

    u = rules.bracket_force(end_state, -3e5, 4e5, target, trigger)
    assert u == pytest.approx(exact, rel=1e-6, abs=1e-3)
    e1, stalled = end_state(u)
    assert not stalled and abs(e1 - target) <= trigger - target


def test_reward_weights_validation():
    assert costs.reward_weights(None) == dict(costs.DEFAULT_REWARD_WEIGHTS)
    assert costs.reward_weights({"lateness": 3})["lateness"] == 3.0
    with pytest.raises(ValueError, match=r"unknown reward terms \['late'\]; valid terms"):
        costs.reward_weights({"late": 1.0})
    with pytest.raises(ValueError, match="finite"):
        costs.reward_weights({"energy": float("nan")})


# ---------------------------------------------------------------------------- speed limit
LIMIT_DROP = route_of([(500.0, 0.0, 30.0)] * 3 + [(500.0, 0.0, 25.0)] * 3)


def test_speed_limit_reduces_traction_just_enough():
    env = LiMETIMEEnv(route=LIMIT_DROP, efficiency_map=None)
    infos = drive(env, [1.0, 1.0, 1.0, 1.0])
    stepper = env.course.stepper
    # Interval 0 under full traction reaches ~28 m/s < 30: no intervention.
    assert infos[0]["intervention_kind"] == "" and infos[0]["intervention"] == 0.0
    # Interval 1 would exceed 30 m/s: traction reduced, end speed exactly on the limit.
    assert infos[1]["intervention_kind"] == "speed_limit"
    assert infos[1]["v"] == pytest.approx(30.0, abs=1e-9)
    assert -4e5 < infos[1]["intervention"] < 0.0
    assert infos[1]["u"] == pytest.approx(infos[1]["u_requested"] + infos[1]["intervention"])
    # Interval 2 ends where the 25 m/s segment starts: braking added.
    assert infos[2]["intervention_kind"] == "speed_limit"
    assert -3e5 < infos[2]["u"] < 0.0 and infos[2]["v"] == pytest.approx(25.0, abs=1e-9)
    # The reported force is what the exact step applies.
    e1 = stepper.step(2, 0.5 * infos[1]["v"] ** 2, infos[2]["u"]).E1
    assert e1 == pytest.approx(0.5 * 25.0**2, abs=1e-9)
    assert infos[2]["costs"]["intervention"] == pytest.approx(
        abs(infos[2]["intervention"]) * 500.0 / 1e6
    )
    assert all(x["overspeed"] == 0.0 for x in infos)


def test_vehicle_max_speed_is_a_limit():
    route = route_of([(3_000.0, -0.01, 80.0)] * 3)
    env = LiMETIMEEnv(route=route, vehicle=THESIS.replace(max_speed=25.0), efficiency_map=None)
    infos = drive(env, [1.0, 1.0])
    assert infos[0]["intervention_kind"] == "speed_limit"
    assert infos[0]["v"] == pytest.approx(25.0, abs=1e-9)


def test_full_brake_when_the_limit_cannot_be_kept_reports_overspeed():
    # 40 m/s into a 10 m/s segment with only 50 m to brake.
    route = route_of(
        [(2_000.0, 0.0, 45.0), (50.0, 0.0, 45.0), (3_000.0, 0.0, 10.0), (500.0, 0, 10.0)]
    )
    env = LiMETIMEEnv(route=route, efficiency_map=None)
    env.reset(options={"speed": 40.0})
    env.step(act(0.0))
    *_, info = env.step(act(0.5))
    assert info["intervention_kind"] == "full_brake"
    assert info["u"] == -3e5
    assert info["overspeed"] == pytest.approx(info["v"] - 10.0) and info["overspeed"] > 5.0
    assert info["rewards"]["overspeed"] == pytest.approx(-100.0 * info["overspeed"])
    # Entering above the limit, the next interval brakes to the limit at its end.
    *_, info = env.step(act(1.0))
    assert info["intervention_kind"] == "speed_limit" and info["v"] <= 10.0 + 1e-9


def test_steep_descent_overspeeds_even_under_full_braking():
    # 60 ‰ down: gravity (412 kN) beats full braking (300 kN) plus resistance.
    route = route_of([(5_000.0, -0.06, 20.0), (2_000.0, 0.0, 20.0)])
    env = LiMETIMEEnv(route=route, efficiency_map=None)
    infos = drive(env, [0.2])
    assert infos[0]["intervention_kind"] == "full_brake" and infos[0]["overspeed"] > 0.0


def test_route_the_vehicle_cannot_drive_is_rejected_with_the_reasons():
    # The stop at the end of a 60 ‰ descent is out of reach of the brakes.
    with pytest.raises(ValueError, match=r"cannot be driven .* full braking cannot"):
        LiMETIMEEnv(route=route_of([(5_000.0, -0.06, 20.0)] * 2))


# ---------------------------------------------------------------------------- final stop
def test_final_stop_brakes_exactly_to_standstill():
    env = LiMETIMEEnv(route="thesis-1")
    infos = drive(env, [0.5] + [0.04] * 18 + [0.0])
    last = infos[-1]
    assert len(infos) == 20 and last["arrived"] and not last["stalled"]
    assert last["intervention_kind"] == "stop" and last["u"] < 0.0
    assert last["E"] <= E_TOL and last["overrun"] == 0.0
    assert last["arrival_time"] == last["t"]
    assert last["interval"] == 20 and last["position"] == 10_000.0


def test_overrun_when_full_braking_cannot_stop():
    route = route_of([(3_000.0, 0.0, 40.0), (60.0, 0.0, 40.0)])
    env = LiMETIMEEnv(route=route, efficiency_map=None)
    infos = drive(env, [1.0, -0.2])
    last = infos[-1]
    assert last["arrived"] and last["intervention_kind"] == "full_brake"
    assert last["u"] == -3e5 and last["overrun"] == pytest.approx(last["v"]) and last["v"] > 5
    assert last["rewards"]["overrun"] == pytest.approx(-100.0 * last["overrun"])
    assert "overrun" in env.render() if env.render_mode else True


def test_v_end_above_zero_is_targeted_and_slower_arrival_allowed():
    route = route_of([(2_000.0, 0.0, 30.0), (1_500.0, 0.0, 30.0)], v_end=2.0)
    env = LiMETIMEEnv(route=route, efficiency_map=None)
    fast = drive(env, [0.3, 0.0])[-1]
    assert fast["intervention_kind"] == "stop" and fast["v"] == pytest.approx(2.0, abs=1e-9)
    v1 = drive(env, [0.3])[0]["v"]
    stepper = env.course.stepper
    u_slow = rules.closed_form_force(
        0.5 * v1**2, 0.5, stepper.c0[1], stepper.c2[1], stepper.m_rho, 1_500.0
    )
    env.reset()
    env.step(act(0.3))
    *_, slow = env.step(act(env.force_to_action(u_slow)))
    assert slow["arrived"] and slow["intervention_kind"] == "" and slow["v"] == pytest.approx(1.0)


# ---------------------------------------------------------------------------- stall
def test_braking_at_standstill_is_a_stall():
    env = LiMETIMEEnv(route="thesis-1")
    env.reset()
    obs, reward, terminated, truncated, info = env.step(act(-0.5))
    assert terminated and not truncated and info["stalled"] and not info["arrived"]
    assert info["position"] == 0.0 and info["interval"] == 0 and info["t"] == 0.0
    assert info["costs"]["stall"] == pytest.approx(1.0 + 10.0)
    assert reward == pytest.approx(-100.0 * 11.0)
    assert env.observation_space.contains(obs)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(act(0.0))


def test_stall_mid_route_terminates_with_position_and_lateness_so_far():
    env = LiMETIMEEnv(route="thesis-1", efficiency_map=None)
    infos = drive(env, [0.2, -1.0], options={"time_used": 650.0})
    info = infos[-1]
    assert info["stalled"] and 500.0 < info["position"] < 1_000.0
    assert info["lateness"] == pytest.approx(info["t"] - 600.0)
    assert info["costs"]["stall"] == pytest.approx(1.0 + (10_000.0 - info["position"]) / 1e3)


def test_stopping_short_of_the_end_within_1_cm_counts_as_arrival():
    route = route_of([(1_000.0, 0.0, 30.0), (500.0, 0.0, 30.0)])
    for short, arrived in ((0.004, True), (1.0, False)):
        env = LiMETIMEEnv(route=route, efficiency_map=None)
        env.reset()
        env.step(act(0.3))
        st = env.course.stepper
        u = rules.closed_form_force(env._E, 0.0, st.c0[1], st.c2[1], st.m_rho, 500.0 - short)
        *_, terminated, _, info = env.step(act(env.force_to_action(u)))
        assert terminated and info["arrived"] is arrived and info["stalled"] is not arrived
        assert info["position"] == pytest.approx(1_500.0 - short, abs=1e-6)


# ---------------------------------------------------------------------------- deadline
def test_lateness_is_exact_arrival_minus_deadline():
    env = LiMETIMEEnv(route="thesis-1", efficiency_map=None)
    infos = drive(env, [0.3] + [0.03] * 18 + [0.0])
    last = infos[-1]
    assert last["arrived"] and last["arrival_time"] > 600.0
    assert last["lateness"] == pytest.approx(last["arrival_time"] - 600.0)
    assert last["rewards"]["lateness"] == pytest.approx(-10.0 * last["lateness"])
    assert all(x["lateness"] == 0.0 for x in infos[:-1])


def test_power_limited_vehicle_uses_the_bracketed_exact_step():
    virm = Vehicle.preset("gpops-virm6")  # Davis r1 > 0, power envelopes: the numerical path
    route = route_of([(2_000.0, 0.0, 30.0)] * 3 + [(2_000.0, 0.0, 20.0)] * 2, trip_time=3_000.0)
    env = LiMETIMEEnv(route=route, vehicle=virm, efficiency_map=None)
    assert not env.course.closed_form
    infos = drive(env, [1.0, 1.0, 1.0, 0.0, 0.0])
    kinds = [x["intervention_kind"] for x in infos]
    assert kinds == ["speed_limit", "speed_limit", "speed_limit", "", "stop"]
    assert infos[0]["v"] == pytest.approx(30.0, abs=1e-6)
    assert infos[2]["v"] == pytest.approx(20.0, abs=1e-6) and infos[2]["u"] < 0.0
    last = infos[-1]
    assert last["arrived"] and last["E"] <= 1e-6 and last["overrun"] == 0.0
    # Available forces follow the power envelope at the start speed of the interval.
    v = infos[2]["v"]
    assert infos[3]["u_requested"] == 0.0
    assert env.force_to_action(3_129_277.0 / v, speed=v) == pytest.approx(1.0)
