"""Piecewise-affine (PWA) approximations of the time and speed functions of kinetic energy.

The MILP cannot hold the nonlinear functions of ``E = v²/2`` (thesis §2.1, §2.2.1)::

    f(E) = 1 / (2 √(2E))      time per metre, halved (trapezoid rule, thesis eq. 3)
    g(E) = √(2E)              speed, for the motor RPM (thesis eq. 8)

so both are replaced by affine pieces ``α_m E + β_m`` on regions ``E_{m−1} ≤ E ≤ E_m`` that
share their borders (the thesis's choice, so one set of region binaries serves both). The
defaults are the thesis's Tables 7 and 8 (borders 145 and 800 J/kg, ``E_max = 1250``).

:func:`fit_pwa` fits the same kind of tables for any number of regions by least squares. The
thesis's coefficients are *not* what a plain least-squares fit on its borders gives (region 1
of Table 7 is far from the fit on [0, 145]), so they are shipped as printed, not refitted.

Fit used here (documented choice): samples on a uniform grid ``E = h, 2h, …, E_max``
(``h = 1 J/kg``; ``E = 0`` is excluded because ``f(0) = ∞``); in every region ``α, β`` minimise
the squared *relative* error ``Σ ((α E + β − F(E)) / F(E))²`` of each function ``F``; the
borders (on a 5 J/kg grid unless given) minimise the summed relative squared error of the time
function ``f`` exactly, by dynamic programming over the grid.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import overload

import numpy as np


@overload
def time_function(E: np.ndarray) -> np.ndarray: ...
@overload
def time_function(E: float) -> float: ...
def time_function(E: np.ndarray | float) -> np.ndarray | float:
    """``f(E) = 1/(2√(2E))`` [s/m]; the trapezoid rule gives ``Δt = Δs (f(E_i) + f(E_{i+1}))``."""
    return 0.5 / np.sqrt(2.0 * np.asarray(E, dtype=float))


@overload
def speed_function(E: np.ndarray) -> np.ndarray: ...
@overload
def speed_function(E: float) -> float: ...
def speed_function(E: np.ndarray | float) -> np.ndarray | float:
    """``g(E) = √(2E)`` [m/s]."""
    return np.sqrt(2.0 * np.asarray(E, dtype=float))


@dataclass(frozen=True)
class PwaFunction:
    """A PWA function ``α_m E + β_m`` on ``borders[m] ≤ E ≤ borders[m+1]``.

    Attributes:
        borders: ``n + 1`` increasing kinetic energies [J/kg], ``borders[0] = E_min``.
        slopes: ``α_m``, one per region.
        intercepts: ``β_m``, one per region.
    """

    borders: tuple[float, ...]
    slopes: tuple[float, ...]
    intercepts: tuple[float, ...]

    def __post_init__(self) -> None:
        b = np.asarray(self.borders, dtype=float)
        if b.ndim != 1 or b.size < 2 or not np.all(np.diff(b) > 0) or b[0] < 0:
            raise ValueError(
                f"PwaFunction.borders must be >= 2 increasing values >= 0, got {self.borders!r}"
            )
        n = b.size - 1
        if len(self.slopes) != n or len(self.intercepts) != n:
            raise ValueError(
                f"PwaFunction needs {n} slopes and intercepts for {n} regions, got "
                f"{len(self.slopes)} and {len(self.intercepts)}"
            )
        if not (np.isfinite(self.slopes).all() and np.isfinite(self.intercepts).all()):
            raise ValueError("PwaFunction slopes and intercepts must be finite")
        object.__setattr__(self, "borders", tuple(float(x) for x in b))
        object.__setattr__(self, "slopes", tuple(float(x) for x in self.slopes))
        object.__setattr__(self, "intercepts", tuple(float(x) for x in self.intercepts))

    @property
    def n_regions(self) -> int:
        """Number of regions."""
        return len(self.slopes)

    def region(self, E: np.ndarray | float) -> np.ndarray:
        """Region index of each ``E`` (a border belongs to the lower region)."""
        inner = np.asarray(self.borders[1:-1])
        return np.searchsorted(inner, np.asarray(E, dtype=float), side="left")

    def __call__(self, E: np.ndarray | float, region: np.ndarray | None = None) -> np.ndarray:
        """The PWA value at ``E``, in ``region`` where given (at a border either applies)."""
        E = np.asarray(E, dtype=float)
        m = self.region(E) if region is None else np.asarray(region)
        return np.asarray(self.slopes)[m] * E + np.asarray(self.intercepts)[m]


@dataclass(frozen=True)
class PwaTables:
    """The time and speed approximations, on common borders.

    Attributes:
        name: ``"thesis-tables-7-8"`` or ``"lsq-<n>"``.
        time: Approximation of :func:`time_function`.
        speed: Approximation of :func:`speed_function`.
    """

    name: str
    time: PwaFunction
    speed: PwaFunction

    def __post_init__(self) -> None:
        if self.time.borders != self.speed.borders:
            raise ValueError(
                "PwaTables: the time and speed approximations must share their borders "
                f"(one set of region binaries), got {self.time.borders} and {self.speed.borders}"
            )

    @property
    def borders(self) -> tuple[float, ...]:
        """Region borders [J/kg], ``E_min … E_max``."""
        return self.time.borders

    @property
    def n_regions(self) -> int:
        """Number of regions."""
        return self.time.n_regions

    @property
    def e_max(self) -> float:
        """Largest kinetic energy covered [J/kg]."""
        return self.borders[-1]

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "name": self.name,
            "borders": list(self.borders),
            "time_slopes": list(self.time.slopes),
            "time_intercepts": list(self.time.intercepts),
            "speed_slopes": list(self.speed.slopes),
            "speed_intercepts": list(self.speed.intercepts),
        }

    @classmethod
    def from_dict(cls, data: dict) -> PwaTables:
        """Inverse of :meth:`to_dict`."""
        b = tuple(data["borders"])
        return cls(
            name=str(data["name"]),
            time=PwaFunction(b, tuple(data["time_slopes"]), tuple(data["time_intercepts"])),
            speed=PwaFunction(b, tuple(data["speed_slopes"]), tuple(data["speed_intercepts"])),
        )


THESIS_BORDERS = (0.0, 145.0, 800.0, 1250.0)
"""Region borders of Tables 7 and 8 [J/kg]."""


def thesis_pwa() -> PwaTables:
    """Tables 7 (time) and 8 (speed) of the thesis, as printed."""
    return PwaTables(
        name="thesis-tables-7-8",
        time=PwaFunction(
            THESIS_BORDERS, (-0.3525e-3, -0.0184e-3, -0.0031e-3), (0.0746, 0.0262, 0.0140)
        ),
        speed=PwaFunction(THESIS_BORDERS, (0.1084, 0.0351, 0.0197), (1.306, 11.944, 24.259)),
    )


def _prefix_moments(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Cumulative weighted moments (Σw, Σwx, Σwxx, Σwy, Σwxy, Σwyy), one row per prefix."""
    mom = np.stack([w, w * x, w * x * x, w * y, w * x * y, w * y * y], axis=1)
    return np.vstack([np.zeros(6), np.cumsum(mom, axis=0)])


def _lsq_from_moments(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted affine least squares from moment sums: slope, intercept and residual SSE."""
    s, sx, sxx, sy, sxy, syy = (m[..., k] for k in range(6))
    det = s * sxx - sx * sx
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(det > 0, (s * sxy - sx * sy) / det, 0.0)
        b = np.where(s > 0, (sy - a * sx) / s, 0.0)
    sse = syy - 2 * a * sxy - 2 * b * sy + a * a * sxx + 2 * a * b * sx + b * b * s
    return a, b, np.maximum(sse, 0.0)


def _fit_region(
    F: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, step: float
) -> tuple[float, float]:
    E = np.arange(max(lo, step), hi + 1e-9, step)
    if E.size < 2:
        E = np.linspace(max(lo, 1e-3), hi, 3)
    y = F(E)
    m = _prefix_moments(E, y, 1.0 / (y * y))[-1]
    a, b, _ = _lsq_from_moments(m)
    return float(a), float(b)


def fit_pwa(
    n_regions: int,
    e_max: float = 1250.0,
    *,
    borders: tuple[float, ...] | None = None,
    step: float = 1.0,
    border_step: float = 5.0,
) -> PwaTables:
    """Least-squares PWA tables with ``n_regions`` regions on ``[0, e_max]`` (module docstring).

    Args:
        n_regions: Number of affine pieces (>= 1).
        e_max: Largest kinetic energy covered [J/kg] (``V_max²/2``).
        borders: Inner borders to use instead of the optimal ones (``n_regions − 1`` values).
        step: Sample spacing [J/kg].
        border_step: Grid of candidate borders [J/kg].

    Returns:
        The fitted :class:`PwaTables`, named ``lsq-<n>``.
    """
    if not isinstance(n_regions, int | np.integer) or n_regions < 1:
        raise ValueError(f"pwa_regions must be a positive integer, got {n_regions!r}")
    if not e_max > 0:
        raise ValueError(f"e_max must be > 0, got {e_max!r}")
    if borders is None:
        inner = _optimal_borders(int(n_regions), e_max, step, border_step)
    else:
        inner = tuple(float(b) for b in borders)
        if len(inner) != n_regions - 1:
            raise ValueError(
                f"{n_regions} regions need {n_regions - 1} inner borders, got {len(inner)}"
            )
    full = (0.0, *inner, float(e_max))
    if not all(b1 > b0 for b0, b1 in zip(full[:-1], full[1:], strict=True)):
        raise ValueError(f"PWA borders must increase inside (0, {e_max}), got {inner!r}")
    fits_f = [
        _fit_region(time_function, lo, hi, step) for lo, hi in zip(full[:-1], full[1:], strict=True)
    ]
    fits_g = [
        _fit_region(speed_function, lo, hi, step)
        for lo, hi in zip(full[:-1], full[1:], strict=True)
    ]
    return PwaTables(
        name=f"lsq-{n_regions}",
        time=PwaFunction(full, tuple(a for a, _ in fits_f), tuple(b for _, b in fits_f)),
        speed=PwaFunction(full, tuple(a for a, _ in fits_g), tuple(b for _, b in fits_g)),
    )


def _optimal_borders(n: int, e_max: float, step: float, border_step: float) -> tuple[float, ...]:
    """Inner borders minimising the total relative SSE of the time fit (dynamic programming)."""
    if n == 1:
        return ()
    E = np.arange(step, e_max + 1e-9, step)
    y = time_function(E)
    prefix = _prefix_moments(E, y, 1.0 / (y * y))
    # candidate cut positions: sample counts at the border grid
    cand_E = np.arange(border_step, e_max - 1e-9, border_step)
    cuts = np.concatenate([[0], np.searchsorted(E, cand_E, side="right"), [E.size]])
    cuts = np.unique(cuts)
    k = cuts.size
    if k - 1 < n:
        raise ValueError(f"too many PWA regions ({n}) for the border grid of {border_step} J/kg")
    # cost[i, j]: SSE of one region covering samples cuts[i] … cuts[j]−1 (i < j)
    seg = prefix[cuts][None, :, :] - prefix[cuts][:, None, :]
    _, _, cost = _lsq_from_moments(seg)
    cost = np.where(np.triu(np.ones((k, k), dtype=bool), 1), cost, np.inf)
    best = cost[0].copy()  # one region from 0 to j
    back = np.zeros((n, k), dtype=int)
    for r in range(1, n):
        total = best[:, None] + cost  # previous end i, new end j
        back[r] = np.argmin(total, axis=0)
        best = total[back[r], np.arange(k)]
    ends = [k - 1]
    for r in range(n - 1, 0, -1):
        ends.append(back[r][ends[-1]])
    inner_idx = sorted(ends[1:])
    return tuple(float(E[cuts[i] - 1]) for i in inner_idx)
