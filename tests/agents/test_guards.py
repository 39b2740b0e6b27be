"""The learned drivers' station-approach guards (:mod:`agents.forces`): exact, minimal."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from agents.envs import EnvConfig
from agents.forces import arrival_action, course_braking_curve, curve_action, stop_action

CONFIG = EnvConfig("thesis-1", "thesis", None)


def _arrival(env, action: float) -> float:
    """Arrival time after ``action`` in the second-to-last interval and an exact stop."""
    sim = copy.deepcopy(env.unwrapped)
    _, _, _, _, info = sim.step(np.array([action], np.float32))
    _, _, _, _, info = sim.step(np.array([stop_action(sim, info)], np.float32))
    return float(info["t"])


def _at(env, interval: int, speed: float, time_used: float):
    return env.reset(options={"interval": interval, "speed": speed, "time_used": time_used})


def test_arrival_guard_raises_a_late_action_just_enough() -> None:
    env = CONFIG.make()
    n = env.unwrapped.route.n
    obs, info = _at(env, n - 2, 15.0, 520.0)  # 1 km and 80 s left at 54 km/h
    deadline = env.unwrapped.route.trip_time
    assert _arrival(env, -0.2) > deadline  # braking now is late
    a = arrival_action(env, info, -0.2)
    assert a is not None and a > -0.2
    assert _arrival(env, a) <= deadline
    assert _arrival(env, a - 1e-4) > deadline  # and no more than needed
    # An action that is on time already is left alone; other intervals are not the guard's.
    assert arrival_action(env, info, 1.0) is None
    obs, info = _at(env, n - 3, 15.0, 520.0)
    assert arrival_action(env, info, -0.2) is None


def test_arrival_guard_returns_full_traction_when_nothing_is_in_time() -> None:
    env = CONFIG.make()
    obs, info = _at(env, env.unwrapped.route.n - 2, 5.0, 590.0)
    assert arrival_action(env, info, 0.0) == 1.0


def test_curve_guard_keeps_the_train_below_the_braking_curve() -> None:
    env = CONFIG.make()
    base = env.unwrapped
    n = base.route.n
    curve = course_braking_curve(base.course, base.route.v_end)
    speed = float(np.sqrt(2.0 * curve[n - 3] * 0.999))  # just below the curve, 1.5 km out
    obs, info = _at(env, n - 3, speed, 400.0)
    a = curve_action(env, info, 1.0)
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
    assert curve_action(env, info, 0.0) is None
    obs, info = _at(env, n - 1, 20.0, 560.0)
    assert curve_action(env, info, 1.0) is None
