"""MILP experts for energy-optimal train driving, solved with HiGHS (highspy).

Public API::

    from expert import solve, validate
    plan = solve("thesis-1", formulation="literature")          # thesis §2.1, Table 11
    plan = solve("thesis-1", efficiency_map="thesis-table9", formulation="limetime")
    report = validate(plan)                                      # replay in the exact simulator
    print(report.summary())                                      # "ARRIVES 23.4 s LATE" …
    plan = solve("thesis-1", formulation="exact")                # on time under exact dynamics
    policy = ExpertPolicy("thesis-1")                            # closed-loop re-solving expert

The comfort weight λ defaults to the vehicle's convention (:func:`expert.problem.default_comfort`:
500 for the thesis vehicle, 0 for others); ``comfort=`` overrides it.

Formulations live in the registry :data:`FORMULATIONS` (:mod:`expert.registry`, which lists
the built-in ones explicitly); :func:`register_formulation` adds another.

Modules: :mod:`~expert.milp` (sparse MILP container, named blocks → HiGHS; the one HiGHS
runner: options, scheduler, status words, IIS), :mod:`~expert.errors` (one error hierarchy),
:mod:`~expert.blocks` (the constraint blocks: thesis §2.1, the efficiency map of §2.2, the exact
interval time), :mod:`~expert.formulations` (the recipes: ``literature``, ``limetime`` and the
exact-time expert ``exact``), :mod:`~expert.solver` (:func:`build`, :func:`solve`, warm start,
infeasibility diagnosis), :mod:`~expert.plan`, :mod:`~expert.validate`, :mod:`~expert.pwa`
(Tables 7/8, least-squares fits), :mod:`~expert.cells`, :mod:`~expert.calibrate` (routes 2–6),
:mod:`~expert.report` and :mod:`~expert.figures` (``limetime reproduce``), :mod:`~expert.cli`,
and :mod:`~expert.policy` (:class:`ExpertPolicy`, the closed-loop exact expert).
"""

from __future__ import annotations

from expert.errors import ExpertError, InfeasiblePlanError, NoSolutionError
from expert.plan import Plan
from expert.policy import ExpertPolicy
from expert.pwa import PwaTables, fit_pwa, thesis_pwa
from expert.registry import FORMULATIONS, register_formulation
from expert.solver import build, solve
from expert.validate import Validation, validate

__all__ = [
    "FORMULATIONS",
    "ExpertError",
    "ExpertPolicy",
    "InfeasiblePlanError",
    "NoSolutionError",
    "Plan",
    "PwaTables",
    "Validation",
    "build",
    "fit_pwa",
    "register_formulation",
    "solve",
    "thesis_pwa",
    "validate",
]
