"""The supervision rules (:mod:`limetime_env.supervision`) on the environment's own states:
exact, minimal (each checked against the environment's own steps)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from agents.envs import EnvConfig
from limetime_env.supervision import (
    RouteContext,
    approach_action,
    arrival_action,
    constant_stop_force,
    curve_action,
    stop_action,
)

CONFIG = EnvConfig("thesis-1", "thesis", None)


def _arrival(env, action: float) -> float:
    """Arrival time after ``action`` in the second-to-last interval and an exact stop, in a
    copy of the environment itself (independent of the guard's own probe)."""
    sim = copy.deepcopy(env.unwrapped)
    _, _, _, _, info = sim.step(np.array([action], np.float32))
    _, _, _, _, info = sim.step(np.array([stop_action(_ctx(sim), info)], np.float32))
    return float(info["t"])


def _ctx(env) -> RouteContext:
    return RouteContext.of(env)


def _at(env, interval: int, speed: float, time_used: float):
    return env.reset(options={"interval": interval, "speed": speed, "time_used": time_used})


def test_arrival_guard_raises_a_late_action_just_enough() -> None:
    env = CONFIG.make()
    n = env.unwrapped.route.n
    obs, info = _at(env, n - 2, 15.0, 520.0)  # 1 km and 80 s left at 54 km/h
    deadline = env.unwrapped.route.trip_time
    assert _arrival(env, -0.2) > deadline  # braking now is late
    a = arrival_action(_ctx(env), info, -0.2)
    assert a is not None and a > -0.2
    assert _arrival(env, a) <= deadline
    assert _arrival(env, a - 1e-4) > deadline  # and no more than needed
    # An action that is on time already is left alone; other intervals are not the guard's.
    assert arrival_action(_ctx(env), info, 1.0) is None
    obs, info = _at(env, n - 3, 15.0, 520.0)
    assert arrival_action(_ctx(env), info, -0.2) is None


def test_arrival_guard_returns_full_traction_when_nothing_is_in_time() -> None:
    env = CONFIG.make()
    obs, info = _at(env, env.unwrapped.route.n - 2, 5.0, 590.0)
    assert arrival_action(_ctx(env), info, 0.0) == 1.0


def test_curve_guard_keeps_the_train_below_the_braking_curve() -> None:
    env = CONFIG.make()
    base = env.unwrapped
    n = base.route.n
    curve = _ctx(env).curve
    speed = float(np.sqrt(2.0 * curve[n - 3] * 0.999))  # just below the curve, 1.5 km out
    obs, info = _at(env, n - 3, speed, 400.0)
    a = curve_action(_ctx(env), info, 1.0)
    assert a is not None and a < 1.0
    _, _, _, _, after = env.step(np.array([a], np.float32))
    assert after["E"] <= curve[n - 2] * (1 + 1e-6)
    # From there full braking still stops at the platform: no overrun.
    done = False
    while not done:
        _, _, term, trunc, after = env.step(np.array([-1.0], np.float32))
        done = term or trunc
    assert after["overrun"] == pytest.approx(0.0, abs=1e-6)
    # A coasting action that stays below the curve is left alone; the last interval is the
    # stop guard's.
    obs, info = _at(env, 5, 20.0, 100.0)
    assert curve_action(_ctx(env), info, 0.0) is None
    obs, info = _at(env, n - 1, 20.0, 560.0)
    assert curve_action(_ctx(env), info, 1.0) is None


def _drive(env, actions) -> dict:
    """Apply ``actions`` in turn from the current state; the last step's info."""
    for a in actions:
        _, _, _, _, info = env.step(np.array([a], np.float32))
    return info


def test_constant_stop_force_stops_exactly_at_the_platform() -> None:
    env = CONFIG.make()
    base = env.unwrapped
    n = base.route.n
    obs, info = _at(env, n - 4, 20.0, 400.0)  # 2 km out at 72 km/h
    braking = base.vehicle.brake_force_limit(20.0)
    u, duration = constant_stop_force(_ctx(env).stepper, n - 4, float(info["E"]), 0.0, braking)
    assert -braking < u < 0.0
    # Independent replay in the environment: the same force in every interval. The first
    # three are plain constant-force steps, and the stop rule of the last one asks for the same
    # force again (to the bisection's resolution), so the environment never intervenes.
    before = _drive(env, [base.force_to_action(u, math.sqrt(2 * float(info["E"])))])
    for _ in range(2):
        before = _drive(env, [base.force_to_action(u, float(before["v"]))])
    last = stop_action(_ctx(env), before)
    assert last * base.vehicle.brake_force_limit(float(before["v"])) == pytest.approx(u, rel=1e-6)
    after = _drive(env, [last])
    assert after["u"] == pytest.approx(u, rel=1e-5) and after["arrived"]
    assert after["overrun"] == pytest.approx(0.0, abs=1e-6)
    assert after["t"] == pytest.approx(400.0 + duration, abs=1e-2)  # ends at v ≈ 0: sensitive
    # Out of reach: coasting from a crawl already stops short, full braking cannot stop in time.
    obs, info = _at(env, n - 4, 2.0, 400.0)
    assert constant_stop_force(_ctx(env).stepper, n - 4, float(info["E"]), 0.0, braking) is None
    obs, info = _at(env, n - 1, 49.0, 400.0)
    assert constant_stop_force(_ctx(env).stepper, n - 1, float(info["E"]), 0.0, braking) is None


def test_approach_controller_takes_over_braking_only_when_asked_and_in_time() -> None:
    env = CONFIG.make()
    base = env.unwrapped
    n = base.route.n
    obs, info = _at(env, n - 4, 20.0, 380.0)  # 2 km and 220 s left: constant braking is in time
    braking = base.vehicle.brake_force_limit(20.0)
    u, _ = constant_stop_force(_ctx(env).stepper, n - 4, float(info["E"]), 0.0, braking)
    brake = u / braking  # the constant brake as an action (< 0)
    # Traction or a brake lighter than `share` of the constant brake: the driver's own action.
    assert approach_action(_ctx(env), info, 0.3, 0.5, engaged=False) is None
    assert approach_action(_ctx(env), info, 0.4 * brake, 0.5, engaged=False) is None
    # Braking at least that share: the constant brake itself, whatever the driver asked.
    assert approach_action(_ctx(env), info, 0.6 * brake, 0.5, engaged=False) == pytest.approx(brake)
    assert approach_action(_ctx(env), info, -1.0, 0.5, engaged=False) == pytest.approx(brake)
    # Engaged, it brakes whatever the driver does.
    assert approach_action(_ctx(env), info, 0.3, 0.5, engaged=True) == pytest.approx(brake)
    # Braking constantly from here would be late: not yet.
    late = dict(info, t=base.route.trip_time - 100.0)
    assert approach_action(_ctx(env), late, -1.0, 0.5, engaged=False) is None


def test_arrival_probe_is_the_environments_own_two_steps() -> None:
    from limetime_env.supervision import arrival_time

    env = CONFIG.make()
    n = env.unwrapped.route.n
    for speed, used in ((15.0, 520.0), (30.0, 500.0), (8.0, 450.0)):
        _, info = _at(env, n - 2, speed, used)
        for a in (-0.6, -0.2, 0.0, 0.37, 1.0):
            sim = copy.deepcopy(env.unwrapped)
            _, _, stalled, _, after = sim.step(np.array([a], np.float32))
            expected = math.inf if stalled else _arrival(env, a)
            assert arrival_time(_ctx(env), info, a) == expected
