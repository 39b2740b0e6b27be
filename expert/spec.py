"""What a formulation is: :class:`Formulation` (name, builder, options, own solve loop), the
:class:`BuiltModel` a builder returns and the :class:`Decoded` profile of a solution.

The registry of named formulations is :mod:`expert.registry`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from expert.cells import CellTable
from expert.milp.model import MilpModel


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
