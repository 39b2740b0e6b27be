"""TTOBench tracks: :func:`load_track` reads and validates a track file into a :class:`Track`
(stops, speed limits, gradients, curvatures and tunnels in SI units)."""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from limetime_env.ttobench.sources import _load, _metadata, _Source
from limetime_env.ttobench.units import (
    _AREA,
    _LENGTH,
    _SLOPE,
    _SPEED,
    _number,
    _table,
    _unit_factor,
)

EPS_POSITION = 1e-9
"""Pieces shorter than this [m] are floating noise and are dropped when merging."""


def _change_points(src: _Source, field: str, rows: list[tuple[Any, ...]], length: float) -> None:
    """Tracks README: "The positions must be strictly increasing ... The position of the first
    pair should be 0 and the position of the last pair must be smaller than the length of the
    track"."""
    where = f"{src.name}: {field!r}"
    if not rows:
        raise ValueError(f"{where} must list at least one entry (at position 0)")
    if rows[0][0] != 0.0:
        raise ValueError(f"{where}: the first position must be 0, got {rows[0][0]!r}")
    for k in range(1, len(rows)):
        if rows[k][0] <= rows[k - 1][0]:
            raise ValueError(
                f"{where}: positions must be strictly increasing, but values[{k}] position "
                f"{rows[k][0]!r} <= values[{k - 1}] position {rows[k - 1][0]!r}"
            )
    if rows[-1][0] >= length:
        raise ValueError(
            f"{where}: the last position {rows[-1][0]!r} m must be smaller than the track length "
            f"{length!r} m (the last stop)"
        )


@dataclass(frozen=True)
class Track:
    """A TTOBench track in SI units, validated.

    Attributes:
        id: ``metadata.id``.
        library_version: ``metadata["library version"]``.
        source: The file the track came from (or ``"<track dict>"``).
        stops: Stop positions [m]; the first is 0, the last is the track length.
        speed_limits: ``(position [m], limit [m/s])`` change points.
        gradients: ``(position [m], gradient [-])`` change points (``((0, 0),)`` if absent).
        curvatures: ``(position [m], radius at start [m], radius at end [m])``, signed,
            ``inf`` for straight track; the curvature 1/R is linear in between (clothoid);
            ``((0, inf, inf),)`` if absent.
        tunnels: ``(position [m], length [m], cross section [m²])``; zero-length ones dropped.
        has_gradients: Whether the file has ``gradients``.
        has_curvatures: Whether the file has ``curvatures``.
    """

    id: str
    library_version: str
    source: str
    stops: tuple[float, ...]
    speed_limits: tuple[tuple[float, float], ...]
    gradients: tuple[tuple[float, float], ...]
    curvatures: tuple[tuple[float, float, float], ...]
    tunnels: tuple[tuple[float, float, float], ...]
    has_gradients: bool
    has_curvatures: bool

    @property
    def length(self) -> float:
        """Track length S [m] (the last stop)."""
        return self.stops[-1]

    def speed_limit_at(self, s: float) -> float:
        """Speed limit [m/s] in force at position ``s`` [m]."""
        return _step(self.speed_limits, s)

    def gradient_at(self, s: float) -> float:
        """Gradient [-] in force at position ``s`` [m]."""
        return _step(self.gradients, s)

    def tunnel_at(self, s: float) -> float | None:
        """Cross section [m²] of the tunnel at ``s`` [m], or ``None`` in the open."""
        for pos, length, area in self.tunnels:
            if pos <= s < pos + length:
                return area
        return None

    def curvature_section(self, s: float) -> tuple[float, float, float, float]:
        """``(start, end, R_start, R_end)`` of the curvature section holding position ``s``."""
        k = max(0, bisect.bisect_right([c[0] for c in self.curvatures], s) - 1)
        start, r0, r1 = self.curvatures[k]
        end = self.curvatures[k + 1][0] if k + 1 < len(self.curvatures) else self.length
        return start, end, r0, r1

    def mean_curve_radius(self, a: float, b: float) -> float:
        """``1 / mean|κ|`` over ``[a, b]`` [m] (``inf`` when straight).

        ``[a, b]`` must lie in one curvature section, where κ is linear (tracks README:
        "the curvature of the section varies linearly with the travelled distance"); |κ| is then
        piecewise linear and its mean is exact from the end values.
        """
        start, end, r0, r1 = self.curvature_section(0.5 * (a + b))
        if r0 == r1:  # constant curvature (or straight)
            return abs(r0)
        k0, k1 = 1.0 / r0, 1.0 / r1
        ka = k0 + (k1 - k0) * (a - start) / (end - start)
        kb = k0 + (k1 - k0) * (b - start) / (end - start)
        if ka * kb >= 0.0:
            mean = 0.5 * (abs(ka) + abs(kb))
        else:  # the curvature changes sign inside: integrate both triangles
            mean = 0.5 * (ka * ka + kb * kb) / (abs(ka) + abs(kb))
        return math.inf if mean == 0.0 else 1.0 / mean

    def change_points(self) -> list[float]:
        """Every position where a property may change [m], stops excluded."""
        points = [p for p, _ in self.speed_limits] + [p for p, _ in self.gradients]
        points += [c[0] for c in self.curvatures]
        points += [x for p, n, _ in self.tunnels for x in (p, p + n)]
        return points


def _step(table: Sequence[tuple[float, ...]], s: float) -> float:
    k = max(0, bisect.bisect_right([row[0] for row in table], s) - 1)
    return table[k][1]


def load_track(track: str | Path | Mapping[str, Any]) -> Track:
    """Read and validate a TTOBench track (path, shipped id or dict) into a :class:`Track`.

    Rules checked (tracks README): ``metadata.id`` and ``library version``; ``stops`` start at 0
    and are strictly increasing (the last is the track length); ``speed limits`` (required),
    ``gradients`` and ``curvatures`` (optional) start at position 0, are strictly increasing and
    end before the track length; speed limits > 0; radii nonzero or "infinity"; ``tunnels``
    (optional) have strictly increasing positions, nonnegative lengths, positive cross sections,
    do not overlap and end within the track.

    Raises:
        ValueError: Naming the file, the field and the value.
    """
    src = _load(track, "tracks")
    meta = _metadata(src)
    stops_entry = src.data.get("stops")
    if not isinstance(stops_entry, dict) or not isinstance(stops_entry.get("values"), list):
        raise ValueError(f'{src.name}: missing required field \'stops\' {{"unit", "values"}}')
    factor = _unit_factor(stops_entry.get("unit"), _LENGTH, f"{src.name}: 'stops'")
    stops = [
        _number(x, f"{src.name}: 'stops' values[{k}]") * factor
        for k, x in enumerate(stops_entry["values"])
    ]
    if len(stops) < 2 or stops[0] != 0.0:
        raise ValueError(
            f"{src.name}: 'stops' must hold at least two positions starting with 0, got {stops}"
        )
    for k in range(1, len(stops)):
        if stops[k] <= stops[k - 1]:
            raise ValueError(
                f"{src.name}: 'stops' must be strictly increasing, but values[{k}] {stops[k]!r} "
                f"<= values[{k - 1}] {stops[k - 1]!r}"
            )
    length = stops[-1]
    limits = _table(
        src, "speed limits", [("position", _LENGTH), ("velocity", _SPEED)], required=True
    )
    _change_points(src, "speed limits", limits, length)
    for k, (_, v) in enumerate(limits):
        if v <= 0:
            raise ValueError(f"{src.name}: 'speed limits' values[{k}] must be > 0, got {v!r}")
    grads = _table(src, "gradients", [("position", _LENGTH), ("slope", _SLOPE)], required=False)
    if src.data.get("gradients") is not None:
        _change_points(src, "gradients", grads, length)
    for k, (_, g) in enumerate(grads):
        if abs(g) > 0.5:
            raise ValueError(f"{src.name}: 'gradients' values[{k}] {g * 1000!r}‰ exceeds 500‰")
    curves = _table(
        src,
        "curvatures",
        [("position", _LENGTH), ("radius at start", _LENGTH), ("radius at end", _LENGTH)],
        required=False,
        radius_columns=(1, 2),
    )
    if src.data.get("curvatures") is not None:
        _change_points(src, "curvatures", curves, length)
    tunnels = _table(
        src,
        "tunnels",
        [("position", _LENGTH), ("length", _LENGTH), ("cross section", _AREA)],
        required=False,
    )
    _check_tunnels(src, tunnels, length)
    return Track(
        id=meta["id"],
        library_version=meta["library version"],
        source=src.file,
        stops=tuple(stops),
        speed_limits=tuple(limits),
        gradients=tuple(grads) or ((0.0, 0.0),),
        curvatures=tuple(curves) or ((0.0, math.inf, math.inf),),
        tunnels=tuple(t for t in tunnels if t[1] > 0.0),
        has_gradients=bool(grads),
        has_curvatures=bool(curves),
    )


def _check_tunnels(src: _Source, tunnels: list[tuple[Any, ...]], length: float) -> None:
    where = f"{src.name}: 'tunnels'"
    for k, (pos, n, area) in enumerate(tunnels):
        if pos < 0 or n < 0 or area <= 0:
            raise ValueError(
                f"{where} values[{k}] needs position >= 0, length >= 0 and cross section > 0, "
                f"got {[pos, n, area]!r}"
            )
        if pos + n > length + EPS_POSITION:
            raise ValueError(
                f"{where} values[{k}]: the tunnel {pos!r} m + {n!r} m ends beyond the track end "
                f"{length!r} m"
            )
        if k and pos <= tunnels[k - 1][0]:
            raise ValueError(f"{where}: positions must be strictly increasing at values[{k}]")
        if k and pos < tunnels[k - 1][0] + tunnels[k - 1][1] - EPS_POSITION:
            raise ValueError(f"{where} values[{k}] at {pos!r} m overlaps the previous tunnel")
