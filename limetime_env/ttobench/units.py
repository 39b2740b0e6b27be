"""TTOBench units: the accepted unit spellings and their SI factors, and the conversion of a
file's quantities (``{"unit", "value"}``) and tables (``{"units", "values"}``) to SI.

The table of quantities and units is in the package docstring (:mod:`limetime_env.ttobench`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, overload

from limetime_env.constants import KMH
from limetime_env.ttobench.sources import _Source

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


@overload
def _unit_factor(unit: object, accepted: Mapping[str, float], where: str) -> float: ...
@overload
def _unit_factor(
    unit: object, accepted: Mapping[str, float | None], where: str
) -> float | None: ...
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
