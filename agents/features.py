"""Agent-side observation features: what the rest of the trip asks for.

The environment observes the state, the current interval and ``k`` intervals ahead
(:mod:`limetime_env.envs.observation`), but nothing about the route beyond that window, and not
how much of the time left the physics needs: a 10 km trip with 300 s left is relaxed on a flat
180 km/h line and hopeless up a grade, and a 6 km climb to the station (thesis route 6) is out
of sight of a 5-interval window until it begins. A driver meant for any line needs both. Two
optional feature groups, switched on per run by hyperparameters, are appended to the
environment's observation in this order:

``time_pressure: true`` — one entry,

    p = T_min(rest) / (T − t),   clipped to [0, 2]

the minimum running time from the current state to the end
(:func:`limetime_env.min_time.minimum_running_time` on the remaining segments, starting at the
current speed) over the time left: ``p ≈ 1`` means flat out is just in time, ``p > 1``
that the train is late whatever it does, small ``p`` a slack timetable (0 at the end).

``route_preview: true`` — :data:`PREVIEW_NAMES`, from the route and the position alone:

* ``required_speed``: ``(L − s) / (T − t) / v_max``, the average speed the rest asks for,
  clipped to ``[0, 2]`` (2 once the deadline has passed; 0 at the end);
* ``rest_gradient``: the mean gradient of the rest of the route, ``Δz / (L − s) / 0.04``
  (the height still to climb per metre), clipped to ``±1``;
* ``gradient_<a>_<b>km`` and ``limit_<a>_<b>km`` for the distance windows
  :data:`PREVIEW_WINDOWS` ahead: the window's mean gradient (/ 0.04, clipped to ``±1``) and its
  lowest speed limit ``min(limit, v_max) / v_max``, over the part of the window before the
  stop (a window wholly past the stop reads gradient 0 and limit ``v_end / v_max``).

Distance windows (not interval counts) keep the preview's meaning the same whatever a route's
interval length. The features are computed from the environment's exact state by
:class:`ObservationFeatures` for training (:class:`FeatureWrapper`), demonstrations and
evaluation (:class:`agents.drivers.SB3Driver`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from limetime_env.envs.observation import GRADIENT_SCALE
from limetime_env.min_time import minimum_running_time
from limetime_env.route import Route

PRESSURE_CLIP = 2.0
"""Upper bound of the time pressure (twice the time the physics needs)."""

SPEED_RATIO_CLIP = 2.0
"""Upper bound of ``required_speed`` (twice the vehicle's maximum speed)."""

PREVIEW_WINDOWS: tuple[tuple[float, float], ...] = (
    (0.0, 1_000.0),
    (1_000.0, 2_000.0),
    (2_000.0, 4_000.0),
    (4_000.0, 8_000.0),
)
"""Distance windows ahead of the current node [m] of the route preview."""


def _km(x: float) -> str:
    return f"{x / 1000:g}"


PREVIEW_NAMES: tuple[str, ...] = (
    "required_speed",
    "rest_gradient",
    *(f"gradient_{_km(a)}_{_km(b)}km" for a, b in PREVIEW_WINDOWS),
    *(f"limit_{_km(a)}_{_km(b)}km" for a, b in PREVIEW_WINDOWS),
)
"""Entries of the ``route_preview`` group, in order."""

_BOUNDS: dict[str, tuple[float, float]] = {
    "time_pressure": (0.0, PRESSURE_CLIP),
    "required_speed": (0.0, SPEED_RATIO_CLIP),
}


def _bounds(name: str) -> tuple[float, float]:
    if name in _BOUNDS:
        return _BOUNDS[name]
    return (0.0, 1.0) if name.startswith("limit_") else (-1.0, 1.0)


@dataclass(frozen=True)
class ObservationFeatures:
    """The extra entries a run appends to the observation (empty: none; falsy then).

    Args:
        names: Entry names, ``"time_pressure"`` and/or the :data:`PREVIEW_NAMES` group.
    """

    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        known = ("time_pressure", *PREVIEW_NAMES)
        bad = [n for n in self.names if n not in known]
        if bad:
            raise ValueError(f"unknown observation feature(s) {bad}; valid: {list(known)}")

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> ObservationFeatures:
        """The features a run's hyperparameters ask for (``time_pressure``, ``route_preview``)."""
        names: list[str] = []
        if params.get("time_pressure"):
            names.append("time_pressure")
        if params.get("route_preview"):
            names.extend(PREVIEW_NAMES)
        return cls(tuple(names))

    def __bool__(self) -> bool:
        return bool(self.names)

    @property
    def dim(self) -> int:
        """Number of entries."""
        return len(self.names)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the entries (float32)."""
        pairs = [_bounds(n) for n in self.names]
        low = np.array([p[0] for p in pairs], dtype=np.float32)
        high = np.array([p[1] for p in pairs], dtype=np.float32)
        return low, high

    def values(self, env: Any, info: dict[str, Any]) -> np.ndarray:
        """The entries at the state in ``info`` (float32, inside :meth:`bounds`)."""
        out: list[float] = []
        if "time_pressure" in self.names:
            out.append(time_pressure(env, info))
        if PREVIEW_NAMES[0] in self.names:
            out.extend(route_preview(env, info))
        return np.asarray(out, dtype=np.float32)

    def augment(self, obs: np.ndarray, env: Any, info: dict[str, Any]) -> np.ndarray:
        """``obs`` with the entries appended (float32; ``obs`` itself when there are none)."""
        obs = np.asarray(obs, dtype=np.float32)
        if not self.names:
            return obs
        return np.concatenate([obs, self.values(env, info)]).astype(np.float32)


def time_pressure(env: Any, info: dict[str, Any]) -> float:
    """``T_min(rest) / (T − t)`` at the state in ``info``, clipped to ``[0, 2]`` (0 at the end)."""
    base = env.unwrapped
    route = base.route
    k = int(info["interval"])
    if route is None or k >= route.n:
        return 0.0
    v = min(float(info["v"]), float(route.segments[k].speed_limit))
    rest = route.replace(segments=route.segments[k:], v_start=v)
    left = route.trip_time - float(info["t"])
    if left <= 0.0:
        return PRESSURE_CLIP
    return float(np.clip(minimum_running_time(rest, base.vehicle) / left, 0.0, PRESSURE_CLIP))


@lru_cache(maxsize=64)
def _profile(route: Route, v_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node positions, node heights and interval limits ``min(limit, v_max)`` of ``route``."""
    positions = route.positions
    heights = np.concatenate([[0.0], np.cumsum(route.gradients * route.lengths)])
    return positions, heights, np.minimum(route.speed_limits, v_max)


def route_preview(env: Any, info: dict[str, Any]) -> list[float]:
    """The :data:`PREVIEW_NAMES` entries at the state in ``info`` (module docstring)."""
    base = env.unwrapped
    route: Route = base.route
    v_max = float(base.vehicle.max_speed)
    k = int(info["interval"])
    n_windows = len(PREVIEW_WINDOWS)
    end_limit = min(float(route.v_end) / v_max, 1.0)
    if k >= route.n:
        return [0.0, 0.0] + [0.0] * n_windows + [end_limit] * n_windows
    positions, heights, limits = _profile(route, v_max)
    s, total = float(positions[k]), float(positions[-1])
    left_time = route.trip_time - float(info["t"])
    left = total - s
    speed = SPEED_RATIO_CLIP if left_time <= 0.0 else left / left_time / v_max
    rest = (heights[-1] - heights[k]) / left / GRADIENT_SCALE
    grads, lims = [], []
    for a, b in PREVIEW_WINDOWS:
        lo, hi = s + a, min(s + b, total)
        if hi <= lo:
            grads.append(0.0)
            lims.append(end_limit)
            continue
        z = np.interp([lo, hi], positions, heights)
        grads.append(float(np.clip((z[1] - z[0]) / (hi - lo) / GRADIENT_SCALE, -1.0, 1.0)))
        first = int(np.searchsorted(positions, lo, side="right")) - 1
        last = int(np.searchsorted(positions, hi, side="left")) - 1
        lims.append(float(limits[first : max(last, first) + 1].min()) / v_max)
    return [
        float(np.clip(speed, 0.0, SPEED_RATIO_CLIP)),
        float(np.clip(rest, -1.0, 1.0)) if math.isfinite(rest) else 0.0,
        *grads,
        *lims,
    ]


class FeatureWrapper(gym.Wrapper):
    """Appends :class:`ObservationFeatures` to the environment's observation."""

    def __init__(self, env: gym.Env, features: ObservationFeatures) -> None:
        super().__init__(env)
        self.features = features
        box = env.observation_space
        assert isinstance(box, spaces.Box), "the base observation space is a Box"
        low, high = features.bounds()
        self.observation_space = spaces.Box(
            np.concatenate([box.low, low]).astype(np.float32),
            np.concatenate([box.high, high]).astype(np.float32),
            dtype=np.float32,
        )

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self.features.augment(obs, self.env, info), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.features.augment(obs, self.env, info), reward, terminated, truncated, info
