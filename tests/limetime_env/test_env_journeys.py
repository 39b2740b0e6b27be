"""LiMETIME-v0 on real lines: stops with dwell, passing windows, acceleration limits and train
length (``docs/real-lines.md``, section Environment)."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

from limetime_env import Vehicle
from limetime_env.envs import LiMETIMEEnv, costs
from limetime_env.route import Route, Segment, Stop, TimingPoint
from limetime_env.simulator import simulate

THESIS = Vehicle.preset("thesis")


def _journey(trip_time: float = 600.0) -> Route:
    """4 km at 25 m/s in 500 m segments, a stop at 2 km (30 s dwell, departure not before
    150 s, arrival by 200 s) and a passing window at 3 km (250–260 s)."""
    segments = tuple(Segment(500.0, 0.0, 25.0) for _ in range(8))
    return Route(
        "toy-journey",
        segments,
        trip_time=trip_time,
        stops=(Stop(2000.0, min_dwell=30.0, arrival_latest=200.0, departure_earliest=150.0),),
        timing_points=(TimingPoint(3000.0, earliest=250.0, latest=260.0),),
    )


def _env(**kwargs) -> LiMETIMEEnv:
    return LiMETIMEEnv(route=_journey(), efficiency_map=None, **kwargs)


def _drive(env: LiMETIMEEnv, action) -> list[dict]:
    env.reset(seed=0)
    infos = []
    while True:
        *_, terminated, _, info = env.step(np.array([action(env)], np.float32))
        infos.append(info)
        if terminated:
            return infos


def test_a_driver_that_brakes_into_the_stop_rests_dwells_and_continues() -> None:
    env = _env()
    stop_node = env.course.route.stop_nodes[0]

    def rule(e: LiMETIMEEnv) -> float:  # full power, brake hard in the interval before a stop
        return -1.0 if e.course.stop_at[e._i] >= 0 else 1.0

    infos = _drive(env, rule)
    at = [k for k, info in enumerate(infos) if info["at_stop"] is not None]
    assert at == [stop_node - 1]
    info = infos[at[0]]
    before = infos[at[0] - 1]["t"]
    arrival = before + info["dt"]
    # the dwell rule: max(arrival + 30 s, 150 s)
    assert info["dwell"] == pytest.approx(max(arrival + 30.0, 150.0) - arrival)
    assert info["t"] == pytest.approx(arrival + info["dwell"])
    assert info["v"] == 0.0 and info["E"] == 0.0 and not info["stalled"]
    assert not any(i["missed_stop"] for i in infos)
    # the next interval starts from rest, and the trip goes on to the end
    assert infos[at[0] + 1]["interval"] == stop_node + 1
    assert infos[-1]["arrived"]


def test_passing_a_stop_at_speed_fails_with_the_named_cost() -> None:
    route = _journey()
    # the last 100 m before the stop entered at 25 m/s: full braking cannot stop there
    short = route.replace(
        segments=(*route.segments[:3], Segment(400.0, 0.0, 25.0), Segment(100.0, 0.0, 25.0))
        + route.segments[4:],
    )
    env = LiMETIMEEnv(route=short, efficiency_map=None)
    stop_node = env.course.route.stop_nodes[0]
    env.reset(options={"interval": stop_node - 1, "speed": 25.0, "time_used": 100.0})
    *_, terminated, _, info = env.step(np.array([1.0], np.float32))
    assert terminated and info["missed_stop"] and not info["stalled"] and not info["arrived"]
    assert info["intervention_kind"] == "full_brake"
    left_km = (env.course.length - info["position"]) / 1000.0
    assert info["costs"]["missed_stop"] == pytest.approx(1.0 + left_km)
    assert info["rewards"]["missed_stop"] == pytest.approx(-100.0 * (1.0 + left_km))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_actions_never_pass_a_stop(seed: int) -> None:
    """The stops' braking curve: the one-interval protection stops every train in time."""
    env = _env()
    rng = np.random.default_rng(seed)
    rested = 0
    for episode in range(30):
        env.reset(seed=episode)
        while True:
            *_, terminated, _, info = env.step(rng.uniform(-1.0, 1.0, 1).astype(np.float32))
            assert not info["missed_stop"]
            rested += info["at_stop"] is not None
            if terminated:
                break
    assert rested > 0


def test_the_observation_carries_the_next_window() -> None:
    env = _env()
    assert env.journey_observation and env.observation_names[-5:] == (
        "next_point_distance",
        "next_point_is_stop",
        "next_point_earliest",
        "next_point_latest",
        "next_point_dwell",
    )
    assert env.observation_space.shape == (27,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    T = 600.0
    # the stop at 2 km: no earliest (−1), latest 200 s, dwell 30 s
    np.testing.assert_allclose(obs[-5:], [0.5, 1.0, -1.0, 200.0 / T, 30.0 / T], rtol=1e-6)
    obs, _ = env.reset(options={"interval": 5, "speed": 10.0, "time_used": 230.0})
    # the timing point at 3 km from node 5 (2.5 km): window 250–260 s at t = 230 s
    np.testing.assert_allclose(obs[-5:], [0.125, 0.0, 20.0 / T, 30.0 / T, 0.0], rtol=1e-5)
    obs, _ = env.reset(options={"interval": 7, "speed": 10.0})
    # none ahead: the end, open windows
    np.testing.assert_allclose(obs[-5:], [0.125, 0.0, -1.0, 1.0, 0.0])


def test_thesis_routes_keep_their_observation_and_info() -> None:
    env = LiMETIMEEnv(route="thesis-1")
    assert not env.journey_observation and env.observation_space.shape == (22,)
    env.reset(seed=0)
    *_, info = env.step(np.array([0.5], np.float32))
    assert not set(costs.JOURNEY_INFO) & set(info)
    on = LiMETIMEEnv(route="thesis-1", journey_observation=True)
    assert on.observation_space.shape == (27,)
    obs, _ = on.reset(seed=0)
    np.testing.assert_array_equal(obs[-5:], [1.0, 0.0, -1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="journey_observation must be True or False"):
        LiMETIMEEnv(route="thesis-1", journey_observation="yes")


def test_the_window_term_prices_seconds_outside_a_passing_window() -> None:
    env = _env()
    env.reset(options={"interval": 5, "speed": 25.0, "time_used": 200.0})
    *_, info = env.step(np.array([0.0], np.float32))  # pass 3 km at about 220 s: 30 s early
    early = 250.0 - info["t"]
    assert early > 0.0
    assert info["costs"]["window"] == pytest.approx(early)
    assert info["rewards"]["window"] == pytest.approx(-10.0 * early)
    env.reset(options={"interval": 5, "speed": 25.0, "time_used": 235.0})
    *_, info = env.step(np.array([0.0], np.float32))  # inside the window
    assert 250.0 <= info["t"] <= 260.0 and info["costs"]["window"] == 0.0


def test_a_late_arrival_at_a_stop_is_priced() -> None:
    env = _env()
    node = env.course.route.stop_nodes[0]
    env.reset(options={"interval": node - 1, "speed": 10.0, "time_used": 190.0})
    *_, info = env.step(np.array([1.0], np.float32))  # the protection stops it at the stop
    assert info["at_stop"] == 0 and info["intervention_kind"] == "stop"
    arrival = info["t"] - info["dwell"]
    assert arrival > 200.0
    assert info["costs"]["window"] == pytest.approx(arrival - 200.0)


def _limited(**limits) -> Vehicle:
    return dataclasses.replace(THESIS, name="thesis-limited", **limits)


def _run(env: LiMETIMEEnv, action: float) -> tuple[list[float], set[str]]:
    env.reset(seed=0)
    forces, kinds = [], set()
    while True:
        *_, terminated, _, info = env.step(np.array([action], np.float32))
        forces.append(info["u"])
        kinds.add(info["intervention_kind"])
        if terminated:
            return forces, kinds


def test_acceleration_limits_clip_the_force_and_are_reported() -> None:
    vehicle = _limited(max_acceleration=0.5, max_deceleration=0.4)
    env = LiMETIMEEnv(route="thesis-1", vehicle=vehicle, efficiency_map=None)
    forces, kinds = _run(env, 1.0)
    assert "acceleration_limit" in kinds
    traj = simulate(np.array(forces), env.route, vehicle)
    assert not traj.acceleration_violations
    assert traj.max_acceleration <= 0.5 + 1e-9
    off = LiMETIMEEnv(
        route="thesis-1", vehicle=vehicle, efficiency_map=None, acceleration_limits=False
    )
    forces, kinds = _run(off, 1.0)
    assert "acceleration_limit" not in kinds
    traj = simulate(np.array(forces), off.route, vehicle)
    assert traj.acceleration_violations and traj.max_acceleration > 0.5


def test_the_deceleration_limit_bounds_full_braking() -> None:
    vehicle = _limited(max_deceleration=0.3)
    env = LiMETIMEEnv(route="thesis-1", vehicle=vehicle, efficiency_map=None)
    env.reset(options={"interval": 3, "speed": 20.0})
    *_, info = env.step(np.array([-1.0], np.float32))
    assert info["intervention_kind"] == "acceleration_limit"
    c = env.course
    resistance = c.c0[3] + c.c2[3] * 20.0**2
    assert (resistance - info["u"]) / c.m_rho == pytest.approx(0.3)


def test_train_length_is_applied_by_default() -> None:
    segments = (Segment(1000.0, 0.0, 20.0), Segment(1000.0, 0.0, 30.0), Segment(1000.0, 0.0, 30.0))
    route = Route("rise", segments, trip_time=400.0)
    vehicle = dataclasses.replace(THESIS, name="thesis-200m", length=200.0)
    env = LiMETIMEEnv(route=route, vehicle=vehicle, efficiency_map=None)
    want = route.for_train_length(200.0)
    np.testing.assert_array_equal(env.route.speed_limits, want.speed_limits)
    assert env.route.metadata["train_length_m"] == 200.0
    assert env.route.positions[2] == pytest.approx(1200.0)  # the rise takes effect 200 m later
    off = LiMETIMEEnv(route=route, vehicle=vehicle, efficiency_map=None, train_length=False)
    np.testing.assert_array_equal(off.route.speed_limits, route.speed_limits)


def test_gymnasium_and_sb3_checkers_pass_on_a_journey() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(_env(), skip_render_check=True)
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(_env(), warn=True)


def test_the_native_vector_env_drives_journeys() -> None:
    """(Step-by-step equality: tests/limetime_env/test_vector_journeys.py.)"""
    from limetime_env.envs.vector import LiMETIMEVectorEnv

    vec = LiMETIMEVectorEnv(num_envs=2, route=_journey(), efficiency_map=None)
    assert vec.journey_observation and vec.single_observation_space.shape == (27,)
    vec.reset(seed=0)
    info = vec.step(np.ones((2, 1), np.float32))[4]
    assert set(costs.JOURNEY_INFO) <= set(info) and not info["missed_stop"].any()


def test_gym_make_takes_the_journey_options() -> None:
    env = gym.make("LiMETIME-v0", route=_journey(), efficiency_map=None)
    assert env.observation_space.shape == (27,)
    env = gym.make("LiMETIME-v0", route=_journey(), efficiency_map=None, journey_observation=False)
    assert env.observation_space.shape == (22,)
    assert math.isfinite(env.unwrapped.course.minimum_running_time)
