"""``limetime solve`` and ``limetime reproduce``.

``limetime solve --route R --formulation F [--map M] [--vehicle V] [--deadline equal|max]
[--trip-time S] [--v0 V] [--v-end V] [--solver-time-limit S] [--json]`` solves one plan, replays
it under the exact dynamics and prints a table, or with ``--json`` one JSON object. Its keys are
stable (add new ones, never rename):

=========================  ==================================================================
key                        meaning
=========================  ==================================================================
``status``                 ``optimal`` (proven), ``time limit``, ``gap limit``, …
``optimal``                true only for a proven optimum (gap ≤ 1e-4)
``formulation``            formulation name
``route``, ``vehicle``     names; ``map`` the efficiency map name or null
``deadline``               ``equal`` or ``max``; ``trip_time_s`` the deadline [s]
``objective_MJ``           solver objective [MJ] (the thesis's "Final Energy")
``energy_MJ``              objective energy term [MJ]; ``energy_kind`` ``wheel`` or ``battery``
``comfort_MJ``             comfort term λ Σ|Δu| [MJ]
``comfort_lambda``         λ used [J/N]: ``--comfort``, else the vehicle's convention (500 for
                           the thesis vehicle, 0 for others: energy only)
``model_battery_MJ``       battery energy the model assigns to the plan [MJ]
``solve_s``                HiGHS run time [s]; ``build_s`` model building time [s]
``predicted_arrival_s``    arrival the PWA time model predicts [s]
``exact_arrival_s``        arrival under the exact dynamics [s] (null after a stall)
``exact_energy_MJ``        battery energy under the exact dynamics [MJ]
``on_time``                exact arrival meets the deadline; ``verdict`` the one-line account
``mip_gap``                relative MIP gap (null if unknown)
``n_variables``            MILP columns; ``n_binaries`` binary columns; ``n_constraints`` rows
``forces_N``               force per interval [N]
``speeds_mps``             model node speeds √(2E) [m/s]
``pwa_speeds_mps``         PWA node speeds [m/s]
``times_s``                model node times [s]
``exact_speeds_mps``       exact node speeds [m/s]
``exact_times_s``          exact node times [s]
``cells``                  map cell (row, col) per interval, or null
=========================  ==================================================================

``limetime reproduce --out DIR`` solves the thesis's case study (six routes, with and without
the Table 9 map), validates every plan under the exact dynamics and writes ``DIR/report.md``
with our Tables 11–13 beside the thesis's, the exact-time expert's table (``formulation exact``,
without and with the map; ``--skip-exact`` to leave it out) against the thesis-model plans
replayed exactly, plus ``DIR/route-<i>.png`` six-panel figures.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from collections.abc import Iterator
from typing import Any


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``solve`` and ``reproduce`` to the ``limetime`` parser."""
    import expert  # noqa: F401  (registers every formulation, including optional modules)
    from expert.problem import DEADLINES
    from expert.registry import FORMULATIONS

    p = subparsers.add_parser(
        "solve",
        help="solve an energy-optimal plan with a MILP formulation and replay it exactly",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--route", required=True, help="preset (thesis-1), JSON file or ttobench:<id>")
    p.add_argument("--formulation", default="literature", choices=sorted(FORMULATIONS))
    p.add_argument(
        "--map",
        default=None,
        help="efficiency map preset or CSV (default for map formulations: thesis-table9)",
    )
    p.add_argument("--vehicle", default="thesis", help="vehicle preset (default: thesis)")
    p.add_argument("--deadline", default="equal", choices=DEADLINES)
    p.add_argument("--trip-time", type=float, default=None, help="deadline [s] (default: route's)")
    p.add_argument("--v0", type=float, default=None, help="start speed [m/s]")
    p.add_argument("--v-end", type=float, default=None, help="end speed [m/s]")
    p.add_argument(
        "--comfort",
        type=float,
        default=None,
        help="comfort weight λ [J/N] (default: the vehicle's convention, 500 for the thesis "
        "vehicle as in the thesis, 0 = energy only for other vehicles such as gpops-virm6 "
        "and TTOBench trains)",
    )
    p.add_argument(
        "--pwa-regions",
        type=int,
        default=None,
        help="fit PWA tables with this many regions (default: thesis Tables 7/8)",
    )
    p.add_argument("--solver-time-limit", type=float, default=None, help="HiGHS limit [s]")
    p.add_argument("--mip-gap", type=float, default=None, help="relative MIP gap (1e-4)")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--seed", type=int, default=None, help="HiGHS random seed")
    p.add_argument("--log-file", default=None, help="write the HiGHS log here")
    p.add_argument("--save", default=None, help="write the plan as JSON to this path")
    p.add_argument("--write-lp", default=None, help="write the MILP as an LP file to this path")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_solve)

    r = subparsers.add_parser(
        "reproduce",
        help="reproduce the thesis's case study: Tables 11-13, exact replay, figures",
    )
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--routes", default="1,2,3,4,5,6", help="thesis routes, comma separated")
    r.add_argument(
        "--time-limit",
        type=float,
        default=60.0,
        help="HiGHS time limit per map solve [s] (default 60)",
    )
    r.add_argument(
        "--skip-literal",
        action="store_true",
        help="do not solve the (slow) limetime-literal formulation",
    )
    r.add_argument(
        "--skip-exact",
        action="store_true",
        help="do not solve the exact-time formulation (formulation exact, with and without map)",
    )
    r.add_argument("--no-figures", action="store_true")
    r.set_defaults(func=_reproduce)


def _solve(args: argparse.Namespace) -> int:
    from expert import FORMULATIONS, solve, validate

    emap = args.map
    if emap is None and FORMULATIONS[args.formulation].needs_map:
        emap = "thesis-table9"
    options: dict[str, Any] = {
        "deadline": args.deadline,
        "trip_time": args.trip_time,
        "v0": args.v0,
        "v_end": args.v_end,
        "pwa_regions": args.pwa_regions,
    }
    solver = {
        "time_limit": args.solver_time_limit,
        "mip_rel_gap": args.mip_gap,
        "threads": args.threads,
        "random_seed": args.seed,
        "log_file": args.log_file,
    }
    if args.comfort is not None:
        options["comfort"] = args.comfort
    options |= {k: v for k, v in solver.items() if v is not None}
    if args.write_lp:
        from expert import build

        with _stdout_to_stderr(True):
            built = build(args.route, args.vehicle, emap, formulation=args.formulation, **options)
            built.model.to_highs().writeModel(str(args.write_lp))
    with _stdout_to_stderr(args.json):  # HiGHS prints its banner on the C-level stdout
        plan = solve(args.route, args.vehicle, emap, formulation=args.formulation, **options)
        check = validate(plan)
    if args.save:
        plan.save(args.save)
    if args.json:
        print(json.dumps(solve_json(plan, check), allow_nan=False))
    else:
        print(plan.table())
        print()
        print(check.summary())
    return 0


@contextlib.contextmanager
def _stdout_to_stderr(active: bool) -> Iterator[None]:
    """Send file descriptor 1 to stderr while active, so ``--json`` keeps stdout clean."""
    if not active:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def solve_json(plan: Any, check: Any) -> dict[str, Any]:
    """The ``--json`` object (keys in the module docstring)."""

    def num(x: float | None) -> float | None:
        return None if x is None or not math.isfinite(x) else float(x)

    exact = check.to_dict()
    return {
        "status": plan.status,
        "optimal": plan.optimal,
        "formulation": plan.formulation,
        "route": plan.route_name,
        "vehicle": plan.vehicle_name,
        "map": plan.map_name,
        "deadline": plan.deadline,
        "trip_time_s": plan.trip_time,
        "objective_MJ": num(plan.objective_MJ),
        "energy_MJ": plan.energy_MJ,
        "energy_kind": plan.energy_kind,
        "comfort_MJ": plan.comfort_MJ,
        "comfort_lambda": plan.comfort_weight,
        "model_battery_MJ": plan.total_battery_energy / 1e6,
        "solve_s": plan.solve_time_s,
        "build_s": plan.build_time_s,
        "predicted_arrival_s": plan.predicted_arrival,
        "exact_arrival_s": exact["exact_arrival_s"],
        "exact_energy_MJ": exact["exact_energy_MJ"],
        "on_time": exact["on_time"],
        "verdict": exact["verdict"],
        "mip_gap": num(plan.mip_gap),
        "n_variables": plan.n_variables,
        "n_binaries": plan.n_binaries,
        "n_constraints": plan.n_constraints,
        "forces_N": plan.forces.tolist(),
        "speeds_mps": plan.model_speed.tolist(),
        "pwa_speeds_mps": plan.pwa_speed.tolist(),
        "times_s": plan.time.tolist(),
        "exact_speeds_mps": exact["exact_speeds_mps"],
        "exact_times_s": exact["exact_times_s"],
        "cells": None if plan.cell is None else plan.cell.tolist(),
    }


def _reproduce(args: argparse.Namespace) -> int:
    from expert.report import reproduce

    routes = [int(x) for x in args.routes.split(",") if x.strip()]
    path = reproduce(
        args.out,
        routes=routes,
        time_limit=args.time_limit,
        literal=not args.skip_literal,
        exact=not args.skip_exact,
        figures=not args.no_figures,
    )
    print(f"wrote {path}", file=sys.stderr)
    return 0
