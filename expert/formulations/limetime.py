"""The LiMETIME formulations of thesis §2.2: the literature model with the efficiency map.

* ``limetime-literal`` — §2.2 exactly as written on top of the literature model (torque, RPM
  from the PWA speed, eqs. 9–10, revised and product binaries, per-segment efficiency), plus
  *exactly one cell per segment* and an exact linearisation of the bilinear energy
  (:mod:`expert.blocks.efficiency`); objective ``Σ E_batt + λ Σ Y``.
* ``limetime`` — a compact equivalent: one binary per node and PWA region, one binary per
  interval and map cell, force and speed split over the cells; same optimum as the literal form.

The comfort term is not divided by the efficiency (it is not energy); SPEC §5 keeps energy and
comfort apart.
"""

from __future__ import annotations

import numpy as np

from expert.blocks import efficiency as eff
from expert.blocks import mld
from expert.cells import CellTable, MergedCells, cell_table, merge_cells
from expert.formulations.literature import core, decoder
from expert.milp.model import MilpModel
from expert.problem import Problem
from expert.spec import BuiltModel, Decoded


def _compact_decoder(
    model: MilpModel,
    regions: mld.PwaRegions,
    cells: CellTable,
    merged: MergedCells,
    problem: Problem,
):
    """Decoder of the compact form: the merged cell's row, and the RPM column of the model's
    mean PWA speed inside the merged cell's columns."""
    base = decoder(model, regions, None)
    x_cell = model.variables["cell"]
    rpm_per_speed = problem.vehicle.rpm_per_speed

    def decode(x: np.ndarray) -> Decoded:
        d = base(x)
        c = np.argmax(np.asarray(x)[x_cell], axis=1)
        g = problem.pwa.speed(d.E, d.region)
        rpm = 0.5 * (g[:-1] + g[1:]) * rpm_per_speed
        col = np.searchsorted(cells.rpm_lo, rpm, side="right") - 1
        col = np.clip(col, merged.col_lo[c], merged.col_hi[c])
        return Decoded(d.u, d.E, d.t, d.region, np.stack([merged.row[c], col], axis=1))

    return decode


def build_limetime_literal(problem: Problem) -> BuiltModel:
    """LiMETIME as written in thesis §2.2, on top of the literature model.

    Adds to the thesis's rows (eqs. 9, 10, revised and product binaries, per-segment
    efficiency) the constraint that **exactly one map cell is chosen per segment**
    (``one_cell``): as written, at ``TRQ = trq_max`` every torque binary may be 0, no cell is
    chosen and traction would cost nothing. The bilinear ``u Δs / η`` is linearised exactly
    with one force copy per cell (:func:`expert.blocks.efficiency.add_battery_energy_literal`);
    eq. 11 (rounding) is omitted. ``valid_cuts`` adds
    :func:`~expert.blocks.efficiency.add_cell_cuts`.
    """
    model, regions = core(problem, "limetime-literal", compact=False)
    if problem.objective != "energy":
        return BuiltModel(model, decoder(model, regions, None), energy="battery")
    assert problem.efficiency_map is not None, "needs_map: the solver checks for a map"
    cells = cell_table(problem.efficiency_map, problem.vehicle, problem.rpm_top)
    v_pwa = eff.add_pwa_speed(model, problem, regions.expression(problem.pwa.speed))
    trq = eff.add_torque(model, problem, cells)
    rpm = eff.add_rpm(model, problem, cells, v_pwa)
    d_trq = eff.add_torque_binaries(model, problem, cells, trq)
    d_rpm = eff.add_rpm_binaries(model, problem, cells, rpm)
    dr_trq = eff.add_revised_binaries(model, "trq", d_trq)
    dr_rpm = eff.add_revised_binaries(model, "rpm", d_rpm)
    chosen = eff.add_product_binaries(model, dr_trq, dr_rpm)
    eff.add_one_cell(model, chosen)
    eff.add_segment_efficiency(model, cells, chosen)
    eff.add_battery_energy_literal(model, problem, cells, chosen)
    if problem.valid_cuts:
        eff.add_cell_cuts(model, problem, cells, chosen, rpm)
    return BuiltModel(model, decoder(model, regions, "d_chosen"), energy="battery", cells=cells)


def build_limetime(problem: Problem) -> BuiltModel:
    """The compact LiMETIME formulation (module docstring)."""
    model, regions = core(problem, "limetime", compact=True)
    if problem.objective != "energy":
        return BuiltModel(model, decoder(model, regions, None), energy="battery")
    assert problem.efficiency_map is not None, "needs_map: the solver checks for a map"
    cells = cell_table(problem.efficiency_map, problem.vehicle, problem.rpm_top)
    merged = merge_cells(cells)
    eff.add_efficiency_cells(model, problem, merged, regions.expression(problem.pwa.speed))
    return BuiltModel(
        model,
        _compact_decoder(model, regions, cells, merged, problem),
        energy="battery",
        cells=cells,
    )
