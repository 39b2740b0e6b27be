"""Import TTOBench trains, tracks and journeys (Kouzoupis, Pendharkar & Corman 2023, BSD-2).

TTOBench (``limetime_env/data/ttobench``, SPEC §8) describes trains, tracks and journeys in JSON
files whose quantities are ``{"unit": ..., "value": ...}`` objects and whose tables are
``{"units": {column: unit}, "values": [[...], ...]}``. This module reads them, checks every field
against the rules of the TTOBench READMEs (``tracks/README.md``, ``trains/README.md``,
``journeys/README.md``) and converts them **once** to SI (SPEC §2):

============================  =======================  ===========================================
quantity                      file units (accepted)    SI value
============================  =======================  ===========================================
mass                          kg, t                    kg
rho                           % or -                   factor ``1 + %/100`` (or the plain factor)
power                         W, kW, MW                W
force, Davis r0               N, kN, MN                N
Davis r1                      kN/(km/h), N/(m/s), …    N/(m/s)   (kN/(km/h) × 1000 × 3.6)
Davis r2, tunnel coefficient  kN/(km/h)^2, …           N/(m/s)²  (kN/(km/h)^2 × 1000 × 3.6²)
speed, speed limit            km/h, m/s                m/s
acceleration                  m/s^2                    m/s²
efficiency                    % or -                   fraction (a "%" value ≤ 1: see below)
position, length, radius      m, km                    m
gradient                      permil, ‰, %, -          rise over run [-]
cross section                 m^2                      m²
time                          s, min, h                s
============================  =======================  ===========================================

Unit spellings are compared after removing spaces and writing ``²`` as ``^2`` (so
``kN/(km/h)²`` and ``kN / (km/h)^2`` are the same unit); an unknown unit is a ``ValueError`` that
names the file, the field, the unit and the accepted units.

Merging (tracks README: "the positions of speed limits, gradients, and curvatures will in general
not coincide and a preprocessing step to derive track sections with constant properties is
necessary"): the change points of the speed limits, gradients, curvatures and the start and end
of every tunnel between the origin and destination stops are merged; each piece between two
consecutive points becomes one :class:`~limetime_env.route.Segment` with the properties in force
there; pieces shorter than 1e-9 m (floating noise) are dropped and neighbours with identical
properties are joined. Positions in the :class:`~limetime_env.route.Route` are relative to the
origin stop. ``max_interval`` then cuts the sections into control intervals with
:meth:`Route.split`.

Assumptions (each is also written into the result's ``description`` or ``metadata``):

* **Curvature.** A curvature triple ``(position, radius at start, radius at end)`` opens a
  section that ends at the next triple (or the track end). Curvature ``κ = 1/R`` (signed; the
  string ``"infinity"`` is a straight track, ``κ = 0``) varies linearly along the section from
  ``1/R_start`` to ``1/R_end`` (tracks README: clothoid). A segment keeps the *mean absolute
  curvature* over its own extent, ``Segment.curve_radius = 1 / mean|κ|`` (``inf`` for straight
  track); for a constant-curvature section this is ``|R|``. Curve resistance formulas are not
  linear in ``1/R``, so on clothoids this is an approximation that becomes exact as the control
  intervals shrink; after ``max_interval`` every interval gets the mean over itself.
* **Tunnels** occupy ``[position, position + length)`` and give the segments there their cross
  section; zero-length tunnels are ignored.
* **Efficiencies** absent from a train file are 1.0 (the train README says their documentation
  is pending). Some files give ``0.9`` under the unit ``"%"`` (SPEC §8): a ``"%"`` value ≤ 1 is
  read as a fraction, and the vehicle's description says so.
* **Davis r2** is kept as the file gives it, although some TTOBench r2 values are known to be
  doubled (SPEC §8); a file cannot reveal this.
* **ETCS braking data** (trains and tracks) and the informative fields (``altitude``,
  ``num seats``, ``num coaches``, ``length``) are ignored; so are unknown top-level keys, for
  compatibility with later library versions.
* **Trip time**: the ``trip_time`` argument; else the journey (latest arrival at the destination
  minus the earliest departure from the origin, lower bounds where no upper bound is given);
  else the placeholder ``length / (0.75 × length-weighted mean speed limit)``, recorded as
  ``metadata["trip_time_source"]``; override it with :meth:`Route.with_trip_time`.

Example::

    from limetime_env.ttobench import route_from_ttobench, vehicle_from_ttobench

    train = vehicle_from_ttobench("NL_Intercity_VIRM6")
    route = route_from_ttobench("CH_StGallen_Wil", "CH_StGallen_Wil_Journey_01", max_interval=100)
"""

from __future__ import annotations

import bisect
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from limetime_env.constants import KMH
from limetime_env.route import Route, Segment, TimingPoint
from limetime_env.vehicle import Vehicle

KINDS = ("tracks", "trains", "journeys")
"""The three TTOBench libraries, as folder names."""

EPS_POSITION = 1e-9
"""Pieces shorter than this [m] are floating noise and are dropped when merging."""

_STOP_TOLERANCE = 1e-6
"""A journey timing point this close [m] to a stop is at that stop."""

_STOP_SELECTION = re.compile(r"(.+)\[(\d+)-(\d+)\]")
"""``<track>[i-j]``: a track with a stop selection, as in the route names."""

DEFAULT_TRIP_TIME_FACTOR = 0.75
"""Placeholder trip time = length / (this × length-weighted mean speed limit)."""

# ---------------------------------------------------------------------------------------- units
_LENGTH = {"m": 1.0, "km": 1000.0}
_MASS = {"kg": 1.0, "t": 1000.0}
_FORCE = {"N": 1.0, "kN": 1e3, "MN": 1e6}
_POWER = {"W": 1.0, "kW": 1e3, "MW": 1e6}
_SPEED = {"km/h": KMH, "kmh": KMH, "kph": KMH, "m/s": 1.0}
_ACCEL = {"m/s^2": 1.0, "m/s/s": 1.0}
_AREA = {"m^2": 1.0, "m2": 1.0}
_TIME = {"s": 1.0, "min": 60.0, "h": 3600.0}
_SLOPE = {"permil": 1e-3, "permille": 1e-3, "‰": 1e-3, "%": 1e-2, "-": 1.0}
_FACTOR = {"%": None, "-": None}  # rho and efficiencies: handled by their own rules
_R1 = {f"{f}/({s})": ff / sf for f, ff in _FORCE.items() for s, sf in _SPEED.items()}
_R1 |= {"Ns/m": 1.0, "kNs/m": 1e3, "kg/s": 1.0}
_R2 = {f"{f}/({s})^2": ff / sf**2 for f, ff in _FORCE.items() for s, sf in _SPEED.items()}
_R2 |= {"Ns^2/m^2": 1.0, "kNs^2/m^2": 1e3, "kg/m": 1.0}


def _normalise_unit(unit: str) -> str:
    return "".join(unit.split()).replace("²", "^2").replace("**", "^")


def _unit_factor(unit: object, accepted: Mapping[str, float | None], where: str) -> float | None:
    """The SI factor of ``unit`` (None for the special "%"/"-" rules) or a ValueError."""
    if isinstance(unit, str) and _normalise_unit(unit) in accepted:
        return accepted[_normalise_unit(unit)]
    raise ValueError(f"{where}: unknown unit {unit!r}; accepted units: {', '.join(accepted)}")


def _number(value: object, where: str) -> float:
    """A finite JSON number (not a bool, not a string)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return float(value)


def _radius(value: object, where: str) -> float:
    """A signed curve radius [file unit]; "infinity" (any case, either sign) for straight."""
    if isinstance(value, str) and value.strip().lower().lstrip("+-") in ("infinity", "inf"):
        return math.inf
    if isinstance(value, float) and math.isinf(value):  # JSON Infinity
        return math.inf
    radius = _number(value, where)
    if radius == 0.0:
        raise ValueError(f"{where} must be a nonzero radius or 'infinity', got {value!r}")
    return radius


# ---------------------------------------------------------------------------------------- files
@dataclass(frozen=True)
class _Source:
    data: dict[str, Any]
    name: str  # for messages: the file path, "shipped <kind> <id>" or "<dict>"
    file: str  # for metadata: the path, the package-relative path or "<track dict>" etc.
    path: Path | None = None


def list_shipped() -> dict[str, list[str]]:
    """The ids of the TTOBench files shipped with the package, by kind.

    Returns:
        ``{"tracks": [...], "trains": [...], "journeys": [...]}``, each sorted; an id is the
        file stem, which equals the file's ``metadata.id``.
    """
    root = resources.files("limetime_env").joinpath("data/ttobench")
    return {
        kind: sorted(p.name[:-5] for p in root.joinpath(kind).iterdir() if p.name.endswith(".json"))
        for kind in KINDS
    }


def _load(obj: object, kind: str) -> _Source:
    """Read a TTOBench file given as a dict, a path or a shipped id (``ttobench:`` optional)."""
    if isinstance(obj, Mapping):
        return _Source(dict(obj), name=f"<{kind[:-1]} dict>", file=f"<{kind[:-1]} dict>")
    if not isinstance(obj, str | Path):
        raise ValueError(
            f"a TTOBench {kind[:-1]} must be a path, a shipped id or a dict, got {obj!r}"
        )
    text = str(obj).removeprefix("ttobench:") if isinstance(obj, str) else str(obj)
    shipped = list_shipped()[kind]
    if isinstance(obj, str) and text in shipped:
        rel = f"data/ttobench/{kind}/{text}.json"
        raw = resources.files("limetime_env").joinpath(rel).read_text()
        return _parse_json(raw, name=f"shipped {kind[:-1]} {text}", file=f"limetime_env/{rel}")
    path = Path(text)
    if not path.is_file():
        raise ValueError(
            f"unknown TTOBench {kind[:-1]} {text!r}: not a file and not a shipped id; shipped "
            f"{kind}: {', '.join(shipped)}"
        )
    return _parse_json(path.read_text(), name=str(path), file=str(path), path=path)


def _parse_json(raw: str, name: str, file: str, path: Path | None = None) -> _Source:
    try:
        data = json.loads(raw)
    except json.JSONDecodeError as err:
        raise ValueError(f"{name}: not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{name}: a TTOBench file must be a JSON object, got {data!r:.60}")
    return _Source(data, name=name, file=file, path=path)


def _metadata(src: _Source, *required: str) -> dict[str, Any]:
    """``metadata`` with its required string fields checked (READMEs: ``id``, ``library
    version``, and for journeys ``associated track``)."""
    meta = src.data.get("metadata")
    if not isinstance(meta, dict):
        raise ValueError(f"{src.name}: missing required field 'metadata' (an object with 'id')")
    for key in ("id", "library version", *required):
        value = meta.get(key)
        if not isinstance(value, str) or not value.strip():
            raise ValueError(
                f"{src.name}: 'metadata.{key}' is required and must be a non-empty string, "
                f"got {value!r}"
            )
    return meta


def _scalar(
    src: _Source,
    field: str,
    units: Mapping[str, float | None],
    *,
    required: bool = True,
    minimum: str = "nonnegative",
) -> tuple[float, str] | None:
    """A ``{"unit", "value"}`` quantity as (value in SI, normalised unit); ``None`` if absent
    and optional. ``minimum`` is ``"positive"``, ``"nonnegative"`` or ``"any"``. For the
    special units ("%", "-") the value is returned unconverted."""
    entry = src.data.get(field)
    if entry is None:
        if required:
            raise ValueError(f"{src.name}: missing required field {field!r}")
        return None
    where = f"{src.name}: {field!r}"
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
        raise ValueError(f'{where} must be {{"unit": ..., "value": ...}}, got {entry!r}')
    factor = _unit_factor(entry["unit"], units, where)
    value = _number(entry["value"], f"{where} value")
    if (minimum == "positive" and value <= 0) or (minimum == "nonnegative" and value < 0):
        sign = "> 0" if minimum == "positive" else ">= 0"
        raise ValueError(f"{where} must be {sign}, got {value!r}")
    return value * (1.0 if factor is None else factor), _normalise_unit(entry["unit"])


# ---------------------------------------------------------------------------------------- trains
def vehicle_from_ttobench(train: str | Path | Mapping[str, Any]) -> Vehicle:
    """A :class:`~limetime_env.vehicle.Vehicle` from a TTOBench train file.

    Field mapping (trains README): ``mass``; ``rho`` (optional, default 1: "If omitted, total
    mass is equal to mass"); ``max traction force/power`` → ``max_traction_force/power``;
    ``max reg braking force/power`` → ``max_regen_force/power``; ``max pn braking force``
    (optional, "If omitted, maximum force is equal to 0") → ``max_friction_brake_force``;
    ``max acceleration``/``max deceleration`` (optional) → comfort limits; ``max speed``;
    ``rolling resistance r0/r1/r2`` → Davis ``r0/r1/r2``; ``efficiency traction`` /
    ``efficiency reg brake`` (optional, default 1.0) → ``traction/regen_efficiency``;
    ``tunnel resistance`` (optional; table of cross section and extra quadratic coefficient) →
    ``tunnel_resistance``. The vehicle name is ``metadata.id``. ETCS braking data are ignored.

    The r2 value is kept as given: some TTOBench r2 values are known to be doubled (SPEC §8),
    which cannot be detected from the file. An efficiency given as ≤ 1 under the unit "%" is
    read as a fraction (noted in the description). Wheel radius and gear ratio are the package
    defaults (TTOBench has neither; they only matter with an efficiency map).

    Args:
        train: A path to a train JSON file, a shipped id (``"NL_Intercity_VIRM6"``, optionally
            prefixed ``"ttobench:"``; see :func:`list_shipped`) or the parsed JSON dict.

    Returns:
        The vehicle in SI units.

    Raises:
        ValueError: A required field is missing, a unit is unknown, or a value is invalid; the
            message names the file and the field.
    """
    src = _load(train, "trains")
    meta = _metadata(src)
    notes: list[str] = []

    def req(field: str, units: Mapping[str, float | None], minimum: str = "nonnegative") -> float:
        got = _scalar(src, field, units, minimum=minimum)
        assert got is not None  # _scalar raises for a missing required field
        return got[0]

    def opt(field: str, units: Mapping[str, float | None], minimum: str) -> float | None:
        got = _scalar(src, field, units, required=False, minimum=minimum)
        return None if got is None else got[0]

    rho_entry = _scalar(src, "rho", _FACTOR, required=False)
    rho = 1.0
    if rho_entry is not None:
        rho = 1.0 + rho_entry[0] / 100.0 if rho_entry[1] == "%" else rho_entry[0]
    efficiencies = {}
    for field in ("efficiency traction", "efficiency reg brake"):
        entry = _scalar(src, field, _FACTOR, required=False, minimum="positive")
        if entry is None:
            efficiencies[field] = 1.0
            notes.append(f"{field!r} absent: 1.0 assumed")
        elif entry[1] == "%" and entry[0] <= 1.0:
            efficiencies[field] = entry[0]
            notes.append(f"{field!r} {entry[0]!r} '%' read as the fraction {entry[0]!r}")
        else:
            efficiencies[field] = entry[0] / 100.0 if entry[1] == "%" else entry[0]
    regen_force = req("max reg braking force", _FORCE)
    regen_power: float | None = req("max reg braking power", _POWER)
    if regen_power == 0.0:  # no regenerative braking at all
        regen_force, regen_power = 0.0, None
        notes.append("'max reg braking power' 0: no regenerative braking")
    notes.append("Davis r2 kept as given (some TTOBench r2 values are known to be doubled)")
    notes.append("ETCS braking data ignored; wheel radius and gear ratio are package defaults")
    try:
        return Vehicle(
            name=meta["id"],
            mass=req("mass", _MASS, "positive"),
            rho=rho,
            r0=req("rolling resistance r0", _FORCE),
            r1=req("rolling resistance r1", _R1),
            r2=req("rolling resistance r2", _R2),
            max_traction_force=req("max traction force", _FORCE, "positive"),
            max_regen_force=regen_force,
            max_friction_brake_force=opt("max pn braking force", _FORCE, "nonnegative") or 0.0,
            max_speed=req("max speed", _SPEED, "positive"),
            max_traction_power=req("max traction power", _POWER, "positive"),
            max_regen_power=regen_power,
            traction_efficiency=efficiencies["efficiency traction"],
            regen_efficiency=efficiencies["efficiency reg brake"],
            max_acceleration=opt("max acceleration", _ACCEL, "positive"),
            max_deceleration=opt("max deceleration", _ACCEL, "positive"),
            tunnel_resistance=_tunnel_table(src),
            description=(
                f"TTOBench train {meta['id']} ({src.file}, {meta['library version']}). "
                + "; ".join(notes)
                + "."
            ),
        )
    except ValueError as err:
        if str(err).startswith(src.name):
            raise
        raise ValueError(f"{src.name}: {err}") from None


def _tunnel_table(src: _Source) -> tuple[tuple[float, float], ...]:
    """``tunnel resistance``: rows (cross section [m²], extra r2 [N/(m/s)²])."""
    if src.data.get("tunnel resistance") is None:
        return ()
    rows = _table(
        src, "tunnel resistance", [("cross section", _AREA), ("coefficient", _R2)], required=True
    )
    for k, (area, coef) in enumerate(rows):
        if area <= 0 or coef < 0:
            raise ValueError(
                f"{src.name}: 'tunnel resistance' values[{k}] needs cross section > 0 and "
                f"coefficient >= 0, got {[area, coef]!r}"
            )
    return tuple((area, coef) for area, coef in rows)


# ---------------------------------------------------------------------------------------- tables
def _column_key(name: str) -> str:
    return "".join(ch for ch in name.lower() if ch not in " -_")


def _table(
    src: _Source,
    field: str,
    columns: Sequence[tuple[str, Mapping[str, float]]],
    *,
    required: bool,
    radius_columns: tuple[int, ...] = (),
    nullable: bool = False,
) -> list[tuple[Any, ...]]:
    """A ``{"units": {column: unit}, "values": [[...], ...]}`` table converted to SI.

    Column names are matched ignoring case, spaces, hyphens and underscores. ``radius_columns``
    accept "infinity"; with ``nullable`` a ``null`` entry becomes ``None``.
    """
    entry = src.data.get(field)
    where = f"{src.name}: {field!r}"
    if entry is None:
        if required:
            raise ValueError(f"{src.name}: missing required field {field!r}")
        return []
    if not isinstance(entry, dict) or not isinstance(entry.get("values"), list):
        raise ValueError(f'{where} must be {{"units": {{...}}, "values": [[...], ...]}}')
    units = entry.get("units")
    if not isinstance(units, dict):
        raise ValueError(f"{where}: missing 'units' (an object naming the unit of each column)")
    by_key = {_column_key(str(k)): v for k, v in units.items()}
    factors = []
    for name, accepted in columns:
        if _column_key(name) not in by_key:
            raise ValueError(f"{where}: 'units' has no unit for column {name!r}, got {units!r}")
        factors.append(_unit_factor(by_key[_column_key(name)], accepted, f"{where} {name!r}"))
    rows: list[tuple[Any, ...]] = []
    for k, row in enumerate(entry["values"]):
        if not isinstance(row, list | tuple) or len(row) != len(columns):
            names = ", ".join(n for n, _ in columns)
            raise ValueError(f"{where} values[{k}] must be [{names}], got {row!r}")
        out: list[Any] = []
        for j, (x, factor) in enumerate(zip(row, factors, strict=True)):
            at = f"{where} values[{k}][{j}] ({columns[j][0]})"
            if nullable and x is None:
                out.append(None)
            elif j in radius_columns:
                out.append(_radius(x, at) * factor)
            else:
                out.append(_number(x, at) * factor)
        rows.append(tuple(out))
    return rows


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


# ---------------------------------------------------------------------------------------- tracks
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


# ---------------------------------------------------------------------------------------- journeys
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


# ---------------------------------------------------------------------------------------- routes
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

    The trip runs from ``stops[from_stop]`` to ``stops[to_stop]`` without stopping in between;
    the segments are the merged constant-property sections (module docstring). Journey timing
    points between origin and destination (the departure at the origin, the arrival at the
    destination, everything in between) become ``Route.timing_points`` with positions from the
    origin and times from the departure.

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
    points: tuple[TimingPoint, ...] = ()
    time_source = "trip_time argument"
    if jny is not None:
        points, journey_time, journey_source = _journey_window(jny, trk, origin, dest)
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
        f"{time_source}" + ("" if jny is None else f"; journey {jny.id}") + "."
    )
    try:
        route = Route(
            name=name,
            segments=tuple(segments),
            trip_time=trip_time,
            v_start=0.0 if v_start is None else v_start,
            v_end=0.0 if v_end is None else v_end,
            timing_points=points,
            description=description,
            metadata=metadata,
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


def _journey_as_track(track: object) -> tuple[object, object]:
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
    """Constant-property sections between ``origin`` and ``dest`` (module docstring)."""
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
