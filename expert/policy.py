"""``ExpertPolicy``: the exact expert in closed loop (re-solve from any state, act, repeat).

From a state — interval index ``k`` (the train is at node k), speed ``v``, time used ``t`` and
the previous force ``u_prev`` — the policy solves the exact formulation
(:mod:`expert.formulations.exact.closed_form`) on the rest of the route,

    nodes k … N,  E_k = v²/2 fixed,  deadline T − t,  comfort λ|u_k − u_prev| + λ Σ |Δu|,

and returns the first force as an action in the environment's scale (``LiMETIME-v0``:
``a = u / min(u_max, P/v)`` in traction, ``a = u / (min(F_regen, P_regen/v) + F_friction)``
when braking; :func:`limetime_env.envs.rules.force_to_action`).

Warm starts. One live HiGHS model is kept per start interval; a re-solve only changes the
bound of ``E_k``, the deadline's right-hand side and the comfort rows' right-hand sides, so
HiGHS starts from the previous basis. Tangent cuts of ``T_i`` do not depend on the state, so
every cut found from one state is shared with every model that contains interval i. If the
remaining time is below the minimum running time from that state, the policy drives the
minimum-time plan instead (the fastest recovery).

SB3 interface: :meth:`ExpertPolicy.predict` decodes the documented observation of
``LiMETIME-v0`` (speed ``v/v_max``, time used ``t/T``, previous force fraction, distance done
``s/L``); :meth:`ExpertPolicy.predict_from_info` reads the exact state from the env's ``info``
(``interval``, ``E``, ``t``, ``u``) and is exact, while float32 observations round the state.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from expert.blocks.exact import ExactData
from expert.blocks.interval_time import Cut
from expert.formulations.exact.closed_form import build_lp, exact_data, is_closed_form
from expert.formulations.exact.cuts import ARRIVAL_TOL, run_cut_loop, violated_cuts
from expert.formulations.exact.general import solve_general, tangent_refs
from expert.formulations.exact.mip import run_map_loop
from expert.formulations.exact.model import ExactLP, ExactSolution
from limetime_env import EfficiencyMap, Route, Vehicle, resolve_route
from limetime_env.simulator import IntervalStepper


@dataclass(frozen=True)
class Decision:
    """One re-solve.

    Attributes:
        action: First action in the environment's scale, clipped to [−1, 1].
        force: First force [N].
        forces: Planned forces of intervals k … N−1 [N].
        arrival: Exact arrival time of the remaining plan [s] (absolute, from the route start).
        feasible: Whether the deadline can still be met (else: minimum-time plan).
        seconds: Wall time of the re-solve [s].
        rounds: Solves in the cut loop.
        objective: Remaining objective: battery energy plus comfort from interval k [J].
    """

    action: float
    force: float
    forces: np.ndarray
    arrival: float
    feasible: bool
    seconds: float
    rounds: int
    objective: float = math.nan


class ExpertPolicy:
    """Closed-loop exact expert for one route, vehicle and map (module docstring).

    Args:
        route: Route, preset name, ``ttobench:<id>`` or JSON path.
        vehicle: Vehicle or preset name. Thesis-type vehicles are re-solved exactly; general
            ones (``r1``, power envelope) with the converged surrogate of the open-loop plan
            (:mod:`expert.formulations.exact.general`), whose corrections are exact along that plan.
        efficiency_map: Map, preset name or ``None`` (constant efficiencies).
        comfort: λ [J/N]; ``None`` (the default): the vehicle's ``comfort_weight`` (500 for
            the thesis vehicle, 0 for the others), as :func:`expert.solve` and the environment.
        deadline: ``"max"`` (default) or ``"equal"``.
        arrival_tol: Tolerance of the exact arrival [s].
        max_interval_length: Split the route's segments as the environment does [m].
        threads: HiGHS threads (``None``: HiGHS's default).
    """

    def __init__(
        self,
        route: Route | str | Path,
        vehicle: Vehicle | str = "thesis",
        efficiency_map: EfficiencyMap | str | Path | None = None,
        *,
        comfort: float | None = None,
        deadline: str = "max",
        arrival_tol: float = ARRIVAL_TOL,
        max_interval_length: float | None = None,
        threads: int | None = None,
    ) -> None:
        rt = resolve_route(route)
        if max_interval_length is not None:
            rt = rt.split(max_interval_length)
        self.route = rt
        self.vehicle = vehicle if isinstance(vehicle, Vehicle) else Vehicle.preset(str(vehicle))
        if efficiency_map is not None and not isinstance(efficiency_map, EfficiencyMap):
            efficiency_map = EfficiencyMap.load(efficiency_map)
        self.general = not is_closed_form(self.vehicle)
        if self.general and efficiency_map is not None:
            raise ValueError(
                f"ExpertPolicy for vehicle {self.vehicle.name!r} (r1 or power limits) supports "
                "constant efficiencies only; drop the efficiency map"
            )
        self.efficiency_map = efficiency_map
        if comfort is None:
            comfort = self.vehicle.comfort_weight
        self.comfort = comfort
        self.deadline = deadline
        self.arrival_tol = arrival_tol
        self.threads = threads
        self.stepper = IntervalStepper(rt, self.vehicle, efficiency_map)
        self.full = exact_data(rt, self.vehicle, comfort=comfort, deadline=deadline)
        self._power_ref: np.ndarray | None = None
        if self.general:
            # General vehicles: the converged surrogate of the open-loop plan (exact along it;
            # off the plan its force and time corrections are first-order accurate).
            plan = solve_general(
                rt,
                self.vehicle,
                comfort=comfort,
                deadline=deadline,
                arrival_tol=arrival_tol,
                threads=threads,
            )
            assert plan.data is not None
            self.full = plan.data
            self.open_loop = plan
            self._power_ref = tangent_refs(
                plan.data, plan.solution.E, plan.solution.u, self.vehicle
            )
        self._pool: list[Cut] = []  # shared cuts, global interval index, valid for all E >= 0
        self._models: dict[int, tuple[ExactLP, int, bool]] = {}  # k -> (lp, pool seen, E_k = 0)
        self.last: Decision | None = None

    # ------------------------------------------------------------------ models
    def _suffix_data(self, k: int, e_start: float, time_left: float) -> ExactData:
        f = self.full
        return ExactData(
            lengths=f.lengths[k:],
            eta=f.eta[k:],
            c0=f.c0[k:],
            m_rho=f.m_rho,
            e_upper=f.e_upper[k:],
            e_start=e_start,
            e_end=f.e_end,
            traction_max=f.traction_max[k:],
            regen_max=f.regen_max[k:],
            friction_max=f.friction_max,
            traction_factor=f.traction_factor,
            regen_factor=f.regen_factor,
            comfort=f.comfort,
            trip_time=time_left,
            deadline=f.deadline,
            time_offset=np.asarray(f.time_offset)[k:],
            traction_power=f.traction_power,
            regen_power=f.regen_power,
        )

    def _model(self, k: int, e_start: float, time_left: float) -> ExactLP:
        zero = e_start <= 0.0
        entry = self._models.get(k)
        if entry is None or entry[2] != zero:
            data = self._suffix_data(k, e_start, time_left)
            sub = replace(self.route, segments=self.route.segments[k:])
            lp = build_lp(sub, self.vehicle, self.efficiency_map, data, threads=self.threads)
            entry = (lp, 0, zero)
        lp, seen, _ = entry
        fresh = [
            Cut(c.interval - k, c.g0, c.g1, c.c, c.standstill)
            for c in self._pool[seen:]
            if c.interval >= k
        ]
        lp.add_exact_time_cuts(fresh)
        self._models[k] = (lp, len(self._pool), zero)
        lp.set_start(e_start)
        lp.set_deadline(time_left)
        if self._power_ref is not None:
            ref = np.array(self._power_ref[k:], dtype=float)
            ref[0] = e_start
            lp.set_power_tangents(ref)
        return lp

    def _share(self, k: int, lp: ExactLP, before: int) -> None:
        for c in lp.cuts[before:]:
            if c.standstill == "start":
                continue
            self._pool.append(Cut(c.interval + k, c.g0, c.g1, c.c, c.standstill))
        self._models[k] = (lp, len(self._pool), self._models[k][2])

    # ------------------------------------------------------------------ acting
    def solve_from(
        self,
        interval: int,
        speed: float,
        time_used: float,
        previous_force: float | None = None,
    ) -> Decision:
        """Re-solve from node ``interval`` at ``speed`` [m/s] after ``time_used`` [s]."""
        t0 = time.perf_counter()
        n = self.route.n
        if not 0 <= interval < n:
            raise ValueError(
                f"interval must be in 0 … {n - 1} for route {self.route.name!r}, got {interval!r}"
            )
        k = int(interval)
        e0 = min(0.5 * float(speed) ** 2, float(self.full.e_upper[k]))
        lp = self._model(k, e0, self.route.trip_time - float(time_used))
        lp.set_previous_force(previous_force)
        before = len(lp.cuts)
        judge = self._referee(k, e0, float(time_used))
        feasible = True
        try:
            loop, rounds = self._loop(lp, judge)
        except ValueError:
            loop = None
        if loop is None:  # the open-loop plan may use the arrival tolerance: allow it too
            lp.set_deadline(self.route.trip_time - float(time_used) + self.arrival_tol)
            try:
                loop, rounds = self._loop(lp, judge)
            except ValueError:
                loop = None
            lp.set_deadline(self.route.trip_time - float(time_used))
        if loop is None:
            feasible = False
            lp.use_time_objective(True)
            try:
                loop, rounds = self._loop(lp, judge, min_time=True)
            except ValueError:
                loop, rounds = None, 0
            finally:
                lp.use_time_objective(False)
        self._share(k, lp, before)
        if loop is None:
            return self._fallback(k, e0, float(time_used), t0)
        sol = loop.solution
        u0 = float(sol.u[0])
        action = self.force_to_action(u0, math.sqrt(2.0 * e0))
        decision = Decision(
            action=float(np.clip(action, -1.0, 1.0)),
            force=u0,
            forces=np.asarray(sol.u),
            arrival=float(time_used) + judge(sol),
            feasible=feasible,
            seconds=time.perf_counter() - t0,
            rounds=rounds,
            objective=float(sol.objective) if feasible else math.nan,
        )
        self.last = decision
        return decision

    def _fallback(self, k: int, e0: float, time_used: float, t0: float) -> Decision:
        """No plan from this state (not even a minimum-time one, e.g. a speed the limits
        ahead cannot absorb): brake fully if above the open-loop plan's speed, else drive its
        force (0 without one), clipped to what is available."""
        v = math.sqrt(2.0 * e0)
        plan = getattr(self, "open_loop", None)
        u = 0.0
        if plan is not None:
            u = float(plan.solution.u[k])
            if e0 > float(plan.solution.E[k]) * 1.01:
                u = -float(self.vehicle.brake_force_limit(max(v, 1e-9)))
        action = float(np.clip(self.force_to_action(u, v), -1.0, 1.0))
        u = action * float(
            self.vehicle.traction_force_limit(max(v, 1e-9))
            if action >= 0
            else self.vehicle.brake_force_limit(max(v, 1e-9))
        )
        decision = Decision(
            action=action,
            force=u,
            forces=np.array([u]),
            arrival=math.nan,
            feasible=False,
            seconds=time.perf_counter() - t0,
            rounds=0,
        )
        self.last = decision
        return decision

    def _loop(self, lp: ExactLP, judge: Any, min_time: bool = False) -> tuple[Any, int]:
        if min_time:
            rounds = 0
            for _ in range(200):
                rounds += 1
                sol = lp.solve()
                if sol.status != "optimal":
                    raise ValueError(f"minimum-time re-solve: status {sol.status!r}")
                new = violated_cuts(lp.data, sol, tol=1e-4)
                if not new:
                    break
                lp.add_exact_time_cuts(new)
            return _Loop(sol), rounds

        def fail(status: str) -> Exception:
            return ValueError(f"re-solve: status {status!r}")

        if lp.cells is not None:
            loop, _ = run_map_loop(
                lp, judge, tol=self.arrival_tol, max_rounds=200, on_infeasible=fail
            )
        else:
            loop = run_cut_loop(lp, judge, tol=self.arrival_tol, max_rounds=200, on_infeasible=fail)
        return loop, loop.rounds

    def _referee(self, k: int, e0: float, t_used: float) -> Any:
        step = self.stepper.step

        def arrival(sol: ExactSolution) -> float:
            E, total = e0, 0.0
            for j, u in enumerate(sol.u):
                try:
                    res = step(k + j, E, float(u))
                except IndexError:  # node one ulp below a map column edge (see exact.replay)
                    res = step(k + j, E, float(u) * (1.0 + 1e-12))
                if res.stalled:
                    return math.inf
                E, total = res.E1, total + res.dt
            return total

        return arrival

    def force_to_action(self, u: float, v: float) -> float:
        """The environment's action for force ``u`` [N] at interval-start speed ``v``."""
        veh = self.vehicle
        if u >= 0.0:
            return u / float(veh.traction_force_limit(max(v, 1e-9)))
        return u / float(veh.brake_force_limit(max(v, 1e-9)))

    def act(
        self, interval: int, speed: float, time_used: float, previous_force: float | None = None
    ) -> float:
        """The first action of :meth:`solve_from`."""
        return self.solve_from(interval, speed, time_used, previous_force).action

    def predict_from_info(
        self, info: dict[str, Any], previous_force: float | None = None
    ) -> np.ndarray:
        """Action ``(1,)`` float32 from the env's ``info`` (exact state).

        ``info["u"]`` is taken as the previous force except at the route start (interval 0,
        ``t = 0``), where the env counts no comfort unless a previous force was given
        (pass it as ``previous_force`` then).
        """
        k = int(info["interval"])
        v = math.sqrt(2.0 * float(info["E"])) if "E" in info else float(info["v"])
        t = float(info["t"])
        u_prev = previous_force
        if u_prev is None and not (k == 0 and t == 0.0):
            u_prev = float(info.get("u", 0.0))
        return np.array([self.act(k, v, t, u_prev)], dtype=np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3-style ``(actions, state)`` from ``LiMETIME-v0`` observations, shape (dim,) or
        (n_envs, dim): speed = obs[0]·v_max, time used = obs[1]·T, previous force = obs[3]·
        (u_max or F_brake), node = nearest node to obs[4]·L."""
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        rows = obs[None, :] if single else obs
        veh = self.vehicle
        out = []
        for row in rows:
            s = row[4] * self.route.length
            k = int(np.argmin(np.abs(self.route.positions - s)))
            k = min(k, self.route.n - 1)
            v = row[0] * veh.max_speed
            t = row[1] * self.route.trip_time
            frac = row[3]
            u_prev = frac * (veh.max_traction_force if frac >= 0 else veh.max_brake_force)
            if k == 0 and t == 0.0 and frac == 0.0:
                u_prev = None
            out.append([self.act(k, v, t, u_prev)])
        actions = np.asarray(out, dtype=np.float32)
        return (actions[0] if single else actions), state


@dataclass
class _Loop:
    solution: ExactSolution


def rollout(
    policy: ExpertPolicy,
    start: int = 0,
    speed: float | None = None,
    time_used: float = 0.0,
    previous_force: float | None = None,
) -> dict[str, Any]:
    """Drive the rest of the route in closed loop through the simulator (no env needed):
    re-solve at every node and apply the first force. Returns forces, arrival, energy."""
    route = policy.route
    E = 0.5 * (route.v_start if speed is None else speed) ** 2
    t, u_prev = time_used, previous_force
    forces, energy, seconds = [], 0.0, []
    for k in range(start, route.n):
        d = policy.solve_from(k, math.sqrt(2.0 * E), t, u_prev)
        res = policy.stepper.step(k, E, d.force)
        forces.append(d.force)
        seconds.append(d.seconds)
        energy += res.battery
        E, t, u_prev = res.E1, t + res.dt, d.force
    return {
        "forces": np.asarray(forces),
        "arrival": t,
        "battery_energy": energy,
        "solve_seconds": np.asarray(seconds),
    }
