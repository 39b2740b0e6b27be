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
      "metadata": {...}            # optional, free form (e.g. reconstruction data)
    }

Gradients are given in per mille (rise over run × 1000, positive uphill); speed limits in km/h
(``speed_limit_kmh``) or m/s (``speed_limit_mps``); ``curve_radius_m`` is the absolute curve
radius (``null`` for straight track) and ``tunnel_cross_section_m2`` the tunnel cross section
(``null`` outside tunnels). Units are converted to SI once, at load time.
"""

from __future__ import annotations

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

FORMAT = "limetime-route/1"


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
class TimingPoint:
    """A journey timing point (TTOBench): time and speed windows at a position.

    ``None`` means no constraint. Times [s] from departure, speeds [m/s].
    """

    position: float
    earliest: float | None = None
    latest: float | None = None
    v_min: float | None = None
    v_max: float | None = None


@dataclass(frozen=True)
class Route:
    """A trip: segments, a deadline and boundary speeds.

    Attributes:
        name: Identifier (preset name, ``ttobench:...`` or file stem).
        segments: The control intervals, in driving order.
        trip_time: Time limit T_max [s].
        v_start: Speed at the start [m/s] (the thesis: 0).
        v_end: Speed at the end [m/s] (the thesis: 0).
        timing_points: Journey timing points inside the trip (informative; the trip deadline
            is ``trip_time``).
        description: Free text.
        metadata: Free-form data kept with the route (e.g. the reconstruction of thesis routes
            2–6: shape, amplitude, whether calibrated).
    """

    name: str
    segments: tuple[Segment, ...]
    trip_time: float
    v_start: float = 0.0
    v_end: float = 0.0
    timing_points: tuple[TimingPoint, ...] = ()
    description: str = field(default="", compare=False)
    metadata: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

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

    # ------------------------------------------------------------------ transformations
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
        known |= {"segments", "metadata", "timing_points"}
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
            points.append(TimingPoint(position, *rest))
        return cls(
            name=str(data.get("name", source)),
            segments=tuple(segments),
            trip_time=check.finite(f"{source}: trip_time_s", data["trip_time_s"]),
            v_start=check.finite(f"{source}: v_start_mps", data.get("v_start_mps", 0.0)),
            v_end=check.finite(f"{source}: v_end_mps", data.get("v_end_mps", 0.0)),
            timing_points=tuple(points),
            description=str(data.get("description", "")),
            metadata=dict(metadata or {}),
        )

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
