"""Exact simulator throughput: control intervals simulated per second, in one process.

Run ``python benchmarks/bench_simulator.py [--rounds R]``. Prints one table: every row is the
best of R interleaved rounds (so that load from other processes biases all rows alike), with
CartPole-v1 steps/s through ``gym.make`` in the same run as the reference. Force profiles are
drawn fresh for every round (continuous random forces, so no cache of a repeated command helps).

Rows (with their targets):

* ``closed form, simulate()``: thesis vehicle, Table 9 map, thesis routes 1–6 — ≥ 100 000/s.
* ``closed form, IntervalStepper.step``: the same intervals through the environment's hot path.
* ``simulate_batch K=1024``: the numpy-vectorised closed form (if ``limetime_env.batch`` exists).
* ``numerical, simulate()``: the TTOBench VIRM6 train (``gpops-virm6``: Davis r1, traction and
  regen power limits) on thesis routes 1–6 — ≥ 20 000/s.
* ``numerical, IntervalStepper.step`` and ``numerical + Table 9 map``: the same, hot path only,
  and with map-cell splitting along the power envelope; ``uniform forces``: independent uniform
  forces in [u_min, u_max] per interval (more kinks and stalls, shorter trips).
* ``numerical accuracy``: the largest relative error in node time and kinetic energy against
  ``solve_ivp`` (DOP853, rtol 1e-13, time domain) over random intervals — ≤ 1e-8.
* ``minimum running time``: thesis route 2 (≤ 50 ms) and TTOBench ``00_var_speed_limit_100``
  (48.5 km, split into 100 m intervals, ≤ 0.5 s).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env.min_time import minimum_running_time
from limetime_env.simulator import IntervalStepper, simulate

CLOSED_TARGET = 100_000.0
"""Closed-form intervals per second through ``simulate()``."""

NUMERICAL_TARGET = 20_000.0
"""Numerical-path intervals per second through ``simulate()``."""

ACCURACY_TARGET = 1e-8
"""Largest relative error in node time and kinetic energy."""

MIN_TIME_TARGETS = {"thesis-2": 0.05, "ttobench 48.5 km": 0.5}
"""Seconds allowed for one minimum-running-time computation."""

PROFILES = 300
"""Force profiles per round and row (20 intervals each on the thesis routes)."""


def driving_profiles(k: int, n: int, vehicle: Vehicle, rng: np.random.Generator) -> np.ndarray:
    """K random trips [N]: 25 % of the intervals at 60–100 % traction, cruising at 0–15 %, the
    last 15 % braking at 10–40 % of the braking limit."""
    a, b = max(1, n // 4), n - max(1, (3 * n) // 20)
    u = np.empty((k, n))
    u[:, :a] = rng.uniform(0.6, 1.0, (k, a)) * vehicle.u_max
    u[:, a:b] = rng.uniform(0.0, 0.15, (k, b - a)) * vehicle.u_max
    u[:, b:] = rng.uniform(0.1, 0.4, (k, n - b)) * vehicle.u_min
    return u


def random_profiles(k: int, n: int, vehicle: Vehicle, rng: np.random.Generator) -> np.ndarray:
    """K trips of independent uniform forces in [u_min, u_max] [N] (many end in a stall)."""
    return rng.uniform(vehicle.u_min, vehicle.u_max, (k, n))


def work(
    vehicle: Vehicle, rng: np.random.Generator, profiles: Callable = driving_profiles
) -> list[tuple[Route, np.ndarray]]:
    """Thesis routes 1–6, :data:`PROFILES` fresh force profiles in all."""
    routes = [Route.preset(f"thesis-{k}") for k in range(1, 7)]
    per = PROFILES // len(routes)
    out = []
    for r in routes:
        out += [(r, u) for u in profiles(per, r.n, vehicle, rng)]
    return out


def rate_simulate(
    vehicle: Vehicle,
    emap: EfficiencyMap | None,
    rng: np.random.Generator,
    profiles: Callable = driving_profiles,
) -> float:
    """Intervals per second through ``simulate()`` (stepper construction included; a stalled
    trip counts the intervals up to its stall)."""
    jobs = work(vehicle, rng, profiles)
    count = 0
    start = time.perf_counter()
    for route, u in jobs:
        tr = simulate(u, route, vehicle, emap)
        count += tr.stall_interval + 1 if tr.stalled else route.n
    return count / (time.perf_counter() - start)


def rate_step(vehicle: Vehicle, emap: EfficiencyMap | None, rng: np.random.Generator) -> float:
    """Intervals per second through ``IntervalStepper.step`` (steppers built beforehand)."""
    jobs = work(vehicle, rng)
    steppers = {r.name: IntervalStepper(r, vehicle, emap) for r, _ in jobs}
    count = 0
    start = time.perf_counter()
    for route, u in jobs:
        step = steppers[route.name].step
        E = 0.5 * route.v_start**2
        for i, ui in enumerate(u.tolist()):
            res = step(i, E, ui)
            count += 1
            if res.stalled:
                break
            E = res.E1
    return count / (time.perf_counter() - start)


def rate_batch(rng: np.random.Generator) -> float | None:
    """Intervals per second through ``simulate_batch`` (K = 1024, thesis route 1)."""
    try:
        from limetime_env.batch import simulate_batch
    except ImportError:
        return None
    vehicle, route = Vehicle.preset("thesis"), Route.preset("thesis-1")
    u = driving_profiles(1024, route.n, vehicle, rng)
    start = time.perf_counter()
    simulate_batch(u, route, vehicle, EfficiencyMap.preset("thesis-table9"))
    return u.size / (time.perf_counter() - start)


def rate_cartpole(steps: int = 20_000) -> float:
    """CartPole-v1 steps per second through ``gym.make`` (random actions, resets included)."""
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 2, steps).tolist()
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def numerical_accuracy(samples: int = 150) -> float:
    """Largest relative error (time, energy) of the numerical path against solve_ivp."""
    from scipy.integrate import solve_ivp

    vehicle = Vehicle.preset("gpops-virm6")
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(samples):
        route = Route.preset(f"thesis-{int(rng.integers(1, 7))}")
        step = IntervalStepper(route, vehicle)
        i = int(rng.integers(route.n))
        v0 = float(rng.choice([0.0, rng.uniform(1.0, 44.0)]))
        u = float(rng.uniform(-1.0, 1.0)) * vehicle.u_max
        res = step.step(i, 0.5 * v0 * v0, u)
        c0, c1, c2, m_rho, ds = step.c0[i], step.c1, step.c2[i], step.m_rho, step.lengths[i]

        def rhs(
            t: float, y: list[float], u: float = u, c: tuple = (c0, c1, c2, m_rho)
        ) -> list[float]:
            c0, c1, c2, m_rho = c
            v = max(y[1], 0.0)  # applied force from the vehicle's envelope at speed v
            if u > 0:
                f = min(u, float(vehicle.traction_force_limit(v)))
            else:
                f = -min(-u, float(vehicle.brake_force_limit(v)))
            return [y[1], (f - c0 - c1 * y[1] - c2 * y[1] ** 2) / m_rho]

        def end(t: float, y: list[float], ds: float = ds) -> float:
            return y[0] - ds

        def stop(t: float, y: list[float]) -> float:
            return y[1]

        end.terminal = stop.terminal = True  # type: ignore[attr-defined]
        stop.direction = -1  # type: ignore[attr-defined]
        if res.stalled or (v0 == 0.0 and rhs(0.0, [0.0, 0.0])[1] <= 0.0):
            continue
        sol = solve_ivp(rhs, (0.0, 1e5), [0.0, v0], "DOP853", rtol=1e-13, atol=1e-12, events=[end])
        if not sol.t_events[0].size:
            continue
        t_ref, v_ref = sol.t_events[0][0], sol.y_events[0][0][1]
        E_ref = 0.5 * v_ref**2
        err_t = abs(res.dt - t_ref) / t_ref
        err_E = abs(res.E1 - E_ref) / max(E_ref, 0.5 * v0 * v0)
        worst = max(worst, err_t, err_E)
    return worst


def min_time_seconds() -> dict[str, float]:
    """Wall time of one minimum-running-time computation per case (best of 3)."""
    virm6 = Vehicle.preset("gpops-virm6")
    cases: dict[str, Callable[[], float]] = {
        "thesis-2": lambda: minimum_running_time(Route.preset("thesis-2"), virm6),
    }
    try:
        long = Route.from_ttobench("00_var_speed_limit_100").split(100.0)
        cases["ttobench 48.5 km"] = lambda: minimum_running_time(long, virm6)
    except (ImportError, ValueError):  # importer not available
        pass
    out = {}
    for name, fn in cases.items():
        best = math.inf
        for _ in range(3):
            start = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - start)
        out[name] = best
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds per row")
    args = parser.parse_args()
    thesis, virm6 = Vehicle.preset("thesis"), Vehicle.preset("gpops-virm6")
    table9 = EfficiencyMap.preset("thesis-table9")
    rows: dict[str, Callable[[np.random.Generator], float | None]] = {
        "CartPole-v1 (gym.make), steps/s": lambda rng: rate_cartpole(),
        "closed form, simulate()": lambda rng: rate_simulate(thesis, table9, rng),
        "closed form, IntervalStepper.step": lambda rng: rate_step(thesis, table9, rng),
        "simulate_batch K=1024 (closed form)": rate_batch,
        "numerical, simulate()": lambda rng: rate_simulate(virm6, None, rng),
        "numerical, IntervalStepper.step": lambda rng: rate_step(virm6, None, rng),
        "numerical + Table 9 map, simulate()": lambda rng: rate_simulate(virm6, table9, rng),
        "numerical, simulate(), uniform forces": lambda rng: rate_simulate(
            virm6, None, rng, random_profiles
        ),
    }
    targets = {"closed form, simulate()": CLOSED_TARGET, "numerical, simulate()": NUMERICAL_TARGET}
    best: dict[str, float | None] = {name: None for name in rows}
    rng = np.random.default_rng(0)
    for _ in range(args.rounds):
        for name, fn in rows.items():
            value = fn(rng)
            if value is not None and (best[name] is None or value > best[name]):
                best[name] = value
    ok = True
    line = "-" * 78
    print(f"{'row':<40} {'per second':>14} {'target':>12} {'result':>8}")
    print(line)
    for name, value in best.items():
        if value is None:
            print(f"{name:<40} {'(n/a)':>14}")
            continue
        target = targets.get(name)
        verdict = ""
        if target is not None:
            verdict = "PASS" if value >= target else "FAIL"
            ok &= value >= target
        tgt = f">= {target:,.0f}" if target else ""
        print(f"{name:<40} {value:>14,.0f} {tgt:>12} {verdict:>8}")
    print(line)
    acc = numerical_accuracy()
    ok &= acc <= ACCURACY_TARGET
    verdict = "PASS" if acc <= ACCURACY_TARGET else "FAIL"
    label = "numerical accuracy vs solve_ivp (max rel)"
    print(f"{label:<40} {acc:>14.2e} {'<= 1e-08':>12} {verdict:>8}")
    for name, seconds in min_time_seconds().items():
        limit = MIN_TIME_TARGETS[name]
        verdict = "PASS" if seconds <= limit else "FAIL"
        ok &= seconds <= limit
        label = f"minimum running time, {name} [ms]"
        print(f"{label:<40} {seconds * 1e3:>14.1f} {f'<= {limit * 1e3:.0f}':>12} {verdict:>8}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
