"""The thesis's formulations as recipes of blocks, registered under their names.

* ``literature`` — the mixed logical dynamical model of thesis §2.1 (Wang et al. 2013): exact
  kinetic-energy recursion, PWA time through δ/z (eqs. 4–6), ``|Δu|`` through ``Y``, deadline,
  speed limits, standstill at both ends; objective ``Σ u Δs + λ Σ Y``.
* ``limetime-literal`` — §2.2 exactly as written on top of it (torque, RPM from the PWA speed,
  eqs. 9–10, revised and product binaries, per-segment efficiency), plus *exactly one cell per
  segment* and an exact linearisation of the bilinear energy (:mod:`expert.efficiency_blocks`);
  objective ``Σ E_batt + λ Σ Y``.
* ``limetime`` — a compact equivalent: one binary per node and PWA region, one binary per
  interval and map cell, force and speed split over the cells; same optimum as the literal form.

The comfort term is not divided by the efficiency (it is not energy); SPEC §5 keeps energy and
comfort apart.
"""

from __future__ import annotations

import numpy as np

from expert import blocks
from expert import efficiency_blocks as eff
from expert.cells import CellTable, MergedCells, cell_table, merge_cells
from expert.milp.model import MilpModel
from expert.problem import Problem
from expert.spec import BuiltModel, Decoded


def _core(problem: Problem, name: str, compact: bool) -> tuple[MilpModel, blocks.PwaRegions]:
    """Variables, dynamics, PWA regions and time, deadline and comfort — shared by all three."""
    model = MilpModel(f"{name}:{problem.route.name}")
    blocks.add_state_variables(model, problem)
    blocks.add_energy_dynamics(model, problem)
    if compact:
        regions = blocks.add_pwa_regions_compact(model, problem)
    else:
        regions = blocks.add_pwa_regions(model, problem)
        if problem.valid_cuts:
            blocks.add_pwa_region_cuts(model, problem)
    blocks.add_pwa_time(model, problem, regions)
    if problem.objective == "energy":
        blocks.add_time_budget(model, problem)
        blocks.add_comfort(model, problem)
    else:
        blocks.add_time_objective(model, problem)
    return model, regions


def _decoder(model: MilpModel, regions: blocks.PwaRegions, cell_block: str | None):
    v = model.variables

    def decode(x: np.ndarray) -> Decoded:
        x = np.asarray(x)
        cell = None
        if cell_block is not None:
            chosen = x[v[cell_block]]
            n, q, w = chosen.shape
            flat = np.argmax(chosen.reshape(n, q * w), axis=1)
            cell = np.stack([flat // w, flat % w], axis=1)
        return Decoded(u=x[v["u"]], E=x[v["E"]], t=x[v["t"]], region=regions.region(x), cell=cell)

    return decode


def _compact_decoder(
    model: MilpModel,
    regions: blocks.PwaRegions,
    cells: CellTable,
    merged: MergedCells,
    problem: Problem,
):
    """Decoder of the compact form: the merged cell's row, and the RPM column of the model's
    mean PWA speed inside the merged cell's columns."""
    base = _decoder(model, regions, None)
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


def build_literature(problem: Problem) -> BuiltModel:
    """The literature model (thesis §2.1); also the time model of the min/max-time checks."""
    model, regions = _core(problem, "literature", compact=False)
    if problem.objective == "energy":
        blocks.add_wheel_energy_objective(model, problem)
    return BuiltModel(model, _decoder(model, regions, None), energy="wheel")


def build_weighted_literature(
    problem: Problem, k_plus: np.ndarray, k_minus: np.ndarray
) -> BuiltModel:
    """The literature model with battery energy at fixed per-interval efficiencies — the
    warm-start heuristic of the map formulations (:func:`expert.solver.warm_start`)."""
    model, regions = _core(problem, "weighted-literature", compact=False)
    blocks.add_weighted_energy_objective(model, problem, k_plus, k_minus)
    return BuiltModel(model, _decoder(model, regions, None), energy="battery")


def build_limetime_literal(problem: Problem) -> BuiltModel:
    """LiMETIME as written in thesis §2.2, on top of the literature model.

    Adds to the thesis's rows (eqs. 9, 10, revised and product binaries, per-segment
    efficiency) the constraint that **exactly one map cell is chosen per segment**
    (``one_cell``): as written, at ``TRQ = trq_max`` every torque binary may be 0, no cell is
    chosen and traction would cost nothing. The bilinear ``u Δs / η`` is linearised exactly
    with one force copy per cell (:func:`expert.efficiency_blocks.add_battery_energy_literal`);
    eq. 11 (rounding) is omitted. ``valid_cuts`` adds
    :func:`~expert.efficiency_blocks.add_cell_cuts`.
    """
    model, regions = _core(problem, "limetime-literal", compact=False)
    if problem.objective != "energy":
        return BuiltModel(model, _decoder(model, regions, None), energy="battery")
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
    return BuiltModel(model, _decoder(model, regions, "d_chosen"), energy="battery", cells=cells)


def build_limetime(problem: Problem) -> BuiltModel:
    """The compact LiMETIME formulation (module docstring)."""
    model, regions = _core(problem, "limetime", compact=True)
    if problem.objective != "energy":
        return BuiltModel(model, _decoder(model, regions, None), energy="battery")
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
