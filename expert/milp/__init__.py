"""The MILP layer shared by every formulation: the model container and the HiGHS runner.

:mod:`expert.milp.model` holds :class:`MilpModel` (named variable and row blocks, handed to
HiGHS in one go); :mod:`expert.milp.highs` is the one place that sets HiGHS options, resets its
global scheduler around a run, maps HiGHS statuses to the project's status words and reads the
irreducible infeasible subset.
"""

from __future__ import annotations

from expert.milp.highs import (
    EARLY_STOP,
    HIGHS_TUNING,
    configure,
    has_point,
    iis_names,
    mip_status_word,
    run,
    status_word,
)
from expert.milp.model import INF, MilpModel, RowBlock

__all__ = [
    "EARLY_STOP",
    "HIGHS_TUNING",
    "INF",
    "MilpModel",
    "RowBlock",
    "configure",
    "has_point",
    "iis_names",
    "mip_status_word",
    "run",
    "status_word",
]
