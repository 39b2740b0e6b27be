"""The efficiency map as the MILP sees it: cells with torque and RPM bounds and an energy factor.

Cell ``(a, b)`` of a map covers ``trq_lo[a] ≤ TRQ ≤ trq_hi[a]`` and ``rpm_lo[b] ≤ RPM ≤
rpm_hi[b]`` (closed in the MILP: at an edge either neighbour may be chosen, as in the thesis's
inequalities). Battery energy of an interval in that cell (SPEC §4)::

    E_batt = k_ab · u · Δs,   k_ab = 1/η_ab on a traction row,  k_ab = η_ab on a regeneration row

The outer edges are widened to the vehicle's envelope, as :meth:`EfficiencyMap.lookup` clamps:
the first row starts at ``TRQ_min = u_min r_w/i_g``, the last ends at ``TRQ_max``, the first
column starts at (or below) 0 rpm and the last ends at the largest motor speed the model can
produce. A map without regeneration rows gets one virtual row ``[TRQ_min, 0)`` with its scalar
``regen_efficiency`` (reported as row −1).

Both MILP stacks merge cells the same way (:func:`merge_cells`: neighbours of equal efficiency
in a row are one cell). The thesis formulations use the :class:`MergedCells` in torque and RPM;
the exact model uses them as :class:`CellBoxes` in force and kinetic energy
(:func:`cell_boxes`): cell ``(a, b)`` is the box ``trq_lo_a/k ≤ u ≤ trq_hi_a/k``
(``k = r_w/i_g``) and ``Ê_b ≤ E ≤ Ê_{b+1}`` with ``Ê_b = (rpm_b/κ)²/2`` (κ rpm per m/s).
(Table 9's regeneration row is one cell; its 25 cells become 15.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from limetime_env import EfficiencyMap, Vehicle


@dataclass(frozen=True)
class CellTable:
    """Torque rows × RPM columns with their bounds, efficiencies and energy factors.

    Attributes:
        trq_lo: Lower torque bound per row [N·m].
        trq_hi: Upper torque bound per row [N·m].
        rpm_lo: Lower motor speed per column [rpm].
        rpm_hi: Upper motor speed per column [rpm].
        efficiency: ``q × w`` efficiencies.
        regen: Per row, whether it is a regeneration row (``TRQ ≤ 0``).
        map_rows: Per row, the row index in the map (−1 for the virtual regeneration row).
    """

    trq_lo: np.ndarray
    trq_hi: np.ndarray
    rpm_lo: np.ndarray
    rpm_hi: np.ndarray
    efficiency: np.ndarray
    regen: np.ndarray
    map_rows: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(q, w)``."""
        return self.efficiency.shape

    @property
    def factor(self) -> np.ndarray:
        """``k_ab``: battery energy per wheel energy in each cell (module docstring)."""
        return np.where(self.regen[:, None], self.efficiency, 1.0 / self.efficiency)


def cell_table(emap: EfficiencyMap, vehicle: Vehicle, rpm_top: float) -> CellTable:
    """The :class:`CellTable` of ``emap`` for ``vehicle``; ``rpm_top`` bounds the model's RPM."""
    k = vehicle.torque_per_force
    trq_min, trq_max = vehicle.u_min * k, vehicle.u_max * k
    edges = np.asarray(emap.torque_edges, dtype=float)
    table = emap.table.copy()
    regen = np.asarray(emap.regen_rows, dtype=bool)
    rows = np.arange(emap.shape[0])
    lo, hi = edges[:-1].copy(), edges[1:].copy()
    if not regen.any() and trq_min < 0:
        lo = np.r_[trq_min, 0.0, lo[1:]]
        hi = np.r_[0.0, hi]
        table = np.vstack([np.full(table.shape[1], emap.regen_efficiency), table])
        regen = np.r_[True, regen]
        rows = np.r_[-1, rows]
    lo[0] = min(lo[0], trq_min)
    hi[-1] = max(hi[-1], trq_max)
    rpm = np.asarray(emap.rpm_edges, dtype=float)
    rlo, rhi = rpm[:-1].copy(), rpm[1:].copy()
    rlo[0] = min(0.0, -rpm_top)  # a fitted PWA speed may dip below 0 near E = 0
    rhi[-1] = max(rhi[-1], rpm_top)
    return CellTable(
        trq_lo=lo,
        trq_hi=hi,
        rpm_lo=rlo,
        rpm_hi=rhi,
        efficiency=table,
        regen=regen,
        map_rows=rows,
    )


@dataclass(frozen=True)
class MergedCells:
    """Cells of a :class:`CellTable` with neighbours of equal efficiency in a row merged.

    Merging is exact: adjacent RPM columns of one torque row with the same efficiency form one
    cell covering their union, and a regeneration row of constant efficiency becomes a single
    cell over all RPM (its column cannot change the energy). Table 9 has 15 such cells
    instead of 25, which removes equivalent choices from the search.

    Attributes:
        row: Torque row (of the :class:`CellTable`) of each cell, (C,).
        col_lo: First RPM column of each cell, (C,).
        col_hi: Last RPM column of each cell (inclusive), (C,).
        trq_lo: Lower torque bound [N·m], (C,).
        trq_hi: Upper torque bound [N·m], (C,).
        rpm_lo: Lower motor speed [rpm], (C,).
        rpm_hi: Upper motor speed [rpm], (C,).
        factor: Battery energy per wheel energy ``k``, (C,).
    """

    row: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    trq_lo: np.ndarray
    trq_hi: np.ndarray
    rpm_lo: np.ndarray
    rpm_hi: np.ndarray
    factor: np.ndarray

    def __len__(self) -> int:
        return int(self.row.size)


def merge_cells(cells: CellTable) -> MergedCells:
    """The :class:`MergedCells` of ``cells``."""
    out: list[tuple[int, int, int]] = []
    q, w = cells.shape
    for a in range(q):
        eff = cells.efficiency[a]
        b = 0
        while b < w:
            e = b
            while e + 1 < w and eff[e + 1] == eff[b]:
                e += 1
            out.append((a, b, e))
            b = e + 1
    rows = np.array([o[0] for o in out])
    lo = np.array([o[1] for o in out])
    hi = np.array([o[2] for o in out])
    return MergedCells(
        row=rows,
        col_lo=lo,
        col_hi=hi,
        trq_lo=cells.trq_lo[rows],
        trq_hi=cells.trq_hi[rows],
        rpm_lo=cells.rpm_lo[lo],
        rpm_hi=cells.rpm_hi[hi],
        factor=cells.factor[rows, lo],
    )


TORQUE_MARGIN = 1.0
"""Margin [N] below a row's inner upper torque edge: the environment's cells are half-open
(``trq_lo ≤ TRQ < trq_hi``), so a force exactly on an inner edge belongs to the row above."""


@dataclass(frozen=True)
class CellBoxes:
    """Merged cells (:func:`merge_cells`) as boxes in (force, kinetic energy) for the exact
    model, flat arrays of length K.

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


def cell_boxes(
    cells: CellTable,
    torque_per_force: float,
    rpm_per_speed: float,
    *,
    traction_max: float,
    regen_max: float,
    e_top: float,
) -> CellBoxes:
    """The :class:`CellBoxes` of the merged cells of ``cells`` (:func:`merge_cells`), clipped
    to the vehicle's force envelope and to kinetic energies up to ``e_top`` [J/kg]."""
    f_lo = np.maximum(np.asarray(cells.trq_lo) / torque_per_force, -regen_max)
    f_hi = np.asarray(cells.trq_hi) / torque_per_force
    f_hi[:-1] -= TORQUE_MARGIN
    f_hi = np.minimum(f_hi, traction_max)
    rpm = np.maximum(np.r_[cells.rpm_lo, cells.rpm_hi[-1]], 0.0)  # outer edges may be widened
    edges = 0.5 * (rpm / rpm_per_speed) ** 2
    edges[0] = 0.0
    edges[-1] = max(edges[-1], e_top)
    out: dict[str, list[float]] = {k: [] for k in CellBoxes.__dataclass_fields__}
    merged = merge_cells(cells)
    for a, b, last in zip(merged.row, merged.col_lo, merged.col_hi, strict=True):
        if f_hi[a] < f_lo[a] or edges[b] > e_top:
            continue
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
    return CellBoxes(**{k: np.asarray(v) for k, v in out.items()})
