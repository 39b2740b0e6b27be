"""The registry of MILP formulations: ``FORMULATIONS`` and :func:`register_formulation`.

:func:`expert.solve` and the ``limetime solve --formulation`` choices read this one dict, so a
new formulation (say ``exact`` in ``expert/exact.py``) is added by calling
:func:`register_formulation` at import time of its module — no dispatch code changes::

    from expert.registry import BuiltModel, register_formulation

    def build_exact(problem: Problem) -> BuiltModel: ...

    register_formulation("exact", build_exact, description="exact-time cut loop",
                         solve=my_cut_loop)        # optional: own solve loop returning a Plan

A builder turns a :class:`~expert.problem.Problem` into a :class:`BuiltModel` (the MILP and a
``decode`` of its solution into a :class:`Decoded` profile) and never solves. :mod:`expert`
imports ``expert.exact`` automatically when that module exists.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from expert.cells import CellTable
from expert.model import MilpModel


@dataclass(frozen=True)
class Decoded:
    """A solved profile, read from the MILP solution.

    Attributes:
        u: Force per interval [N], (N,).
        E: Kinetic energy per unit mass at the nodes [J/kg], (N+1,).
        t: Model time at the nodes [s], (N+1,).
        region: PWA region chosen at each node, (N+1,).
        cell: ``(row, col)`` of the :class:`~expert.cells.CellTable` per interval, (N, 2), or
            ``None`` where the formulation chooses no cell.
    """

    u: np.ndarray
    E: np.ndarray
    t: np.ndarray
    region: np.ndarray
    cell: np.ndarray | None = None


@dataclass(frozen=True)
class BuiltModel:
    """A built (unsolved) formulation.

    Attributes:
        model: The MILP.
        decode: Solution vector → :class:`Decoded`.
        energy: Which energy the objective counts: ``"wheel"`` (literature) or ``"battery"``.
        cells: The cell table used (``None`` without a map).
    """

    model: MilpModel
    decode: Callable[[np.ndarray], Decoded]
    energy: str = "wheel"
    cells: CellTable | None = None


@dataclass(frozen=True)
class Formulation:
    """A registered formulation.

    Attributes:
        name: The name used by ``solve(formulation=...)`` and the CLI.
        build: ``Problem → BuiltModel``.
        needs_map: Whether an efficiency map is required.
        description: One line for ``--help`` and reports.
        options: Extra keyword options this formulation accepts in :func:`expert.solve`.
        solve: Optional own solve procedure ``(Problem, SolverOptions) → Plan`` (e.g. a cut
            loop); ``None`` builds once and solves once.
        time_bounds: Optional ``(Problem, SolverOptions) → (t_min, t_max)`` of the running time
            under this formulation's time model, for infeasibility messages; ``None`` uses the
            literature model (same PWA time).
    """

    name: str
    build: Callable[[Any], BuiltModel]
    needs_map: bool = False
    description: str = ""
    options: tuple[str, ...] = ()
    solve: Callable[..., Any] | None = None
    time_bounds: Callable[..., tuple[float, float]] | None = None


FORMULATIONS: dict[str, Formulation] = {}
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
