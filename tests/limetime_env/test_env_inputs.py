"""Arguments, reset options and bad input of LiMETIME-v0: clear errors, documented clipping."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

import limetime_env.envs.limetime_env as env_module
from limetime_env import EfficiencyMap, Route, Segment
from limetime_env.envs import LiMETIMEEnv, RandomRouteSampler
from limetime_env.envs.course import minimum_running_time
from limetime_env.vehicle import Vehicle

THESIS = Vehicle.preset("thesis")


def test_docstring_example_runs():
    result = doctest.testmod(env_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 5 and result.failed == 0


# ---------------------------------------------------------------------------- actions
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_actions_raise_with_the_value(bad):
    env = LiMETIMEEnv(route="thesis-1")
    env.reset()
    with pytest.raises(ValueError, match=f"action must be finite, got .*{bad}"):
        env.step(np.array([bad], dtype=np.float32))


def test_actions_of_the_wrong_size_raise():
    env = LiMETIMEEnv(route="thesis-1")
    env.reset()
    with pytest.raises(ValueError, match=r"single number \(shape \(1,\)\)"):
        env.step(np.array([0.1, 0.2]))
    with pytest.raises(ValueError, match="single number"):
        env.step("fast")


def test_out_of_range_actions_are_clipped_and_scalars_accepted():
    results = []
    for action in (np.array([7.0]), 1.0, [1.0], np.float32(1.0), np.array([[1.0]])):
        env = LiMETIMEEnv(route="thesis-1")
        env.reset()
        obs, reward, *_ = env.step(action)
        results.append((obs.tobytes(), reward))
    assert len(set(results)) == 1
    env.reset()
    *_, info = env.step(np.array([-3.0]))
    assert info["u_requested"] == -3e5  # clipped to -1: full braking (a stall from rest)


# ---------------------------------------------------------------------------- arguments
def test_bad_constructor_arguments_raise():
    with pytest.raises(ValueError, match="unknown reward terms"):
        LiMETIMEEnv(reward_weights={"speed": 1.0})
    with pytest.raises(ValueError, match="lookahead"):
        LiMETIMEEnv(lookahead=-1)
    with pytest.raises(ValueError, match="lookahead"):
        LiMETIMEEnv(lookahead=2.5)
    with pytest.raises(ValueError, match="render_mode must be one of"):
        LiMETIMEEnv(render_mode="human")
    with pytest.raises(ValueError, match="efficiency map"):
        LiMETIMEEnv(efficiency_map="no-such-map")
    with pytest.raises(ValueError, match="vehicle preset"):
        LiMETIMEEnv(vehicle="no-such-train")
    with pytest.raises(ValueError, match="unknown route"):
        LiMETIMEEnv(route="thesis-9")
    with pytest.raises(ValueError, match="route must be a Route"):
        LiMETIMEEnv(route=42)
    with pytest.raises(ValueError, match="max_interval_length"):
        LiMETIMEEnv(max_interval_length=0.0)


def test_impossible_deadline_is_rejected_with_the_minimum_running_time():
    route = Route.preset("thesis-1")
    t_min = minimum_running_time(route, THESIS)
    assert 10_000.0 / 50.0 < t_min < 600.0
    tight = route.with_trip_time(0.9 * t_min)
    with pytest.raises(ValueError, match=f"minimum running time {t_min:.2f} s"):
        LiMETIMEEnv(route=tight)
    LiMETIMEEnv(route=route.with_trip_time(t_min * 1.0001))  # feasible: accepted


def test_efficiency_map_auto_none_and_explicit():
    assert LiMETIMEEnv().efficiency_map.name == "thesis-table9"
    assert LiMETIMEEnv(efficiency_map=None).efficiency_map is None
    table2 = EfficiencyMap.preset("thesis-table2")
    assert LiMETIMEEnv(efficiency_map=table2).efficiency_map is table2
    other = THESIS.replace(name="other", default_map=None)  # the convention is a field
    assert LiMETIMEEnv(vehicle=other).efficiency_map is None


def test_max_interval_length_splits_and_lookahead_sizes_the_observation():
    env = LiMETIMEEnv(route="thesis-1", max_interval_length=250.0, lookahead=3)
    obs, info = env.reset()
    assert env.route.n == 40 and env.course.lengths[0] == 250.0
    assert obs.shape == (18,) and len(env.observation_names) == 18
    assert env.observation_names[12] == "speed_limit_ahead_1"
    assert env.observation_names[-1] == "gradient_ahead_3"


# ---------------------------------------------------------------------------- reset options
def test_unknown_reset_option_lists_valid_keys():
    env = LiMETIMEEnv()
    with pytest.raises(ValueError, match=r"unknown reset options \['speeed'\]; valid options: "):
        env.reset(options={"speeed": 3.0})


def test_reset_options_set_the_start_state():
    env = LiMETIMEEnv(route="thesis-1")
    obs, info = env.reset(
        options={"interval": 10, "speed": 15.0, "time_used": 300.0, "previous_force": 1e5}
    )
    assert (info["interval"], info["position"], info["v"], info["t"], info["u"]) == (
        10,
        5_000.0,
        15.0,
        300.0,
        1e5,
    )
    assert info["E"] == 112.5
    np.testing.assert_allclose(obs[:6], [15 / 50, 0.5, 0.5, 0.25, 0.5, 0.5], rtol=1e-6)
    *_, step_info = env.step(np.array([0.25]))
    assert step_info["costs"]["comfort"] == 0.0  # same force as the previous one
    assert step_info["interval"] == 11
    # A later plain reset is back at the start.
    obs, info = env.reset()
    assert (info["interval"], info["v"], info["t"], info["u"]) == (0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"interval": 20}, r"'interval' must be an integer in \[0, 19\]"),
        ({"interval": 1.5}, "'interval' must be an integer"),
        ({"speed": 60.0}, r"start speed 60.0 m/s must be in \[0, 50\] m/s"),
        ({"speed": -1.0}, "start speed"),
        ({"speed": "fast"}, "'speed' must be a number"),
        ({"time_used": -5.0}, "time_used must be >= 0"),
        ({"time_used": math.nan}, "'time_used' must be finite"),
        ({"previous_force": 5e5}, r"previous_force must be in \[-300000, 400000\] N"),
    ],
)
def test_bad_reset_options_raise(options, message):
    with pytest.raises(ValueError, match=message):
        LiMETIMEEnv(route="thesis-1").reset(options=options)


def test_route_option_replaces_the_route_and_is_checked():
    env = LiMETIMEEnv(route="thesis-1")
    obs, info = env.reset(options={"route": "thesis-5"})
    assert info["route"].name == "thesis-5" and env.route.n == 20
    assert env.reset(options={"route": "thesis-5"})[1]["route"] is info["route"]  # cached
    assert env.reset()[1]["route"].name == "thesis-1"
    slow = Route.preset("thesis-3")
    too_tight = slow.with_trip_time(100.0)
    with pytest.raises(ValueError, match="minimum running time"):
        env.reset(options={"route": too_tight})


def test_sampler_routes_are_checked_at_reset():
    def impossible(rng):
        return Route(name="x", segments=(Segment(1_000.0, 0.0, 20.0),), trip_time=10.0)

    env = LiMETIMEEnv(route=impossible)
    with pytest.raises(ValueError, match="minimum running time"):
        env.reset(seed=0)
    with pytest.raises(ValueError, match="must return a Route"):
        LiMETIMEEnv(route=lambda rng: "thesis-1").reset()


def test_random_route_sampler_draws_feasible_realistic_routes():
    sampler = RandomRouteSampler(max_gradient=0.03)
    rng = np.random.default_rng(0)
    routes = [sampler(rng) for _ in range(12)]
    for r in routes:
        assert 3_000.0 <= r.length <= 20_000.0
        assert r.lengths.max() <= 500.0 + 1e-9
        assert np.abs(r.gradients).max() <= 0.03
        assert r.speed_limits.max() <= THESIS.max_speed
        factor = r.trip_time / r.metadata["minimum_running_time_s"]
        assert 1.1 <= factor <= 1.5 + 1e-3
    assert len({r.length for r in routes}) == len(routes)
    assert any(len(set(r.speed_limits)) > 1 for r in routes)
    assert any(len(set(r.gradients)) > 2 for r in routes)
    with pytest.raises(ValueError, match="time_factor_range"):
        RandomRouteSampler(time_factor_range=(0.8, 1.2))
    with pytest.raises(ValueError, match="length_range"):
        RandomRouteSampler(length_range=(5_000.0, 1_000.0))
