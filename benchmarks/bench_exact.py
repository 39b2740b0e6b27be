"""Benchmark of formulation "exact": solve time and exact arrival error per route.

Run ``python benchmarks/bench_exact.py`` (threads = 1). Rows: thesis routes 1–6 without a map
(target ≤ 1 s), with the Table 9 map (target ≤ 5 s; energy discrepancy ≤ 0.5 %), and the
TTOBench parity instance of SPEC §7 (target ≤ 5 s, ≤ 442.3 kWh, arrival within 0.5 s; GPOPS-II:
440.14 kWh in 6.99 s, the baseline printed beside it). Arrival error = simulator arrival −
deadline. The thesis routes 2–6 are RECONSTRUCTED (SPEC §6).

``python benchmarks/bench_exact.py --ttobench`` adds every shipped TTOBench track with both
TTOBench trains at 1.15 × the minimum running time (constant efficiencies, λ = 0).
``--repeat 3`` reports the best of three solves per row (for a machine with other load).
"""

from __future__ import annotations

import argparse
import math
import time
from functools import partial
from typing import Any

from expert.exact import solve_thesis_type
from expert.exact_general import solve_general_refined
from limetime_env import EfficiencyMap, Route, Vehicle
from limetime_env.constants import KWH, MJ
from limetime_env.thesis_data import TABLE13_S

GPOPS2_KWH, GPOPS2_S = 440.14, 6.99


def row(
    name: str, seconds: float, target: float, arrival_err: float, extra: str, ok: bool = True
) -> str:
    verdict = "PASS" if seconds <= target and abs(arrival_err) <= 0.05 and ok else "FAIL"
    return f"{name:<28} {seconds:>8.3f} {target:>7.1f} {arrival_err:>+9.4f}  {verdict:<5} {extra}"


def timed(solve: Any, repeat: int) -> tuple[Any, float]:
    """``(result, best wall time of repeat runs)`` of ``solve()`` [s]."""
    best, res = math.inf, None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        res = solve()
        best = min(best, time.perf_counter() - t0)
    return res, best


def main(repeat: int = 1) -> None:
    thesis = Vehicle.preset("thesis")
    emap = EfficiencyMap.preset("thesis-table9")
    print(f"{'instance':<28} {'solve s':>8} {'target':>7} {'arr err s':>9}  {'':<5} details")
    print("-" * 100)
    for k in range(1, 7):
        route = Route.preset(f"thesis-{k}")
        for m, target in ((None, 1.0), (emap, 5.0)):
            res, sec = timed(partial(solve_thesis_type, route, thesis, m, threads=1), repeat)
            err = res.trajectory.arrival_time - route.trip_time
            thesis_s = TABLE13_S[k][0 if m is None else 1]
            extra = (
                f"obj {res.solution.objective / MJ:8.2f} MJ, energy {res.energy / MJ:7.2f} MJ, "
                f"N={res.route.n}, discrepancy {100 * res.discrepancy:.2f} %, "
                f"thesis {thesis_s:g} s"
            )
            name = f"thesis-{k} {'no map' if m is None else 'table9'}"
            print(row(name, sec, target, err, extra, ok=res.discrepancy <= 0.005), flush=True)
    route = Route.from_ttobench("00_var_speed_limit_100", trip_time=1541, v_start=1, v_end=1)
    virm = Vehicle.preset("gpops-virm6")
    res, sec = timed(partial(solve_general_refined, route, virm, comfort=0.0, threads=1), repeat)
    kwh = res.energy / KWH
    err = res.trajectory.arrival_time - route.trip_time
    ref = res.notes["refinement"]
    fine = "/".join(f"{lv['fine_length_m']:g}" for lv in ref["levels"])
    extra = (
        f"{kwh:.3f} kWh (GPOPS-II {GPOPS2_KWH} kWh in {GPOPS2_S} s), N={ref['intervals']} "
        f"({ref['coarse_length_m']:g} m, regime changes {fine} m)"
    )
    print(row("parity gpops-virm6", sec, 5.0, err, extra, ok=kwh <= 442.3), flush=True)


def ttobench_sweep() -> None:
    """Every shipped TTOBench track × train, deadline 1.15 × minimum running time."""
    from limetime_env.min_time import minimum_running_time
    from limetime_env.ttobench import sources

    print()
    print(
        f"{'train':<22} {'track':<28} {'km':>6} {'t_min s':>8} {'T s':>8} {'N':>4} "
        f"{'kWh':>8} {'arr err s':>9} {'solve s':>8}"
    )
    for train in ("NL_Intercity_VIRM6", "CH_Stadler_FLIRT_TPF"):
        veh = Vehicle.preset(f"ttobench:{train}")
        for track in sources.list_shipped()["tracks"]:
            route = Route.from_ttobench(track)
            t_min = minimum_running_time(route, veh)
            route = route.with_trip_time(round(1.15 * t_min, 1))
            t0 = time.perf_counter()
            res = solve_general_refined(route, veh, comfort=0.0, threads=1)
            sec = time.perf_counter() - t0
            err = res.trajectory.arrival_time - route.trip_time
            print(
                f"{train:<22} {track:<28} {route.length / 1e3:>6.2f} {t_min:>8.1f} "
                f"{route.trip_time:>8.1f} {res.route.n:>4d} {res.energy / KWH:>8.2f} "
                f"{err:>+9.4f} {sec:>8.2f}",
                flush=True,
            )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ttobench", action="store_true", help="also sweep all TTOBench tracks")
    parser.add_argument("--repeat", type=int, default=1, help="best of this many solves per row")
    args = parser.parse_args()
    main(args.repeat)
    if args.ttobench:
        ttobench_sweep()
