"""Agent-side observation features (time pressure, route preview) and the route mixture."""

from __future__ import annotations

import numpy as np
import pytest

from agents.envs import MIXTURE_RANGES, EnvConfig, RouteMixture
from agents.features import (
    PREVIEW_NAMES,
    FeatureWrapper,
    ObservationFeatures,
    route_preview,
)
from limetime_env import resolve_route

BOTH = ObservationFeatures.from_params({"time_pressure": True, "route_preview": True})


def test_from_params_and_bad_names() -> None:
    assert not ObservationFeatures.from_params({})
    assert ObservationFeatures.from_params({"time_pressure": True}).names == ("time_pressure",)
    assert BOTH.names == ("time_pressure", *PREVIEW_NAMES)
    assert BOTH.dim == 1 + 2 + 2 * 4
    with pytest.raises(ValueError, match="unknown observation feature.*'speed'"):
        ObservationFeatures(("speed",))


def test_route_preview_by_hand_on_thesis_6() -> None:
    """Thesis route 6: 10 × 600 m at g1, then 10 × 600 m at g2, 12 km in 480 s, 180 km/h."""
    route = resolve_route("thesis-6")
    g1, g2 = float(route.gradients[0]), float(route.gradients[-1])
    assert g1 != g2
    env = EnvConfig("thesis-6", "thesis", None).make()
    _, info = env.reset(seed=0)
    v_max = env.unwrapped.vehicle.max_speed
    p = dict(zip(PREVIEW_NAMES, route_preview(env, info), strict=True))
    assert p["required_speed"] == pytest.approx(12_000 / 480 / v_max)
    assert p["rest_gradient"] == pytest.approx((g1 + g2) / 2 / 0.04)
    assert p["gradient_0_1km"] == pytest.approx(g1 / 0.04)
    assert p["gradient_4_8km"] == pytest.approx((g1 + g2) / 2 / 0.04)  # 4–6 km g1, 6–8 km g2
    assert p["limit_0_1km"] == pytest.approx(min(180 / 3.6, v_max) / v_max)
    # Node 15 (9 km, 100 s used): 3 km left, all at g2; windows past the stop read 0 / v_end.
    late = {**info, "interval": 15, "t": 380.0}
    p = dict(zip(PREVIEW_NAMES, route_preview(env, late), strict=True))
    assert p["required_speed"] == pytest.approx(3_000 / 100 / v_max)
    assert p["rest_gradient"] == pytest.approx(g2 / 0.04)
    assert p["gradient_2_4km"] == pytest.approx(g2 / 0.04)  # only 2–3 km lies before the stop
    assert p["gradient_4_8km"] == 0.0
    assert p["limit_4_8km"] == pytest.approx(route.v_end / v_max)
    assert route_preview(env, {**info, "t": 500.0})[0] == 2.0  # past the deadline: clipped
    end = route_preview(env, {**info, "interval": route.n})
    assert end[:6] == [0.0] * 6


def test_feature_wrapper_stays_in_its_space_on_random_routes() -> None:
    env = FeatureWrapper(EnvConfig("random:3", "thesis", None).make(), BOTH)
    assert env.observation_space.shape == (22 + BOTH.dim,)
    rng = np.random.default_rng(0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            assert env.observation_space.contains(obs)
            obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            done = terminated or truncated
        assert env.observation_space.contains(obs)


def test_route_mixture_covers_its_ranges() -> None:
    """Sustained steep grades, one-limit lines and every interval length all occur."""
    mixture, rng = RouteMixture(seed=0), np.random.default_rng(0)
    routes = [mixture(rng) for _ in range(60)]
    assert all(np.abs(r.gradients).max() <= MIXTURE_RANGES["max_gradient"] for r in routes)
    steep_length = max(float(r.lengths[np.abs(r.gradients) >= 0.008].sum()) for r in routes)
    assert steep_length >= 3_000.0
    assert any(len(set(r.speed_limits)) == 1 for r in routes)
    assert any(len(set(r.speed_limits)) > 1 for r in routes)
    lengths = {round(float(r.lengths.max()), -1) for r in routes}
    assert len(lengths) >= 3
    factors = [r.metadata["time_factor"] for r in routes]
    assert min(factors) >= 1.05 and max(factors) <= 2.4
