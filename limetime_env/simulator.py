"""The exact segment simulator: a force per control interval in, the true trajectory out.

:func:`simulate` replays a force profile through the exact nonlinear dynamics (SPEC §3) and
counts battery energy with the efficiency map along the true speed (SPEC §4). It is the referee
for the environment, the MILP plans and the agents alike. Pure functions, no Gym.

* Thesis-type vehicles (no linear resistance ``r1``, no power envelope): closed form,
  :mod:`limetime_env.dynamics`.
* Otherwise (Davis ``r1 ≠ 0``, power limits ``u ≤ P/v``): the same one-dimensional integrals
  ``s(v) = ∫ mρ v dv / F(v)`` and ``t(v) = ∫ mρ dv / F(v)``, integrated exactly by partial
  fractions on each branch of the force law, with the end speed found by a safeguarded Newton
  solve, :mod:`limetime_env.numerical`.

Curve and tunnel resistance only change the interval coefficients ``c0_i`` and ``c2_i``
(:mod:`limetime_env.physics`), so they keep the closed form where it applies.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from limetime_env import _validate as check
from limetime_env.dynamics import E_TOL, IntervalResult, motion
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.efficiency_map import preset_names as map_presets
from limetime_env.energy import EnergyModel
from limetime_env.physics import interval_coefficients
from limetime_env.route import Route, resolve_route
from limetime_env.vehicle import Vehicle
from limetime_env.vehicle import preset_names as vehicle_presets

if TYPE_CHECKING:
    from limetime_env.numerical import _Context

OVERSPEED_TOL = 1e-6
"""Speeds up to this much [m/s] above a limit are rounding, not overspeed."""

PROGRESS_CHUNK = 4096
"""Intervals between two ``progress`` calls of :func:`simulate`."""

FORCE_TOL = 1e-10
"""Default tolerance [J/kg] on the end energy of :meth:`IntervalStepper.force_to` (general
vehicles): about 1e-9 N of force on a 500 m interval of the thesis train."""


class IntervalStepper:
    """Steps one control interval at a time for a fixed route, vehicle and map.

    Precomputes the interval coefficients (:attr:`coefficients`; ``c0``, ``c2``, ``eta``,
    ``phi`` and ``lengths`` are their per-interval tuples of Python floats) and the map constants
    once; :meth:`step` is the hot path of :func:`simulate` and of the environment.
    """

    _numerical_context: _Context
    """Constants of the numerical path (:mod:`limetime_env.numerical`), set on first use."""

    def __init__(
        self, route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None = None
    ) -> None:
        self.route = route
        self.vehicle = vehicle
        self.efficiency_map = efficiency_map
        coeffs = interval_coefficients(route, vehicle)
        self.coefficients = coeffs
        self.c0 = tuple(float(x) for x in coeffs.c0)
        self.c2 = tuple(float(x) for x in coeffs.c2)
        self.c1 = float(coeffs.c1)
        self.eta = coeffs.etas
        self.phi = coeffs.phis
        self.lengths = tuple(float(x) for x in route.lengths)
        self.m_rho = coeffs.m_rho
        self.energy = EnergyModel(vehicle, efficiency_map)
        self.closed_form = coeffs.closed_form
        self.limits = tuple(min(float(x), vehicle.max_speed) for x in route.speed_limits)

    @property
    def n(self) -> int:
        """Number of control intervals."""
        return len(self.lengths)

    def step(self, i: int, E0: float, u: float) -> IntervalResult:
        """Exact outcome of interval ``i`` entered with energy ``E0`` [J/kg] under force ``u``."""
        if self.closed_form:
            m_rho, c0, eta = self.m_rho, self.c0[i], self.eta[i]
            E1, dt, dist, stalled = motion(E0, u, c0, m_rho, eta, self.phi[i], self.lengths[i])
            b = (u - c0) / m_rho
            wheel, battery, cells = self.energy.constant_force(u, E0, E1, b, eta, dist)
            trq = u * self.energy.torque_per_force
            return IntervalResult(E1, dt, dist, stalled, wheel, battery, cells, (trq, trq))
        from limetime_env.numerical import numerical_interval

        return numerical_interval(self, i, E0, u)

    def force_to(
        self,
        i: int,
        E0: float,
        E_target: float,
        u_lo: float,
        u_hi: float,
        tol: float = FORCE_TOL,
    ) -> float:
        """The constant force in ``[u_lo, u_hi]`` [N] that ends interval ``i`` at ``E_target``
        [J/kg] from ``E0`` under the exact dynamics.

        Closed form (:meth:`~limetime_env.physics.IntervalCoefficients.force_to`) where it
        applies; otherwise the root of the exact step (:func:`force_root`, to ``tol`` J/kg). A
        target out of reach gives the bound that comes closest (``u_hi`` when even it ends at
        or below the target, ``u_lo`` when even it ends at or above it).
        """
        if self.closed_form:
            u = self.coefficients.force_to(i, E0, E_target)
            return u_lo if u < u_lo else (u_hi if u > u_hi else u)
        step = self.step

        def end_state(u: float) -> tuple[float, bool]:
            r = step(i, E0, u)
            return r.E1, r.stalled

        e_hi, stalled_hi = end_state(u_hi)
        if stalled_hi or e_hi <= E_target:
            return u_hi
        e_lo, stalled_lo = end_state(u_lo)
        if not stalled_lo and e_lo >= E_target:
            return u_lo
        return force_root(end_state, u_lo, u_hi, E_target, tol)


def force_root(
    end_state: Callable[[float], tuple[float, bool]],
    u_lo: float,
    u_hi: float,
    target: float,
    tol: float,
    max_iter: int = 200,
) -> float:
    """A force in ``[u_lo, u_hi]`` whose exact end energy is within ``tol`` of ``target``.

    The one root-finder of the force that reaches a target energy (the environment's
    protection, the drivers' guards, the expert's defect correction all come here, through
    :meth:`IntervalStepper.force_to` or :func:`limetime_env.envs.rules.bracket_force`).

    ``end_state(u) -> (E1, stalled)`` must be non-decreasing in ``u`` (it is: the comparison
    principle for the scalar ODE), with ``E1(u_lo) ≤ target`` or a stall, and
    ``E1(u_hi) > target``. Illinois regula falsi, falling back to bisection while the lower
    end stalls, until ``|E1 − target| ≤ tol`` without a stall.

    Returns:
        The accepted force; if ``max_iter`` is reached (the bracket has collapsed onto a
        discontinuity), the upper end for a stop (``target`` ≤ E_TOL, where below is a stall),
        else the lower end (never above the target).
    """
    e, stalled = end_state(u_lo)
    g_lo: float | None = None if stalled else e - target
    e, _ = end_state(u_hi)
    g_hi = e - target
    side = 0
    for _ in range(max_iter):
        if g_lo is None:
            u = 0.5 * (u_lo + u_hi)
        else:
            u = u_hi - g_hi * (u_hi - u_lo) / (g_hi - g_lo)
            if not u_lo < u < u_hi:
                u = 0.5 * (u_lo + u_hi)
        e, stalled = end_state(u)
        g = e - target
        if not stalled and abs(g) <= tol:
            return u
        if stalled or g < 0.0:
            u_lo, g_lo = u, (None if stalled else g)
            if side == -1 and g_hi is not None:
                g_hi *= 0.5
            side = -1
        else:
            u_hi, g_hi = u, g
            if side == 1 and g_lo is not None:
                g_lo *= 0.5
            side = 1
    return u_hi if target <= E_TOL else u_lo


@dataclass(frozen=True)
class Trajectory:
    """The exact trajectory of a force profile.

    Node arrays have N+1 entries (NaN after a stall), interval arrays N.

    Attributes:
        positions: Node positions [m].
        E: Kinetic energy per unit mass at the nodes [J/kg].
        v: Speed at the nodes [m/s].
        t: Time at the nodes [s].
        forces: Commanded force per interval [N].
        wheel_energy: Work of the applied force per interval [J].
        battery_energy: Battery energy per interval [J] (returned energy negative).
        torque_range: Motor torque (min, max) per interval [N·m].
        rpm_range: Motor speed (min, max) per interval [rpm].
        efficiency: Effective efficiency per interval: wheel/battery in traction,
            battery/wheel when braking, NaN when coasting.
        cells: Per interval ``((row, col, metres), ...)``, the map cells passed.
        stalled: Whether the train came to a standstill before the end of an interval.
        stall_interval: Index of that interval, else ``None``.
        stall_position: Where it stopped [m], else ``None``.
        overspeed: Whether the speed exceeded a limit (route or vehicle) anywhere.
        overspeed_intervals: Intervals where it did.
        overspeed_by: Largest excess over the limit per interval [m/s] (0 where none).
    """

    positions: np.ndarray
    E: np.ndarray
    v: np.ndarray
    t: np.ndarray
    forces: np.ndarray
    wheel_energy: np.ndarray
    battery_energy: np.ndarray
    torque_range: np.ndarray
    rpm_range: np.ndarray
    efficiency: np.ndarray
    cells: tuple[tuple[tuple[int, int, float], ...], ...]
    stalled: bool
    stall_interval: int | None
    stall_position: float | None
    overspeed: bool
    overspeed_intervals: tuple[int, ...]
    overspeed_by: np.ndarray

    @property
    def arrival_time(self) -> float:
        """Time at the last node [s] (NaN after a stall)."""
        return float(self.t[-1])

    @property
    def status(self) -> str:
        """``"arrived"`` (reached the end of the route) or ``"stalled"``."""
        return "stalled" if self.stalled else "arrived"

    def verdict(self) -> str:
        """One line: ``arrival 599.87 s, wheel 189.39 MJ, battery 249.28 MJ`` or
        ``failed (stalled at 1757.9 m in interval 3): …``."""
        if self.stalled:
            return (
                f"failed (stalled at {self.stall_position:.1f} m in interval "
                f"{self.stall_interval}): no arrival time, no trip energy"
            )
        return (
            f"arrival {self.arrival_time:.2f} s, wheel {self.total_wheel_energy / 1e6:.3f} MJ, "
            f"battery {self.total_battery_energy / 1e6:.3f} MJ"
        )

    @property
    def total_battery_energy(self) -> float:
        """Battery energy over the whole trajectory [J]."""
        return float(self.battery_energy.sum())

    @property
    def total_wheel_energy(self) -> float:
        """Wheel work over the whole trajectory [J]."""
        return float(self.wheel_energy.sum())

    def table(self) -> str:
        """A per-interval text table (what ``limetime simulate`` prints)."""
        return "\n".join(self.table_lines())

    def table_lines(self) -> Iterator[str]:
        """The lines of :meth:`table`, one at a time."""
        head = (
            f"{'i':>3} {'s0 [m]':>9} {'s1 [m]':>9} {'u [kN]':>8} {'v0 [m/s]':>9} "
            f"{'v1 [m/s]':>9} {'t1 [s]':>9} {'wheel [MJ]':>10} {'batt [MJ]':>10} {'eff':>6}"
        )
        yield head
        yield "-" * len(head)
        done = len(self.forces) if self.stall_interval is None else self.stall_interval + 1
        for i in range(done):
            eff = self.efficiency[i]
            s1 = self.positions[i + 1] if i != self.stall_interval else self.stall_position
            v1 = f"{self.v[i + 1]:>9.3f}" if i != self.stall_interval else f"{0.0:>9.3f}"
            t1 = f"{self.t[i + 1]:>9.2f}" if math.isfinite(self.t[i + 1]) else f"{'-':>9}"
            yield (
                f"{i:>3} {self.positions[i]:>9.1f} {s1:>9.1f} "
                f"{self.forces[i] / 1e3:>8.1f} {self.v[i]:>9.3f} {v1} {t1} "
                f"{self.wheel_energy[i] / 1e6:>10.3f} {self.battery_energy[i] / 1e6:>10.3f} "
                f"{'' if math.isnan(eff) else f'{eff:.3f}':>6}"
            )
        if done < len(self.forces):
            yield f"    (intervals {done}..{len(self.forces) - 1} not reached)"
        yield "-" * len(head)
        yield self.verdict()
        if self.overspeed:
            yield (
                f"OVERSPEED in intervals {list(self.overspeed_intervals)} "
                f"(by up to {self.overspeed_by.max():.3f} m/s)"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary and arrays: only finite numbers, ``null`` where a value does not
        exist (arrival time and trip energies of a stalled trip, nodes after the stall), so
        ``json.dumps(..., allow_nan=False)`` always works."""
        stalled = self.stalled
        return {
            "status": self.status,
            "arrival_s": None if stalled else self.arrival_time,
            "battery_energy_MJ": None if stalled else self.total_battery_energy / 1e6,
            "wheel_energy_MJ": None if stalled else self.total_wheel_energy / 1e6,
            "stalled": stalled,
            "stall_interval": self.stall_interval,
            "stall_position_m": self.stall_position,
            "overspeed": self.overspeed,
            "overspeed_intervals": list(self.overspeed_intervals),
            "positions_m": self.positions.tolist(),
            "speeds_mps": _finite_list(self.v),
            "times_s": _finite_list(self.t),
            "forces_N": self.forces.tolist(),
            "battery_energy_J": self.battery_energy.tolist(),
            "wheel_energy_J": self.wheel_energy.tolist(),
        }


def _finite_list(values: np.ndarray) -> list[float | None]:
    """``values`` as a list, ``None`` for NaN or infinite entries."""
    return [x if math.isfinite(x) else None for x in values.tolist()]


def simulate(
    forces: Any,
    route: Route | str | Path,
    vehicle: Vehicle | str,
    efficiency_map: EfficiencyMap | str | Path | None = None,
    e0: float | None = None,
    *,
    progress: Callable[[int], None] | None = None,
) -> Trajectory:
    """Replay a force profile exactly.

    Args:
        forces: One commanded force per control interval [N], length ``route.n``. With a power
            envelope the applied force is ``min(u, P/v)`` in traction (and the electric braking
            force ``≤ P_regen/v``) along the interval.
        route: The route (each segment is one control interval), or its name as the
            environment and the expert take it: a preset, ``ttobench:<id or path>`` or a route
            JSON path (:func:`~limetime_env.route.resolve_route`).
        vehicle: The vehicle, or a preset name / ``ttobench:<train id or path>``.
        efficiency_map: Motor/inverter map for battery energy, or a preset name or CSV path;
            ``None`` (or ``"none"``) uses the vehicle's constant efficiencies (the literature
            energy for the thesis vehicle).
        e0: Initial kinetic energy per unit mass [J/kg]; default ``route.v_start²/2``.
        progress: Called with the number of intervals simulated since its last call, every
            :data:`PROGRESS_CHUNK` intervals (for a progress bar on long routes).

    Returns:
        The :class:`Trajectory`. A stall ends the simulation (later nodes NaN); overspeed is
        flagged, not corrected.

    Raises:
        ValueError: Forces of the wrong length, non-finite or outside the vehicle's static
            force range ``[u_min, u_max]`` (nothing is clipped silently), a negative ``e0``,
            an unknown route, vehicle or map name.
        TypeError: A route, vehicle or map that is neither the object nor a name.
    """
    route, vehicle, efficiency_map = resolve_inputs(route, vehicle, efficiency_map)
    u = check.finite_array("forces", forces)
    if u.ndim != 1 or u.size != route.n:
        raise ValueError(
            f"forces must hold one value per control interval ({route.n} for route "
            f"{route.name!r}), got shape {u.shape}"
        )
    tol = 1e-9 * max(vehicle.u_max, vehicle.max_brake_force)
    outside = (u > vehicle.u_max + tol) | (u < vehicle.u_min - tol)
    if outside.any():
        k = int(np.argmax(outside))
        raise ValueError(
            f"forces[{k}] = {u[k]:g} N is outside the vehicle's force range "
            f"[{vehicle.u_min:g}, {vehicle.u_max:g}] N"
        )
    e0 = 0.5 * route.v_start**2 if e0 is None else check.nonnegative("e0", e0)
    return run_stepper(_cached_stepper(route, vehicle, efficiency_map), u, e0, progress)


def resolve_inputs(
    route: Route | str | Path,
    vehicle: Vehicle | str,
    efficiency_map: EfficiencyMap | str | Path | None = None,
) -> tuple[Route, Vehicle, EfficiencyMap | None]:
    """Route, vehicle and map objects from objects or names, by the rules the environment and
    the expert use: :func:`~limetime_env.route.resolve_route`, :meth:`Vehicle.preset`
    (``ttobench:`` included) and :meth:`EfficiencyMap.load` (``None`` or ``"none"``: no map)."""
    route = resolve_route(route)
    if isinstance(vehicle, str):
        vehicle = Vehicle.preset(vehicle)
    elif not isinstance(vehicle, Vehicle):
        raise TypeError(
            "vehicle must be a Vehicle or a preset name "
            f"({', '.join(vehicle_presets())}, ttobench:<train id or path>), "
            f"got {type(vehicle).__name__}"
        )
    if isinstance(efficiency_map, str | Path):
        name = str(efficiency_map)
        efficiency_map = None if name.lower() == "none" else EfficiencyMap.load(name)
    elif efficiency_map is not None and not isinstance(efficiency_map, EfficiencyMap):
        raise TypeError(
            "efficiency_map must be an EfficiencyMap, a preset name "
            f"({', '.join(map_presets())}), a CSV path, 'none' or None, "
            f"got {type(efficiency_map).__name__}"
        )
    return route, vehicle, efficiency_map


@functools.lru_cache(maxsize=64)
def _cached_stepper(
    route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None
) -> IntervalStepper:
    """Steppers are immutable after construction; reuse them for repeated replays."""
    return IntervalStepper(route, vehicle, efficiency_map)


def run_stepper(
    stepper: IntervalStepper,
    u: np.ndarray,
    e0: float,
    progress: Callable[[int], None] | None = None,
) -> Trajectory:
    """Run a prepared :class:`IntervalStepper` over the force profile ``u`` from ``e0``;
    ``progress(k)`` (if given) is told every :data:`PROGRESS_CHUNK` intervals how many more
    were simulated."""
    n = stepper.n
    E_list = [e0]
    t_list = [0.0]
    results = []
    stall_interval = None
    stall_position = None
    positions = stepper.route.positions
    step = stepper.step
    forces = u.tolist()
    chunk = max(n, 1) if progress is None else PROGRESS_CHUNK
    for lo in range(0, n, chunk):
        for i, ui in enumerate(forces[lo : lo + chunk], lo):
            res = step(i, E_list[-1], ui)
            results.append(res)
            if res.stalled:
                stall_interval = i
                stall_position = float(positions[i] + res.distance)
                break
            E_list.append(res.E1)
            t_list.append(t_list[-1] + res.dt)
        if progress is not None:
            progress(len(results) - lo)
        if stall_interval is not None:
            break
    done = len(results)
    E = np.full(n + 1, np.nan)
    t = np.full(n + 1, np.nan)
    E[: len(E_list)] = E_list
    t[: len(t_list)] = t_list
    wheel = np.zeros(n)
    battery = np.zeros(n)
    trq = np.full((n, 2), np.nan)
    if done:
        wheel[:done] = [r.wheel for r in results]
        battery[:done] = [r.battery for r in results]
        trq[:done] = [r.torque for r in results]
    cells = tuple(r.cells for r in results) + ((),) * (n - done)
    v = np.sqrt(2.0 * E)
    v_lo = np.fmin(v[:-1], v[1:])
    v_hi = np.fmax(v[:-1], v[1:])
    if stall_interval is not None:
        v_lo[stall_interval] = 0.0
        v_hi[stall_interval] = v[stall_interval]
    rpm = np.stack([v_lo, v_hi], axis=1) * stepper.energy.rpm_per_speed
    with np.errstate(invalid="ignore", divide="ignore"):
        eff = np.where(wheel > 0, wheel / battery, np.where(wheel < 0, battery / wheel, np.nan))
    excess = np.nan_to_num(v_hi - np.asarray(stepper.limits), nan=0.0)
    over = excess > OVERSPEED_TOL
    return Trajectory(
        positions=positions,
        E=E,
        v=v,
        t=t,
        forces=u.copy(),
        wheel_energy=wheel,
        battery_energy=battery,
        torque_range=trq,
        rpm_range=rpm,
        efficiency=eff,
        cells=cells,
        stalled=stall_interval is not None,
        stall_interval=stall_interval,
        stall_position=stall_position,
        overspeed=bool(over.any()),
        overspeed_intervals=tuple(int(i) for i in np.flatnonzero(over)),
        overspeed_by=np.clip(excess, 0.0, None),
    )
