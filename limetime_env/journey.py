"""The journey on a route: passing windows (:class:`TimingPoint`) and intermediate stops
(:class:`Stop`), with their validation and the rules that read them (SPEC §9,
``docs/real-lines.md``).

A :class:`~limetime_env.route.Route` holds them (``timing_points``, ``stops``) and gives each a
node; the simulator, the environment and the expert read them from there. Times [s] are from
the departure at the start of the route, positions [m] from its start, speeds [m/s]; ``None``
is an open bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from limetime_env import _validate as check


@dataclass(frozen=True)
class TimingPoint:
    """A passing window (TTOBench timing point): time and speed windows at a position.

    The train's head must pass ``position`` at a time in ``[earliest, latest]`` and a speed in
    ``[v_min, v_max]``; ``None`` means no constraint. Times [s] from the departure at the start
    of the route, speeds [m/s]. A timing point at the end of the route is the arrival window.

    Raises:
        ValueError: A non-finite number, a negative speed, or a window with lower > upper.
    """

    position: float
    earliest: float | None = None
    latest: float | None = None
    v_min: float | None = None
    v_max: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "position", check.finite("TimingPoint.position", self.position))
        for name in ("earliest", "latest"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, check.finite(f"TimingPoint.{name}", value))
        for name in ("v_min", "v_max"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, check.nonnegative(f"TimingPoint.{name}", value))
        _check_window(f"TimingPoint at {self.position:g} m", "time", self.earliest, self.latest)
        _check_window(f"TimingPoint at {self.position:g} m", "speed", self.v_min, self.v_max)

    @property
    def is_stop(self) -> bool:
        """Whether both speed bounds are 0 (a TTOBench stopping point)."""
        return self.v_min == 0.0 and self.v_max == 0.0

    def time_violation(self, t: float) -> float:
        """How far [s] the passing time ``t`` lies outside ``[earliest, latest]`` (0 inside)."""
        return _outside(t, self.earliest, self.latest)

    def speed_violation(self, v: float) -> float:
        """How far [m/s] the passing speed ``v`` lies outside ``[v_min, v_max]`` (0 inside)."""
        return _outside(v, self.v_min, self.v_max)


@dataclass(frozen=True)
class Stop:
    """An intermediate stop: the train comes to rest at ``position``, stands, and leaves again.

    Attributes:
        position: Where the train stands [m from the start of the route]; strictly inside it.
        min_dwell: Shortest standing time [s], ≥ 0.
        arrival_earliest, arrival_latest: Window on the arrival time [s] (``None`` = free).
        departure_earliest, departure_latest: Window on the departure time [s].

    The dwell rule (:meth:`departure_time`): a train that arrives at ``t_a`` leaves at
    ``max(t_a + min_dwell, departure_earliest)``, the earliest departure the stop allows.

    Raises:
        ValueError: A non-finite number, a negative dwell, a window with earliest > latest, or a
            departure window that closes before ``arrival_earliest + min_dwell``.
    """

    position: float
    min_dwell: float = 0.0
    arrival_earliest: float | None = None
    arrival_latest: float | None = None
    departure_earliest: float | None = None
    departure_latest: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "position", check.finite("Stop.position", self.position))
        set_(self, "min_dwell", check.nonnegative("Stop.min_dwell", self.min_dwell))
        for name in STOP_WINDOWS:
            value = getattr(self, name)
            if value is not None:
                set_(self, name, check.finite(f"Stop.{name}", value))
        where = f"Stop at {self.position:g} m"
        _check_window(where, "arrival", self.arrival_earliest, self.arrival_latest)
        _check_window(where, "departure", self.departure_earliest, self.departure_latest)
        if self.departure_latest is not None and self.arrival_earliest is not None:
            first = self.arrival_earliest + self.min_dwell
            if self.departure_latest < first:
                raise ValueError(
                    f"{where}: departure_latest {self.departure_latest:g} s is before "
                    f"arrival_earliest + min_dwell = {first:g} s; no arrival allows a departure "
                    "in the window"
                )

    def departure_time(self, arrival: float) -> float:
        """The departure [s] of a train that arrives at ``arrival`` [s]: after the minimum
        dwell, and not before the departure window opens."""
        t = arrival + self.min_dwell
        if self.departure_earliest is not None and self.departure_earliest > t:
            return self.departure_earliest
        return t

    def arrival_violation(self, t: float) -> float:
        """How far [s] the arrival ``t`` lies outside the arrival window (0 inside)."""
        return _outside(t, self.arrival_earliest, self.arrival_latest)

    def departure_violation(self, t: float) -> float:
        """How far [s] the departure ``t`` lies outside the departure window (0 inside)."""
        return _outside(t, self.departure_earliest, self.departure_latest)


STOP_WINDOWS = ("arrival_earliest", "arrival_latest", "departure_earliest", "departure_latest")
"""The window attributes of a :class:`Stop`, in file order (``<name>_s`` in a route file)."""


def _check_window(where: str, what: str, lo: float | None, hi: float | None) -> None:
    if lo is not None and hi is not None and lo > hi:
        raise ValueError(f"{where}: {what} window lower {lo:g} > upper {hi:g}")


def _outside(x: float, lo: float | None, hi: float | None) -> float:
    if lo is not None and x < lo:
        return lo - x
    if hi is not None and x > hi:
        return x - hi
    return 0.0


STOP_KEYS = ("position_m", "min_dwell_s") + tuple(f"{name}_s" for name in STOP_WINDOWS)
"""The keys of a stop in a route file."""


def stop_from_dict(raw: Any, where: str) -> Stop:
    """The :class:`Stop` of a route file's ``stops`` entry ``raw`` (keys :data:`STOP_KEYS`,
    times in s), checked; errors name ``where`` and the key."""
    if not isinstance(raw, dict):
        raise ValueError(f"{where} must be an object with keys {list(STOP_KEYS)}, got {raw!r}")
    unknown = sorted(set(raw) - set(STOP_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; valid keys: {list(STOP_KEYS)}")
    if "position_m" not in raw:
        raise ValueError(f"{where}: missing required key 'position_m'")
    values: dict[str, Any] = {
        "position": check.finite(f"{where}.position_m", raw["position_m"]),
        "min_dwell": check.nonnegative(f"{where}.min_dwell_s", raw.get("min_dwell_s", 0.0)),
    }
    for name in STOP_WINDOWS:
        value = raw.get(f"{name}_s")
        values[name] = None if value is None else check.finite(f"{where}.{name}_s", value)
    try:
        return Stop(**values)
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
