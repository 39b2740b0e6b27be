"""The registry of MILP formulations: ``FORMULATIONS`` and :func:`register_formulation`.

:func:`expert.solve` and the ``limetime solve --formulation`` choices read this one dict. The
built-in formulations are listed explicitly in :data:`BUILTIN` (the thesis's three models of
:mod:`expert.formulations.literature` and :mod:`expert.formulations.limetime`, and ``exact``
of :mod:`expert.formulations.exact.plan`); nothing registers itself by being imported. Another
formulation is added with :func:`register_formulation`::

    from expert.registry import BuiltModel, register_formulation

    def build_mine(problem: Problem) -> BuiltModel: ...

    register_formulation("mine", build_mine, description="my model",
                         solve=my_cut_loop)        # optional: own solve loop returning a Plan

A builder turns a :class:`~expert.problem.Problem` into a :class:`BuiltModel` (the MILP and a
``decode`` of its solution into a :class:`Decoded` profile) and never solves.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from expert.formulations import limetime, literature
from expert.formulations.exact import plan as exact_plan
from expert.formulations.exact.closed_form import EXACT_OPTION_NAMES
from expert.spec import BuiltModel, Decoded, Formulation

__all__ = [
    "BUILTIN",
    "FORMULATIONS",
    "BuiltModel",
    "Decoded",
    "Formulation",
    "get_formulation",
    "register_formulation",
]

BUILTIN: tuple[Formulation, ...] = (
    Formulation(
        "literature",
        literature.build_literature,
        description="mixed logical dynamical model of Wang et al. (thesis §2.1), wheel energy",
    ),
    Formulation(
        "limetime-literal",
        limetime.build_limetime_literal,
        needs_map=True,
        description="LiMETIME as written in thesis §2.2 (+ one cell per segment), battery energy",
    ),
    Formulation(
        "limetime",
        limetime.build_limetime,
        needs_map=True,
        description="compact LiMETIME: one binary per map cell, same optimum as the literal form",
    ),
    Formulation(
        "exact",
        exact_plan.build_exact,
        description="exact interval times by tangent cuts, checked by the simulator",
        options=EXACT_OPTION_NAMES,
        solve=exact_plan.solve_exact_problem,
    ),
)
"""The built-in formulations, in the order of ``--help``."""

FORMULATIONS: dict[str, Formulation] = {spec.name: spec for spec in BUILTIN}
"""Every registered formulation by name."""


def register_formulation(
    name: str,
    build: Callable[[Any], BuiltModel],
    *,
    needs_map: bool = False,
    description: str = "",
    options: tuple[str, ...] = (),
    solve: Callable[..., Any] | None = None,
    time_bounds: Callable[..., tuple[float, float]] | None = None,
    replace: bool = False,
) -> Formulation:
    """Register (or, with ``replace=True``, re-register) a formulation under ``name``."""
    if not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ValueError(f"formulation name must be letters, digits, '-' or '_', got {name!r}")
    if name in FORMULATIONS and not replace:
        raise ValueError(f"formulation {name!r} is already registered; pass replace=True")
    spec = Formulation(name, build, needs_map, description, tuple(options), solve, time_bounds)
    FORMULATIONS[name] = spec
    return spec


def get_formulation(name: str) -> Formulation:
    """The registered formulation ``name``, or a ValueError listing the valid names."""
    if name not in FORMULATIONS:
        raise ValueError(
            f"unknown formulation {name!r}; valid formulations: {', '.join(sorted(FORMULATIONS))}"
        )
    return FORMULATIONS[name]
