"""TTOBench routes: :func:`route_from_ttobench` builds a :class:`~limetime_env.route.Route`
from a track (and journey) by merging its change points into constant-property sections."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from limetime_env.journey import Stop, TimingPoint
from limetime_env.route import Route, Segment, split_journey_points
from limetime_env.ttobench.journeys import _journey_window, load_journey
from limetime_env.ttobench.sources import _load, list_shipped
from limetime_env.ttobench.tracks import EPS_POSITION, Track, load_track

_FileArg = str | Path | Mapping[str, Any]
"""A TTOBench file as the loaders take it: a path, a shipped id or a parsed dict."""

_STOP_SELECTION = re.compile(r"(.+)\[(\d+)-(\d+)\]")
"""``<track>[i-j]``: a track with a stop selection, as in the route names."""

DEFAULT_TRIP_TIME_FACTOR = 0.75
"""Placeholder trip time = length / (this × length-weighted mean speed limit)."""


def route_from_ttobench(
    track: str | Path | Mapping[str, Any],
    journey: str | Path | Mapping[str, Any] | None = None,
    from_stop: int = 0,
    to_stop: int = -1,
    *,
    trip_time: float | None = None,
    v_start: float | None = None,
    v_end: float | None = None,
    max_interval: float | None = None,
) -> Route:
    """A :class:`~limetime_env.route.Route` from a TTOBench track (and journey).

    Without a journey the trip runs from ``stops[from_stop]`` to ``stops[to_stop]`` without
    stopping in between; the segments are the merged constant-property sections (package
    docstring). With a journey, its timing points between origin and destination (positions
    from the origin, times from the departure) are honoured (SPEC §9,
    :func:`~limetime_env.route.split_journey_points`): each pair of stopping points inside the
    trip becomes a :class:`~limetime_env.route.Stop` in ``Route.stops`` (arrival and departure
    windows, the minimum dwell they imply), every passing point a ``Route.timing_points``
    window, and the arrival at the destination a timing point at the end of the route; the
    route has a node at each of them.

    A string ``track`` may end in ``[i-j]`` (the form of the route names) to select the stops.
    If ``track`` names a journey (a shipped journey id, or a journey dict or file) and
    ``journey`` is None, that journey is used with its ``associated track`` (a shipped track, or
    ``<id>.json`` next to the journey file or in ``../tracks/``).

    Args:
        track: A track JSON path, a shipped id (``"00_reference"``, optionally prefixed
            ``"ttobench:"``) or a parsed dict.
        journey: The same for a journey on this track, or None.
        from_stop: Index of the origin in the track's ``stops`` (negative counts from the end).
        to_stop: Index of the destination; must come after ``from_stop``.
        trip_time: The deadline [s]; overrides the journey. Without both, a placeholder
            ``length / (0.75 × length-weighted mean speed limit)`` is used.
        v_start: Speed at the origin [m/s] (default 0: a stop).
        v_end: Speed at the destination [m/s] (default 0: a stop).
        max_interval: If given, cut the sections into control intervals of at most this length
            [m] (:meth:`Route.split`).

    Returns:
        The route, named ``ttobench:<track id>`` (``ttobench:<id>[i-j]`` for other stops than
        the first and last), with ``metadata`` recording the source and the assumptions.

    Raises:
        ValueError: Invalid files, stop indices out of range, a journey for another track, or a
            journey without the times needed for the deadline.
    """
    if isinstance(track, str) and (selection := _STOP_SELECTION.fullmatch(track)):
        if (from_stop, to_stop) != (0, -1):
            raise ValueError(
                f"track {track!r} names its stops; do not also pass from_stop/to_stop "
                f"({from_stop!r}, {to_stop!r})"
            )
        track, from_stop, to_stop = selection[1], int(selection[2]), int(selection[3])
    if journey is None:
        track, journey = _journey_as_track(track)
    trk = load_track(track)
    jny = None if journey is None else load_journey(journey)
    if jny is not None and jny.associated_track != trk.id:
        raise ValueError(
            f"{jny.source}: 'metadata.associated track' is {jny.associated_track!r} but the track "
            f"is {trk.id!r}; pass the journey's own track"
        )
    i, j = _stop_indices(trk, from_stop, to_stop)
    origin, dest = trk.stops[i], trk.stops[j]
    segments = _merge(trk, origin, dest)
    points: list[TimingPoint] = []
    stops: list[Stop] = []
    time_source = "trip_time argument"
    if jny is not None:
        raw, journey_time, journey_source = _journey_window(jny, trk, origin, dest)
        points, stops = split_journey_points(
            raw, dest - origin, where=f"{jny.source}: 'timing points'"
        )
        if trip_time is None and journey_time is None:
            raise ValueError(
                f"{jny.source}: {journey_source}, so it gives no trip time; a trip time is "
                "needed: pass trip_time="
            )
        if trip_time is None:
            trip_time, time_source = journey_time, journey_source
    if trip_time is None:
        length = sum(s.length for s in segments)
        mean_limit = sum(s.length * s.speed_limit for s in segments) / length
        trip_time = length / (DEFAULT_TRIP_TIME_FACTOR * mean_limit)
        time_source = "default: length / (0.75 × mean speed limit)"
    default_stops = i == 0 and j == len(trk.stops) - 1
    # a journey route is named by the journey, so that resolve_route(route.name) round-trips
    base = trk.id if jny is None else jny.id
    name = f"ttobench:{base}" + ("" if default_stops else f"[{i}-{j}]")
    metadata = {
        "source": "TTOBench",
        "track_id": trk.id,
        "library_version": trk.library_version,
        "source_file": trk.source,
        "from_stop": i,
        "to_stop": j,
        "origin_m": origin,
        "destination_m": dest,
        "passed_stops_m": [s - origin for s in trk.stops[i + 1 : j]],
        "journey_stops_m": [s.position for s in stops],
        "has_gradients": trk.has_gradients,
        "has_curvatures": trk.has_curvatures,
        "has_tunnels": any(p < dest and p + n > origin for p, n, _ in trk.tunnels),
        "curvature_model": "curve_radius = 1 / mean |curvature| over the segment",
        "journey_id": None if jny is None else jny.id,
        "journey_file": None if jny is None else jny.source,
        "trip_time_source": time_source,
    }
    description = (
        f"TTOBench track {trk.id} ({trk.library_version}), stop {i} at {origin:g} m to stop {j} "
        f"at {dest:g} m ({dest - origin:g} m); trip time {float(trip_time):.6g} s from "
        f"{time_source}"
        + (
            ""
            if jny is None
            else f"; journey {jny.id}: {len(stops)} intermediate stop(s), "
            f"{len(points)} timing point(s)"
        )
        + "."
    )
    try:
        route = Route(
            name=name,
            segments=tuple(segments),
            trip_time=trip_time,
            v_start=0.0 if v_start is None else v_start,
            v_end=0.0 if v_end is None else v_end,
            timing_points=tuple(points),
            description=description,
            metadata=metadata,
            stops=tuple(stops),
        )
        if max_interval is not None:
            route = route.split(max_interval)
    except ValueError as err:
        raise ValueError(f"route from TTOBench track {trk.id}: {err}") from None
    if max_interval is not None and trk.has_curvatures:
        ends = [origin + float(x) for x in route.positions]
        refined = [
            replace(seg, curve_radius=trk.mean_curve_radius(ends[k], ends[k + 1]))
            for k, seg in enumerate(route.segments)
        ]
        route = route.replace(segments=tuple(refined))
    return route


def _journey_as_track(track: _FileArg) -> tuple[_FileArg, _FileArg | None]:
    """(track, journey) when ``track`` actually names a journey, else (track, None)."""
    if isinstance(track, str) and track.removeprefix("ttobench:") in list_shipped()["journeys"]:
        return load_journey(track).associated_track, track
    if isinstance(track, Mapping) and "timing points" in track:
        return load_journey(track).associated_track, track
    path = Path(track.removeprefix("ttobench:")) if isinstance(track, str) else track
    if isinstance(path, Path) and path.is_file():
        src = _load(path, "journeys")
        if "timing points" in src.data:
            track_id = load_journey(src.data).associated_track
            for folder in (path.parent, path.parent.parent / "tracks"):
                if (folder / f"{track_id}.json").is_file():
                    return folder / f"{track_id}.json", path
            return track_id, path
    return track, None


def _stop_indices(trk: Track, from_stop: int, to_stop: int) -> tuple[int, int]:
    n = len(trk.stops)
    out = []
    for field, k in (("from_stop", from_stop), ("to_stop", to_stop)):
        if isinstance(k, bool) or not isinstance(k, int) or not -n <= k < n:
            raise ValueError(
                f"{field} must be an integer index into the {n} stops of track {trk.id} "
                f"(from {-n} to {n - 1}), got {k!r}"
            )
        out.append(k % n)
    if out[1] <= out[0]:
        raise ValueError(
            f"to_stop ({to_stop!r} → stop {out[1]}) must come after from_stop ({from_stop!r} → "
            f"stop {out[0]}) on track {trk.id}"
        )
    return out[0], out[1]


def _merge(trk: Track, origin: float, dest: float) -> list[Segment]:
    """Constant-property sections between ``origin`` and ``dest`` (package docstring)."""
    inner = sorted(p for p in trk.change_points() if origin < p < dest)
    bounds = [origin]
    for p in inner:
        if p - bounds[-1] > EPS_POSITION:
            bounds.append(p)
    if len(bounds) > 1 and dest - bounds[-1] <= EPS_POSITION:
        bounds.pop()
    bounds.append(dest)
    segments: list[Segment] = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        mid = 0.5 * (a + b)
        seg = Segment(
            length=b - a,
            gradient=trk.gradient_at(mid),
            speed_limit=trk.speed_limit_at(mid),
            curve_radius=trk.mean_curve_radius(a, b),
            tunnel_cross_section=trk.tunnel_at(mid),
        )
        last = segments[-1] if segments else None
        if last is not None and replace(last, length=seg.length) == seg:
            segments[-1] = replace(last, length=last.length + seg.length)
        else:
            segments.append(seg)
    return segments
