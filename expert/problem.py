"""The resolved inputs of one expert solve: route, vehicle, map, PWA tables, deadline, comfort.

:func:`make_problem` turns the user's arguments (names or objects, keyword options) into a
validated, frozen :class:`Problem` and :class:`SolverOptions`, and rejects unknown options with
the list of valid ones. Every formulation builder reads only a :class:`Problem`.

Discrete dynamics (thesis §2.1, SPEC §3): with ``ζ = 1/(mρ)``, ``η_i = −2 c2_i/(mρ)`` (``= −a2/ρ``
for the thesis vehicle) and ``γ_i = −c0_i/(mρ)``, the exact solution over interval ``i`` is::

    E_{i+1} = A_i E_i + B_i u_i + C_i,   A_i = e^{η_i Δs_i},  B_i = φ_i ζ,  C_i = φ_i γ_i,
    φ_i = (e^{η_i Δs_i} − 1)/η_i   (= Δs_i for η_i = 0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from expert.pwa import PwaTables, fit_pwa, thesis_pwa
from limetime_env import EfficiencyMap, Route, Vehicle, resolve_route
from limetime_env.cliutil import show
from limetime_env.constants import COMFORT_LAMBDA
from limetime_env.physics import closed_form_applies, interval_coefficients, phi_batch

THESIS_COMFORT = COMFORT_LAMBDA
"""λ of the thesis and Wang et al. [J per N of force change] (:mod:`limetime_env.constants`)."""

DEFAULT_COMFORT = THESIS_COMFORT
"""Kept for compatibility: the thesis's λ. The *default* λ of a solve depends on the vehicle,
see :func:`default_comfort`."""


def default_comfort(vehicle: Vehicle) -> float:
    """The comfort weight λ [J/N] a solve uses when none is given: the vehicle's convention,
    :attr:`~limetime_env.Vehicle.comfort_weight` — the field the environment's comfort cost
    reads too.

    The thesis vehicle (the preset and :meth:`~limetime_env.Vehicle.from_thesis`) follows the
    thesis and Wang et al.: λ = :data:`THESIS_COMFORT` (500, SPEC §5). Every other vehicle
    (TTOBench trains, the ``gpops-virm6`` train of the GPOPS-II parity run, custom vehicles)
    defaults to λ = 0: those comparisons minimise energy only. An explicit ``comfort=``
    always wins.
    """
    return vehicle.comfort_weight


OPTIMALITY_GAP = 1e-4
"""Relative MIP gap at or below which a solve counts as proven optimal (HiGHS's default)."""

DEADLINES = ("equal", "max")
"""``equal``: ``t_N = T_max`` (thesis); ``max``: ``t_N ≤ T_max`` (operation)."""

SOLVER_OPTION_NAMES = (
    "time_limit",
    "mip_rel_gap",
    "threads",
    "random_seed",
    "log_file",
    "output_flag",
    "warm_start",
)
PROBLEM_OPTION_NAMES = (
    "deadline",
    "comfort",
    "pwa_regions",
    "valid_cuts",
    "trip_time",
    "v0",
    "v_end",
)


@dataclass(frozen=True)
class SolverOptions:
    """HiGHS controls.

    Attributes:
        time_limit: Wall-clock limit [s], ``None`` for none.
        mip_rel_gap: Relative MIP gap at which HiGHS stops.
        threads: HiGHS threads, ``None`` for HiGHS's choice.
        random_seed: HiGHS random seed, ``None`` for HiGHS's default.
        log_file: Path of a HiGHS log file, ``None`` for none.
        output_flag: Print HiGHS's log to the console.
        warm_start: Start the map formulations from the literature plan (solved first, then
            completed with its forces fixed), so that even a time-limited solve has a plan.
    """

    time_limit: float | None = None
    mip_rel_gap: float = OPTIMALITY_GAP
    threads: int | None = None
    random_seed: int | None = None
    log_file: str | None = None
    output_flag: bool = False
    warm_start: bool = True

    def __post_init__(self) -> None:
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError(f"time_limit must be > 0 s, got {self.time_limit!r}")
        if not 0 <= self.mip_rel_gap < 1:
            raise ValueError(f"mip_rel_gap must be in [0, 1), got {self.mip_rel_gap!r}")
        if self.threads is not None and (int(self.threads) != self.threads or self.threads < 1):
            raise ValueError(f"threads must be a positive integer, got {self.threads!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {k: getattr(self, k) for k in SOLVER_OPTION_NAMES}


@dataclass(frozen=True)
class Problem:
    """Everything a formulation builder needs.

    Attributes:
        route: The route (its ``trip_time`` is the deadline ``T_max``).
        vehicle: The vehicle (closed-form dynamics needed by the thesis formulations).
        efficiency_map: The motor/inverter map, or ``None``.
        pwa: The PWA time and speed tables.
        deadline: ``"equal"`` or ``"max"`` (see :data:`DEADLINES`).
        comfort: λ [J/N]; 0 drops the comfort term; ``None`` (the default) resolves to the
            vehicle's convention, :func:`default_comfort` (500 for the thesis vehicle, else 0).
        valid_cuts: Add valid inequalities to the thesis's δ/z and threshold-binary forms
            (:func:`expert.blocks.mld.add_pwa_region_cuts`,
            :func:`expert.blocks.efficiency.add_cell_cuts`): same feasible set and optimum,
            much faster. ``False`` gives the thesis's rows exactly.
        objective: ``"energy"`` (the plan), ``"min_time"`` or ``"max_time"`` (feasibility
            diagnostics: the deadline is dropped and ``t_N`` optimised).
        extra: Options of a registered formulation, by name.
    """

    route: Route
    vehicle: Vehicle
    efficiency_map: EfficiencyMap | None
    pwa: PwaTables
    deadline: str = "equal"
    comfort: float | None = None
    valid_cuts: bool = True
    objective: str = "energy"
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if self.deadline not in DEADLINES:
            raise ValueError(
                f"deadline must be one of {', '.join(DEADLINES)}, got {self.deadline!r}"
            )
        comfort = float(default_comfort(self.vehicle) if self.comfort is None else self.comfort)
        object.__setattr__(self, "comfort", comfort)
        if not (math.isfinite(comfort) and comfort >= 0):
            raise ValueError(f"comfort (λ) must be a finite number >= 0, got {comfort!r}")
        if self.objective not in ("energy", "min_time", "max_time"):
            raise ValueError(f"objective must be energy, min_time or max_time: {self.objective!r}")

    def check_pwa_range(self) -> None:
        """Raise a ValueError when the route's and vehicle's speeds exceed the PWA tables' range.

        Only the thesis formulations use the PWA tables; they reach this check through
        :attr:`dynamics` (every one of them builds its recursion from it), so the formulation
        ``exact`` — which never reads PWA tables nor :attr:`dynamics` — is not blocked.
        """
        top = float(self.e_upper.max())
        if top > self.pwa.e_max * (1 + 1e-9):
            raise ValueError(
                f"the PWA tables {self.pwa.name!r} cover E <= {self.pwa.e_max:g} J/kg "
                f"(v <= {math.sqrt(2 * self.pwa.e_max):.2f} m/s) but route {self.route.name!r} "
                f"with vehicle {self.vehicle.name!r} allows {math.sqrt(2 * top):.2f} m/s; pass "
                "pwa_regions=<n> to fit tables up to the vehicle's speed"
            )

    @property
    def n(self) -> int:
        """Number of control intervals N."""
        return self.route.n

    @property
    def trip_time(self) -> float:
        """The deadline ``T_max`` [s]."""
        return self.route.trip_time

    @cached_property
    def dynamics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of the exact recursion (module docstring), shape (N,) each.

        The thesis formulations' entry point into the problem data: it also checks that the
        PWA tables cover the speeds (:meth:`check_pwa_range`)."""
        self.check_pwa_range()
        veh = self.vehicle
        if not closed_form_applies(veh):
            raise ValueError(
                f"the thesis MILP needs the linear closed-form dynamics (SPEC §3): vehicle "
                f"{veh.name!r} has r1 = {veh.r1:g} N/(m/s) and power limits "
                f"{veh.max_traction_power}/{veh.max_regen_power} W; use a vehicle without "
                "linear resistance and power envelope, or a formulation for general vehicles"
            )
        co = interval_coefficients(self.route, veh)
        eta = co.eta
        ds = np.asarray(self.route.lengths)
        A = np.exp(eta * ds)
        phi = phi_batch(eta, ds)
        return A, phi / co.m_rho, -phi * np.asarray(co.c0) / co.m_rho

    @cached_property
    def e_upper(self) -> np.ndarray:
        """Upper bound of E at every node: ``min(V_node, V_max)²/2`` [J/kg] (SPEC §5)."""
        v = np.minimum(np.asarray(self.route.node_speed_limits), self.vehicle.max_speed)
        return 0.5 * v * v

    @property
    def e_start(self) -> float:
        """``E_0 = v_start²/2``."""
        return 0.5 * self.route.v_start**2

    @property
    def e_end(self) -> float:
        """``E_N = v_end²/2``."""
        return 0.5 * self.route.v_end**2

    @property
    def rpm_top(self) -> float:
        """Largest motor speed the PWA speed can give [rpm]."""
        self.check_pwa_range()
        E = np.asarray(self.pwa.borders)
        v = max(
            float(np.max(self.pwa.speed(E[:-1], np.arange(E.size - 1)))),
            float(np.max(self.pwa.speed(E[1:], np.arange(E.size - 1)))),
        )
        return max(v, self.vehicle.max_speed) * self.vehicle.rpm_per_speed

    def replace(self, **changes: Any) -> Problem:
        """A copy with some fields changed."""
        return replace(self, **changes)


def _resolve_vehicle(vehicle: Vehicle | str | None) -> Vehicle:
    if vehicle is None:
        return Vehicle.preset("thesis")
    return vehicle if isinstance(vehicle, Vehicle) else Vehicle.preset(str(vehicle))


def _resolve_map(emap: EfficiencyMap | str | Path | None, vehicle: Vehicle) -> EfficiencyMap | None:
    """The map object; ``"auto"``: the vehicle's :attr:`~limetime_env.Vehicle.default_map`
    (what the environment's ``efficiency_map="auto"`` resolves to)."""
    if emap is None or isinstance(emap, EfficiencyMap):
        return emap
    if isinstance(emap, str) and emap == "auto":
        return None if vehicle.default_map is None else EfficiencyMap.load(vehicle.default_map)
    return EfficiencyMap.load(emap)


def _number(option: str, value: Any, unit: str) -> float:
    """``float(value)``, or a ValueError naming the option (the route checks the range)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{option} must be a number [{unit}], got {show(value)}") from None


def make_problem(
    route: Route | str | Path,
    vehicle: Vehicle | str | None = None,
    efficiency_map: EfficiencyMap | str | Path | None = None,
    extra_names: tuple[str, ...] = (),
    **options: Any,
) -> tuple[Problem, SolverOptions]:
    """Validate the inputs of :func:`expert.solve` (see there for the options)."""
    valid = set(PROBLEM_OPTION_NAMES) | set(SOLVER_OPTION_NAMES) | set(extra_names)
    unknown = sorted(set(options) - valid)
    if unknown:
        raise ValueError(f"unknown solve options {unknown}; valid options: {sorted(valid)}")
    rt = resolve_route(route)
    changes: dict[str, Any] = {}
    for option, name, unit in (
        ("trip_time", "trip_time", "s"),
        ("v0", "v_start", "m/s"),
        ("v_end", "v_end", "m/s"),
    ):
        if options.get(option) is not None:
            changes[name] = _number(option, options[option], unit)
    if changes:
        rt = rt.replace(**changes)
    veh = _resolve_vehicle(vehicle)
    emap = _resolve_map(efficiency_map, veh)
    pwa = options.get("pwa_regions")
    v_top = min(float(np.max(rt.speed_limits)), veh.max_speed)
    if pwa is None:
        tables = thesis_pwa()
    elif isinstance(pwa, PwaTables):
        tables = pwa
    else:
        tables = fit_pwa(int(pwa), e_max=0.5 * v_top * v_top)
    problem = Problem(
        route=rt,
        vehicle=veh,
        efficiency_map=emap,
        pwa=tables,
        deadline=str(options.get("deadline", "equal")),
        comfort=None if options.get("comfort") is None else float(options["comfort"]),
        valid_cuts=bool(options.get("valid_cuts", True)),
        extra={k: options[k] for k in extra_names if k in options},
    )
    solver = SolverOptions(**{k: options[k] for k in SOLVER_OPTION_NAMES if k in options})
    return problem, solver
