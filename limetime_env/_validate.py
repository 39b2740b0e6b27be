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
    """Return ``value`` as a finite float or raise naming ``field``.

    Numbers only: ``True``/``False``, strings, ``None`` and containers are rejected (a JSON
    ``"length_m": true`` or ``"500"`` is a mistake, not 1 or 500 m). Text from a CSV cell goes
    through :func:`parse_finite`.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise ValueError(f"{field} must be a number, got {_show(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{field} must be finite, got {_show(value)}")
    return x


def real(field: str, value: object) -> float:
    """A number (not a bool or a string) as a float; ``±inf`` allowed, NaN not."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise ValueError(f"{field} must be a number, got {_show(value)}")
    x = float(value)
    if math.isnan(x):
        raise ValueError(f"{field} must not be NaN")
    return x


def parse_finite(field: str, text: str) -> float:
    """A finite number written as text (a CSV cell), or raise naming ``field``."""
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{field} must be a number, got {text!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{field} must be finite, got {text!r}")
    return x


def _show(value: object) -> str:
    """``value`` for a message, numpy scalars as plain numbers."""
    item = getattr(value, "item", None)
    if callable(item) and getattr(value, "ndim", None) == 0:
        value = item()
    text = f"{value:g}" if isinstance(value, float) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def positive(field: str, value: object) -> float:
    """A finite number > 0."""
    x = finite(field, value)
    if x <= 0.0:
        raise ValueError(f"{field} must be > 0, got {_show(value)}")
    return x


def nonnegative(field: str, value: object) -> float:
    """A finite number >= 0."""
    x = finite(field, value)
    if x < 0.0:
        raise ValueError(f"{field} must be >= 0, got {_show(value)}")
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
        raise ValueError(f"{field} must be in {bracket}{lo:g}, {hi:g}], got {_show(value)}")
    return x


def efficiency(field: str, value: object) -> float:
    """An efficiency in (0, 1]."""
    return in_range(field, value, 0.0, 1.0, lo_open=True)


def finite_array(field: str, values: object, *, ndim: int | None = None) -> np.ndarray:
    """A float array with only finite entries (and the given number of dimensions); booleans,
    strings and ragged nestings are rejected."""
    if isinstance(values, str | bytes | bool | np.bool_) or values is None:
        raise ValueError(f"{field} must be numeric, got {_show(values)}")
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError):
        raise ValueError(
            f"{field} must be numeric (a regular array), got {_show(values)}"
        ) from None
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{field} must be numeric (numbers only), got {_show(values)}")
    arr = raw.astype(float)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{field} must be {ndim}-dimensional, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise ValueError(f"{field}[{where}] must be finite, got {_show(arr[bad][0])}")
    return arr


def strictly_increasing(field: str, values: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    """A finite, strictly increasing sequence of at least two numbers."""
    arr = finite_array(field, values, ndim=1)
    if arr.size < 2:
        raise ValueError(f"{field} needs at least two values, got {arr.tolist()}")
    steps = np.diff(arr)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0))
        raise ValueError(
            f"{field} must be strictly increasing, but {field}[{k}]={arr[k]:g} "
            f">= {field}[{k + 1}]={arr[k + 1]:g}"
        )
    return tuple(float(x) for x in arr)


def text(field: str, value: object) -> str:
    """A string, or raise naming ``field``."""
    if not isinstance(value, str):
        raise ValueError(f"{field} must be a string, got {_show(value)}")
    return value


def choice(field: str, value: str, valid: Iterable[str]) -> str:
    """One of the ``valid`` names."""
    names = sorted(valid)
    if not isinstance(value, str) or value not in names:
        raise ValueError(f"unknown {field} {value!r}; valid names: {', '.join(names)}")
    return value


def json_ready(obj: Any) -> Any:
    """``obj`` with numpy arrays and scalars as plain lists and numbers and every NaN or
    infinity as ``None``, so ``json.dumps(obj, allow_nan=False)`` always succeeds (nested dicts,
    lists and tuples included; dict keys become strings)."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.generic):
        return json_ready(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def load_json(path: str | Path) -> Any:
    """Parse a JSON file; malformed JSON is a ``ValueError`` naming the file."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not a JSON file")
    try:
        return json.loads(path.read_text(), parse_constant=_reject_constant)
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text (JSON) file") from None


def _reject_constant(name: str) -> Any:
    """JSON has no NaN or Infinity; Python's reader accepts them unless told not to."""
    raise ValueError(f"{name} is not a JSON number; every number must be finite")
