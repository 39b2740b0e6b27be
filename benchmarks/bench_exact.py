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

from expert.formulations.exact.closed_form import solve_thesis_type
from expert.formulations.exact.discretisation import attach, solve_adaptive, solve_mesh
from expert.formulations.exact.general import solve_general_refined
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


def main(repeat: int = 1, parity_tol: float | None = None) -> None:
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
    res, sec = timed(partial(solve_mesh, route, virm, None, None, comfort=0.0, threads=1), repeat)
    print(parity_row("parity gpops-virm6", res, route, sec), flush=True)
    res, sec = timed(partial(solve_general_refined, route, virm, comfort=0.0, threads=1), repeat)
    estimate_notes = attach(res, virm, "regime changes 1000/200/50 m", [])
    print(parity_row("parity, regime refinement", estimate_notes, route, sec), flush=True)
    if parity_tol is not None:
        res, sec = timed(
            partial(solve_adaptive, route, virm, tol_pct=parity_tol, comfort=0.0, threads=1),
            repeat,
        )
        print(parity_row(f"parity, tol {parity_tol:g} %", res, route, sec), flush=True)


def parity_row(name: str, res: Any, route: Route, sec: float) -> str:
    """A row of the GPOPS-II parity instance (SPEC §7)."""
    kwh = res.energy / KWH
    err = res.trajectory.arrival_time - route.trip_time
    extra = (
        f"{kwh:.3f} kWh (GPOPS-II {GPOPS2_KWH} kWh in {GPOPS2_S} s), N={res.route.n}, "
        f"estimate {_cell(res.notes.get('discretisation_error_pct'), '.3f')} % "
        f"({res.notes['discretisation']['mesh']})"
    )
    return row(name, sec, 5.0, err, extra, ok=kwh <= 442.3)


MESHES: tuple[float | None, ...] = (None, 100.0, 50.0, 25.0)
"""The meshes of the TTOBench table: the default (``None``), then uniform lengths [m]."""


def _cell(value: Any, spec: str) -> str:
    """``value`` formatted, or ``—`` where it does not exist."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return format(value, spec)


def solve_plan(route: Route, vehicle: Vehicle, mesh: float | str | None, **options: Any) -> Any:
    """``(plan, validation, wall seconds)`` of formulation exact on ``mesh``."""
    import expert

    kw: dict[str, Any] = {"comfort": 0.0, "threads": 1, **options}
    if mesh is not None:
        kw["max_interval_length"] = mesh
    t0 = time.perf_counter()
    plan = expert.solve(route, vehicle, formulation="exact", **kw)
    seconds = time.perf_counter() - t0
    return plan, expert.validate(plan), seconds


def plan_row(label: str, route: Route, plan: Any, check: Any, seconds: float) -> dict[str, Any]:
    """The table's values of one solved plan."""
    exact = check.to_dict()
    arrival = exact.get("exact_arrival_s")
    return {
        "mesh": label,
        "kwh": plan.energy_J / KWH,
        "arrival_error_s": None if arrival is None else arrival - route.trip_time,
        "n": len(plan.forces),
        "estimate_pct": plan.extra.get("discretisation_error_pct"),
        "certified_gap_pct": plan.extra.get("certified_gap_pct", plan.certified_gap_pct),
        "seconds": seconds,
        "max_acc": exact.get("max_acceleration_mps2"),
        "max_dec": exact.get("max_deceleration_mps2"),
    }


def ttobench_sweep(
    tracks: list[str] | None = None,
    trains: list[str] | None = None,
    progress: Any = None,
) -> str:
    """Every shipped TTOBench track × train at 1.15 × the minimum running time (v0 = vN = 0,
    the track's own boundary speeds; λ = 0, constant efficiencies): the default mesh and
    uniform 100/50/25 m; the default's energy against the 25 m one; the journey case. Returns
    the markdown written by ``--out`` (also printed as it goes); ``progress(text)`` gets the
    tables so far after every instance."""
    from limetime_env.min_time import minimum_running_time
    from limetime_env.ttobench import sources

    shipped = sources.list_shipped()
    tracks = tracks or list(shipped["tracks"])
    trains = trains or list(shipped["trains"])
    head = (
        "| train | track | T s | mesh | kWh | arr err s | N | est % | cert gap % | solve s "
        "| max acc m/s² | max dec m/s² |"
    )
    lines = [head, "|" + "---|" * 12]
    summary = [
        "| train | track | default kWh | 25 m kWh | default vs 25 m % | default N | 25 m N "
        "| default s | 25 m s | time ~ N^p (100→25 m) |",
        "|" + "---|" * 10,
    ]
    journey = ["- (not run yet)"]
    print(head, flush=True)
    for train in trains:
        veh = Vehicle.preset(f"ttobench:{train}")
        for track in tracks:
            route = Route.from_ttobench(track)
            t_min = minimum_running_time(route, veh)
            route = route.with_trip_time(round(1.15 * t_min, 1))
            rows = {}
            for mesh in MESHES:
                label = "default" if mesh is None else f"{mesh:g} m"
                try:
                    plan, check, sec = solve_plan(route, veh, mesh)
                except ValueError as err:  # an infeasible instance is a row, not a crash
                    line = f"| {train} | {track} | {route.trip_time:.1f} | {label} | {err} |"
                    lines.append(line)
                    print(line, flush=True)
                    continue
                r = rows[label] = plan_row(label, route, plan, check, sec)
                line = (
                    f"| {train} | {track} | {route.trip_time:.1f} | {label} | {r['kwh']:.3f} "
                    f"| {_cell(r['arrival_error_s'], '+.3f')} | {r['n']} "
                    f"| {_cell(r['estimate_pct'], '.3f')} | {_cell(r['certified_gap_pct'], '.3f')} "
                    f"| {sec:.2f} | {_cell(r['max_acc'], '.3f')} | {_cell(r['max_dec'], '.3f')} |"
                )
                lines.append(line)
                print(line, flush=True)
            d, f, c = rows.get("default"), rows.get("25 m"), rows.get("100 m")
            if d and f:
                ratio = 100.0 * (d["kwh"] / f["kwh"] - 1.0)
                p = None
                if c and c["n"] != f["n"]:
                    p = math.log(f["seconds"] / c["seconds"]) / math.log(f["n"] / c["n"])
                summary.append(
                    f"| {train} | {track} | {d['kwh']:.3f} | {f['kwh']:.3f} | {ratio:+.3f} "
                    f"| {d['n']} | {f['n']} | {d['seconds']:.2f} | {f['seconds']:.2f} "
                    f"| {_cell(p, '.2f')} |"
                )
            if progress is not None:
                progress(render(summary, lines, journey, complete=False))
    journey = journey_rows(shipped)
    print("\n".join(journey), flush=True)
    text = render(summary, lines, journey, complete=True)
    print("\n".join(summary), flush=True)
    return text


def render(summary: list[str], lines: list[str], journey: list[str], complete: bool) -> str:
    """The markdown of the TTOBench tables."""
    return "\n".join(
        [
            "# Exact expert on shipped TTOBench instances",
            "",
            "Written by `python benchmarks/bench_exact.py --ttobench --out FILE`: every shipped",
            "track × train at 1.15 × the minimum running time, the track's boundary speeds,",
            "λ = 0, constant efficiencies, threads = 1. `default` is the adaptive mesh",
            "(`expert.formulations.exact.discretisation`), the others uniform intervals of at",
            "most that length.",
            "`est %` is the a-posteriori estimate of the distance to the converged energy;",
            "`cert gap %` the certified gap where the plan carries one; accelerations are the",
            "replay's extremes. Solve times are wall seconds on a shared machine.",
            *([] if complete else ["", "**Partial: the run has not finished.**"]),
            "",
            "## Default against the uniform 25 m mesh",
            "",
            *summary,
            "",
            "## Every mesh",
            "",
            *lines,
            "",
            "## Journey",
            "",
            *journey,
            "",
        ]
    )


JOURNEY_TIME_LIMIT = 120.0
"""Solver time limit of each journey solve [s]."""


def journey_rows(shipped: dict[str, Any]) -> list[str]:
    """The shipped journey with each train: stops and windows as the plan reports them, or
    why it is not planned (windows that cannot all be met are retried with soft windows)."""
    out = []
    for name in shipped.get("journeys", []):
        track = name.split("_Journey")[0]
        for train in shipped["trains"]:
            veh = Vehicle.preset(f"ttobench:{train}")
            try:
                route = Route.from_ttobench(track, name)
            except (TypeError, ValueError) as err:
                out.append(f"- {name}, {train}: not imported ({err})")
                continue
            mode, result = "hard", None
            for mode in ("hard", "soft"):
                try:
                    result = solve_plan(
                        route, veh, None, windows=mode, time_limit=JOURNEY_TIME_LIMIT
                    )
                    break
                except ValueError as err:
                    out.append(f"- {name}, {train}, windows {mode}: {err}")
            if result is None:
                continue
            plan, check, sec = result
            r = plan_row("default", route, plan, check, sec)
            exact = check.to_dict()
            out.append(
                f"- {name}, {train}, windows {mode}: {r['kwh']:.3f} kWh, N = {r['n']}, "
                f"est {_cell(r['estimate_pct'], '.3f')} %, arrival error "
                f"{_cell(r['arrival_error_s'], '+.3f')} s, {sec:.1f} s"
            )
            for stop in exact.get("stops") or []:
                out.append(
                    f"  - stop at {stop.get('position_m'):.0f} m: arrival "
                    f"{_cell(stop.get('arrival_s'), '.1f')} s, departure "
                    f"{_cell(stop.get('departure_s'), '.1f')} s"
                )
            for tp in exact.get("timing_points") or []:
                out.append(
                    f"  - timing point {tp.get('position_m'):.0f} m: "
                    f"{_cell(tp.get('time_s'), '.1f')} s in "
                    f"[{_cell(tp.get('earliest_s'), '.1f')}, {_cell(tp.get('latest_s'), '.1f')}],"
                    f" violation {_cell(tp.get('violation_s'), '.1f')} s"
                )
    return out or ["- no journey shipped"]


if __name__ == "__main__":
    from limetime_env.cliutil import (
        add_overwrite,
        atomic_write_text,
        output_file,
        positive_float,
        positive_int,
    )

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ttobench", action="store_true", help="also sweep all TTOBench tracks")
    parser.add_argument(
        "--only-ttobench", action="store_true", help="the TTOBench sweep without the other rows"
    )
    parser.add_argument("--tracks", default=None, help="comma list of tracks (default: all)")
    parser.add_argument("--trains", default=None, help="comma list of trains (default: both)")
    parser.add_argument("--out", default=None, help="write the TTOBench tables (markdown) here")
    add_overwrite(parser, "an existing --out file")
    parser.add_argument(
        "--repeat", type=positive_int, default=1, help="best of this many solves per row"
    )
    parser.add_argument(
        "--parity-tol",
        type=positive_float,
        default=None,
        help="also solve the parity instance adaptively to this estimate [%%]",
    )
    args = parser.parse_args()
    out = None
    if args.out is not None:
        out = output_file(args.out, option="--out", overwrite=args.overwrite)
    if not args.only_ttobench:
        main(args.repeat, args.parity_tol)
    if args.ttobench or args.only_ttobench:
        text = ttobench_sweep(
            None if args.tracks is None else args.tracks.split(","),
            None if args.trains is None else args.trains.split(","),
            progress=None if out is None else (lambda text: atomic_write_text(out, text)),
        )
        if out is not None:
            atomic_write_text(out, text)
            print(f"wrote {out}")
