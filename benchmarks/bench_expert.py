"""Benchmark of the MILP experts on the six thesis routes, beside the thesis's Table 13.

Run: ``python benchmarks/bench_expert.py [--repeat 3] [--routes 1,2,3] [--skip-literal]``.

Each cell is the wall time of one ``expert.solve(...)`` call (build, warm start, HiGHS, plan
assembly) with ``threads=1`` and the default relative MIP gap 1e-4, the best of ``--repeat``
runs, as ``wall/cpu`` seconds (CPU time of this process: HiGHS runs single-threaded
in it, so the CPU time is what the solve costs even when other jobs share the cores). Targets
(:data:`TARGETS`): ``literature`` ≤ 0.5 s and ``limetime``
(compact, with the Table 9 map) ≤ 2 s to proven optimality on every route; ``limetime-literal``
is reported as measured. ``literature*`` is the thesis's model exactly as written
(``valid_cuts=False``), for comparison with our default (valid inequalities added). The thesis's
times are MATLAB R2020b intlinprog on a 3.6 GHz 6-core PC.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import highspy

from expert import solve
from limetime_env.thesis_data import TABLE13_S

TARGETS = {"literature": 0.5, "limetime": 2.0}
"""Solve-time targets per formulation [s]."""

MAP = "thesis-table9"


def timed(route: str, formulation: str, repeat: int, **kw) -> tuple[float, float, object]:
    """Best wall and CPU time of ``repeat`` solves [s], and the last plan."""
    wall, cpu, plan = float("inf"), float("inf"), None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        plan = solve(route, formulation=formulation, threads=1, **kw)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu, plan


def cell(times: tuple[float, float, object], target: float | None) -> str:
    """``wall/cpu`` and a verdict: PASS (wall ≤ target), PASS(cpu) (only the CPU time is:
    other processes slowed the wall time), FAIL; NOT OPTIMAL when the solve was not proven
    optimal."""
    wall, cpu, plan = times
    text = f"{wall:6.3f}/{cpu:6.3f}"
    if not plan.optimal:
        return f"{text} NOT OPTIMAL ({plan.status})"
    if target is None:
        return text
    verdict = "PASS" if wall <= target else ("PASS(cpu)" if cpu <= target else "FAIL")
    return f"{text} {verdict}"


def main() -> int:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per cell, best taken")
    ap.add_argument("--routes", default="1,2,3,4,5,6")
    ap.add_argument("--skip-literal", action="store_true")
    ap.add_argument("--literal-time-limit", type=float, default=300.0)
    args = ap.parse_args()
    routes = [int(r) for r in args.routes.split(",")]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"HiGHS {highspy.Highs().version()}, threads=1, {os.cpu_count()} CPUs, "
        f"{platform.processor() or platform.machine()}, load average {load:.2f}"
    )
    head = (
        f"{'route':>5} | {'literature wall/cpu [s]':>27} | {'literature* [s]':>15} | "
        f"{'limetime wall/cpu [s]':>27} | {'literal [s]':>15} | {'thesis no-eff':>13} | "
        f"{'thesis with-eff':>15}"
    )
    print(head)
    print("-" * len(head))
    fails = 0
    for r in routes:
        name = f"thesis-{r}"
        lit = timed(name, "literature", args.repeat)
        raw = timed(name, "literature", 1, valid_cuts=False)
        com = timed(name, "limetime", args.repeat, efficiency_map=MAP)
        literal = "skipped"
        if not args.skip_literal:
            ltr = timed(
                name, "limetime-literal", 1, efficiency_map=MAP, time_limit=args.literal_time_limit
            )
            literal = cell(ltr, None)
        c_lit, c_com = cell(lit, TARGETS["literature"]), cell(com, TARGETS["limetime"])
        fails += ("PASS" not in c_lit) + ("PASS" not in c_com)
        thesis = TABLE13_S[r]
        print(
            f"{r:>5} | {c_lit:>27} | {cell(raw, None):>15} | {c_com:>27} | "
            f"{literal:>15} | {thesis[0]:>13.2f} | {thesis[1]:>15.2f}"
        )
    print("-" * len(head))
    print(
        f"targets: literature <= {TARGETS['literature']} s, limetime <= {TARGETS['limetime']} s "
        f"(gap <= 1e-4) on every route: {'ALL PASS' if fails == 0 else f'{fails} FAIL'}"
    )
    print("literature* = the thesis's rows exactly as written (valid_cuts=False)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
