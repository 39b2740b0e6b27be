"""Observation layout of ``LiMETIME-v0``: names, bounds, and the per-route static table.

The observation at node ``i`` (the start of control interval ``i``; ``i = N`` at the end) is a
float32 vector. Four entries depend on the dynamic state (speed, time, previous force); the rest
depend only on the route and ``i`` and are precomputed once per route as a ``(N + 1, dim)``
table, so a step copies one row and writes four numbers.

Reference scales: speeds by the vehicle's maximum speed ``v_max``, times by the deadline ``T``,
positions by the route length ``L``, gradients by :data:`GRADIENT_SCALE`, the route length by
:data:`ROUTE_LENGTH_SCALE`.

Why every entry stays in its bounds, for every reachable state:

* speed: ``E ≥ 0`` from the stepper, so ``v ≥ 0``; clipped at :data:`SPEED_CLIP` (reachable
  only after an overspeed full braking could not prevent);
* time used / left: ``t ≥ 0`` (``time_used ≥ 0`` is checked, ``dt ≥ 0``), so ``t/T ≥ 0`` and
  ``1 − t/T ≤ 1``; clipped at 2 and −1 (more than 100 % late);
* previous force: the applied force lies in ``[−F_brake(v0), F_traction(v0)]`` (the
  protection only lowers it, never below full braking), inside the vehicle's absolute limits;
  the reset option is checked against them;
* distances: node positions are partial sums of positive lengths, ``0 ≤ s_i ≤ s_N = L``; a
  stall point lies inside its interval; ``0 ≤ Δs_i ≤ L``;
* schedule speed: ``T ≥`` minimum running time ``≥ L / v_max`` (checked for every route);
* speed limits: ``0 < V_i = min(segment limit, v_max) ≤ v_max``; ``0 ≤ v_end ≤ v_max``
  (checked);
* gradients and route length: clipped (beyond ±40 ‰, beyond 100 km);
* journey entries (:data:`JOURNEY_FEATURES`, with ``journey=True``): the next point lies
  ahead of the node and on the route, so its distance is in ``[0, 1]``; the window times are
  clipped at ``±1`` (more than a deadline away; an open bound is ``∓inf`` and clips to the
  most permissive value); the dwell is clipped at 1.

The remaining clips (the static table, the force fraction) only guard against rounding.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from limetime_env.envs.rules import ForceEnvelope, force_fraction

GRADIENT_SCALE = 0.04
"""Gradient reference (40 ‰ ↦ 1); steeper grades saturate at ±1."""

ROUTE_LENGTH_SCALE = 100_000.0
"""Route length reference [m] (100 km ↦ 1); longer routes saturate at 1."""

SPEED_CLIP = 2.0
"""Upper bound of the speed entry (2 v_max)."""

TIME_CLIP = 2.0
"""Upper bound of the time-used entry (twice the deadline)."""


@dataclass(frozen=True)
class Feature:
    """One observation entry: name, formula, unit of the raw quantity, bounds, clip note."""

    name: str
    formula: str
    unit: str
    low: float
    high: float
    note: str = ""


# Indices of the dynamic entries (written every step).
SPEED, TIME_USED, TIME_LEFT, PREVIOUS_FORCE = 0, 1, 2, 3
DISTANCE_DONE, DISTANCE_LEFT = 4, 5
N_FIXED = 12
"""Entries before the lookahead block."""

_PACK_DYNAMIC = struct.Struct("=4f").pack_into
"""Writes the four dynamic entries (float32, indices 0–3) into one observation at once."""
assert (SPEED, TIME_USED, TIME_LEFT, PREVIOUS_FORCE) == (0, 1, 2, 3)

FIXED_FEATURES = (
    Feature(
        "speed",
        "v / v_max",
        "m/s",
        0.0,
        SPEED_CLIP,
        "clipped at 2; above 1 only after an overspeed full braking could not prevent",
    ),
    Feature("time_used", "t / T", "s", 0.0, TIME_CLIP, "clipped at 2 (100 % late)"),
    Feature("time_left", "(T − t) / T", "s", -1.0, 1.0, "clipped at −1 (100 % late)"),
    Feature(
        "previous_force",
        "u_prev / u_max (traction), u_prev / F_brake,max (braking)",
        "N",
        -1.0,
        1.0,
        "0 when no previous force is given at reset",
    ),
    Feature("distance_done", "s / L", "m", 0.0, 1.0),
    Feature("distance_left", "(L − s) / L", "m", 0.0, 1.0),
    Feature("interval_length", "Δs_i / L", "m", 0.0, 1.0, "0 at the end"),
    Feature("route_length", "L / 100 km", "m", 0.0, 1.0, "clipped at 1 (routes over 100 km)"),
    Feature(
        "schedule_speed",
        "(L / T) / v_max",
        "m/s",
        0.0,
        1.0,
        "≤ 1 since T ≥ minimum running time ≥ L / v_max",
    ),
    Feature("speed_limit", "V_i / v_max", "m/s", 0.0, 1.0, "v_end / v_max at the end"),
    Feature(
        "speed_limit_end",
        "V̄_i / v_max: min(V_i, V_{i+1}), v_end for the last interval",
        "m/s",
        0.0,
        1.0,
    ),
    Feature("gradient", "g_i / 0.04", "–", -1.0, 1.0, "clipped at ±1 (±40 ‰); 0 at the end"),
)
assert len(FIXED_FEATURES) == N_FIXED


JOURNEY_FEATURES = (
    Feature(
        "next_point_distance",
        "(s_p − s) / L, s_p the next stop or timing point ahead",
        "m",
        0.0,
        1.0,
        "none ahead: the end, (L − s) / L",
    ),
    Feature("next_point_is_stop", "1 for a stop, 0 for a timing point", "–", 0.0, 1.0),
    Feature(
        "next_point_earliest",
        "(earliest − t) / T (a stop's arrival window)",
        "s",
        -1.0,
        1.0,
        "clipped at ±1; −1 when open (or none ahead)",
    ),
    Feature(
        "next_point_latest",
        "(latest − t) / T (a stop's arrival window)",
        "s",
        -1.0,
        1.0,
        "clipped at ±1; 1 when open (or none ahead)",
    ),
    Feature(
        "next_point_dwell", "min_dwell / T (0 for a timing point)", "s", 0.0, 1.0, "clipped at 1"
    ),
)
"""The journey entries, after the lookahead block (``journey=True``)."""

EARLIEST, LATEST = 2, 3
"""Offsets of the two dynamic journey entries in :data:`JOURNEY_FEATURES`."""


def features(lookahead: int, journey: bool = False) -> tuple[Feature, ...]:
    """All entries for a lookahead of ``lookahead`` intervals (and the journey entries when
    ``journey``), in order."""
    limits = tuple(
        Feature(
            f"speed_limit_ahead_{j}",
            f"V_(i+{j}) / v_max",
            "m/s",
            0.0,
            1.0,
            "v_end / v_max past the end",
        )
        for j in range(1, lookahead + 1)
    )
    grads = tuple(
        Feature(f"gradient_ahead_{j}", f"g_(i+{j}) / 0.04", "–", -1.0, 1.0, "0 past the end")
        for j in range(1, lookahead + 1)
    )
    return FIXED_FEATURES + limits + grads + (JOURNEY_FEATURES if journey else ())


def bounds(lookahead: int, journey: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` float32 arrays of the observation space."""
    feats = features(lookahead, journey)
    low = np.array([f.low for f in feats], dtype=np.float32)
    high = np.array([f.high for f in feats], dtype=np.float32)
    return low, high


def static_table(
    lengths: np.ndarray,
    gradients: np.ndarray,
    limits: np.ndarray,
    v_end: float,
    v_max: float,
    trip_time: float,
    lookahead: int,
) -> np.ndarray:
    """The route-dependent entries at every node ``i = 0 … N``, shape ``(N + 1, dim)``.

    Dynamic entries are left 0 and written by :func:`write_dynamic`. The clips only guard
    rounding except where :data:`FIXED_FEATURES` says otherwise.

    Args:
        lengths: Interval lengths Δs_i [m], shape (N,).
        gradients: Gradients g_i [-], shape (N,).
        limits: Speed limits ``min(segment limit, v_max)`` [m/s], shape (N,).
        v_end: Speed at the final stop [m/s].
        v_max: Vehicle maximum speed [m/s].
        trip_time: Deadline T [s].
        lookahead: Number of intervals ahead.
    """
    n = len(lengths)
    k = lookahead
    positions = np.concatenate([[0.0], np.cumsum(lengths)])
    total = positions[-1]
    table = np.zeros((n + 1, N_FIXED + 2 * k))
    # Padded per-interval arrays: index j ≥ n is "past the end".
    lim = np.concatenate([limits, np.full(k + 1, v_end)]) / v_max
    grad = np.concatenate([gradients, np.zeros(k + 1)]) / GRADIENT_SCALE
    ds = np.concatenate([lengths, [0.0]])
    ends = np.concatenate([np.minimum(limits[:-1], limits[1:]), [v_end, v_end]]) / v_max
    rows = np.arange(n + 1)
    table[:, DISTANCE_DONE] = positions / total
    table[:, DISTANCE_LEFT] = (total - positions) / total
    table[:, 6] = ds / total
    table[:, 7] = total / ROUTE_LENGTH_SCALE
    table[:, 8] = total / trip_time / v_max
    table[:, 9] = lim[rows]
    table[:, 10] = ends[rows]
    table[:, 11] = grad[rows]
    for j in range(1, k + 1):
        table[:, N_FIXED + j - 1] = lim[rows + j]
        table[:, N_FIXED + k + j - 1] = grad[rows + j]
    low, high = bounds(k)
    return np.clip(table, low, high).astype(np.float32)


def with_journey(
    table: np.ndarray,
    positions: np.ndarray,
    next_positions: tuple[float, ...],
    next_flags: tuple[tuple[float, float], ...],
) -> np.ndarray:
    """``table`` with the static journey entries appended (distance to the next point, stop
    flag, dwell; the two window entries are left 0 for :func:`write_journey`).

    Args:
        table: The static table of :func:`static_table`, ``(N + 1, dim)``.
        positions: Node positions [m], ``(N + 1,)``.
        next_positions: Per node, the position [m] of the next point ahead (the end if none).
        next_flags: Per node, ``(is stop, min_dwell / T)`` of that point.
    """
    total = float(positions[-1])
    extra = np.zeros((table.shape[0], len(JOURNEY_FEATURES)))
    extra[:, 0] = (np.asarray(next_positions) - np.asarray(positions)) / total
    flags = np.asarray(next_flags, dtype=float).reshape(-1, 2)
    extra[:, 1] = flags[:, 0]
    extra[:, 4] = flags[:, 1]
    low = np.array([f.low for f in JOURNEY_FEATURES])
    high = np.array([f.high for f in JOURNEY_FEATURES])
    extra = np.clip(extra, low, high)
    return np.concatenate([table, extra], axis=1).astype(np.float32)


def write_journey(obs: np.ndarray, t: float, trip_time: float, window: tuple[float, float]) -> None:
    """Write the next point's window ``(earliest, latest)`` [s] relative to the time ``t`` [s]
    into the journey entries of one observation (in place): ``(earliest − t)/T`` and
    ``(latest − t)/T``, clipped at ±1 (an open bound, ``∓inf``, becomes ∓1)."""
    base = len(obs) - len(JOURNEY_FEATURES)
    earliest = (window[0] - t) / trip_time
    latest = (window[1] - t) / trip_time
    obs[base + EARLIEST] = -1.0 if earliest < -1.0 else (1.0 if earliest > 1.0 else earliest)
    obs[base + LATEST] = -1.0 if latest < -1.0 else (1.0 if latest > 1.0 else latest)


def write_dynamic(
    obs: np.ndarray,
    v: Any,
    t: Any,
    u_prev: Any,
    v_max: float,
    trip_time: float,
    envelope: ForceEnvelope,
) -> None:
    """Write speed, time used, time left and previous force into ``obs`` (in place).

    ``min(v / v_max, 2)``, ``min(t / T, 2)``, ``max(1 − t / T, −1)`` and the force fraction
    (:func:`~limetime_env.envs.rules.force_fraction`). One train: ``obs`` a row and floats;
    many trains: ``obs`` of shape ``(N, dim)`` and arrays of ``N`` values.

    Args:
        obs: A row of the static table (a copy), or rows of it, modified in place.
        v: Speed [m/s].
        t: Time since departure [s].
        u_prev: Force of the previous interval [N] (0 if none).
        v_max: Vehicle maximum speed [m/s].
        trip_time: Deadline T [s].
        envelope: Force envelope (for the force fraction).
    """
    if type(v) is np.ndarray:
        x = t / trip_time
        obs[:, : PREVIOUS_FORCE + 1] = np.array(
            [
                np.minimum(v / v_max, SPEED_CLIP),
                np.minimum(x, TIME_CLIP),
                np.maximum(1.0 - x, -1.0),
                force_fraction(u_prev, envelope),
            ]
        ).T
        return
    speed = v / v_max
    used = t / trip_time
    left = 1.0 - used
    _PACK_DYNAMIC(
        obs,  # type: ignore[arg-type]  # an ndarray is a buffer; numpy's stubs do not say so
        0,
        speed if speed < SPEED_CLIP else SPEED_CLIP,
        used if used < TIME_CLIP else TIME_CLIP,
        left if left > -1.0 else -1.0,
        force_fraction(u_prev, envelope),
    )


def write_position(obs: np.ndarray, s: Any, length: float, trains: Any = None) -> None:
    """Write distance done ``s / L`` and left ``(L − s) / L`` into ``obs`` (in place), for a
    train that stopped at ``s`` [m] inside an interval (the table holds the node values).

    Args:
        obs: One observation, or ``(N, dim)`` observations.
        s: Position [m] (float, or an array of ``N``).
        length: Route length L [m].
        trains: With many trains, the indices of the rows to write (``s`` is indexed alike).
    """
    if trains is None:
        obs[DISTANCE_DONE] = s / length
        obs[DISTANCE_LEFT] = (length - s) / length
        return
    obs[trains, DISTANCE_DONE] = s[trains] / length
    obs[trains, DISTANCE_LEFT] = (length - s[trains]) / length
