"""``formulation="exact"``: plans that are optimal and on time under the true dynamics.

What it solves (SPEC §3–§5). Variables are the node energies ``E_j``; the force of interval i is
the affine function of ``(E_i, E_{i+1})`` given by the exact recursion, so the dynamics are
exact, and the interval time is the **exact** convex ``T_i(E_i, E_{i+1})``, imposed through
tangent cuts generated in a loop until the simulator's arrival meets the deadline within
:data:`~expert.formulations.exact.cuts.ARRIVAL_TOL` (0.05 s)::

    min   Σ_i battery_i(u_i) + λ Σ_i |u_{i+1} − u_i|
    s.t.  u_i = k_i (E_{i+1} − a_i E_i) + c0_i                       (exact recursion)
          t_i ≥ g0 E_i + g1 E_{i+1} + c   for every tangent of T_i      (exact time, cuts)
          Σ_i t_i ≤ T_max  (deadline "max"; "equal" adds an inner restriction when early)
          0 ≤ E_j ≤ V_j²/2, E_0, E_N fixed; u_min ≤ u_i ≤ u_max; power tangents (general)

Battery energy: without a map ``Σ Δs_i (u⁺_i/η_t − η_r u^r_i)`` (linear, no binaries); with a map
one binary per interval and box of equal efficiency, the RPM bounds as kinetic-energy bounds on
the interval's mid energy ``(E_i + E_{i+1})/2``
(:func:`~expert.blocks.exact.add_efficiency_cells`; E is monotone within an interval).
An interval whose exact trajectory crosses an RPM column edge is then charged one column's
efficiency: the plan states the model–simulator discrepancy and :func:`solve_thesis_type` cuts such
intervals at the crossing points (``Route`` pieces) and re-solves, warm, while it exceeds
:data:`MAP_DISCREPANCY` of the route energy. The MILP cut loop works with bounds
(:mod:`expert.formulations.exact.mip`): the MILP with the cuts so far is a lower bound, the plan
with its cells fixed and the cut loop run to the simulator's arrival an upper bound.

General vehicles (Davis ``r1 ≠ 0``, power limits, curves, tunnels) go through the sequential
linearisation of :mod:`expert.formulations.exact.general`. The thesis vehicle is solved directly.

Time limit: ``time_limit`` bounds the whole solve (one
:class:`~expert.formulations.exact.model.TimeBudget` shared by every HiGHS run of all phases). When
it runs out, the best plan found so far is returned with ``notes["stopped"]`` (``"time limit"``) and
``notes["stopped_gap"]`` (the gap to the best known bound, ``None`` if none), and
:func:`expert.formulations.exact.plan.to_plan` reports it as not optimal; without any plan
:class:`~expert.errors.SolveStopped` is raised.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from expert.blocks.exact import MJ, WINDOW_WEIGHT_MJ_PER_S, AccelLimits, ExactData, WindowBound
from expert.blocks.interval_time import Cut
from expert.cells import cell_boxes, cell_table
from expert.formulations.exact.cuts import (
    ARRIVAL_TOL,
    InfeasibleError,
    Replay,
    SolveStopped,
    bundle_cuts,
    initial_cuts,
    run_cut_loop,
    violated_cuts,
)
from expert.formulations.exact.mip import run_map_loop
from expert.formulations.exact.model import ExactLP, ExactSolution, TimeBudget
from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env.cliutil import show
from limetime_env.constants import COMFORT_LAMBDA
from limetime_env.physics import closed_form_applies, eta, interval_coefficients
from limetime_env.simulator import IntervalStepper, Trajectory, run_stepper

WARM_BUNDLE = (0.7, 0.8, 0.9, 0.96, 1.04, 1.1, 1.25, 1.4)
"""Factors of the tangent bundle around a warm start's node energies
(:func:`~expert.formulations.exact.cuts.bundle_cuts`): the exact time is then accurate near the
expected optimum before the first MILP. A refinement's MILP otherwise tends to land, e.g. in the
slow start or stop, where the cuts underestimate the time by seconds, and needs a second
branch-and-bound (thesis route 6: 2 instead of 1 on the refined route)."""

MAP_DISCREPANCY = 0.005
"""Largest allowed |model − simulator| battery energy, as a share of the route energy."""

MIN_MEAN_SPEED = 0.1
"""Slowest mean speed ``L/T`` [m/s] the exact formulation solves (a deadline of at most
``L/0.1`` s: 28 h on a 10 km route). Slower, the optimal plan only crawls closer to the
rolling-resistance energy, its node energies approach the cuts' floor
(:func:`~expert.formulations.exact.cuts.floor_energy`) and the tangents lose their precision (at
``L/T`` ≈ 1e-4 m/s the replay stalls)."""

EXACT_OPTION_NAMES = (
    "arrival_tol",
    "max_interval_length",
    "discretisation_tol",
    "windows",
    "window_weight",
    "acceleration_limits",
    "train_length",
)
"""Options of the exact formulation on top of the common solve options."""

WINDOW_MODES = ("hard", "soft")
"""``windows=``: journey windows as constraints (``hard``) or penalised (``soft``)."""


@dataclass
class ExactResult:
    """A solved exact plan and its replay.

    Attributes:
        route: The route actually solved (possibly split into finer intervals).
        solution: The model solution (node energies, forces, time variables).
        trajectory: The simulator's replay of the forces (the referee).
        model_energy: Battery energy the model counts [J].
        solve_seconds: Wall time of the whole solve [s].
        rounds: Model solves (cut rounds, over all phases).
        n_cuts: Tangent cuts in the final model.
        model_size: ``(variables, binaries, constraints)`` of the final model.
        notes: Free-form facts (phases, discrepancy, splits, SLP iterations).
        data: The linear model's data of the final solve (for general vehicles the final
            surrogate: what :class:`expert.policy.ExpertPolicy` re-solves with).
        cuts: The tangent cuts of the final model (:mod:`expert.formulations.exact.certify` re-uses
    them).
    """

    route: Route
    solution: ExactSolution
    trajectory: Trajectory
    model_energy: float
    solve_seconds: float
    rounds: int
    n_cuts: int
    model_size: tuple[int, int, int]
    notes: dict[str, Any] = field(default_factory=dict)
    data: ExactData | None = None
    cuts: tuple[Cut, ...] = ()

    @property
    def energy(self) -> float:
        """Battery energy by the simulator [J]."""
        return self.trajectory.total_battery_energy

    @property
    def discrepancy(self) -> float:
        """``|model − simulator|`` battery energy relative to the simulator's [-]."""
        sim = self.energy
        return abs(self.model_energy - sim) / max(abs(sim), 1.0)


def journey_bounds(route: Route, deadline: str = "max") -> tuple[WindowBound, ...]:
    """The window bounds of the route's journey on node times, in driving order: each timing
    point's passing window, each stop's arrival and departure window (open bounds left out);
    with stops and ``deadline="equal"`` also the arrival at the end as an earliest bound."""
    events: list[tuple[float, int, WindowBound]] = []

    def add(label: str, pos: float, node: int, stop: int | None, lo: Any, hi: Any) -> None:
        for lower, value in ((True, lo), (False, hi)):
            if value is not None:
                b = WindowBound(label, pos, node, stop, lower, float(value))
                events.append((pos, 0 if stop is None else 1, b))

    for p, j in zip(route.timing_points, route.timing_nodes, strict=True):
        add(f"timing point {p.position:g} m", p.position, j, None, p.earliest, p.latest)
    for k, (st, j) in enumerate(zip(route.stops, route.stop_nodes, strict=True)):
        where = f"stop {st.position:g} m"
        add(f"arrival at {where}", st.position, j, None, st.arrival_earliest, st.arrival_latest)
        add(f"departure from {where}", st.position, j, k, st.departure_earliest, None)
        add(f"departure from {where}", st.position, j, k, None, st.departure_latest)
    if route.stops and deadline == "equal":
        end = "arrival at the end (deadline 'equal')"
        add(end, route.length, route.n, None, route.trip_time, None)
    return tuple(b for _, _, b in sorted(events, key=lambda e: (e[0], e[1])))


def exact_data(
    route: Route,
    vehicle: Vehicle,
    *,
    comfort: float,
    deadline: str,
    e_start: float | None = None,
    windows: str = "hard",
    window_weight: float | None = None,
) -> ExactData:
    """The linear-model data of a thesis-type vehicle (exact) or the first linearisation of a
    general vehicle (``r1 v`` at the mean speed, see :mod:`expert.formulations.exact.general`).

    With the route's journey (stops at rest, window bounds, speed windows at timing points;
    ``windows="soft"`` penalises the time windows at ``window_weight`` MJ/s, default
    :data:`~expert.blocks.exact.WINDOW_WEIGHT_MJ_PER_S`) and the vehicle's acceleration
    limits (:class:`~expert.blocks.exact.AccelLimits`, when it has any)."""
    if windows not in WINDOW_MODES:
        raise ValueError(f"windows must be one of {', '.join(WINDOW_MODES)}, got {show(windows)}")
    co = interval_coefficients(route, vehicle)
    c2 = np.asarray(co.c2, dtype=float)
    c0 = np.asarray(co.c0, dtype=float)
    if co.c1 != 0.0:
        v_bar = max(route.length / route.trip_time, 1.0)
        c0 = c0 + 0.5 * co.c1 * v_bar
        c2 = c2 + co.c1 / (2.0 * v_bar)
    v_up = np.minimum(np.asarray(route.node_speed_limits), vehicle.max_speed)
    n = route.n
    e_lower = None
    for p, j in zip(route.timing_points, route.timing_nodes, strict=True):
        if p.v_max is not None:
            v_up[j] = min(v_up[j], p.v_max)
        if p.v_min is not None and 0 < j < n:
            e_lower = np.zeros(n + 1) if e_lower is None else e_lower
            e_lower[j] = max(e_lower[j], 0.5 * p.v_min**2)
    accel = None
    if vehicle.max_acceleration is not None or vehicle.max_deceleration is not None:
        accel = AccelLimits(
            max_acceleration=vehicle.max_acceleration,
            max_deceleration=vehicle.max_deceleration,
            c0=np.asarray(co.c0, dtype=float),
            c1=float(co.c1),
            c2=np.asarray(co.c2, dtype=float),
            m_rho=co.m_rho,
            v_ref=max(route.length / route.trip_time, 1.0),
        )
    weight = WINDOW_WEIGHT_MJ_PER_S if window_weight is None else float(window_weight)
    if not (math.isfinite(weight) and weight > 0):
        raise ValueError(
            f"window_weight must be a positive number [MJ/s], got {show(window_weight)}"
        )
    return ExactData(
        stops=tuple(route.stops),
        stop_nodes=tuple(route.stop_nodes),
        bounds=journey_bounds(route, deadline),
        soft_windows=windows == "soft",
        window_weight=weight * MJ,
        e_lower=e_lower,
        accel=accel,
        lengths=np.asarray(route.lengths, dtype=float),
        eta=np.asarray(eta(c2, co.m_rho)),  # an array for array c2
        c0=c0,
        m_rho=co.m_rho,
        e_upper=0.5 * v_up * v_up,
        e_start=0.5 * route.v_start**2 if e_start is None else e_start,
        e_end=0.5 * route.v_end**2,
        traction_max=np.full(n, vehicle.max_traction_force),
        regen_max=np.full(n, vehicle.max_regen_force),
        friction_max=vehicle.max_friction_brake_force,
        traction_factor=1.0 / vehicle.traction_efficiency,
        regen_factor=vehicle.regen_efficiency,
        comfort=comfort,
        trip_time=route.trip_time,
        deadline=deadline,
        traction_power=vehicle.max_traction_power,
        regen_power=vehicle.max_regen_power,
    )


is_closed_form = closed_form_applies
"""Whether the linear model is exact for this vehicle (no ``r1``, no power envelope):
:func:`limetime_env.physics.closed_form_applies`."""


def build_lp(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None,
    data: ExactData,
    *,
    threads: int | None = None,
    time_limit: float | None = None,
    mip_rel_gap: float = 1e-4,
    budget: TimeBudget | None = None,
) -> ExactLP:
    """The live model with its initial cuts (``budget``: a time budget shared with other
    models; otherwise one of ``time_limit`` for this model)."""
    cells = None
    if efficiency_map is not None:
        rpm_top = vehicle.rpm_per_speed * math.sqrt(2.0 * float(np.max(data.e_upper)))
        cells = cell_boxes(
            cell_table(efficiency_map, vehicle, rpm_top),
            vehicle.torque_per_force,
            vehicle.rpm_per_speed,
            traction_max=vehicle.max_traction_force,
            regen_max=vehicle.max_regen_force,
            e_top=float(np.max(data.e_upper)),
        )
    lp = ExactLP(
        data,
        cells,
        threads=threads,
        time_limit=time_limit,
        mip_rel_gap=mip_rel_gap,
        name=f"exact-{route.name}",
        budget=budget,
    )
    lp.add_exact_time_cuts(initial_cuts(data))
    return lp


def minimum_plan_running_time(
    route: Route, vehicle: Vehicle, *, e_start: float | None = None, tol: float = 1e-3
) -> float:
    """Minimum exact running time [s] of a *plan* of a thesis-type vehicle: one constant force
    per control interval of ``route`` (the cut loop on ``Σ t_i``).

    Not the continuous-control bound :func:`limetime_env.min_time.minimum_running_time` (which
    lets the force vary within an interval and is never larger): this is the fastest the
    formulation's own decision space allows. Returns the exact time of the model's fastest
    plan (an upper bound within ``tol`` of the cut model's lower bound); ``inf`` when the
    boundary speeds contradict the limits.
    """
    data = exact_data(route, vehicle, comfort=0.0, deadline="max", e_start=e_start)
    lp = build_lp(route, vehicle, None, data)
    lp.use_time_objective(True)
    for _ in range(400):
        sol = lp.solve()
        if sol.status != "optimal":
            return math.inf
        exact = float(np.sum(data.times(sol.E)))
        if exact - float(np.sum(sol.t)) <= tol:
            return exact
        lp.add_exact_time_cuts(violated_cuts(data, sol))
    return exact


def infeasible_deadline_error(
    route: Route, vehicle: Vehicle, e_start: float | None = None
) -> InfeasibleError:
    """The error for people: the deadline and the minimum running time (on a route with a
    journey: that its windows and deadline cannot be met together by a plan of the model)."""
    if route.has_windows:
        return InfeasibleError(
            f"route {route.name!r}: no exact plan of vehicle {vehicle.name!r} meets every window "
            f"of the journey and the deadline {route.trip_time:g} s (the minimum running times "
            "between the points allow them, but not with one constant force per control "
            "interval, the acceleration limits or together); try finer intervals "
            "(max_interval_length) or windows='soft' (--windows soft)"
        )
    try:
        t_min = _min_time(route, vehicle, e_start)
    except Exception:  # noqa: BLE001 - diagnostics must not hide the original problem
        t_min = math.nan
    if not math.isfinite(t_min):
        return InfeasibleError(
            f"route {route.name!r}: no plan reaches v_end = {route.v_end:g} m/s within the "
            "speed and force limits at any trip time; check the boundary speeds and limits"
        )
    if t_min <= route.trip_time:
        return InfeasibleError(
            f"route {route.name!r}: no exact plan found although the minimum running time "
            f"{t_min:.1f} s is below the deadline {route.trip_time:g} s; the conflict is with "
            "deadline='equal' (arriving exactly on time) or the map's cell bounds; try "
            "deadline='max' or finer intervals (max_interval_length)"
        )
    return InfeasibleError(
        f"deadline {route.trip_time:g} s is below the minimum running time {t_min:.1f} s of "
        f"route {route.name!r} with vehicle {vehicle.name!r}; pass a trip time of at least "
        f"{math.ceil(t_min * 10) / 10:.1f} s"
    )


def slowest_trip_error(route: Route) -> InfeasibleError | None:
    """The error for a deadline beyond ``L /`` :data:`MIN_MEAN_SPEED`, else ``None``."""
    longest = route.length / MIN_MEAN_SPEED
    if route.trip_time <= longest:
        return None
    return InfeasibleError(
        f"deadline {route.trip_time:g} s asks route {route.name!r} ({route.length:.0f} m) for a "
        f"mean speed of {route.length / route.trip_time:.3g} m/s; formulation 'exact' solves "
        f"mean speeds down to {MIN_MEAN_SPEED:g} m/s, i.e. trip times of at most {longest:.0f} s "
        "on this route (slower, the plan only crawls nearer to the rolling-resistance energy, "
        f"with either deadline); choose a trip time of at most {longest:.0f} s"
    )


def _min_time(route: Route, vehicle: Vehicle, e_start: float | None) -> float:
    if is_closed_form(vehicle):
        return minimum_plan_running_time(route, vehicle, e_start=e_start)
    try:
        from limetime_env.min_time import minimum_running_time as env_min_time

        return float(env_min_time(route, vehicle))
    except ImportError:
        return minimum_plan_running_time(
            route, vehicle.replace(r1=0.0, max_traction_power=None, max_regen_power=None)
        )


def replay(stepper: IntervalStepper, u: np.ndarray, e0: float) -> Trajectory:
    """``run_stepper``, guarded against a known simulator issue: a node energy one ulp below
    an RPM column edge can make the map-cell walk index past the last column (IndexError in
    ``EnergyModel.cell_efficiency``); the forces are then scaled by ``1 + 1e-12·k`` (moving
    the nodes by ~1e-9 J/kg) and replayed again. ``Trajectory.forces`` holds the forces used."""
    for k in range(4):
        try:
            return run_stepper(stepper, np.asarray(u, dtype=float) * (1.0 + 1e-12 * k), e0)
        except IndexError:
            if k == 3:
                raise
    raise AssertionError("unreachable")


def referee(stepper: IntervalStepper, e0: float) -> Any:
    """``solution -> exact arrival [s]`` by the simulator's own stepper; on a route with a
    journey a :class:`~expert.formulations.exact.cuts.Replay` (arrival, node times, departures),
    with an infinite arrival when the replay stalls or passes a stop without resting there."""
    route = stepper.route

    def arrival(sol: ExactSolution) -> float:
        traj = replay(stepper, np.asarray(sol.u, dtype=float), e0)
        return traj.arrival_time if not traj.stalled else math.inf

    if not route.has_windows:
        return arrival

    def journey(sol: ExactSolution) -> Replay:
        traj = replay(stepper, np.asarray(sol.u, dtype=float), e0)
        return journey_replay(traj, len(route.stops))

    return journey


def journey_replay(traj: Trajectory, n_stops: int) -> Replay:
    """The :class:`~expert.formulations.exact.cuts.Replay` of a trajectory (module
    :func:`referee`)."""
    departures = np.full(n_stops, math.nan)
    for k, visit in enumerate(traj.stops):
        departures[k] = visit.departure
    missed = traj.stalled or len(traj.stops) < n_stops or not all(v.stopped for v in traj.stops)
    arrival = math.inf if missed else traj.arrival_time
    return Replay(arrival, np.asarray(traj.t, dtype=float), departures)


def solve_closed_form(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None = None,
    *,
    comfort: float = COMFORT_LAMBDA,
    deadline: str = "max",
    arrival_tol: float = ARRIVAL_TOL,
    threads: int | None = None,
    time_limit: float | None = None,
    mip_rel_gap: float = 1e-4,
    max_rounds: int = 400,
    warm_E: np.ndarray | None = None,
    warm_u: np.ndarray | None = None,
    budget: TimeBudget | None = None,
    windows: str = "hard",
    window_weight: float | None = None,
) -> ExactResult:
    """The exact plan of a thesis-type vehicle on ``route`` as given (no splitting).

    ``windows``, ``window_weight``: the journey's windows as constraints or penalised
    (:func:`exact_data`).

    ``warm_E``, ``warm_u``: node energies and forces of a nearby plan (e.g. the previous
    refinement's); tangent cuts there are added from the start and, with a map, its cells
    start the first MILP. ``budget``: the time budget of the whole solve (default: one of
    ``time_limit`` seconds); a plan found before it ran out carries ``notes["stopped"]``.

    Raises:
        InfeasibleError: The deadline is below the minimum running time (stated).
        SolveStopped: The budget ran out (or HiGHS was interrupted) before any plan.
    """
    t0 = time.perf_counter()
    if budget is None:
        budget = TimeBudget(time_limit)
    data = exact_data(
        route,
        vehicle,
        comfort=comfort,
        deadline=deadline,
        windows=windows,
        window_weight=window_weight,
    )
    lp = build_lp(
        route,
        vehicle,
        efficiency_map,
        data,
        threads=threads,
        mip_rel_gap=mip_rel_gap,
        budget=budget,
    )
    if warm_E is not None and np.all(np.isfinite(warm_E)):
        lp.add_exact_time_cuts(bundle_cuts(data, np.asarray(warm_E, dtype=float), WARM_BUNDLE))
    stepper = IntervalStepper(route, vehicle, efficiency_map)
    judge = referee(stepper, data.e_start)

    def fail(status: str) -> Exception:
        if status == "infeasible":
            return infeasible_deadline_error(route, vehicle)
        return InfeasibleError(f"exact model of route {route.name!r}: status {status!r}")

    rounds = 0
    notes: dict[str, Any] = {}
    if efficiency_map is not None:
        warm = None
        if warm_E is not None and warm_u is not None:
            warm = ExactSolution(
                "warm",
                np.asarray(warm_E),
                np.asarray(warm_u),
                np.zeros(route.n),
                math.nan,
                math.nan,
                None,
                0.0,
            )
        loop, map_notes = run_map_loop(
            lp, judge, tol=arrival_tol, max_rounds=max_rounds, on_infeasible=fail, warm=warm
        )
        notes.update(map_notes)
    else:
        loop = run_cut_loop(lp, judge, tol=arrival_tol, max_rounds=max_rounds, on_infeasible=fail)
        if loop.stopped:
            if not (loop.accepted and loop.solution.has_values):
                raise SolveStopped(loop.stopped)
            # a plan on time, from an LP stopped before optimality: no bound is known
            notes.update(stopped=loop.stopped, stopped_gap=None)
    rounds += loop.rounds
    sol = loop.solution
    traj = replay(stepper, np.asarray(sol.u, dtype=float), data.e_start)
    if traj.stalled:  # never a solution, whatever the model says
        raise InfeasibleError(
            f"route {route.name!r}: the exact model's plan stalls at {traj.stall_position:.1f} m "
            f"in the simulator and never arrives (deadline {route.trip_time:g} s); "
            "check the deadline and the boundary speeds"
        )
    sol.u = np.asarray(traj.forces, dtype=float)  # as replayed (see replay)
    model_energy = sol.objective - sol.comfort - sol.penalty
    h = lp.h
    n_bin = int(lp.var["cell"].size) if "cell" in lp.var else 0
    result = ExactResult(
        route=route,
        solution=sol,
        trajectory=traj,
        model_energy=model_energy,
        solve_seconds=time.perf_counter() - t0,
        rounds=rounds,
        n_cuts=len(lp.cuts),
        model_size=(h.getNumCol(), n_bin, h.getNumRow()),
        notes=notes,
        data=data,
        cuts=tuple(lp.cuts),
    )
    notes["energy_discrepancy"] = result.discrepancy
    return result


def split_intervals(route: Route, which: list[int], parts: int = 2) -> Route:
    """``route`` with the listed intervals cut into ``parts`` equal control intervals."""
    chosen = set(which)
    segs = []
    for i, seg in enumerate(route.segments):
        if i in chosen:
            segs.extend([seg.__class__(**{**seg.__dict__, "length": seg.length / parts})] * parts)
        else:
            segs.append(seg)
    return route.replace(segments=tuple(segs))


def split_at_crossings(route: Route, traj: Trajectory, min_share: float = 0.05) -> Route:
    """``route`` with every interval that crosses an RPM column edge cut at the crossing
    points of the trajectory ``traj`` (pieces shorter than ``min_share`` of the interval are
    merged into their neighbour), so that each piece lies in one column for that plan."""
    segs = []
    for i, seg in enumerate(route.segments):
        pieces = [m for _, _, m in traj.cells[i]] if i < len(traj.cells) else []
        if len({c[1] for c in traj.cells[i]}) <= 1:
            segs.append(seg)
            continue
        lengths: list[float] = []
        for m in pieces:
            if lengths and (m < min_share * seg.length or lengths[-1] < min_share * seg.length):
                lengths[-1] += m
            else:
                lengths.append(m)
        scale = seg.length / sum(lengths)
        segs.extend(replace(seg, length=m * scale) for m in lengths)
    return route.replace(segments=tuple(segs))


def expand_forces(route: Route, refined: Route, forces: np.ndarray) -> np.ndarray:
    """Forces of ``route`` repeated on the pieces of ``refined`` (same node positions plus
    new ones)."""
    parent = np.searchsorted(route.positions, refined.positions[:-1], side="right") - 1
    return np.asarray(forces)[np.clip(parent, 0, route.n - 1)]


def crossing_intervals(traj: Trajectory) -> list[int]:
    """Intervals whose exact trajectory passes more than one map column."""
    return [i for i, cells in enumerate(traj.cells) if len({c[1] for c in cells}) > 1]


def solve_thesis_type(
    route: Route,
    vehicle: Vehicle,
    efficiency_map: EfficiencyMap | None = None,
    *,
    max_refinements: int = 3,
    max_interval_length: float | None = None,
    **options: Any,
) -> ExactResult:
    """:func:`solve_closed_form`, then, with a map, split the intervals that cross an RPM
    column edge until the model–simulator energy discrepancy is below :data:`MAP_DISCREPANCY`
    of the route energy (at most ``max_refinements`` times; the notes say how it ended).

    ``time_limit`` (or ``budget``) bounds all refinements together; when it runs out during a
    refinement, the previous refinement's plan is returned, marked ``notes["stopped"]``.
    """
    t0 = time.perf_counter()
    if max_interval_length is not None:
        route = route.split(max_interval_length)
    if options.get("budget") is None:  # one budget for every refinement
        options["budget"] = TimeBudget(options.pop("time_limit", None))
    options.pop("time_limit", None)
    result = solve_closed_form(route, vehicle, efficiency_map, **options)
    history = [(route.n, result.discrepancy)]
    while (
        efficiency_map is not None
        and result.discrepancy > MAP_DISCREPANCY
        and len(history) <= max_refinements
        and "stopped" not in result.notes
    ):
        if not crossing_intervals(result.trajectory):
            break
        refined = split_at_crossings(route, result.trajectory)
        warm_u = expand_forces(route, refined, result.solution.u)
        warm = replay(
            IntervalStepper(refined, vehicle, efficiency_map), warm_u, 0.5 * route.v_start**2
        ).E
        try:
            finer = solve_closed_form(
                refined, vehicle, efficiency_map, warm_E=warm, warm_u=warm_u, **options
            )
        except SolveStopped as stop:
            # the previous plan stands, but the refinement it needed was not solved: no bound
            # of the refined problem is known
            result.notes.update(stopped=stop.status, stopped_gap=None)
            break
        route, result = refined, finer
        history.append((route.n, result.discrepancy))
    result.notes["refinements"] = [{"intervals": n, "energy_discrepancy": d} for n, d in history]
    result.solve_seconds = time.perf_counter() - t0
    return result
