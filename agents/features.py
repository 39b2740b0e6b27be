"""Agent-side observation feature: the time pressure of the rest of the trip.

The environment observes the time used and left against the deadline, but not how much of the
time left the physics needs: a 10 km trip with 300 s left is relaxed on a flat 180 km/h line and
hopeless up a grade. The *time pressure*

    p = T_min(rest) / (T − t),   clipped to [0, 2]

compares the minimum running time from the current state to the end
(:func:`limetime_env.min_time.minimum_running_time` on the remaining segments, starting at the
current speed; ~0.7 ms) with the time left: ``p ≈ 1`` means flat out is just in time, ``p > 1``
that the train is late whatever it does, small ``p`` a slack timetable. Generalist drivers need
it to tell a tight timetable (thesis route 5: 8 % supplement) from a slack one (route 1: 96 %).

Enabled per run with the hyperparameter ``time_pressure: true``; the feature is appended as the
last observation entry by :class:`TimePressure` (training), :func:`augment` (demonstrations)
and :class:`agents.drivers.SB3Driver` (evaluation), always from the environment's exact state.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from limetime_env.min_time import minimum_running_time

PRESSURE_CLIP = 2.0
"""Upper bound of the feature (twice the time the physics needs)."""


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


def augment(obs: np.ndarray, env: Any, info: dict[str, Any]) -> np.ndarray:
    """``obs`` with the time pressure appended (float32)."""
    extra = np.float32(time_pressure(env, info))
    return np.append(np.asarray(obs, dtype=np.float32), extra).astype(np.float32)


class TimePressure(gym.Wrapper):
    """Appends the time pressure to the environment's observation."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = env.observation_space
        self.observation_space = spaces.Box(
            np.append(box.low, 0.0).astype(np.float32),
            np.append(box.high, PRESSURE_CLIP).astype(np.float32),
            dtype=np.float32,
        )

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return augment(obs, self.env, info), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return augment(obs, self.env, info), reward, terminated, truncated, info
