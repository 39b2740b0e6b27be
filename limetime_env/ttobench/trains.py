"""TTOBench trains: :func:`vehicle_from_ttobench` reads a train file into a
:class:`~limetime_env.vehicle.Vehicle` in SI units."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from limetime_env.ttobench.sources import _load, _metadata, _Source
from limetime_env.ttobench.units import (
    _ACCEL,
    _AREA,
    _FACTOR,
    _FORCE,
    _LENGTH,
    _MASS,
    _POWER,
    _R1,
    _R2,
    _SPEED,
    _scalar,
    _table,
)
from limetime_env.vehicle import Vehicle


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
    ``tunnel_resistance``; ``length`` (optional) → ``length`` [m]. The vehicle name is
    ``metadata.id``. ETCS braking data are ignored.

    The r2 value is kept as given: some TTOBench r2 values are known to be doubled (SPEC §8),
    which cannot be detected from the file. An efficiency given as ≤ 1 under the unit "%" is
    read as a fraction (noted in the description). Wheel radius and gear ratio are the package
    defaults (TTOBench has neither; they only matter with an efficiency map).

    Args:
        train: A path to a train JSON file, a shipped id (``"NL_Intercity_VIRM6"``, optionally
            prefixed ``"ttobench:"``; see :func:`~limetime_env.ttobench.list_shipped`) or the
            parsed JSON dict.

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
            length=opt("length", _LENGTH, "positive"),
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
