"""Routes: segments of constant gradient, speed limit, curvature and tunnel, with a deadline.

A :class:`Route` is a sequence of :class:`Segment`. Each segment is one *control interval*: the
force is constant over it (thesis §2.1). :meth:`Route.split` cuts segments into control intervals
of at most a given length, keeping the properties.

File format (JSON, :meth:`Route.save` / :meth:`Route.load`)::

    {
      "format": "limetime-route/1",
      "name": "thesis-1",
      "description": "...",
      "trip_time_s": 600.0,
      "v_start_mps": 0.0,
      "v_end_mps": 0.0,
      "segments": [
        {"length_m": 500.0, "gradient_permil": 0.0, "speed_limit_kmh": 180.0,
         "curve_radius_m": null, "tunnel_cross_section_m2": null},
        ...
      ],
      "timing_points": [[12500.0, 480.0, 540.0, 2.78, null], ...],   # optional
      "stops": [                                                      # optional
        {"position_m": 15000.0, "min_dwell_s": 120.0,
         "arrival_earliest_s": 620.0, "arrival_latest_s": 680.0,
         "departure_earliest_s": 800.0, "departure_latest_s": 840.0},
        ...
      ],
      "metadata": {...}            # optional, free form (e.g. reconstruction data)
    }

Gradients are given in per mille (rise over run × 1000, positive uphill); speed limits in km/h
(``speed_limit_kmh``) or m/s (``speed_limit_mps``); ``curve_radius_m`` is the absolute curve
radius (``null`` for straight track) and ``tunnel_cross_section_m2`` the tunnel cross section
(``null`` outside tunnels). Units are converted to SI once, at load time.

Journeys (SPEC §9, ``docs/real-lines.md``): ``timing_points`` are passing windows
``[position m, earliest s, latest s, v_min m/s, v_max m/s]`` (``null`` = free) on the time and
speed at which the train's head passes a position; ``stops`` are intermediate stops where the
train comes to rest, stands at least ``min_dwell_s`` and leaves within the departure window.
Times are from the departure at the start of the route. Every stop and timing point gets a node:
:class:`Route` cuts the segment that contains one (the pieces keep the segment's properties), so
a route with points has nodes exactly there (:meth:`Route.node_index`). A file without a
``stops`` key may still give stops the TTOBench way, as stopping points (``v_min = v_max = 0``)
among the timing points (:func:`split_journey_points`).
"""

from __future__ import annotations

import bisect
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from limetime_env import _validate as check
from limetime_env.constants import KMH
from limetime_env.journey import STOP_WINDOWS, Stop, TimingPoint, stop_from_dict

FORMAT = "limetime-route/1"

NODE_TOL = 1e-6
"""A stop or timing point this close [m] to a node is at that node (no cut is made)."""


@dataclass(frozen=True)
class Segment:
    """A stretch of track with constant properties (one control interval).

    Attributes:
        length: Length Δs [m], > 0.
        gradient: Rise over run [-], positive uphill (files use per mille).
        speed_limit: Speed limit [m/s], > 0.
        curve_radius: Absolute curve radius [m], ``inf`` for straight track.
        tunnel_cross_section: Tunnel cross section [m²], or ``None`` in the open.
    """

    length: float
    gradient: float = 0.0
    speed_limit: float = math.inf
    curve_radius: float = math.inf
    tunnel_cross_section: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "length", check.positive("Segment.length", self.length))
        set_(self, "gradient", check.in_range("Segment.gradient", self.gradient, -0.5, 0.5))
        limit = check.real("Segment.speed_limit", self.speed_limit)
        if limit <= 0 or limit == math.inf:
            raise ValueError(f"Segment.speed_limit must be a finite speed > 0 m/s, got {limit:g}")
        set_(self, "speed_limit", limit)
        radius = check.real("Segment.curve_radius", self.curve_radius)
        if radius <= 0:
            raise ValueError(
                f"Segment.curve_radius must be > 0 m (inf for straight track), got {radius:g}"
            )
        set_(self, "curve_radius", radius)
        set_(
            self,
            "tunnel_cross_section",
            check.optional_positive("Segment.tunnel_cross_section", self.tunnel_cross_section),
        )


@dataclass(frozen=True)
class Route:
    """A trip: segments, a deadline and boundary speeds.

    Attributes:
        name: Identifier (preset name, ``ttobench:...`` or file stem).
        segments: The control intervals, in driving order.
        trip_time: Time limit T_max [s].
        v_start: Speed at the start [m/s] (the thesis: 0).
        v_end: Speed at the end [m/s] (the thesis: 0).
        timing_points: Passing windows (:class:`TimingPoint`), ordered by position, in
            ``[0, length]``; the trip deadline is ``trip_time`` whatever they say.
        description: Free text.
        metadata: Free-form data kept with the route (e.g. the reconstruction of thesis routes
            2–6: shape, amplitude, whether calibrated).
        stops: Intermediate stops (:class:`Stop`), strictly inside the route, in increasing
            position.

    The segment that contains a stop or timing point (farther than :data:`NODE_TOL` from its
    ends) is cut there, so every point has a node. A route without points is unchanged.
    """

    name: str
    segments: tuple[Segment, ...]
    trip_time: float
    v_start: float = 0.0
    v_end: float = 0.0
    timing_points: tuple[TimingPoint, ...] = ()
    description: str = field(default="", compare=False)
    metadata: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    stops: tuple[Stop, ...] = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        check.text("Route.name", self.name)
        if isinstance(self.segments, str | bytes) or not hasattr(self.segments, "__iter__"):
            raise TypeError(
                f"Route.segments must be a sequence of Segment, got {type(self.segments).__name__}"
            )
        segs = tuple(self.segments)
        if not segs:
            raise ValueError("Route.segments must hold at least one segment, got none")
        for k, seg in enumerate(segs):
            if not isinstance(seg, Segment):
                raise ValueError(f"Route.segments[{k}] must be a Segment, got {seg!r}")
        set_(self, "segments", segs)
        set_(self, "trip_time", check.positive("Route.trip_time", self.trip_time))
        set_(self, "v_start", check.nonnegative("Route.v_start", self.v_start))
        set_(self, "v_end", check.nonnegative("Route.v_end", self.v_end))
        if self.v_start > segs[0].speed_limit:
            raise ValueError(
                f"Route.v_start {self.v_start!r} m/s exceeds the first speed limit "
                f"{segs[0].speed_limit!r} m/s"
            )
        if self.v_end > segs[-1].speed_limit:
            raise ValueError(
                f"Route.v_end {self.v_end!r} m/s exceeds the last speed limit "
                f"{segs[-1].speed_limit!r} m/s"
            )
        if not hasattr(self.timing_points, "__iter__"):
            raise TypeError(
                "Route.timing_points must be a sequence of TimingPoint, got "
                f"{type(self.timing_points).__name__}"
            )
        points = tuple(self.timing_points)
        for k, p in enumerate(points):
            if not isinstance(p, TimingPoint):
                raise TypeError(f"Route.timing_points[{k}] must be a TimingPoint, got {p!r}")
        set_(self, "timing_points", points)
        if isinstance(self.stops, str | bytes) or not hasattr(self.stops, "__iter__"):
            raise TypeError(
                f"Route.stops must be a sequence of Stop, got {type(self.stops).__name__}"
            )
        stops = tuple(self.stops)
        for k, stop in enumerate(stops):
            if not isinstance(stop, Stop):
                raise TypeError(f"Route.stops[{k}] must be a Stop, got {stop!r}")
        set_(self, "stops", stops)
        if points or stops:
            set_(self, "segments", _cut_at_points(segs, points, stops))
        if not isinstance(self.metadata, dict):
            raise TypeError(f"Route.metadata must be a dict, got {type(self.metadata).__name__}")

    def __hash__(self) -> int:
        # cached: routes key the simulator's stepper cache and hashing 100s of segments is slow
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash(
                (
                    self.name,
                    self.segments,
                    self.trip_time,
                    self.v_start,
                    self.v_end,
                    self.timing_points,
                    self.stops,
                )
            )
            self.__dict__["_hash"] = h
        return h

    def __getstate__(self) -> dict[str, Any]:
        # str hashes differ between processes: never ship the cached hash
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

    # ------------------------------------------------------------------ array views
    @property
    def n(self) -> int:
        """Number of control intervals N."""
        return len(self.segments)

    @cached_property
    def lengths(self) -> np.ndarray:
        """Interval lengths Δs_i [m], shape (N,)."""
        return _frozen([s.length for s in self.segments])

    @cached_property
    def gradients(self) -> np.ndarray:
        """Gradients g_i [-], shape (N,)."""
        return _frozen([s.gradient for s in self.segments])

    @cached_property
    def speed_limits(self) -> np.ndarray:
        """Speed limits V_i [m/s], shape (N,)."""
        return _frozen([s.speed_limit for s in self.segments])

    @cached_property
    def positions(self) -> np.ndarray:
        """Node positions s_0 = 0, …, s_N = length [m], shape (N+1,)."""
        return _frozen(np.concatenate([[0.0], np.cumsum(self.lengths)]))

    @property
    def length(self) -> float:
        """Total length [m]."""
        return float(self.positions[-1])

    @cached_property
    def node_speed_limits(self) -> np.ndarray:
        """Speed limit at each node: the smaller of the two adjacent segments' (N+1,)."""
        lim = self.speed_limits
        return _frozen(np.minimum(np.r_[lim[0], lim], np.r_[lim, lim[-1]]))

    def node_index(self, position: float) -> int:
        """The index of the node at ``position`` [m] (within :data:`NODE_TOL`).

        Raises:
            ValueError: No node is there.
        """
        pos = self.positions
        k = int(np.searchsorted(pos, position))
        best = min(
            (j for j in (k - 1, k) if 0 <= j < len(pos)), key=lambda j: abs(pos[j] - position)
        )
        if abs(pos[best] - position) > NODE_TOL:
            raise ValueError(f"route {self.name!r} has no node at {position:g} m")
        return best

    @cached_property
    def stop_nodes(self) -> tuple[int, ...]:
        """Node index of each stop."""
        return tuple(self.node_index(s.position) for s in self.stops)

    @cached_property
    def timing_nodes(self) -> tuple[int, ...]:
        """Node index of each timing point."""
        return tuple(self.node_index(p.position) for p in self.timing_points)

    @property
    def has_windows(self) -> bool:
        """Whether the route has stops or timing points."""
        return bool(self.stops or self.timing_points)

    # ------------------------------------------------------------------ transformations
    def for_train_length(self, length: float) -> Route:
        """The speed limits a train of ``length`` [m] must keep, as a route (SPEC §9).

        A limit holds until the train's tail has left its section, so the limit at head
        position ``s`` is ``W(s) = min V(x)`` over ``x ∈ [s − length, s]`` (the part before the
        start of the route is not known and is left out: the train starts there). A drop of
        the limit takes effect at its change point, a rise ``length`` metres later. Segments are
        cut where ``W`` changes and get ``speed_limit = W`` there; every other property, every
        node, stop and timing point is kept. ``metadata["train_length_m"]`` records the length:
        applying the same length again returns the route itself, another length is refused
        (the original limits are no longer known). ``length = 0`` returns the route.

        Raises:
            ValueError: A negative or non-finite length, a route already adjusted for another
                length, or an end speed above the effective last limit.
        """
        length = check.nonnegative("train length", length)
        done = self.metadata.get("train_length_m")
        if done is not None:
            if done == length:
                return self
            raise ValueError(
                f"route {self.name!r} already has the speed limits of a {done:g} m train; "
                f"apply for_train_length({length:g}) to the original route"
            )
        if length == 0.0:
            return self
        pos, lim = self.positions, self.speed_limits
        starts, values = [0.0], [float(lim[0])]
        for i in range(1, self.n):
            if lim[i] != values[-1]:
                starts.append(float(pos[i]))
                values.append(float(lim[i]))
        total = self.length
        ends = starts[1:] + [total]
        cuts = sorted(
            {p for p in starts[1:]} | {p + length for p in starts[1:] if p + length < total}
        )
        grid = [0.0]
        for p in cuts:
            if p - grid[-1] > NODE_TOL and total - p > NODE_TOL:
                grid.append(p)
        grid.append(total)

        def effective(a: float, b: float) -> float:
            mid = 0.5 * (a + b)
            lo = bisect.bisect_right(ends, mid - length)
            hi = bisect.bisect_left(starts, mid)
            return min(values[lo:hi])

        pieces = [(a, b, effective(a, b)) for a, b in zip(grid[:-1], grid[1:], strict=True)]
        pieces = _join_equal(pieces)
        segs: list[Segment] = []
        k = 0
        for i, seg in enumerate(self.segments):
            a, b = float(pos[i]), float(pos[i + 1])
            while pieces[k][1] <= a + NODE_TOL:
                k += 1
            j = k
            here = a
            while True:
                stop_at = min(pieces[j][1], b)
                if b - stop_at <= NODE_TOL:
                    stop_at = b
                segs.append(replace(seg, length=stop_at - here, speed_limit=pieces[j][2]))
                if stop_at >= b:
                    break
                here = stop_at
                j += 1
        meta = {**self.metadata, "train_length_m": length}
        return replace(self, segments=tuple(segs), metadata=meta)

    def split(self, max_length: float) -> Route:
        """Cut every segment into equal control intervals no longer than ``max_length`` [m]."""
        max_length = check.positive("max_length", max_length)
        segs: list[Segment] = []
        for seg in self.segments:
            parts = max(1, math.ceil(seg.length / max_length - 1e-9))
            segs.extend([replace(seg, length=seg.length / parts)] * parts)
        return replace(self, segments=tuple(segs))

    def with_trip_time(self, trip_time: float) -> Route:
        """The same route with another deadline [s]."""
        return replace(self, trip_time=trip_time)

    def replace(self, **changes: Any) -> Route:
        """A validated copy with some fields changed."""
        return replace(self, **changes)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """The documented JSON structure (SI converted back to file units)."""
        return {
            "format": FORMAT,
            "name": self.name,
            "description": self.description,
            "trip_time_s": self.trip_time,
            "v_start_mps": self.v_start,
            "v_end_mps": self.v_end,
            "segments": [
                {
                    "length_m": s.length,
                    "gradient_permil": s.gradient * 1000.0,
                    "speed_limit_mps": s.speed_limit,
                    "curve_radius_m": None if math.isinf(s.curve_radius) else s.curve_radius,
                    "tunnel_cross_section_m2": s.tunnel_cross_section,
                }
                for s in self.segments
            ],
            "timing_points": [
                [p.position, p.earliest, p.latest, p.v_min, p.v_max] for p in self.timing_points
            ],
            "stops": [
                {
                    "position_m": s.position,
                    "min_dwell_s": s.min_dwell,
                    **{f"{name}_s": getattr(s, name) for name in STOP_WINDOWS},
                }
                for s in self.stops
            ],
            "metadata": self.metadata,
        }

    def save(self, path: str | Path) -> None:
        """Write the route as JSON (the format in the module docstring)."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "route") -> Route:
        """Parse the documented JSON structure, checking every field."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: a route must be a JSON object, got {type(data).__name__}")
        fmt = data.get("format", FORMAT)
        if fmt != FORMAT:
            raise ValueError(f"{source}: format must be {FORMAT!r}, got {fmt!r}")
        known = {"format", "name", "description", "trip_time_s", "v_start_mps", "v_end_mps"}
        known |= {"segments", "metadata", "timing_points", "stops"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{source}: unknown keys {unknown}; valid keys: {sorted(known)}")
        for key in ("segments", "trip_time_s"):
            if key not in data:
                raise ValueError(f"{source}: missing required key {key!r}")
        segs_raw = data["segments"]
        if not isinstance(segs_raw, list) or not segs_raw:
            raise ValueError(f"{source}: 'segments' must be a non-empty list, got {segs_raw!r}")
        segments = [
            _segment_from_dict(s, f"{source}: segments[{k}]") for k, s in enumerate(segs_raw)
        ]
        raw_points = data.get("timing_points")
        if raw_points is not None and not isinstance(raw_points, list):
            raise ValueError(
                f"{source}: 'timing_points' must be a list of [position, earliest, latest, "
                f"v_min, v_max], got {raw_points!r}"
            )
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                raise ValueError(f"{source}: {key!r} must be a string, got {data[key]!r}")
        metadata = data.get("metadata")
        if metadata is not None and not isinstance(metadata, dict):
            raise ValueError(f"{source}: 'metadata' must be an object, got {metadata!r}")
        points = []
        for k, p in enumerate(raw_points or []):
            if not isinstance(p, list | tuple) or len(p) != 5:
                raise ValueError(
                    f"{source}: timing_points[{k}] must be [position, earliest, latest, v_min, "
                    f"v_max], got {p!r}"
                )
            position = check.finite(f"{source}: timing_points[{k}][0] (position)", p[0])
            rest = [
                None if x is None else check.finite(f"{source}: timing_points[{k}][{j}]", x)
                for j, x in enumerate(p[1:], start=1)
            ]
            try:
                points.append(TimingPoint(position, *rest))
            except ValueError as err:
                raise ValueError(f"{source}: timing_points[{k}]: {err}") from None
        length = float(sum(seg.length for seg in segments))
        if "stops" in data:
            raw_stops = data["stops"]
            if not isinstance(raw_stops, list):
                raise ValueError(
                    f"{source}: 'stops' must be a list of objects with 'position_m', "
                    f"'min_dwell_s' and the window times, got {raw_stops!r}"
                )
            stops = [stop_from_dict(x, f"{source}: stops[{k}]") for k, x in enumerate(raw_stops)]
        else:  # TTOBench style: stopping points (v_min = v_max = 0) among the timing points
            points, stops = split_journey_points(points, length, where=f"{source}: timing_points")
        try:
            return cls(
                name=str(data.get("name", source)),
                segments=tuple(segments),
                trip_time=check.finite(f"{source}: trip_time_s", data["trip_time_s"]),
                v_start=check.finite(f"{source}: v_start_mps", data.get("v_start_mps", 0.0)),
                v_end=check.finite(f"{source}: v_end_mps", data.get("v_end_mps", 0.0)),
                timing_points=tuple(points),
                description=str(data.get("description", "")),
                metadata=dict(metadata or {}),
                stops=tuple(stops),
            )
        except ValueError as err:
            message = str(err)
            raise ValueError(
                message if message.startswith(source) else f"{source}: {message}"
            ) from None

    @classmethod
    def load(cls, path: str | Path) -> Route:
        """Read a route JSON file."""
        return cls.from_dict(check.load_json(path), source=str(path))

    @classmethod
    def preset(cls, name: str) -> Route:
        """A shipped route: ``thesis-1`` … ``thesis-6``."""
        check.choice("route preset", name, preset_names())
        text = resources.files("limetime_env").joinpath(f"data/routes/{name}.json").read_text()
        return cls.from_dict(json.loads(text), source=f"preset {name}")

    @classmethod
    def from_ttobench(
        cls,
        track: Any,
        journey: Any = None,
        from_stop: int = 0,
        to_stop: int = -1,
        **kwargs: Any,
    ) -> Route:
        """Import a TTOBench track (path, shipped id or parsed dict); see
        :func:`limetime_env.ttobench.route_from_ttobench` for the options."""
        from limetime_env.ttobench import route_from_ttobench

        return route_from_ttobench(track, journey, from_stop=from_stop, to_stop=to_stop, **kwargs)


def _segment_from_dict(raw: Any, where: str) -> Segment:
    if not isinstance(raw, dict):
        raise ValueError(f"{where} must be an object, got {raw!r}")
    known = {"length_m", "gradient_permil", "speed_limit_kmh", "speed_limit_mps"}
    known |= {"curve_radius_m", "tunnel_cross_section_m2"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; valid keys: {sorted(known)}")
    if "length_m" not in raw:
        raise ValueError(f"{where}: missing required key 'length_m'")
    if ("speed_limit_kmh" in raw) == ("speed_limit_mps" in raw):
        raise ValueError(f"{where}: give exactly one of 'speed_limit_kmh' or 'speed_limit_mps'")
    limit = (
        check.finite(f"{where}.speed_limit_kmh", raw["speed_limit_kmh"]) * KMH
        if "speed_limit_kmh" in raw
        else check.finite(f"{where}.speed_limit_mps", raw["speed_limit_mps"])
    )
    radius = raw.get("curve_radius_m")
    try:
        return Segment(
            length=check.finite(f"{where}.length_m", raw["length_m"]),
            gradient=check.finite(f"{where}.gradient_permil", raw.get("gradient_permil", 0.0))
            / 1000.0,
            speed_limit=limit,
            curve_radius=math.inf
            if radius is None
            else check.finite(f"{where}.curve_radius_m", radius),
            tunnel_cross_section=check.optional_positive(
                f"{where}.tunnel_cross_section_m2", raw.get("tunnel_cross_section_m2")
            ),
        )
    except ValueError as err:
        message = str(err)
        raise ValueError(message if message.startswith(where) else f"{where}: {message}") from None


def split_journey_points(
    points: Sequence[TimingPoint], length: float, where: str = "timing points"
) -> tuple[list[TimingPoint], list[Stop]]:
    """Passing windows and stops from TTOBench-style timing points (SPEC §9).

    Positions are from the start of the route (``0 … length`` [m]), times from the departure.
    A stopping point (``v_min = v_max = 0``) at the start is the departure and is dropped (the
    times are relative to it); one at the end becomes the arrival window (a timing point at
    ``length`` with its time window and no speed window: the end speed is ``Route.v_end``). Two
    consecutive stopping points at one position inside the route are a :class:`Stop`: the
    first window bounds the arrival, the second the departure, and ``min_dwell`` is the dwell
    the two windows imply, ``max(0, departure earliest − arrival latest)`` (0 when either is
    open). A single stopping point inside is a stop with only an arrival window. Every other
    point is a passing window and is kept as it is.

    Raises:
        ValueError: Naming ``where`` and the point, for a stop whose windows contradict.
    """
    passing: list[TimingPoint] = []
    stops: list[Stop] = []
    k = 0
    while k < len(points):
        p = points[k]
        if not p.is_stop:
            passing.append(p)
        elif p.position <= NODE_TOL:
            pass  # the departure from the start
        elif p.position >= length - NODE_TOL:
            passing.append(TimingPoint(p.position, p.earliest, p.latest))
        else:
            nxt = points[k + 1] if k + 1 < len(points) else None
            pair = nxt is not None and nxt.is_stop and abs(nxt.position - p.position) <= NODE_TOL
            dep = nxt if pair and nxt is not None else TimingPoint(p.position)
            dwell = 0.0
            if dep.earliest is not None and p.latest is not None:
                dwell = max(0.0, dep.earliest - p.latest)
            try:
                stops.append(
                    Stop(p.position, dwell, p.earliest, p.latest, dep.earliest, dep.latest)
                )
            except ValueError as err:
                raise ValueError(f"{where}[{k}]: {err}") from None
            k += 1 if pair else 0
        k += 1
    return passing, stops


def _cut_at_points(
    segments: tuple[Segment, ...], points: tuple[TimingPoint, ...], stops: tuple[Stop, ...]
) -> tuple[Segment, ...]:
    """Check the points' positions and order; cut the segments so that each has a node."""
    ends = np.cumsum([s.length for s in segments])
    total = float(ends[-1])
    last = -math.inf
    for k, p in enumerate(points):
        if not -NODE_TOL <= p.position <= total + NODE_TOL:
            raise ValueError(
                f"Route.timing_points[{k}] position {p.position:g} m is outside the route "
                f"[0, {total:g}] m"
            )
        if p.position < last:
            raise ValueError(
                f"Route.timing_points must be ordered by position: timing_points[{k}] at "
                f"{p.position:g} m comes after {last:g} m"
            )
        last = p.position
        if p.is_stop and NODE_TOL < p.position < total - NODE_TOL:
            raise ValueError(
                f"Route.timing_points[{k}] at {p.position:g} m has v_min = v_max = 0, a stop: "
                "give it as a Stop in Route.stops (with its arrival and departure windows)"
            )
    last = NODE_TOL
    for k, stop in enumerate(stops):
        if not NODE_TOL < stop.position < total - NODE_TOL:
            raise ValueError(
                f"Route.stops[{k}] position {stop.position:g} m must be strictly inside the "
                f"route (0, {total:g}) m; the start and end speeds are Route.v_start/v_end"
            )
        if k and stop.position <= last + NODE_TOL:
            raise ValueError(
                f"Route.stops must be in increasing position: stops[{k}] at "
                f"{stop.position:g} m comes at or before {last:g} m"
            )
        last = stop.position
        for j, p in enumerate(points):
            if abs(p.position - stop.position) <= NODE_TOL:
                raise ValueError(
                    f"Route.timing_points[{j}] is at the stop at {stop.position:g} m; give the "
                    "windows there as the stop's arrival and departure windows"
                )
    wanted = sorted({p.position for p in points} | {s.position for s in stops})
    out: list[Segment] = []
    start = 0.0
    w = 0
    for seg, end in zip(segments, ends.tolist(), strict=True):
        here = start
        while w < len(wanted) and wanted[w] < end - NODE_TOL:
            cut = wanted[w]
            w += 1
            if cut - here > NODE_TOL:
                out.append(replace(seg, length=cut - here))
                here = cut
        out.append(seg if here == start else replace(seg, length=end - here))
        while w < len(wanted) and wanted[w] <= end + NODE_TOL:
            w += 1
        start = end
    return tuple(out)


def _join_equal(pieces: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """``(start, end, value)`` pieces with neighbours of equal value joined."""
    out = [pieces[0]]
    for a, b, v in pieces[1:]:
        if v == out[-1][2]:
            out[-1] = (out[-1][0], b, v)
        else:
            out.append((a, b, v))
    return out


def _frozen(values: Sequence[float] | np.ndarray) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


def preset_names() -> list[str]:
    """Names accepted by :meth:`Route.preset`."""
    folder = resources.files("limetime_env").joinpath("data/routes")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def resolve_route(route: Route | str | Path) -> Route:
    """A :class:`Route` from a route object, a preset name, ``ttobench:<id or path>`` or a
    JSON path — the one rule used wherever a route is named (env, expert, CLI)."""
    if isinstance(route, Route):
        return route
    if not isinstance(route, str | Path):
        raise TypeError(
            f"route must be a Route, a preset name, 'ttobench:<id or path>' or a route JSON "
            f"path, got {type(route).__name__}"
        )
    text = str(route)
    valid = (
        f"a preset ({', '.join(preset_names())}), 'ttobench:<track id or path>', or a route "
        "JSON file (*.json)"
    )
    if text.startswith("ttobench:"):
        return Route.from_ttobench(text.removeprefix("ttobench:"))
    if text in preset_names():
        return Route.preset(text)
    path = Path(text)
    if path.suffix == ".json":
        if not path.exists():
            raise ValueError(f"route file {text!r} does not exist; a route may be {valid}")
        if not path.is_file():
            raise ValueError(f"route file {text!r} is not a file; a route may be {valid}")
        return Route.load(path)
    if path.exists():
        raise ValueError(f"route {text!r} exists but is not a .json file; a route may be {valid}")
    raise ValueError(f"unknown route {text!r}; a route may be {valid}")
