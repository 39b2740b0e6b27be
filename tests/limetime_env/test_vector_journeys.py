"""Journeys in the native vector environment: stops with dwell, missed stops, passing windows,
the journey observation entries and info keys, and acceleration limits, equal to single
LiMETIME-v0 environments (``SyncVectorEnv``) step by step."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from limetime_env.envs import LiMETIMEEnv
from limetime_env.envs.costs import JOURNEY_INFO
from limetime_env.envs.registration import ENV_ID
from limetime_env.envs.sampler import RoutePool
from limetime_env.envs.vector import LiMETIMEVectorEnv
from limetime_env.route import Route, Segment, Stop, TimingPoint
from limetime_env.vehicle import Vehicle

TOL = 1e-9
"""Absolute and relative tolerance on every float (observations included)."""

THESIS = Vehicle.preset("thesis")
LIMITED = dataclasses.replace(
    THESIS, name="thesis-limited", max_acceleration=0.5, max_deceleration=0.4
)
"""The thesis vehicle with acceleration limits (still the closed form)."""


def toy_journey(trip_time: float = 600.0, short: bool = False) -> Route:
    """4 km at 25 m/s in 500 m segments, a stop at 2 km (30 s dwell, departure not before
    150 s, arrival by 200 s) and a passing window at 3 km (250–260 s); ``short``: the stop's
    last segment 100 m long (entered at 25 m/s, full braking cannot stop in it)."""
    segments = [Segment(500.0, 0.0, 25.0) for _ in range(8)]
    if short:
        segments[3:4] = [Segment(400.0, 0.0, 25.0), Segment(100.0, 0.0, 25.0)]
    return Route(
        "toy-journey-short" if short else "toy-journey",
        tuple(segments),
        trip_time=trip_time,
        stops=(Stop(2000.0, min_dwell=30.0, arrival_latest=200.0, departure_earliest=150.0),),
        timing_points=(TimingPoint(3000.0, earliest=250.0, latest=260.0),),
    )


class JourneyInfoAsFloat(gym.Wrapper):
    """``info["at_stop"]`` as a float (NaN for ``None``), the vector env's form, so that
    ``SyncVectorEnv`` can batch it (an int array cannot hold the ``None`` of another env)."""

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "at_stop" in info:
            info = dict(info)
            info["at_stop"] = math.nan if info["at_stop"] is None else float(info["at_stop"])
        return obs, reward, terminated, truncated, info


def single_envs(n: int, **kwargs: Any) -> SyncVectorEnv:
    return SyncVectorEnv(
        [lambda: JourneyInfoAsFloat(gym.make(ENV_ID, **kwargs)) for _ in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )


def as_float(values: np.ndarray) -> np.ndarray:
    if values.dtype == object:
        return np.array([math.nan if x is None else x for x in values], dtype=float)
    return values.astype(float)


def assert_info_equal(got: dict, ref: dict, where: str) -> None:
    """Every key of the reference info, with its mask, equal to TOL where reported."""
    for key, value in ref.items():
        if key.startswith("_"):
            continue
        mask = ref[f"_{key}"]
        assert key in got, f"{where}: {key} missing"
        np.testing.assert_array_equal(got[f"_{key}"], mask, err_msg=f"{where}: mask of {key}")
        if not mask.any():
            continue
        if isinstance(value, dict):
            assert_info_equal(got[key], value, f"{where}: {key}")
            continue
        mine, theirs = got[key][mask], value[mask]
        if key in ("torque", "rpm"):
            theirs = np.array([list(x) for x in theirs], dtype=float)
        if key == "route":
            assert all(a == b for a, b in zip(mine, theirs, strict=True)), f"{where}: route"
        elif key == "intervention_kind" or theirs.dtype == bool or mine.dtype == bool:
            np.testing.assert_array_equal(mine, theirs, err_msg=f"{where}: {key}")
        else:
            np.testing.assert_allclose(
                np.asarray(mine, dtype=float), as_float(theirs), rtol=TOL, atol=TOL,
                equal_nan=True, err_msg=f"{where}: {key}",
            )  # fmt: skip


def run_both(
    n: int,
    steps: int,
    seed: int,
    low: float = -0.3,
    options: dict | None = None,
    **kwargs: Any,
) -> dict:
    """Step the vector env and SyncVectorEnv alike; compare everything; count what happened."""
    rng = np.random.default_rng(seed)
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    ref = single_envs(n, **kwargs)
    obs_v, info_v = vec.reset(seed=seed, options=options)
    obs_r, info_r = ref.reset(seed=seed, options=options)
    assert obs_v.shape == obs_r.shape
    np.testing.assert_allclose(obs_v, obs_r, rtol=TOL, atol=TOL)
    assert_info_equal(info_v, info_r, "reset")
    seen = {"ended": 0, "rested": 0, "missed": 0, "window": 0.0, "kinds": set(), "journeys": 0}
    for k in range(steps):
        actions = rng.uniform(low, 1.0, (n, 1)).astype(np.float32)
        actions[rng.random(n) < 0.2] = 1.0
        out_v, out_r = vec.step(actions), ref.step(actions)
        where = f"seed {seed}, step {k}"
        np.testing.assert_allclose(out_v[0], out_r[0], rtol=TOL, atol=TOL, err_msg=where)
        np.testing.assert_allclose(out_v[1], out_r[1], rtol=TOL, atol=TOL, err_msg=where)
        np.testing.assert_array_equal(out_v[2], out_r[2], err_msg=f"{where}: terminations")
        np.testing.assert_array_equal(out_v[3], out_r[3], err_msg=f"{where}: truncations")
        assert_info_equal(out_v[4], out_r[4], where)
        assert vec.observation_space.contains(out_v[0]), where
        info = out_r[4]
        seen["ended"] += int(out_v[2].sum())
        if "at_stop" in info:
            reported = info["_at_stop"]
            seen["journeys"] += int(reported.sum())
            seen["rested"] += int((~np.isnan(info["at_stop"][reported].astype(float))).sum())
            seen["missed"] += int(info["missed_stop"][reported].sum())
        if "costs" in info:
            seen["window"] += float(info["costs"]["window"][info["costs"]["_window"]].sum())
        if "intervention_kind" in info:
            seen["kinds"] |= set(info["intervention_kind"][info["_intervention_kind"]].tolist())
    vec.close()
    ref.close()
    return seen


@pytest.mark.parametrize("seed", [0, 1])
def test_toy_journey_rests_dwells_and_prices_windows_as_single_envs(seed: int) -> None:
    seen = run_both(6, 60, seed, route=toy_journey(), efficiency_map=None, low=-1.0)
    assert seen["ended"] >= 6 and seen["rested"] >= 6 and seen["window"] > 0.0
    assert "stop" in seen["kinds"]


def test_missed_stops_from_a_start_beyond_the_braking_curve() -> None:
    """Every train starts at 25 m/s into the short stop interval: full braking, a missed stop
    (the episode fails), and the autoresets start from the default start again."""
    route = toy_journey(short=True)
    node = LiMETIMEEnv(route=route, efficiency_map=None).course.route.stop_nodes[0]
    options = {"interval": node - 1, "speed": 25.0, "time_used": 100.0}
    seen = run_both(4, 40, 2, options=options, route=route, efficiency_map="thesis-table9")
    assert seen["missed"] == 4 and seen["rested"] > 0 and "full_brake" in seen["kinds"]


def test_ttobench_journey_with_the_thesis_vehicle_equals_single_envs() -> None:
    """CH_StGallen_Wil_Journey_01 (394 intervals, a stop at node 206 (15 km), timing points at
    nodes 163, 270 and the end), from node 190 (14 km) through the stop to the end."""
    options = {"interval": 190, "speed": 15.0, "time_used": 600.0}
    seen = run_both(
        2,
        206,
        5,
        options=options,
        route="ttobench:CH_StGallen_Wil_Journey_01",
        efficiency_map="thesis-table9",
    )
    assert seen["rested"] >= 2 and seen["window"] > 0.0 and seen["ended"] >= 2


def test_pool_of_journeys_and_plain_routes_reports_the_keys_per_route() -> None:
    """A pool mixing journeys and thesis routes: the journey rules and keys for the trains on
    a journey, the plain rules for the others, with and without the journey entries."""
    pool = RoutePool([toy_journey(), "thesis-1", toy_journey(700.0), "thesis-3"])
    for journey_observation in (True, False):
        seen = run_both(
            6, 80, 7, route=pool, efficiency_map=None, journey_observation=journey_observation
        )
        assert seen["rested"] > 0 and seen["ended"] >= 10
        assert 0 < seen["journeys"] < 6 * 80


@pytest.mark.parametrize("route", ["thesis-1", "journey"])
def test_acceleration_limits_equal_single_envs(route: str) -> None:
    source = toy_journey() if route == "journey" else route
    seen = run_both(5, 50, 3, route=source, vehicle=LIMITED, low=-1.0)
    assert "acceleration_limit" in seen["kinds"]


def test_journey_layout_and_flags_follow_the_single_env() -> None:
    vec = LiMETIMEVectorEnv(2, route=toy_journey(), efficiency_map=None)
    single = gym.make(ENV_ID, route=toy_journey(), efficiency_map=None).unwrapped
    assert vec.journey_observation and vec.single_observation_space == single.observation_space
    assert vec.observation_names == single.observation_names
    plain = LiMETIMEVectorEnv(2, route="thesis-1")
    assert not plain.journey_observation and plain.single_observation_space.shape == (22,)
    plain.reset(seed=0)
    info = plain.step(np.ones((2, 1), np.float32))[4]
    assert not set(JOURNEY_INFO) & set(info)
    off = LiMETIMEVectorEnv(2, route=toy_journey(), acceleration_limits=False, train_length=False)
    assert off.course.acceleration_limits is None
    with pytest.raises(ValueError, match="journey_observation must be True or False"):
        LiMETIMEVectorEnv(2, route="thesis-1", journey_observation="yes")
