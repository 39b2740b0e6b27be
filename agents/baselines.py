"""Baseline drivers: a MILP plan replayed open-loop and a rule-based driver.

The rule-based driver follows the classic regimes of energy-efficient train control (maximum
traction, cruising, coasting, maximum braking; Howlett & Pudney, *Energy-efficient train
control*, 1995): it accelerates with full force up to a cruising speed ``v_c``, holds it, coasts
from a *coasting point* ``x_c`` on, and brakes along the braking curve so that every speed limit
holds and the train stops at the end. The force is constant per control interval, as in the
environment, so the regimes are realised per interval:

* before ``x_c``: the force (within the available range) that ends the interval at
  ``min(v_c, braking curve)``: full traction while far below ``v_c``, then the cruising force;
* in the interval that holds ``x_c``: that force scaled by the share of the interval before
  ``x_c`` (so the arrival time is continuous in ``x_c`` and bisection converges);
* after ``x_c``: coasting (``u = 0``), or braking just enough to stay under the braking curve.

:func:`tune_rule_based` bisects ``x_c`` for each cruising speed on a grid so that the exact
arrival time meets the deadline, and keeps the cheapest (energy + comfort) on-time pair.
The rollouts use the simulator's own exact interval step (no Gym), so tuning takes a fraction
of a second per route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.forces import (
    available_forces,
    braking_curve,
    end_energy,
    force_to_action,
    force_to_reach,
)
from agents.state import DriveState, drive_state
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs.rules import STOP_SHORT_TOL
from limetime_env.route import Route
from limetime_env.simulator import IntervalStepper
from limetime_env.vehicle import Vehicle

ARRIVAL_TOL_M = STOP_SHORT_TOL
"""A halt this close [m] to the final stopping point is an arrival (the environment's rule)."""

STOP_SHORT_M = 0.002
"""The driver aims to halt this far [m] before the final stopping point (inside the
environment's 1 cm arrival tolerance), so float32 rounding of its action never needs the
train protection's stop braking."""

MIN_COAST_ENERGY = 0.5
"""Energy per mass [J/kg] (1 m/s) kept when coasting would stall before the last interval."""


@dataclass(frozen=True)
class Rollout:
    """Outcome of one simulated trip of a driver (tuning only; the environment is the
    referee for reported numbers)."""

    forces: np.ndarray
    arrival_s: float
    energy_J: float
    comfort_J: float
    stalled: bool

    @property
    def objective_J(self) -> float:
        """Energy plus comfort [J]."""
        return self.energy_J + self.comfort_J


@dataclass
class RuleBasedDriver:
    """Full traction → cruise at ``cruise_speed`` → coast from ``coast_point`` → brake.

    Args:
        route: The route it drives (the braking curve is precomputed for it).
        vehicle: The vehicle.
        cruise_speed: Cruising speed v_c [m/s].
        coast_point: Position x_c [m] from which it coasts.
        efficiency_map: Only for the energy of :meth:`rollout` (forces do not depend on it).
        traction_share: Share of the available traction force used to accelerate (1: the
            classic maximum traction).
    """

    route: Route
    vehicle: Vehicle
    cruise_speed: float
    coast_point: float
    efficiency_map: EfficiencyMap | None = None
    traction_share: float = 1.0
    name: str = "baseline:rule"
    _stepper: IntervalStepper = field(init=False, repr=False)
    _cap: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._stepper = IntervalStepper(self.route, self.vehicle, self.efficiency_map)
        self._cap = braking_curve(self._stepper, 0.5 * self.route.v_end**2)

    def force(self, i: int, E0: float) -> float:
        """The force [N] of interval ``i`` entered with energy ``E0`` [J/kg]."""
        st = self._stepper
        traction, braking = available_forces(self.vehicle, math.sqrt(2.0 * max(E0, 0.0)))
        cap = float(self._cap[i + 1])
        s0 = float(self.route.positions[i])
        ds = st.lengths[i]
        share = float(np.clip((self.coast_point - s0) / ds, 0.0, 1.0))
        last = i == st.n - 1
        if share > 0.0:
            target = min(0.5 * self.cruise_speed**2, cap)
            drive = force_to_reach(st, i, E0, target, -braking, self.traction_share * traction)
            u = share * drive
        else:
            u = 0.0
        if last:  # brake (or push) to end exactly at the final speed
            goal = cap if cap > 0.0 else -STOP_SHORT_M
            return force_to_reach(st, i, E0, goal, -braking, traction)
        e_end = end_energy(st, i, E0, u)
        if e_end > cap:
            u = force_to_reach(st, i, E0, cap, -braking, traction)
        elif e_end < MIN_COAST_ENERGY and share < 1.0:
            u = force_to_reach(st, i, E0, MIN_COAST_ENERGY, -braking, traction)
        return u

    def reset(self, env: Any = None) -> None:
        """Nothing to reset: the driver is a function of the state."""

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action for the state in ``info`` (the environment's exact state)."""
        state: DriveState = drive_state(info)
        u = self.force(state.interval, state.E)
        return np.array([force_to_action(self.vehicle, state.v, u)], dtype=np.float32)

    def rollout(self) -> Rollout:
        """Drive the whole route from its start in the exact simulator."""
        st = self._stepper
        E, t, energy, comfort, u_prev = 0.5 * self.route.v_start**2, 0.0, 0.0, 0.0, 0.0
        forces = np.zeros(st.n)
        for i in range(st.n):
            u = self.force(i, E)
            res = st.step(i, E, u)
            forces[i] = u
            energy += res.battery
            if i > 0:  # λ Σ_i |u_{i+1} − u_i| (thesis eq. 7), λ the vehicle's convention
                comfort += self.vehicle.comfort_weight * abs(u - u_prev)
            u_prev = u
            short = st.lengths[i] - res.distance
            if res.stalled and not (i == st.n - 1 and short <= ARRIVAL_TOL_M):
                return Rollout(forces, math.inf, energy, comfort, True)
            E, t = max(res.E1, 0.0), t + (res.dt if math.isfinite(res.dt) else 0.0)
        return Rollout(forces, t, energy, comfort, False)


def tune_rule_based(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None = None,
    n_speeds: int = 16,
    bisection_steps: int = 24,
    traction_shares: tuple[float, ...] = (1.0,),
) -> RuleBasedDriver:
    """The cheapest on-time rule-based driver for ``route``.

    For each cruising speed on a grid up to the highest limit, bisect the coasting point
    ``x_c ∈ [0, L]`` for the earliest coasting that still arrives by the deadline (arrival time
    falls as ``x_c`` grows); keep the pair of least energy + comfort. ``traction_shares``
    adds the acceleration force as a third tuned parameter (default: the classic full force).

    Raises:
        ValueError: No cruising speed meets the deadline (even without coasting).
    """
    v_top = min(float(np.max(route.speed_limits)), vehicle.max_speed)
    v_mean = route.length / route.trip_time
    best: tuple[float, RuleBasedDriver] | None = None
    for share in traction_shares:
        for v_c in np.linspace(min(v_mean, v_top), v_top, n_speeds):
            driver = _bisect_coast_point(
                route, vehicle, efficiency_map, float(v_c), share, bisection_steps
            )
            if driver is None:
                continue
            cost = driver.rollout().objective_J
            if best is None or cost < best[0]:
                best = (cost, driver)
    if best is None:
        raise ValueError(
            f"no rule-based driver meets the deadline {route.trip_time:.1f} s of route "
            f"{route.name!r}, even cruising at {v_top:.1f} m/s without coasting"
        )
    return best[1]


def _bisect_coast_point(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None,
    v_c: float,
    share: float,
    steps: int,
) -> RuleBasedDriver | None:
    """The earliest coasting point that arrives on time at cruising speed ``v_c``, or
    ``None`` when even driving without coasting is late."""

    def make(x_c: float) -> RuleBasedDriver:
        return RuleBasedDriver(route, vehicle, v_c, x_c, efficiency_map, share)

    def on_time(driver: RuleBasedDriver) -> bool:
        run = driver.rollout()
        return not run.stalled and run.arrival_s <= route.trip_time

    if not on_time(make(route.length)):
        return None
    lo, hi = 0.0, route.length  # hi is on time
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if on_time(make(mid)):
            hi = mid
        else:
            lo = mid
    return make(hi)


@dataclass
class PlanDriver:
    """A plan's forces replayed open-loop: interval ``i`` gets force ``forces[i]``.

    The force is converted to the action that commands it at the speed the train actually has
    (so a plan replayed on its own route reproduces its trajectory exactly).
    """

    forces: np.ndarray
    vehicle: Vehicle
    name: str = "plan"

    def reset(self, env: Any = None) -> None:
        """Nothing to reset: open loop, indexed by interval."""

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action of the plan's force for the current interval."""
        state = drive_state(info)
        if state.interval >= len(self.forces):
            raise ValueError(
                f"plan has {len(self.forces)} intervals but the route has more "
                f"(interval {state.interval}); replay a plan on the route it was solved for"
            )
        u = float(self.forces[state.interval])
        return np.array([force_to_action(self.vehicle, state.v, u)], dtype=np.float32)
