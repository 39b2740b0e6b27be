"""Errors of the expert, for people: each says what was wrong, with the value, and what to do.

One hierarchy for every formulation::

    ExpertError (ValueError)
    ├── InfeasiblePlanError      no plan satisfies the constraints (alias: InfeasibleError)
    └── NoSolutionError          the solver stopped before it found a feasible plan
        └── SolveStopped         ... because the time budget ran out or HiGHS was interrupted
"""

from __future__ import annotations


class ExpertError(ValueError):
    """Base class of the expert's errors (a ``ValueError``: the CLI reports it in one line)."""


class InfeasiblePlanError(ExpertError):
    """No plan satisfies the constraints.

    Attributes:
        min_time: Minimum running time of the route under the same model [s], if computed.
        max_time: Longest running time the model can represent with ``t_N = T_max`` [s], if
            computed (relevant for ``deadline="equal"``).
        conflict: Names of the conflicting rows and columns (HiGHS IIS), when the deadline is
            not the reason.
    """

    def __init__(
        self,
        message: str,
        *,
        min_time: float | None = None,
        max_time: float | None = None,
        conflict: tuple[str, ...] = (),
    ) -> None:
        super().__init__(message)
        self.min_time = min_time
        self.max_time = max_time
        self.conflict = conflict


InfeasibleError = InfeasiblePlanError
"""The name the exact stack's functions raise under (:mod:`expert.formulations.exact.closed_form`):
the same class."""


class NoSolutionError(ExpertError):
    """The solver stopped (time limit, interrupt) before finding any feasible plan."""


class SolveStopped(NoSolutionError):
    """The time budget ran out (or HiGHS was interrupted) before any plan was found.

    Attributes:
        status: The status word that stopped the solve (``"time limit"`` or
            ``"interrupted"``, :data:`expert.milp.highs.EARLY_STOP`).
    """

    def __init__(self, status: str, message: str | None = None) -> None:
        super().__init__(message or f"the exact solve stopped ({status}) before it found a plan")
        self.status = status
