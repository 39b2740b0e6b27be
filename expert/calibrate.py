"""Calibration of the reconstructed thesis routes 2–6 (SPEC §6).

The grade profiles of routes 2–6 exist only as figures the thesis text lacks. Route i is
rebuilt as ``A_i · shape_i`` per mille (:mod:`limetime_env.thesis_data`), and the single
amplitude ``A_i`` is chosen so that the literature formulation (deadline ``t_N = T_max``,
λ = 500, Tables 7/8) reproduces that route's Table 11 "No Eff." objective::

    J_lit(A_i) = target_i      (386.59, 690.10, 1011.71, 950.48, 1100.00 MJ)

``J_lit`` increases with ``A`` (steeper climbs cost more), so the root is bracketed and found by
the Illinois variant of regula falsi (a secant step that keeps the bracket), each evaluation a
literature solve to a relative MIP gap of 1e-7. An amplitude at which the route becomes
infeasible (the deadline can no longer be met) counts as "too high".

Run ``python -m expert.calibrate`` to recalibrate and rewrite the shipped route files with
``calibrated=True``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from expert.errors import InfeasiblePlanError
from expert.solver import solve
from limetime_env.thesis_data import TABLE11_NO_EFF_MJ, thesis_route, write_thesis_route

CALIBRATION_TOL_MJ = 0.005
"""Calibration stops when the objective is this close to the target [MJ] (SPEC asks 0.05)."""

CALIBRATION_GAP = 1e-7
"""Relative MIP gap of each calibration solve (1e-4 would leave ±0.1 MJ of slack)."""


@dataclass(frozen=True)
class Calibration:
    """Result of calibrating one route.

    Attributes:
        index: Thesis route number (2–6).
        amplitude_permil: Calibrated amplitude A [‰].
        objective_MJ: Literature objective at that amplitude [MJ].
        target_MJ: Table 11 "No Eff." [MJ].
        evaluations: Number of literature solves used.
    """

    index: int
    amplitude_permil: float
    objective_MJ: float  # noqa: N815
    target_MJ: float  # noqa: N815
    evaluations: int

    @property
    def error_MJ(self) -> float:  # noqa: N802
        """Objective minus target [MJ]."""
        return self.objective_MJ - self.target_MJ


def literature_objective(index: int, amplitude_permil: float) -> float:
    """Literature objective [MJ] of thesis route ``index`` with amplitude ``A`` (∞ if
    infeasible)."""
    route = thesis_route(index, amplitude_permil, calibrated=False)
    try:
        plan = solve(route, formulation="literature", mip_rel_gap=CALIBRATION_GAP, threads=1)
    except InfeasiblePlanError:
        return math.inf
    return plan.objective_MJ


def calibrate_amplitude(
    index: int,
    *,
    start: float = 5.0,
    tol_MJ: float = CALIBRATION_TOL_MJ,  # noqa: N803
    max_evaluations: int = 60,
) -> Calibration:
    """The amplitude of route ``index`` whose literature objective hits Table 11 (module doc).

    Raises:
        ValueError: ``index`` is not 2–6, or no bracket / no convergence within
            ``max_evaluations`` solves.
    """
    if index not in (2, 3, 4, 5, 6):
        raise ValueError(f"only the reconstructed routes 2..6 are calibrated, got {index!r}")
    target = TABLE11_NO_EFF_MJ[index]
    evals = 0

    def f(a: float) -> float:
        nonlocal evals
        evals += 1
        return literature_objective(index, a) - target

    lo, f_lo = 0.0, f(0.0)
    if f_lo > 0:
        raise ValueError(
            f"route {index}: even flat track (A = 0) costs {f_lo + target:.2f} MJ, above the "
            f"target {target} MJ; no positive amplitude reproduces Table 11"
        )
    hi, f_hi = start, f(start)
    while f_hi < 0:
        lo, f_lo = hi, f_hi
        hi *= 2.0
        f_hi = f(hi)
        if evals > max_evaluations:
            raise ValueError(f"route {index}: no amplitude up to {hi:g} ‰ reaches {target} MJ")
    side = 0
    best_a, best_f = (lo, f_lo) if abs(f_lo) < abs(f_hi) else (hi, f_hi)
    while abs(best_f) > tol_MJ:
        if evals >= max_evaluations:
            raise ValueError(
                f"route {index}: calibration did not converge in {max_evaluations} solves "
                f"(best A = {best_a:.6f} ‰, error {best_f:+.4f} MJ)"
            )
        if math.isinf(f_hi):
            a = 0.5 * (lo + hi)
        else:
            a = hi - f_hi * (hi - lo) / (f_hi - f_lo)
            if not lo < a < hi:
                a = 0.5 * (lo + hi)
        fa = f(a)
        if abs(fa) < abs(best_f):
            best_a, best_f = a, fa
        if fa < 0:
            lo, f_lo = a, fa
            if side == -1 and math.isfinite(f_hi):
                f_hi *= 0.5  # Illinois: halve the stale end's value
            side = -1
        else:
            hi, f_hi = a, fa
            if side == 1:
                f_lo *= 0.5
            side = 1
    return Calibration(index, best_a, best_f + target, target, evals)


def calibrate_routes(
    indices: Sequence[int] = (2, 3, 4, 5, 6), *, write: bool = True
) -> list[Calibration]:
    """Calibrate ``indices`` and (with ``write``) regenerate their shipped route files."""
    results = []
    for i in indices:
        cal = calibrate_amplitude(i)
        if write:
            write_thesis_route(i, round(cal.amplitude_permil, 6), calibrated=True)
        results.append(cal)
    return results


def main() -> None:
    """Recalibrate routes 2–6, rewrite their files and print the amplitudes."""
    print(f"{'route':>5} {'A [permil]':>11} {'objective MJ':>13} {'target MJ':>10} {'error MJ':>9}")
    for cal in calibrate_routes():
        print(
            f"{cal.index:>5} {cal.amplitude_permil:>11.6f} {cal.objective_MJ:>13.3f} "
            f"{cal.target_MJ:>10.2f} {cal.error_MJ:>+9.4f}"
        )


if __name__ == "__main__":
    main()
