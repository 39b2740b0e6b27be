"""The literature model of thesis §2.1 (Wang et al. 2013) as a recipe of blocks.

``literature`` is the mixed logical dynamical model: exact kinetic-energy recursion, PWA time
through δ/z (eqs. 4–6), ``|Δu|`` through ``Y``, deadline, speed limits, standstill at both ends;
objective ``Σ u Δs + λ Σ Y``. :func:`core` (variables, dynamics, PWA regions and time, deadline
and comfort) and :func:`decoder` are shared with the LiMETIME formulations
(:mod:`expert.formulations.limetime`), which add the efficiency map on top.

The comfort term is not divided by the efficiency (it is not energy); SPEC §5 keeps energy and
comfort apart.
"""

from __future__ import annotations

import numpy as np

from expert.blocks import mld
from expert.milp.model import MilpModel
from expert.problem import Problem
from expert.spec import BuiltModel, Decoded


def core(problem: Problem, name: str, compact: bool) -> tuple[MilpModel, mld.PwaRegions]:
    """Variables, dynamics, PWA regions and time, deadline and comfort — shared by the
    literature and the LiMETIME formulations."""
    model = MilpModel(f"{name}:{problem.route.name}")
    mld.add_state_variables(model, problem)
    mld.add_energy_dynamics(model, problem)
    if compact:
        regions = mld.add_pwa_regions_compact(model, problem)
    else:
        regions = mld.add_pwa_regions(model, problem)
        if problem.valid_cuts:
            mld.add_pwa_region_cuts(model, problem)
    mld.add_pwa_time(model, problem, regions)
    if problem.objective == "energy":
        mld.add_time_budget(model, problem)
        mld.add_comfort(model, problem)
    else:
        mld.add_time_objective(model, problem)
    return model, regions


def decoder(model: MilpModel, regions: mld.PwaRegions, cell_block: str | None):
    """Decoder of ``(u, E, t)``, the PWA regions and, with ``cell_block``, the chosen cell
    (the argmax of that block's binaries per interval)."""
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


def build_literature(problem: Problem) -> BuiltModel:
    """The literature model (thesis §2.1); also the time model of the min/max-time checks."""
    model, regions = core(problem, "literature", compact=False)
    if problem.objective == "energy":
        mld.add_wheel_energy_objective(model, problem)
    return BuiltModel(model, decoder(model, regions, None), energy="wheel")


def build_weighted_literature(
    problem: Problem, k_plus: np.ndarray, k_minus: np.ndarray
) -> BuiltModel:
    """The literature model with battery energy at fixed per-interval efficiencies — the
    warm-start heuristic of the map formulations (:func:`expert.solver.warm_start`)."""
    model, regions = core(problem, "weighted-literature", compact=False)
    mld.add_weighted_energy_objective(model, problem, k_plus, k_minus)
    return BuiltModel(model, decoder(model, regions, None), energy="battery")
