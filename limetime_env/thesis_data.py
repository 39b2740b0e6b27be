"""Thesis case-study routes (Table 10) and their reconstruction (SPEC §6).

Route 1 is flat. The grade profiles of routes 2–6 exist only as figures the thesis text lacks, so
route i is reconstructed as ``A_i · shape_i`` (per mille, per segment) with the shapes of SPEC §6,
and the single amplitude ``A_i`` is calibrated so that the literature formulation reproduces that
route's "No Eff." energy of Table 11. The shipped JSON files record shape, amplitude, target and
whether the amplitude is calibrated; :func:`write_thesis_route` regenerates a file.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from limetime_env.route import Route, Segment

THESIS_SPEED_LIMIT = 50.0
"""V_max of Table 6 [m/s]; the thesis routes have no other speed limit."""

ROUTE_TABLE: dict[int, dict] = {
    1: {"length": 10_000.0, "segment": 500.0, "time": 600.0, "shape": [0.0] * 20},
    2: {
        "length": 10_000.0,
        "segment": 500.0,
        "time": 600.0,
        "shape": [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, -0.5, -0.5, -0.5, -0.5, 0, 0, 0, 0],
    },
    3: {"length": 10_000.0, "segment": 500.0, "time": 500.0, "shape": [1.0] * 20},
    4: {
        "length": 15_000.0,
        "segment": 750.0,
        "time": 490.0,
        "shape": [1, 1, 1, 1, 0, 0, -1, -1, 0, 0, 1, 1, 1, 1, 0, 0, -1, -1, 0, 0],
    },
    5: {"length": 8_000.0, "segment": 400.0, "time": 300.0, "shape": [1.0] * 15 + [0.0] * 5},
    6: {"length": 12_000.0, "segment": 600.0, "time": 480.0, "shape": [0.5] * 10 + [1.0] * 10},
}
"""Table 10: length [m], segment length [m], time limit [s], and the SPEC §6 grade shape."""

TABLE11_NO_EFF_MJ = {1: 266.79, 2: 386.59, 3: 690.10, 4: 1011.71, 5: 950.48, 6: 1100.00}
"""Table 11 "Final Energy, No Eff." [MJ] (objective including comfort, λ = 500)."""

TABLE11_WITH_EFF_MJ = {1: 324.96, 2: 580.13, 3: 929.56, 4: 1252.95, 5: 1177.38, 6: 1208.20}
"""Table 11 "Final Energy, With Eff." [MJ]."""

TABLE11_AVG_EFF_PCT = {1: 89.00, 2: 86.75, 3: 87.70, 4: 88.80, 5: 89.20, 6: 91.45}
"""Table 11 "Avg. Eff." [%]."""

TABLE12 = {
    1: (14.66, 14.37, 1.97),
    2: (14.66, 14.37, 1.97),
    3: (24.03, 22.47, 6.48),
    4: (34.78, 34.27, 1.47),
    5: (30.93, 30.17, 2.47),
    6: (28.14, 27.27, 3.09),
}
"""Table 12: average exact speed, average PWA speed [m/s], difference [%]."""

TABLE13_S = {
    1: (32.66, 375.6),
    2: (33.61, 758.67),
    3: (10.70, 90.48),
    4: (32.47, 246.45),
    5: (2.5, 72.44),
    6: (3.25, 294.82),
}
"""Table 13: execution time [s] without / with the efficiency map (MATLAB, 6-core 3.6 GHz)."""

TABLE1_SPEEDS = [0.0, 9.93, 13.98] + [17.03] * 15 + [16.70, 11.75, 0.0]
"""Table 1: the exact node speeds [m/s] of the route-1 literature plan."""


def thesis_route(index: int, amplitude_permil: float, *, calibrated: bool) -> Route:
    """Route ``index`` of Table 10 with gradient ``amplitude · shape`` [‰]."""
    if index not in ROUTE_TABLE:
        raise ValueError(f"thesis route index must be one of 1..6, got {index!r}")
    row = ROUTE_TABLE[index]
    n = round(row["length"] / row["segment"])
    shape = row["shape"]
    assert len(shape) == n
    segments = tuple(
        Segment(
            length=row["segment"],
            gradient=amplitude_permil * g / 1000.0,
            speed_limit=THESIS_SPEED_LIMIT,
        )
        for g in shape
    )
    reconstructed = index != 1
    desc = (
        f"Thesis route {index} (Table 10): {row['length']:g} m in {n} segments, {row['time']:g} s."
    )
    if reconstructed:
        desc += (
            " Grade profile RECONSTRUCTED (SPEC §6): amplitude × shape per mille, amplitude "
            + ("calibrated to" if calibrated else "NOT YET calibrated to")
            + f" the Table 11 literature energy {TABLE11_NO_EFF_MJ[index]} MJ."
        )
    meta: dict[str, Any] = {"thesis_route": index, "reconstructed": reconstructed}
    if reconstructed:
        meta |= {
            "shape": list(shape),
            "amplitude_permil": amplitude_permil,
            "calibrated": calibrated,
            "target_literature_objective_MJ": TABLE11_NO_EFF_MJ[index],
        }
    return Route(
        name=f"thesis-{index}",
        segments=segments,
        trip_time=row["time"],
        description=desc,
        metadata=meta,
    )


def write_thesis_route(
    index: int, amplitude_permil: float, *, calibrated: bool, folder: Path | None = None
) -> Path:
    """Regenerate the shipped JSON file of a thesis route."""
    folder = folder or Path(str(resources.files("limetime_env").joinpath("data/routes")))
    path = folder / f"thesis-{index}.json"
    thesis_route(index, amplitude_permil, calibrated=calibrated).save(path)
    return path
