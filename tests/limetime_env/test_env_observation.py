"""Every observation of LiMETIME-v0 lies in the declared Box, on ordinary and extreme routes."""

from __future__ import annotations

import numpy as np
import pytest

from limetime_env import Route, Segment, Vehicle
from limetime_env.envs import LiMETIMEEnv, RandomRouteSampler
from limetime_env.envs import observation as obs_layout

THESIS = Vehicle.preset("thesis")


def check_rollouts(env: LiMETIMEEnv, episodes: int, seed: int, low: float = -1.0) -> int:
    """Random-action episodes (no braking below 2 m/s, so that most reach the end); asserts
    every observation is in the space. Returns the number of episodes that arrived."""
    space = env.observation_space
    rng = np.random.default_rng(seed)
    arrivals = 0
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        assert space.contains(obs), (obs, env.observation_names)
        terminated = False
        while not terminated:
            a = rng.uniform(low, 1.0, size=(1,)).astype(np.float32)
            if info["v"] < 2.0:
                a = np.abs(a)
            obs, _, terminated, truncated, info = env.step(a)
            bad = (obs < space.low) | (obs > space.high) | ~np.isfinite(obs)
            assert not bad.any(), [env.observation_names[j] for j in np.flatnonzero(bad)]
            assert obs.dtype == np.float32 and not truncated
        arrivals += info["arrived"]
    return arrivals


def test_layout_matches_the_docstring_table():
    names = [f.name for f in obs_layout.features(2)]
    assert names[:4] == ["speed", "time_used", "time_left", "previous_force"]
    assert names[12:] == [
        "speed_limit_ahead_1",
        "speed_limit_ahead_2",
        "gradient_ahead_1",
        "gradient_ahead_2",
    ]
    doc = LiMETIMEEnv.__doc__
    for f in obs_layout.FIXED_FEATURES:
        assert f.unit in ("m/s", "s", "N", "m", "–")
    assert "| 12 … 11+k  | speed limit ahead j" in doc


@pytest.mark.parametrize("name", [f"thesis-{k}" for k in range(1, 7)])
def test_thesis_routes(name):
    env = LiMETIMEEnv(route=name, lookahead=3)
    assert check_rollouts(env, episodes=8, seed=1, low=-0.3) >= 2
    check_rollouts(env, episodes=8, seed=2)


def test_random_routes_with_steep_grades_and_short_intervals():
    sampler = RandomRouteSampler(
        max_gradient=0.035, gradient_std=0.02, interval_length=150.0, length_range=(2e3, 8e3)
    )
    env = LiMETIMEEnv(route=sampler, lookahead=6)
    assert check_rollouts(env, episodes=15, seed=3, low=-0.2) >= 3
    check_rollouts(env, episodes=15, seed=4)


def test_extreme_route_saturating_entries_stay_in_bounds():
    # 45 ‰ climb and 42 ‰ descent (beyond the ±40 ‰ scale), a 5 m and an 8 km interval,
    # a limit drop from 40 to 8 m/s, a stop at 1 m/s.
    segs = (
        Segment(5.0, 0.0, 40.0),
        Segment(8_000.0, 0.045, 40.0),
        Segment(3_000.0, -0.042, 40.0),
        Segment(400.0, 0.0, 8.0),
        Segment(600.0, 0.0, 40.0),
    )
    route = Route(name="extreme", segments=segs, trip_time=5_000.0, v_end=1.0)
    env = LiMETIMEEnv(route=route, efficiency_map=None, lookahead=4)
    table = env.course.table
    grads = dict(zip(env.observation_names, table[1], strict=True))
    assert grads["gradient"] == 1.0 and grads["gradient_ahead_1"] == -1.0
    assert check_rollouts(env, episodes=20, seed=5, low=-0.2) >= 1
    check_rollouts(env, episodes=20, seed=6)


def test_ttobench_track_with_a_power_limited_train():
    # St. Gallen–Wil: 391 sections, grades up to ±16 ‰, 13 speed limits, curves; FLIRT train
    # with power envelopes (the numerical interval path).
    route = Route.from_ttobench("CH_StGallen_Wil")
    train = Vehicle.preset("ttobench:CH_Stadler_FLIRT_TPF")
    env = LiMETIMEEnv(route=route, vehicle=train, lookahead=3)
    obs, info = env.reset()
    assert env.observation_space.contains(obs) and not env.course.closed_form
    terminated = False
    while not terminated:
        obs, _, terminated, _, info = env.step(np.array([0.6], dtype=np.float32))
        assert env.observation_space.contains(obs)
    assert info["arrived"] and info["interval"] == env.route.n
    check_rollouts(env, episodes=2, seed=8, low=-0.2)


def test_dynamic_entries_saturate_as_documented():
    env = LiMETIMEEnv(route="thesis-1")
    obs = env.course.table[3].copy()
    obs_layout.write_dynamic(obs, 150.0, 9e9, -1e9, 50.0, 600.0, env._envelope)
    assert obs[obs_layout.SPEED] == 2.0 and obs[obs_layout.PREVIOUS_FORCE] == -1.0
    assert obs[obs_layout.TIME_USED] == 2.0 and obs[obs_layout.TIME_LEFT] == -1.0
    assert env.observation_space.contains(obs)


def test_late_train_saturates_time_entries():
    env = LiMETIMEEnv(route="thesis-1")
    obs, _ = env.reset(options={"time_used": 5_000.0})
    assert obs[obs_layout.TIME_USED] == 2.0 and obs[obs_layout.TIME_LEFT] == -1.0
    assert env.observation_space.contains(obs)


def test_static_entries_at_the_end_of_the_route():
    env = LiMETIMEEnv(route="thesis-1", lookahead=2)
    table = env.course.table
    end = dict(zip(env.observation_names, table[-1], strict=True))
    assert end["distance_done"] == 1.0 and end["distance_left"] == 0.0
    assert end["interval_length"] == 0.0 and end["speed_limit"] == 0.0  # v_end = 0
    assert end["speed_limit_ahead_2"] == 0.0 and end["gradient_ahead_1"] == 0.0
    last = dict(zip(env.observation_names, table[-2], strict=True))
    assert last["speed_limit"] == 1.0 and last["speed_limit_end"] == 0.0
    first = dict(zip(env.observation_names, table[0], strict=True))
    assert first["schedule_speed"] == pytest.approx(10_000 / 600 / 50)
    assert first["route_length"] == pytest.approx(0.1)
