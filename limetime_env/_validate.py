"""Input checks shared by every constructor and loader.

Each check raises :class:`ValueError` naming the field and the offending value and saying
what would be valid, so that a user's mistake never surfaces as a traceback from inside numpy.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def finite(field: str, value: object) -> float:
    """Return ``value`` as a finite float or raise naming ``field``."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{field} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{field} must be finite, got {value!r}")
    return x


def positive(field: str, value: object) -> float:
    """A finite number > 0."""
    x = finite(field, value)
    if x <= 0.0:
        raise ValueError(f"{field} must be > 0, got {value!r}")
    return x


def nonnegative(field: str, value: object) -> float:
    """A finite number >= 0."""
    x = finite(field, value)
    if x < 0.0:
        raise ValueError(f"{field} must be >= 0, got {value!r}")
    return x


def optional_positive(field: str, value: object) -> float | None:
    """``None`` or a finite number > 0."""
    return None if value is None else positive(field, value)


def in_range(field: str, value: object, lo: float, hi: float, *, lo_open: bool = False) -> float:
    """A finite number in ``[lo, hi]`` (or ``(lo, hi]`` with ``lo_open``)."""
    x = finite(field, value)
    bad = (x <= lo) if lo_open else (x < lo)
    if bad or x > hi:
        bracket = "(" if lo_open else "["
        raise ValueError(f"{field} must be in {bracket}{lo}, {hi}], got {value!r}")
    return x


def efficiency(field: str, value: object) -> float:
    """An efficiency in (0, 1]."""
    return in_range(field, value, 0.0, 1.0, lo_open=True)


def finite_array(field: str, values: object, *, ndim: int | None = None) -> np.ndarray:
    """A float array with only finite entries (and the given number of dimensions)."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{field} must be numeric, got {values!r}") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{field} must be {ndim}-dimensional, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise ValueError(f"{field}[{where}] must be finite, got {arr[bad][0]!r}")
    return arr


def strictly_increasing(field: str, values: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    """A finite, strictly increasing sequence of at least two numbers."""
    arr = finite_array(field, values, ndim=1)
    if arr.size < 2:
        raise ValueError(f"{field} needs at least two values, got {list(arr)}")
    steps = np.diff(arr)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0))
        raise ValueError(
            f"{field} must be strictly increasing, but {field}[{k}]={arr[k]!r} "
            f">= {field}[{k + 1}]={arr[k + 1]!r}"
        )
    return tuple(float(x) for x in arr)


def choice(field: str, value: str, valid: Iterable[str]) -> str:
    """One of the ``valid`` names."""
    names = sorted(valid)
    if value not in names:
        raise ValueError(f"unknown {field} {value!r}; valid names: {', '.join(names)}")
    return value


def load_json(path: str | Path) -> Any:
    """Parse a JSON file; malformed JSON is a ``ValueError`` naming the file."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
