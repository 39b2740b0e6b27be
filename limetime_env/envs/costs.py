"""Costs and reward of ``LiMETIME-v0``: what a step is charged, for one train or many.

The cost terms of a step (:func:`costs`, with its terms :func:`comfort_cost`,
:func:`lateness`, :func:`intervention_cost`, :func:`stall_cost` and :func:`window_cost`), their
names and default weights (:data:`REWARD_TERMS`, :data:`DEFAULT_REWARD_WEIGHTS`,
:func:`reward_weights`), their weighting into the reward (:func:`weigh`), and the info keys a
step reports with :func:`efficiency`. The decisions they price (the protection's intervention
codes, termination) are :mod:`limetime_env.envs.rules`.

As there, each rule takes Python floats (one train) or numpy arrays with one entry per train
(the same equation, evaluated elementwise); per-route data comes from a
:class:`~limetime_env.envs.course.Course`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from limetime_env.constants import MJ as _MJ
from limetime_env.envs.rules import FULL_BRAKING, KEEP, SPEED_TOL

if TYPE_CHECKING:
    from limetime_env.envs.course import Course

_ARRAY = np.ndarray
"""The type that selects the many-trains form of a rule (anything else is one train)."""

MJ = _MJ
"""One MJ in J (reward unit; :data:`limetime_env.constants.MJ`)."""

REWARD_TERMS = (
    "energy",
    "comfort",
    "lateness",
    "intervention",
    "overspeed",
    "stall",
    "overrun",
    "window",
    "missed_stop",
)
"""Names of the reward terms, in ``info["rewards"]`` order."""

DEFAULT_REWARD_WEIGHTS: Mapping[str, float] = {
    "energy": 1.0,
    "comfort": 1.0,
    "lateness": 10.0,
    "intervention": 0.1,
    "overspeed": 100.0,
    "stall": 100.0,
    "overrun": 100.0,
    "window": 10.0,
    "missed_stop": 100.0,
}
"""Default weights ``w_k`` (reward ``= −Σ_k w_k c_k``, each cost ``c_k`` in its unit):

* energy [MJ⁻¹ · MJ]: 1 — battery energy of the interval,
* comfort [–]: 1 — ``λ |Δu|`` in MJ, λ the vehicle's ``comfort_weight`` (500 m for the
  thesis vehicle, 0 for the others),
* lateness [MJ/s]: 10 — seconds late at arrival (above the deadline's shadow price on the
  thesis routes, so being late never pays),
* intervention [–]: 0.1 — work ``|Δu| Δs`` [MJ] of the force the protection system changed,
* overspeed [MJ/(m/s)]: 100 — speed above a bound that full braking could not prevent,
* stall [MJ]: 100 per (1 + remaining km) — a stall ends the trip as a failure,
* overrun [MJ/(m/s)]: 100 — speed above ``v_end`` at the final stopping point,
* window [MJ/s]: 10 — seconds outside a timing point's passing window or a stop's arrival and
  departure windows (as the lateness: being outside never pays; the exact expert's soft
  windows price a second alike),
* missed_stop [MJ]: 100 per (1 + remaining km) — passing a stop without stopping ends the trip
  as a failure, like a stall.

With these weights an episode that replays a feasible plan (no penalty) returns minus the
plan's objective ``(battery energy + λ Σ|Δu|)`` in MJ.
"""


def reward_weights(overrides: Mapping[str, float] | None) -> dict[str, float]:
    """The default weights updated with ``overrides``; unknown names or bad values raise.

    Raises:
        ValueError: A key that is not a reward term, or a weight that is not a finite number.
    """
    weights = dict(DEFAULT_REWARD_WEIGHTS)
    if overrides is None:
        return weights
    if not isinstance(overrides, Mapping):
        raise ValueError(f"reward_weights must be a dict of term -> weight, got {overrides!r}")
    unknown = sorted(set(overrides) - set(REWARD_TERMS))
    if unknown:
        raise ValueError(f"unknown reward terms {unknown}; valid terms: {list(REWARD_TERMS)}")
    for key, value in overrides.items():
        try:
            w = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"reward weight {key!r} must be a number, got {value!r}") from None
        if not math.isfinite(w):
            raise ValueError(f"reward weight {key!r} must be finite, got {value!r}")
        weights[key] = w
    return weights


# ---------------------------------------------------------------------------- cost terms
def window_cost(course: Course, i: Any, arrival: Any, leave: Any) -> Any:
    """Seconds outside the windows of the node at the end of interval ``i``
    (``course.windows[i]``: ``(earliest, latest, departure_earliest, departure_latest,
    min_dwell)``, ``±inf`` where open; all open at a node without a point).

    ``max(0, earliest − t_a) + max(0, t_a − latest)`` for the passing (timing point) or arrival
    (stop) time ``t_a = arrival``, plus ``max(0, t_d − departure_latest)`` for a stop's
    departure ``t_d = leave`` (never before ``departure_earliest``:
    :func:`~limetime_env.envs.rules.departure`). A timing point's speed window is not priced.
    """
    if type(arrival) is _ARRAY:
        w = course.arrays.windows[i]
        early = np.maximum(w[:, 0] - arrival, 0.0)
        late = np.maximum(arrival - w[:, 1], 0.0)
        return early + late + np.maximum(leave - w[:, 3], 0.0)
    earliest, latest, _, leave_latest, _ = course.windows[i]  # type: ignore[index]
    cost = 0.0
    if arrival < earliest:
        cost += earliest - arrival
    elif arrival > latest:
        cost += arrival - latest
    if leave > leave_latest:
        cost += leave - leave_latest
    return cost


def comfort_cost(u: Any, u_prev: Any, weight: float) -> Any:
    """Comfort ``λ |u − u_prev|`` [MJ] (SPEC §5) with ``λ = weight`` [J/N] (the vehicle's
    :attr:`~limetime_env.vehicle.Vehicle.comfort_weight`); 0 without a previous force
    (``u_prev`` ``None``, or NaN in an array)."""
    if type(u_prev) is _ARRAY:
        cost = weight * np.abs(u - u_prev) / MJ
        missing = np.isnan(u_prev)
        return np.where(missing, 0.0, cost) if missing.any() else cost
    return 0.0 if u_prev is None else weight * abs(u - u_prev) / MJ


def lateness(t: Any, trip_time: float) -> Any:
    """Seconds late: ``max(0, t − T)``."""
    if type(t) is _ARRAY:
        return np.where(t > trip_time, t - trip_time, 0.0)
    return t - trip_time if t > trip_time else 0.0


def stall_cost(distance_left: Any) -> Any:
    """Stall cost ``1 + remaining distance [km]``: a failure, worse the earlier it happens."""
    return 1.0 + distance_left / 1000.0


def intervention_cost(u: Any, u_requested: Any, distance: Any) -> Any:
    """Work of the force the protection system changed, ``|u − u_req| · Δs`` [MJ]."""
    if type(u) is _ARRAY:
        return np.abs(u - u_requested) * distance / MJ
    return abs(u - u_requested) * distance / MJ


def costs(
    course: Course,
    i: Any,
    u: Any,
    u_req: Any,
    code: Any,
    u_prev: Any,
    comfort_weight: float,
    battery: Any,
    distance: Any,
    E1: Any,
    v1: Any,
    t1: Any,
    s1: Any,
    stalled: Any,
    terminated: Any,
    window: Any = 0.0,
    missed: Any = False,
) -> dict[str, Any]:
    """The cost terms ``c_k`` of one step, by name in :data:`REWARD_TERMS` order.

    * ``energy``: battery energy [MJ] of the interval (``battery`` [J]);
    * ``comfort``: :func:`comfort_cost` from the previous force ``u_prev``;
    * ``lateness``: :func:`lateness` at ``t1`` when the episode terminates, else 0;
    * ``intervention``: :func:`intervention_cost` where the protection changed the force;
    * ``overspeed``: under full braking, the end speed above the bound (the interval's limit in
      the last interval, the next bound before it) when above by more than
      :data:`~limetime_env.envs.rules.SPEED_TOL` [m/s];
    * ``stall``: :func:`stall_cost` of the distance left at a stall;
    * ``overrun``: under full braking in the last interval, ``v1 − v_end`` [m/s] when the end
      energy is above the trigger;
    * ``window``: ``window`` [s], the seconds outside the windows of the node reached
      (:func:`window_cost`);
    * ``missed_stop``: :func:`stall_cost` of the distance left where a stop was passed
      without stopping (``missed``).

    Args:
        course: The route's precomputed data.
        i: Interval index (int or int array).
        u, u_req: Applied and requested force [N].
        code: Intervention code of :func:`~limetime_env.envs.rules.protect`.
        u_prev: Previous applied force [N] (``None``, or NaN in an array, when there is none).
        comfort_weight: λ [J/N].
        battery: Battery energy of the interval [J].
        distance: Distance covered [m].
        E1, v1: End energy [J/kg] and speed [m/s].
        t1, s1: Time [s] and position [m] after the interval.
        stalled, terminated: Of :func:`~limetime_env.envs.rules.terminate`.
        window: Seconds outside the node's windows (:func:`window_cost`; 0 without one).
        missed: Whether a stop was passed without stopping
            (:func:`~limetime_env.envs.rules.stop_outcome`).

    Returns:
        A dict term → cost (floats, or arrays for arrays).
    """
    if type(E1) is _ARRAY:
        return _costs_trains(
            course, i, u, u_req, code, u_prev, comfort_weight, battery, distance, E1, v1, t1, s1,
            stalled, terminated, window, missed,
        )  # fmt: skip
    c_late = c_interv = c_over = c_stall = c_overrun = c_missed = 0.0
    if code:
        c_interv = intervention_cost(u, u_req, distance)
        if code == FULL_BRAKING:
            last = i == course.last
            excess = v1 - (course.limits[i] if last else course.bounds[i])
            c_over = excess if excess > SPEED_TOL else 0.0
            if last and E1 > course.triggers[i]:
                c_overrun = v1 - course.v_end
    if terminated:
        c_late = lateness(t1, course.trip_time)
        if stalled:
            c_stall = stall_cost(course.length - s1)
        elif missed:
            c_missed = stall_cost(course.length - s1)
    return {
        "energy": battery / MJ,
        "comfort": comfort_cost(u, u_prev, comfort_weight),
        "lateness": c_late,
        "intervention": c_interv,
        "overspeed": c_over,
        "stall": c_stall,
        "overrun": c_overrun,
        "window": window,
        "missed_stop": c_missed,
    }


def _costs_trains(
    course: Course,
    i: np.ndarray,
    u: np.ndarray,
    u_req: np.ndarray,
    code: np.ndarray,
    u_prev: np.ndarray,
    comfort_weight: float,
    battery: np.ndarray,
    distance: np.ndarray,
    E1: np.ndarray,
    v1: np.ndarray,
    t1: np.ndarray,
    s1: np.ndarray,
    stalled: np.ndarray,
    terminated: np.ndarray,
    window: Any = 0.0,
    missed: Any = False,
) -> dict[str, np.ndarray]:
    """:func:`costs` for many trains."""
    shape = E1.shape
    intervention = overspeed = overrun = late = stall = lost = None
    if code.any():
        intervention = intervention_cost(u, u_req, distance) * (code != KEEP)
        full = code == FULL_BRAKING
        if full.any():
            a = course.arrays
            last = i == course.last
            excess = v1 - np.where(last, a.limits[i], a.bounds[i])
            overspeed = np.where(full & (excess > SPEED_TOL), excess, 0.0)
            overrun = np.where(full & last & (E1 > a.triggers[i]), v1 - course.v_end, 0.0)
    if terminated.any():
        late = np.where(terminated, lateness(t1, course.trip_time), 0.0)
        if stalled.any():
            stall = np.where(stalled, stall_cost(course.length - s1), 0.0)
        if type(missed) is _ARRAY and missed.any():
            lost = np.where(missed & ~stalled, stall_cost(course.length - s1), 0.0)
    return {
        "energy": battery / MJ,
        "comfort": comfort_cost(u, u_prev, comfort_weight),
        "lateness": np.zeros(shape) if late is None else late,
        "intervention": np.zeros(shape) if intervention is None else intervention,
        "overspeed": np.zeros(shape) if overspeed is None else overspeed,
        "stall": np.zeros(shape) if stall is None else stall,
        "overrun": np.zeros(shape) if overrun is None else overrun,
        "window": window + np.zeros(shape) if type(window) is _ARRAY else np.full(shape, window),
        "missed_stop": np.zeros(shape) if lost is None else lost,
    }


def weigh(costs: Mapping[str, Any], weights: Sequence[float]) -> tuple[dict[str, Any], Any]:
    """The weighted reward terms ``r_k = −w_k c_k`` by name and the reward ``Σ_k r_k``
    (summed in :data:`REWARD_TERMS` order).

    Args:
        costs: Term → cost (floats, or arrays of one shape), as :func:`costs` returns them.
        weights: The weights ``w_k`` in :data:`REWARD_TERMS` order (of :func:`reward_weights`).

    Returns:
        ``(rewards, reward)``: term → ``r_k``, and their sum (float or array).
    """
    energy = costs["energy"]
    if type(energy) is _ARRAY:
        w = np.array(weights, dtype=float)[:, None]
        terms = 0.0 - w * np.array([costs[k] for k in REWARD_TERMS])
        return dict(zip(REWARD_TERMS, terms, strict=True)), np.add.reduce(terms, axis=0)
    w_energy, w_comfort, w_late, w_interv, w_over, w_stall, w_overrun, w_window, w_missed = weights
    r_energy = 0.0 - w_energy * energy
    r_comfort = 0.0 - w_comfort * costs["comfort"]
    r_late = 0.0 - w_late * costs["lateness"]
    r_interv = 0.0 - w_interv * costs["intervention"]
    r_over = 0.0 - w_over * costs["overspeed"]
    r_stall = 0.0 - w_stall * costs["stall"]
    r_overrun = 0.0 - w_overrun * costs["overrun"]
    r_window = 0.0 - w_window * costs["window"]
    r_missed = 0.0 - w_missed * costs["missed_stop"]
    rewards = {
        "energy": r_energy,
        "comfort": r_comfort,
        "lateness": r_late,
        "intervention": r_interv,
        "overspeed": r_over,
        "stall": r_stall,
        "overrun": r_overrun,
        "window": r_window,
        "missed_stop": r_missed,
    }
    total = r_energy + r_comfort + r_late + r_interv + r_over + r_stall + r_overrun
    return rewards, total + r_window + r_missed


# ---------------------------------------------------------------------------- info
SHARED_INFO = ("interval", "position", "E", "v", "t", "u", "battery_energy", "wheel_energy")
"""Info keys that a step and a reset both report (the state at the node reached)."""

RESET_INFO = (*SHARED_INFO, "trip_time", "minimum_running_time", "route")
"""Info keys of a reset."""

STEP_INFO = (
    "dt",
    "u_requested",
    "intervention",
    "intervention_kind",
    "torque",
    "rpm",
    "efficiency",
    "interval_battery_energy",
    "interval_wheel_energy",
    "overspeed",
    "overrun",
    "stalled",
    "arrived",
    "arrival_time",
    "lateness",
)
"""Info keys only a step reports, besides :data:`SHARED_INFO` and the dicts ``rewards``
(:func:`weigh`) and ``costs`` (:func:`costs`)."""

JOURNEY_INFO = ("at_stop", "dwell", "missed_stop")
"""Info keys a step adds on a route with stops or timing points: the index of the stop the
train came to rest at (``None`` if none; NaN in the native vector environment), the dwell [s]
added there (0 otherwise), and whether it passed a stop without stopping."""


def efficiency(wheel: Any, battery: Any) -> Any:
    """``info["efficiency"]``: wheel/battery energy in traction, battery/wheel when braking,
    ``None`` when coasting (NaN in an array)."""
    if type(wheel) is _ARRAY:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(
                wheel > 0.0, wheel / battery, np.where(wheel < 0.0, battery / wheel, np.nan)
            )
    if wheel > 0.0:
        return wheel / battery
    return battery / wheel if wheel < 0.0 else None
