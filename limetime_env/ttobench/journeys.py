"""TTOBench journeys: :func:`load_journey` reads and validates a journey file into a
:class:`Journey` (timing points on the track's coordinates), and the window of a journey
between two stops, with times from the departure."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from limetime_env.journey import TimingPoint
from limetime_env.ttobench.sources import _load, _metadata
from limetime_env.ttobench.tracks import Track
from limetime_env.ttobench.units import _LENGTH, _SPEED, _TIME, _table

_STOP_TOLERANCE = 1e-6
"""A journey timing point this close [m] to a stop is at that stop."""


@dataclass(frozen=True)
class Journey:
    """A TTOBench journey in SI units: timing points on the track's coordinates.

    Attributes:
        id: ``metadata.id``.
        associated_track: ``metadata["associated track"]``, the track id.
        library_version: ``metadata["library version"]``.
        source: The file the journey came from.
        points: Timing points (absolute positions [m], times [s] from the journey start, speeds
            [m/s]); ``None`` where a constraint is not set.
    """

    id: str
    associated_track: str
    library_version: str
    source: str
    points: tuple[TimingPoint, ...]


def load_journey(journey: str | Path | Mapping[str, Any]) -> Journey:
    """Read and validate a TTOBench journey (path, shipped id or dict) into a :class:`Journey`.

    Rules checked (journeys README): ``metadata.id``, ``associated track`` and ``library
    version``, the id starting with the associated track and an underscore; at least two timing
    points, ordered by non-decreasing position; equal positions only for consecutive stopping
    points; lower ≤ upper for every defined time and speed window; the first and last points
    stopping points (both speed constraints 0).

    Raises:
        ValueError: Naming the file, the field and the value.
    """
    src = _load(journey, "journeys")
    meta = _metadata(src, "associated track")
    if not meta["id"].startswith(meta["associated track"] + "_"):
        raise ValueError(
            f"{src.name}: 'metadata.id' {meta['id']!r} must start with the 'associated track' "
            f"{meta['associated track']!r} followed by an underscore"
        )
    columns = [
        ("position", _LENGTH),
        ("lower time constraint", _TIME),
        ("upper time constraint", _TIME),
        ("lower speed constraint", _SPEED),
        ("upper speed constraint", _SPEED),
    ]
    rows = _table(src, "timing points", columns, required=True, nullable=True)
    where = f"{src.name}: 'timing points'"
    if len(rows) < 2:
        raise ValueError(f"{where} must hold at least two entries, got {len(rows)}")
    points = []
    for k, (pos, t0, t1, v0, v1) in enumerate(rows):
        if pos is None:
            raise ValueError(f"{where} values[{k}] position must be a number, got null")
        for lo, hi, what in ((t0, t1, "time"), (v0, v1, "speed")):
            if lo is not None and hi is not None and lo > hi:
                raise ValueError(
                    f"{where} values[{k}]: lower {what} constraint {lo!r} > upper {hi!r}"
                )
        if k and pos < rows[k - 1][0]:
            raise ValueError(f"{where}: positions must be non-decreasing at values[{k}] ({pos!r})")
        if k and pos == rows[k - 1][0] and not (_is_stop(rows[k]) and _is_stop(rows[k - 1])):
            raise ValueError(
                f"{where} values[{k}]: equal positions ({pos!r}) are only allowed for an "
                "arrival and a departure stopping point"
            )
        points.append(TimingPoint(pos, t0, t1, v0, v1))
    for k in (0, len(rows) - 1):
        if not _is_stop(rows[k]):
            raise ValueError(
                f"{where} values[{k}] must be a stopping point (speeds 0), got {list(rows[k])!r}"
            )
    return Journey(
        id=meta["id"],
        associated_track=meta["associated track"],
        library_version=meta["library version"],
        source=src.file,
        points=tuple(points),
    )


def _is_stop(row: tuple[Any, ...]) -> bool:
    return row[3] == 0.0 and row[4] == 0.0


def _journey_window(
    jny: Journey, trk: Track, origin: float, dest: float
) -> tuple[tuple[TimingPoint, ...], float | None, str]:
    """Timing points of the trip (relative), the journey's trip time, and its source text."""
    last = jny.points[-1].position
    if last > trk.length + _STOP_TOLERANCE:
        raise ValueError(
            f"{jny.source}: 'timing points' reach {last!r} m, beyond the end of track {trk.id} "
            f"({trk.length!r} m)"
        )
    tol = _STOP_TOLERANCE
    at_origin = [k for k, p in enumerate(jny.points) if abs(p.position - origin) <= tol]
    at_dest = [k for k, p in enumerate(jny.points) if abs(p.position - dest) <= tol]
    if not at_origin:
        raise ValueError(
            f"{jny.source}: no timing point at the origin stop ({origin:g} m), so the journey's "
            "times cannot be taken relative to the departure; choose stops the journey times"
        )
    start = at_origin[-1]  # the departure (the last point there)
    depart = jny.points[start]
    # journeys README: "Time is measured relative to the start of the journey".
    t_dep = _first_defined(depart.earliest, depart.latest, 0.0 if start == 0 else None)
    if t_dep is None:
        raise ValueError(
            f"{jny.source}: 'timing points' values[{start}] (the departure from the origin) sets "
            "no time, so the journey's times cannot be taken relative to the departure"
        )
    t_arr: float | None = None
    if at_dest:
        stop = at_dest[0]  # the arrival (the first point there)
        arrive = jny.points[stop]
        if arrive.latest is not None:
            t_arr, text = arrive.latest, "journey: upper time constraint at the destination"
        else:
            t_arr = arrive.earliest
            text = "journey: lower time constraint at the destination (no upper bound given)"
        text += " minus the earliest departure from the origin"
        if t_arr is None:
            text = "the journey sets no time at the destination"
    else:
        stop = max(k for k, p in enumerate(jny.points) if p.position < dest)
        text = f"the journey has no timing point at the destination ({dest:g} m)"

    def rel(t: float | None) -> float | None:
        return None if t is None else t - t_dep

    points = tuple(
        TimingPoint(p.position - origin, rel(p.earliest), rel(p.latest), p.v_min, p.v_max)
        for p in jny.points[start : stop + 1]
    )
    return points, None if t_arr is None else t_arr - t_dep, text


def _first_defined(*values: float | None) -> float | None:
    return next((v for v in values if v is not None), None)
