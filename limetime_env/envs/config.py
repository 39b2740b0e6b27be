"""Arguments of ``LiMETIME-v0`` shared by the single and the vector environment.

Both environments take the same ``vehicle``, ``efficiency_map``, ``lookahead`` and
``max_interval_length`` arguments and the same ``reset(options=...)`` keys; this module
resolves and checks them once, with the same messages for both.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.vehicle import Vehicle

RESET_OPTIONS = ("route", "interval", "speed", "time_used", "previous_force")
"""Keys accepted in ``reset(options=...)`` (the vector environment adds ``reset_mask``)."""


def resolve_vehicle(vehicle: Vehicle | str) -> Vehicle:
    """The :class:`Vehicle` of a preset name, or ``vehicle`` itself.

    Raises:
        ValueError: Neither a :class:`Vehicle` nor a preset name.
    """
    if isinstance(vehicle, Vehicle):
        return vehicle
    if isinstance(vehicle, str):
        return Vehicle.preset(vehicle)
    raise ValueError(f"vehicle must be a Vehicle or a preset name, got {vehicle!r}")


def resolve_efficiency_map(
    efficiency_map: EfficiencyMap | str | Path | None, vehicle: Vehicle
) -> EfficiencyMap | None:
    """The map of a preset name or CSV path, ``None`` or the map itself; ``"auto"`` is the
    vehicle's :attr:`~limetime_env.vehicle.Vehicle.default_map` (``None`` when it has none).

    Raises:
        ValueError: Not one of those, or an unknown preset or unreadable file.
    """
    if efficiency_map is None or isinstance(efficiency_map, EfficiencyMap):
        return efficiency_map
    if isinstance(efficiency_map, str) and efficiency_map == "auto":
        return None if vehicle.default_map is None else EfficiencyMap.load(vehicle.default_map)
    if isinstance(efficiency_map, str | Path):
        return EfficiencyMap.load(efficiency_map)
    raise ValueError(
        f"efficiency_map must be an EfficiencyMap, a preset name, a CSV path, 'auto' or None, "
        f"got {efficiency_map!r}"
    )


def count(name: str, value: Any, minimum: int) -> int:
    """An integer argument ``>= minimum`` (bools and floats rejected).

    Raises:
        ValueError: Naming the argument and the value.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """A boolean argument (``True``/``False``, numpy bools included).

    Raises:
        ValueError: Naming the argument and the value.
    """
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def interval_length(value: Any) -> float | None:
    """``max_interval_length``: a length > 0 m, or ``None`` (the route's segments).

    Raises:
        ValueError: Not a finite positive number or ``None``.
    """
    if value is None:
        return None
    try:
        length = float(value)
    except (TypeError, ValueError):
        length = math.nan
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"max_interval_length must be a length > 0 m or None, got {value!r}")
    return length
