"""``limetime solve`` and ``limetime reproduce``.

``limetime solve --route R --formulation F [--map M] [--vehicle V] [--deadline equal|max]
[--trip-time S] [--v0 V] [--v-end V] [--solver-time-limit S] [--json]`` solves one plan, replays
it under the exact dynamics and prints a table, or with ``--json`` one JSON object (always valid
JSON: a number that does not exist is ``null``, never NaN). ``--save``, ``--log-file`` and
``--write-lp`` are checked before solving and never replace a file without ``--overwrite``.
Its keys are stable (add new ones, never rename):

=========================  ==================================================================
key                        meaning
=========================  ==================================================================
``status``                 ``optimal`` (proven), ``time limit``, ``gap limit``, …; ``stalled``
                           when the plan never arrives under the exact dynamics
``optimal``                true only for a proven optimum (gap ≤ 1e-4) that arrives
``solver_status``          the solver's status for its model (``status`` before the replay)
``trip_status``            exact replay: ``on time``, ``late``, ``early`` or ``stalled``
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
``exact_energy_MJ``        battery energy under the exact dynamics [MJ] (null after a stall)
``on_time``                exact arrival meets the deadline; ``verdict`` the one-line account
``arrival_tol_s``          on-time tolerance [s] (:data:`expert.validate.ARRIVAL_TOL`)
``mip_gap``                relative MIP gap (null if unknown)
``lower_bound_MJ``         formulation exact: a lower bound of the true problem's objective
                           over plans with one force per interval
                           (:mod:`expert.formulations.exact.certify`), else null;
                           ``certified_gap_pct`` (replayed objective − bound) / bound [%].
                           ``status`` is ``optimal`` only when that gap is within the MIP gap
                           tolerance, else ``feasible (certified gap x %)``
``n_variables``            MILP columns; ``n_binaries`` binary columns; ``n_constraints`` rows
``forces_N``               force per interval [N]
``speeds_mps``             model node speeds √(2E) [m/s]
``pwa_speeds_mps``         PWA node speeds [m/s]
``times_s``                model node times [s]
``exact_speeds_mps``       exact node speeds [m/s]
``exact_times_s``          exact node times [s]
``cells``                  map cell (row, col) per interval, or null
``n_intervals``            control intervals of the plan (after any refinement);
                           ``discretisation_error_pct`` the estimated distance of its energy
                           to the converged one [%]
                           (:mod:`expert.formulations.exact.discretisation`; null where not
                           estimated)
``stops``                  the replay at each stop: ``position_m``, ``arrival_s``,
                           ``departure_s``, ``dwell_s``, ``stopped``, the windows and
                           ``arrival_violation_s``/``departure_violation_s`` (the simulator's)
``timing_points``          the replay at each timing point: ``position_m``, ``time_s``,
                           ``earliest_s``, ``latest_s``, ``violation_s``, speed and its window
``max_acceleration_mps2``  largest dv/dt of the replay, anywhere [m/s²];
                           ``max_deceleration_mps2`` the largest −dv/dt
``acceleration_violation`` the replay exceeds a limit of the vehicle;
                           ``acceleration_violations`` where (interval, position, value, limit)
``train_length_m``         the train length whose limits the replay checked, or null
``windows``                formulation exact on a journey: ``hard`` or ``soft``, else null;
                           ``window_penalty_MJ`` the soft windows' objective term
=========================  ==================================================================

``limetime reproduce --out DIR`` solves the thesis's case study (six routes, with and without
the Table 9 map), validates every plan under the exact dynamics and writes ``DIR/report.md``
with our Tables 11–13 beside the thesis's, the exact-time expert's table (``formulation exact``,
without and with the map; ``--skip-exact`` to leave it out) against the thesis-model plans
replayed exactly, plus ``DIR/route-<i>.png`` six-panel figures. Each finished plan is kept in
``DIR/plans/`` at once; rerunning into the folder of an interrupted run continues it
(:func:`expert.report.reproduce`); any other non-empty folder needs ``--overwrite``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from limetime_env.cliutil import (
    EXIT_INTERRUPTED,
    UsageError,
    add_overwrite,
    atomic_path,
    nonnegative_float,
    nonnegative_int,
    output_file,
    positive_float,
    positive_int,
    show,
)

MAX_SEED = 2**31 - 1
"""Largest HiGHS ``random_seed``."""

LP_SUFFIXES = (".lp", ".mps")
"""File extensions ``--write-lp`` accepts (HiGHS chooses the format by the extension)."""


def seed(text: str) -> int:
    """Argument type of ``--seed``: an integer in ``[0, MAX_SEED]`` (HiGHS ``random_seed``)."""
    value = nonnegative_int(text)
    if value > MAX_SEED:
        raise argparse.ArgumentTypeError(
            f"must be an integer in [0, {MAX_SEED}] (HiGHS random_seed), got {text!r}"
        )
    return value


def thesis_routes(text: str) -> list[int]:
    """Argument type of ``reproduce --routes``: a comma list of thesis route numbers, each
    once, in the order given (``"1,3"`` → ``[1, 3]``)."""
    from limetime_env import thesis_data as td

    valid = sorted(td.ROUTE_TABLE)
    what = f"a comma-separated list of thesis routes {valid[0]}-{valid[-1]}, e.g. 1,2,3"
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            number = int(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if number not in valid:
            raise argparse.ArgumentTypeError(f"must be {what}, got route {number} in {text!r}")
        if number not in out:
            out.append(number)
    if not out:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return out


def interval_length(text: str) -> float | str:
    """Argument type of ``--max-interval-length``: a positive length [m], ``adaptive`` or
    ``route`` (:func:`expert.formulations.exact.discretisation.resolve_mesh`)."""
    from expert.formulations.exact.discretisation import MESH_WORDS

    if text in MESH_WORDS:
        return text
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"must be a positive length in metres, {' or '.join(MESH_WORDS)}, got {text!r}"
        ) from None


def mesh_route(args: argparse.Namespace) -> Any:
    """``--route`` as :func:`expert.solve` takes it, with ``--max-interval-length`` applied:
    the option of a formulation that takes one (``exact``: then ``options`` carries it, see
    :func:`_solve`), else the route cut into equal intervals of at most M metres; the words
    need formulation ``exact``.

    Raises:
        UsageError: ``adaptive`` or ``route`` with a formulation without that option.
    """
    from expert.registry import FORMULATIONS
    from limetime_env import resolve_route

    mesh = args.max_interval_length
    if mesh is None or "max_interval_length" in FORMULATIONS[args.formulation].options:
        return args.route
    if isinstance(mesh, str):
        raise UsageError(
            f"--max-interval-length {mesh}: formulation {args.formulation!r} solves on the "
            "route's intervals as given; give a length in metres, or use --formulation exact"
        )
    return resolve_route(args.route).split(mesh)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``solve`` and ``reproduce`` to the ``limetime`` parser."""
    p = subparsers.add_parser(
        "solve",
        help="solve an energy-optimal plan with a MILP formulation and replay it exactly",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--route", required=True, help="preset (thesis-1), JSON file or ttobench:<id>")
    add_solve_options(p)
    p.add_argument(
        "--max-interval-length",
        type=interval_length,
        default=None,
        metavar="M|adaptive|route",
        help="control intervals: cut every segment into equal intervals of at most M metres; "
        "'adaptive' (formulation exact: refine until the estimated discretisation error is "
        "<= 0.2 %%, the default for Davis/power-limited vehicles) or 'route' (the route's own "
        "intervals, the default otherwise)",
    )
    p.add_argument("--log-file", default=None, help="write the HiGHS log to this file")
    p.add_argument("--save", default=None, help="write the plan as JSON to this file")
    p.add_argument(
        "--write-lp",
        default=None,
        help="write the MILP to this file before solving (.lp or .mps: HiGHS's format by "
        "extension)",
    )
    add_overwrite(p, "existing --save, --log-file and --write-lp files")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_solve, heartbeat=True)  # a long solve prints a line every 10 s

    r = subparsers.add_parser(
        "reproduce",
        help="reproduce the thesis's case study: Tables 11-13, exact replay, figures",
        description="Solve, validate and write up the thesis's case study. Finished plans are "
        "kept in OUT/plans as they finish; rerunning into the folder of an interrupted run "
        "continues it.",
    )
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument(
        "--routes",
        type=thesis_routes,
        default=[1, 2, 3, 4, 5, 6],
        help="thesis routes 1-6, comma separated (default: all)",
    )
    r.add_argument(
        "--time-limit",
        type=positive_float,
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
    add_overwrite(r, "the files of a --out folder that holds anything but an unfinished run")
    r.set_defaults(func=_reproduce)


# ----------------------------------------------------------------------------- solve
def add_solve_options(parser: argparse.ArgumentParser, seed_option: str = "--seed") -> None:
    """The options of one solve, as ``limetime solve`` and ``limetime batch solve`` take them:
    ``--formulation``, ``--map``, ``--vehicle``, ``--deadline``, ``--trip-time``, ``--v0``,
    ``--v-end``, ``--comfort``, ``--pwa-regions``, ``--solver-time-limit``, ``--mip-gap``,
    ``--threads`` and the HiGHS seed, named ``seed_option`` (``batch solve``'s ``--seed`` is
    the seed of its routes) and read back as ``args.solver_seed``; :func:`solve_options`
    turns them into the arguments of :func:`expert.solve`."""
    from expert.problem import DEADLINES
    from expert.registry import FORMULATIONS

    parser.add_argument("--formulation", default="literature", choices=sorted(FORMULATIONS))
    parser.add_argument(
        "--map",
        default=None,
        help="efficiency map preset or CSV (default for map formulations: thesis-table9)",
    )
    parser.add_argument("--vehicle", default="thesis", help="vehicle preset (default: thesis)")
    parser.add_argument("--deadline", default="equal", choices=DEADLINES)
    parser.add_argument(
        "--trip-time", type=positive_float, default=None, help="deadline [s] (default: route's)"
    )
    parser.add_argument("--v0", type=nonnegative_float, default=None, help="start speed [m/s]")
    parser.add_argument("--v-end", type=nonnegative_float, default=None, help="end speed [m/s]")
    parser.add_argument(
        "--comfort",
        type=nonnegative_float,
        default=None,
        help="comfort weight λ [J/N] (default: the vehicle's convention, 500 for the thesis "
        "vehicle as in the thesis, 0 = energy only for other vehicles such as gpops-virm6 "
        "and TTOBench trains)",
    )
    parser.add_argument(
        "--pwa-regions",
        type=positive_int,
        default=None,
        help="fit PWA tables with this many regions (default: thesis Tables 7/8)",
    )
    parser.add_argument(
        "--solver-time-limit", type=positive_float, default=None, help="HiGHS limit [s]"
    )
    parser.add_argument(
        "--mip-gap", type=nonnegative_float, default=None, help="relative MIP gap (1e-4)"
    )
    parser.add_argument("--threads", type=positive_int, default=None, help="HiGHS threads")
    parser.add_argument(
        "--windows",
        default=None,
        choices=("hard", "soft"),
        help="formulation exact: a journey's stops and time windows as constraints (hard, the "
        "default: refused with the conflicting windows named when they cannot all be met) or "
        "penalised per second outside (soft, see --window-weight)",
    )
    parser.add_argument(
        "--window-weight",
        type=positive_float,
        default=None,
        help="formulation exact, --windows soft: price of a second outside a window [MJ/s] "
        "(default 10)",
    )
    parser.add_argument(
        "--discretisation-tol",
        type=positive_float,
        default=None,
        metavar="PCT",
        help="formulation exact, adaptive intervals: refine until the estimated distance to "
        "the converged energy is at most PCT %% (default 0.2)",
    )
    parser.add_argument(
        "--no-acceleration-limits",
        dest="acceleration_limits",
        action="store_false",
        default=None,
        help="formulation exact: ignore the vehicle's max acceleration/deceleration (on by "
        "default when it has them)",
    )
    parser.add_argument(
        "--no-train-length",
        dest="train_length",
        action="store_false",
        default=None,
        help="formulation exact: use the route's own speed limits, not those a train of the "
        "vehicle's length must keep until its tail has passed (on by default when it has one)",
    )
    parser.add_argument(
        seed_option,
        dest="solver_seed",
        metavar="SEED",
        type=seed,
        default=None,
        help=f"HiGHS random seed (0-{MAX_SEED})",
    )


def solve_options(args: argparse.Namespace) -> tuple[str | None, dict[str, Any]]:
    """The efficiency map and the keyword arguments of :func:`expert.solve` that the options
    of :func:`add_solve_options` give: the map is ``--map``, or ``thesis-table9`` for a
    formulation that needs one; the arguments hold the deadline, trip time, speeds and PWA
    regions, ``comfort`` when given and each HiGHS option that is given."""
    from expert import FORMULATIONS

    efficiency_map = args.map
    if efficiency_map is None and FORMULATIONS[args.formulation].needs_map:
        efficiency_map = "thesis-table9"
    options: dict[str, Any] = {
        "deadline": args.deadline,
        "trip_time": args.trip_time,
        "v0": args.v0,
        "v_end": args.v_end,
        "pwa_regions": args.pwa_regions,
    }
    if args.comfort is not None:
        options["comfort"] = args.comfort
    for name in (
        "windows",
        "window_weight",
        "discretisation_tol",
        "acceleration_limits",
        "train_length",
    ):
        if getattr(args, name, None) is not None:
            options[name] = getattr(args, name)
    solver = {
        "time_limit": args.solver_time_limit,
        "mip_rel_gap": args.mip_gap,
        "threads": args.threads,
        "random_seed": args.solver_seed,
    }
    options |= {k: v for k, v in solver.items() if v is not None}
    return efficiency_map, options


def _check_outputs(args: argparse.Namespace) -> dict[str, Path]:
    """The output files of ``solve`` by option, checked before any work: folder exists and
    is writable, not a folder, not an existing file unless ``--overwrite``, all different."""
    given = {"--save": args.save, "--log-file": args.log_file, "--write-lp": args.write_lp}
    paths = {
        opt: output_file(path, option=opt, overwrite=args.overwrite)
        for opt, path in given.items()
        if path is not None
    }
    lp = paths.get("--write-lp")
    if lp is not None and lp.suffix.lower() not in LP_SUFFIXES:
        raise UsageError(
            f"--write-lp {args.write_lp}: HiGHS chooses the format by the extension; use "
            f"{' or '.join(LP_SUFFIXES)}, got {show(lp.suffix or '(none)')}"
        )
    seen: dict[Path, str] = {}
    for opt, path in paths.items():
        key = path.resolve()
        if key in seen:
            raise UsageError(f"{seen[key]} and {opt} name the same file {path}; give two names")
        seen[key] = opt
    return paths


def _solve(args: argparse.Namespace) -> int:
    from expert import solve, validate
    from limetime_env._validate import json_ready

    outputs = _check_outputs(args)
    emap, options = solve_options(args)
    route = mesh_route(args)
    if args.max_interval_length is not None and route is args.route:
        options["max_interval_length"] = args.max_interval_length
    if "--write-lp" in outputs:
        write_lp(outputs["--write-lp"], route, args.vehicle, emap, args.formulation, options)
    with (
        _stdout_to_stderr(args.json),  # HiGHS prints its banner on the C-level stdout
        _staged_log(outputs.get("--log-file")) as log,
    ):
        if log is not None:
            options["log_file"] = str(log)
        plan = solve(route, args.vehicle, emap, formulation=args.formulation, **options)
        check = validate(plan)
    if "--save" in outputs:
        with atomic_path(outputs["--save"]) as tmp:
            plan.save(tmp)
    if args.json:
        print(json.dumps(json_ready(solve_json(plan, check)), allow_nan=False))
    else:
        print(plan.table())
        print()
        print(check.summary())
    return 0


def write_lp(
    path: Path,
    route: Any,
    vehicle: str,
    efficiency_map: str | None,
    formulation: str,
    options: dict[str, Any],
) -> Path:
    """Build ``formulation`` and write its MILP to ``path`` (format by extension), atomically.

    Raises:
        UsageError: The formulation builds no writable MILP, or HiGHS did not write the file.
    """
    import highspy

    from expert import FORMULATIONS, build

    with _stdout_to_stderr(True):
        try:
            built = build(route, vehicle, efficiency_map, formulation=formulation, **options)
        except NotImplementedError:
            built = None
    to_highs = getattr(getattr(built, "model", None), "to_highs", None)
    if to_highs is None:
        raise UsageError(
            f"--write-lp: formulation {formulation!r} does not build a MILP that can be written "
            "as an LP file; leave out --write-lp or use literature, limetime or limetime-literal"
        )
    with _stdout_to_stderr(True), atomic_path(path) as tmp:  # HiGHS says "Writing the model …"
        status = to_highs().writeModel(str(tmp))
        if status == highspy.HighsStatus.kError or tmp.stat().st_size == 0:
            name = str(status).rsplit(".", 1)[-1]
            raise UsageError(f"--write-lp {path}: HiGHS did not write the model (status {name})")
    if not path.is_file() or path.stat().st_size == 0:
        raise UsageError(f"--write-lp {path}: no file was written")
    if FORMULATIONS[formulation].solve is not None:
        print(
            f"limetime solve: note: --write-lp {path} holds the {formulation} model before its "
            "own solve loop adds rows (e.g. cuts); the model finally solved has more",
            file=sys.stderr,
        )
    return path


@contextlib.contextmanager
def _staged_log(path: Path | None) -> Iterator[Path | None]:
    """A temporary file next to ``path`` for HiGHS to log into; moved to ``path`` when the
    block ends, also when the solve fails (the log says why), unless nothing was logged or
    the user interrupted it."""
    if path is None:
        yield None
        return
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    keep = False
    try:
        yield tmp
        keep = True
    except Exception:
        keep = True
        raise
    finally:
        if keep and tmp.exists() and tmp.stat().st_size > 0:
            os.replace(tmp, path)
        else:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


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
    """The ``--json`` object (keys in the module docstring); pass it through
    :func:`expert.validate.json_ready` before ``json.dumps(..., allow_nan=False)``."""
    from expert.validate import ARRIVAL_TOL

    exact = check.to_dict()
    return {
        "status": "stalled" if check.failed else plan.status,
        "optimal": bool(plan.optimal and not check.failed),
        "solver_status": plan.status,
        "trip_status": exact["trip_status"],
        "formulation": plan.formulation,
        "route": plan.route_name,
        "vehicle": plan.vehicle_name,
        "map": plan.map_name,
        "deadline": plan.deadline,
        "trip_time_s": plan.trip_time,
        "objective_MJ": plan.objective_MJ,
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
        "arrival_tol_s": ARRIVAL_TOL,
        "verdict": exact["verdict"],
        "mip_gap": plan.mip_gap,
        "lower_bound_MJ": plan.lower_bound_MJ,
        "certified_gap_pct": plan.certified_gap_pct,
        "n_variables": plan.n_variables,
        "n_binaries": plan.n_binaries,
        "n_constraints": plan.n_constraints,
        "forces_N": plan.forces,
        "speeds_mps": plan.model_speed,
        "pwa_speeds_mps": plan.pwa_speed,
        "times_s": plan.time,
        "exact_speeds_mps": exact["exact_speeds_mps"],
        "exact_times_s": exact["exact_times_s"],
        "cells": plan.cell,
        "n_intervals": len(plan.forces),
        "discretisation_error_pct": plan.extra.get("discretisation_error_pct"),
        "stops": exact["stops"],
        "timing_points": exact["timing_points"],
        "max_acceleration_mps2": exact["max_acceleration_mps2"],
        "max_deceleration_mps2": exact["max_deceleration_mps2"],
        "acceleration_violation": exact["acceleration_violation"],
        "acceleration_violations": exact["acceleration_violations"],
        "train_length_m": exact["train_length_m"],
        "windows": plan.extra.get("windows"),
        "window_penalty_MJ": plan.extra.get("window_penalty_MJ"),
    }


# ----------------------------------------------------------------------------- reproduce
def _reproduce(args: argparse.Namespace) -> int:
    from expert.report import check_out, reproduce

    check_out(args.out, overwrite=args.overwrite, option="--out")
    try:
        path = reproduce(
            args.out,
            routes=args.routes,
            time_limit=args.time_limit,
            literal=not args.skip_literal,
            exact=not args.skip_exact,
            figures=not args.no_figures,
            overwrite=args.overwrite,
        )
    except KeyboardInterrupt:
        print(
            f"limetime reproduce: interrupted; the plans finished so far are kept in "
            f"{args.out}/plans: rerun with the same --out (without --overwrite) to continue",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(f"wrote {path}", file=sys.stderr)
    return 0
