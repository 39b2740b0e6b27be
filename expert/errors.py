"""Errors of the expert, for people: each says what was wrong, with the value, and what to do."""

from __future__ import annotations


class InfeasiblePlanError(ValueError):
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


class NoSolutionError(ValueError):
    """The solver stopped (time limit, interrupt) before finding any feasible plan."""
