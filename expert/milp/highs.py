"""The one place that talks to HiGHS: options, the global scheduler, status words, the IIS.

Both MILP stacks run HiGHS through this module. The thesis stack builds a fresh model per solve
(:func:`expert.solver.run_highs`); the exact stack keeps one live model and re-solves it warm
(:meth:`expert.formulations.exact.model.ExactLP.solve`). Either way a run is :func:`run`, its status
is :func:`status_word`, and the options are set by :func:`configure`.

Status words (the project's, used in plans and reports): ``optimal``, ``gap limit`` (an optimum
HiGHS reports above the proven-optimality gap), ``time limit``, ``interrupted``,
``infeasible``, ``infeasible or unbounded``, ``unbounded``, ``solution limit``,
``iteration limit``, ``objective bound``, ``objective target``, ``not set``, ``unknown`` and
``solve error``. Other HiGHS statuses keep their enum name in lower case.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import highspy

from expert.milp.model import MilpModel

HIGHS_TUNING: dict[str, Any] = {
    "mip_heuristic_run_rins": False,
    "mip_heuristic_run_rens": False,
    "mip_allow_restart": False,
}
"""HiGHS settings for a MILP that starts from a good incumbent: on these small models the
RINS/RENS sub-MIPs and root restarts took most of the run time (literature route 2: 1.3 s →
0.2 s) without helping. Every thesis-stack solve and every exact model with map cells sets
them."""

EARLY_STOP = frozenset({"time limit", "interrupted"})
"""Status words of a run that HiGHS ended early; it may still hold a feasible point."""

NUMERICAL_TROUBLE = frozenset({"unknown", "solve error"})
"""Status words after which a cold restart may succeed."""

SOLUTION_FEASIBLE = 2
"""HiGHS's ``primal_solution_status`` of a feasible point (``kSolutionStatusFeasible``)."""

_MS = highspy.HighsModelStatus
_WORDS = {
    _MS.kOptimal: "optimal",
    _MS.kTimeLimit: "time limit",
    _MS.kInfeasible: "infeasible",
    _MS.kUnboundedOrInfeasible: "infeasible or unbounded",
    _MS.kUnbounded: "unbounded",
    _MS.kInterrupt: "interrupted",
    _MS.kSolutionLimit: "solution limit",
    _MS.kIterationLimit: "iteration limit",
    _MS.kObjectiveBound: "objective bound",
    _MS.kObjectiveTarget: "objective target",
    _MS.kNotset: "not set",
    _MS.kUnknown: "unknown",
    _MS.kSolveError: "solve error",
}


def status_word(status: highspy.HighsModelStatus) -> str:
    """The project's word for a HiGHS model status (every HiGHS optimum is ``"optimal"``)."""
    return _WORDS.get(status, str(status).rsplit(".", 1)[-1].lower())


def mip_status_word(
    status: highspy.HighsModelStatus, gap: float | None, optimality_gap: float
) -> str:
    """:func:`status_word` of a run whose optimum counts only when proven: an optimum whose
    relative MIP gap is unknown (``None``) or above ``optimality_gap`` is ``"gap limit"``."""
    if status == _MS.kOptimal:
        proven = gap is not None and gap <= optimality_gap * (1 + 1e-9)
        return "optimal" if proven else "gap limit"
    return status_word(status)


def configure(
    h: highspy.Highs,
    *,
    mip_rel_gap: float | None = None,
    threads: int | None = None,
    time_limit: float | None = None,
    random_seed: int | None = None,
    tuning: bool = False,
    feasibility_tolerance: float | None = None,
    log_file: str | Path | None = None,
    output_flag: bool | None = None,
) -> None:
    """Set HiGHS options; ``None`` leaves an option at its current value.

    Args:
        h: The solver object.
        mip_rel_gap: Relative MIP gap at which HiGHS stops.
        threads: HiGHS threads.
        time_limit: HiGHS ``time_limit`` [s] (HiGHS compares it with the run time summed over
            all runs of ``h``).
        random_seed: HiGHS's random seed.
        tuning: Apply :data:`HIGHS_TUNING`.
        feasibility_tolerance: Primal and dual feasibility tolerance.
        log_file: Write HiGHS's log there (``output_flag`` then only switches the console).
        output_flag: HiGHS output on or off.
    """
    if tuning:
        for key, value in HIGHS_TUNING.items():
            h.setOptionValue(key, value)
    if mip_rel_gap is not None:
        h.setOptionValue("mip_rel_gap", float(mip_rel_gap))
    if feasibility_tolerance is not None:
        h.setOptionValue("primal_feasibility_tolerance", float(feasibility_tolerance))
        h.setOptionValue("dual_feasibility_tolerance", float(feasibility_tolerance))
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    if threads is not None:
        h.setOptionValue("threads", int(threads))
    if random_seed is not None:
        h.setOptionValue("random_seed", int(random_seed))
    if log_file:
        Path(log_file).parent.mkdir(parents=True, exist_ok=True)
        h.setOptionValue("log_file", str(log_file))
        h.setOptionValue("output_flag", True)
        h.setOptionValue("log_to_console", bool(output_flag))
    elif output_flag is not None:
        h.setOptionValue("output_flag", bool(output_flag))


def run(h: highspy.Highs) -> highspy.HighsModelStatus:
    """Run HiGHS once on ``h`` and return its model status.

    HiGHS keeps one global thread scheduler per process and refuses a run whose ``threads``
    differs from the one it was started with; the scheduler is reset around every run, so that
    solves with different thread counts (ours, or other code in the process) never interfere
    (~10 µs).
    """
    highspy.Highs.resetGlobalScheduler(True)
    try:
        h.run()
    finally:
        highspy.Highs.resetGlobalScheduler(True)
    return h.getModelStatus()


def has_point(h: highspy.Highs) -> bool:
    """Whether HiGHS holds a feasible point after its last run."""
    return bool(h.getInfo().primal_solution_status == SOLUTION_FEASIBLE)


def iis_names(h: highspy.Highs, model: MilpModel, limit: int = 12) -> tuple[str, ...]:
    """Names (from ``model``) of the rows and columns in HiGHS's irreducible infeasible subset
    of ``h`` (may be empty)."""
    try:
        status, iis = h.getIis()
    except Exception:  # noqa: BLE001 - IIS support differs across HiGHS builds
        return ()
    if status != highspy.HighsStatus.kOk:
        return ()
    rows, cols = model.row_names, model.column_names
    names = [rows[i] for i in iis.row_index_] + [f"bounds of {cols[j]}" for j in iis.col_index_]
    return tuple(names[:limit])
