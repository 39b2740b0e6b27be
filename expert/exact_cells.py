"""Efficiency-map cells for the exact model: merged where the efficiency is the same.

Cell ``(a, b)`` of a :class:`~expert.cells.CellTable` is a box in (force, kinetic energy):
``trq_lo_a/k ≤ u ≤ trq_hi_a/k`` (``k = r_w/i_g``) and ``Ê_b ≤ E ≤ Ê_{b+1}`` with
``Ê_b = (rpm_b/κ)²/2`` (κ rpm per m/s). Adjacent columns of one row with the same efficiency
cost the same, so they are merged into one box: fewer binaries, same optimum. (Table 9's
regeneration row is one box; its 25 cells become 15.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from expert.cells import CellTable

TORQUE_MARGIN = 1.0
"""Margin [N] below a row's inner upper torque edge: the environment's cells are half-open
(``trq_lo ≤ TRQ < trq_hi``), so a force exactly on an inner edge belongs to the row above."""


@dataclass(frozen=True)
class MergedCells:
    """Boxes of equal efficiency, flat arrays of length K.

    Attributes:
        row: Row of the cell table.
        col_first: First column of the box.
        col_last: Last column of the box.
        f_lo: Lowest force [N].
        f_hi: Highest force [N] (inner edges less :data:`TORQUE_MARGIN`).
        e_lo: Lowest kinetic energy [J/kg].
        e_hi: Highest kinetic energy [J/kg].
        factor: Battery per wheel energy: ``1/η`` on traction rows, ``η`` on regeneration rows.
        efficiency: ``η``.
    """

    row: np.ndarray
    col_first: np.ndarray
    col_last: np.ndarray
    f_lo: np.ndarray
    f_hi: np.ndarray
    e_lo: np.ndarray
    e_hi: np.ndarray
    factor: np.ndarray
    efficiency: np.ndarray

    @property
    def size(self) -> int:
        """Number of boxes K."""
        return int(self.row.size)


def merge_cells(
    cells: CellTable,
    torque_per_force: float,
    rpm_per_speed: float,
    *,
    traction_max: float,
    regen_max: float,
    e_top: float,
) -> MergedCells:
    """Boxes of :class:`MergedCells` from a cell table, clipped to the vehicle's envelope."""
    q, w = cells.shape
    f_lo = np.maximum(np.asarray(cells.trq_lo) / torque_per_force, -regen_max)
    f_hi = np.asarray(cells.trq_hi) / torque_per_force
    f_hi[:-1] -= TORQUE_MARGIN
    f_hi = np.minimum(f_hi, traction_max)
    rpm = np.maximum(np.r_[cells.rpm_lo, cells.rpm_hi[-1]], 0.0)  # outer edges may be widened
    edges = 0.5 * (rpm / rpm_per_speed) ** 2
    edges[0] = 0.0
    edges[-1] = max(edges[-1], e_top)
    out: dict[str, list[float]] = {k: [] for k in MergedCells.__dataclass_fields__}
    for a in range(q):
        if f_hi[a] < f_lo[a]:
            continue
        b = 0
        while b < w:
            last = b
            while last + 1 < w and cells.efficiency[a, last + 1] == cells.efficiency[a, b]:
                last += 1
            if edges[b] <= e_top:
                eff = float(cells.efficiency[a, b])
                out["row"].append(a)
                out["col_first"].append(b)
                out["col_last"].append(last)
                out["f_lo"].append(float(f_lo[a]))
                out["f_hi"].append(float(f_hi[a]))
                out["e_lo"].append(float(edges[b]))
                out["e_hi"].append(float(min(edges[last + 1], e_top)))
                out["efficiency"].append(eff)
                out["factor"].append(eff if cells.regen[a] else 1.0 / eff)
            b = last + 1
    return MergedCells(**{k: np.asarray(v) for k, v in out.items()})
