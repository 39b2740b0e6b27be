"""``limetime simulate`` and ``limetime routes``.

``limetime simulate`` replays a force profile through the exact simulator and prints the
per-interval table (or JSON). Force profiles:

* ``--forces 4e5,4e5,...`` — one value per control interval [N];
* ``--profile NAME`` — a built-in profile: ``accelerate-cruise-brake`` (default: full traction
  until a cruise speed, hold it, full braking to stop at the end — the classic regimes) or
  ``flat-out`` (full traction, then full braking).

Real lines (``docs/real-lines.md``): on a route with stops the profiles brake to rest at every
stop and stand for the dwell, and the output reports each stop (arrival, departure, dwell,
window violations) and timing point (time, speed, violations), the largest acceleration and
deceleration against the vehicle's limits, and which windows no driver could meet
(:func:`limetime_env.windows.check_windows`). For a vehicle with a length the overspeed check
keeps each limit until the train's tail has passed (``--no-train-length`` switches it off).

A trip that stalls is reported as failed (``failed (stalled at 1757.9 m …)``; in JSON
``"status": "stalled"`` and ``null`` arrival and energies), never with a zero energy or time.
Routes of more than :data:`MAX_INTERVALS` control intervals are refused before any work;
from :data:`PROGRESS_FROM` intervals on, progress bars go to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from limetime_env.cliutil import UsageError, positive_float, show

PROFILES = ("accelerate-cruise-brake", "flat-out")

MAX_INTERVALS = 200_000
"""Most control intervals ``limetime simulate`` accepts: above it the command refuses with the
size and a hint instead of working for minutes (profile search, simulation and table are
linear in the count)."""

PROGRESS_FROM = 20_000
"""Routes with at least this many control intervals show progress bars on stderr."""

ROUTE_HELP = "a preset name, ttobench:<track id or path>, or a route .json file"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` and ``routes`` sub-commands."""
    p = sub.add_parser("simulate", help="replay a force profile through the exact dynamics")
    p.add_argument("--route", default="thesis-1", help=ROUTE_HELP)
    p.add_argument("--vehicle", default="thesis", help="preset name or ttobench:<train id>")
    p.add_argument(
        "--map", default="thesis-table9", help="efficiency map preset or CSV path, or 'none'"
    )
    p.add_argument("--forces", help="comma-separated force per interval [N]")
    p.add_argument(
        "--profile", choices=PROFILES, help="built-in profile (default accelerate-cruise-brake)"
    )
    p.add_argument(
        "--cruise-speed",
        type=positive_float,
        help="[m/s] for the profile; default: the lowest cruise speed that meets the deadline",
    )
    p.add_argument(
        "--max-interval",
        type=positive_float,
        help=f"split into intervals of at most [m] (at most {MAX_INTERVALS} intervals in all)",
    )
    p.add_argument(
        "--no-train-length",
        action="store_true",
        help="check the speed limits at the train's head only (default for a vehicle with a "
        "length: each limit holds until the tail has passed)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_simulate)

    r = sub.add_parser("routes", help="list the route, vehicle and map presets with their data")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=_routes)


# ----------------------------------------------------------------------------- checks
def _check_profile_options(args: argparse.Namespace) -> None:
    """Options that contradict each other, before anything is loaded."""
    if args.forces is not None and (args.profile is not None or args.cruise_speed is not None):
        raise UsageError("--forces cannot be combined with --profile or --cruise-speed")
    if args.cruise_speed is not None and args.profile == "flat-out":
        raise UsageError(
            "--cruise-speed applies to --profile accelerate-cruise-brake, not flat-out"
        )


def _option_error(option: str, value: str, err: Exception) -> UsageError:
    """``err`` prefixed with the option (and its value, unless the message names it)."""
    message = str(err)
    where = option if value in message else f"{option} {value}"
    return UsageError(f"{where}: {message}")


def _resolve(args: argparse.Namespace):
    """Route (split), vehicle and map from the options; sizes checked before splitting."""
    from limetime_env import EfficiencyMap, Vehicle, resolve_route

    try:
        route = resolve_route(args.route)
    except ValueError as err:
        raise _option_error("--route", args.route, err) from None
    try:
        vehicle = Vehicle.preset(args.vehicle)
    except ValueError as err:
        raise _option_error("--vehicle", args.vehicle, err) from None
    try:
        emap = None if args.map.lower() == "none" else EfficiencyMap.load(args.map)
    except ValueError as err:
        raise _option_error("--map", args.map, err) from None
    n = route.n
    if args.max_interval is not None:
        n = sum(max(1, math.ceil(length / args.max_interval - 1e-9)) for length in route.lengths)
    if n > MAX_INTERVALS:
        hint = (
            "use a larger --max-interval"
            if args.max_interval is not None
            else "merge segments or simulate it from Python (limetime_env.simulate)"
        )
        split = f" with --max-interval {show(args.max_interval)}" if args.max_interval else ""
        raise UsageError(
            f"route {route.name!r} has {n} control intervals{split} (at most "
            f"{MAX_INTERVALS}); {hint}"
        )
    if args.max_interval is not None:
        route = route.split(args.max_interval)
    return route, vehicle, emap


def parse_forces(text: str, n: int, route_name: str) -> list[float]:
    """``--forces``: comma-separated finite numbers, one per control interval of the route."""
    items = text.split(",")
    forces = []
    for k, item in enumerate(items):
        if not item.strip():
            raise UsageError(f"--forces: value {k} is empty (give comma-separated numbers [N])")
        try:
            value = float(item)
        except ValueError:
            raise UsageError(f"--forces: value {k} {item.strip()!r} is not a number [N]") from None
        if not math.isfinite(value):
            raise UsageError(f"--forces: value {k} {item.strip()!r} must be a finite number [N]")
        forces.append(value)
    if len(forces) != n:
        raise UsageError(
            f"--forces has {len(forces)} values, but route {route_name!r} has {n} control "
            "intervals: give one value per control interval"
        )
    return forces


class _Progress:
    """tqdm bars on stderr for long routes; does nothing for short ones."""

    def __init__(self, n: int) -> None:
        self.on = n >= PROGRESS_FROM
        self.n = n

    def bar(self, desc: str, total: int | None):
        if not self.on:
            return None
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit="interval", file=sys.stderr, leave=False)


# ----------------------------------------------------------------------------- commands
def _simulate(args: argparse.Namespace) -> int:
    from limetime_env.profiles import accelerate_cruise_brake, on_time_profile
    from limetime_env.simulator import simulate

    _check_profile_options(args)
    route, vehicle, emap = _resolve(args)
    if args.cruise_speed is not None and args.cruise_speed > vehicle.max_speed:
        raise UsageError(
            f"--cruise-speed {show(args.cruise_speed)} m/s is above the maximum speed "
            f"{show(vehicle.max_speed)} m/s of vehicle {vehicle.name!r}; give a speed in "
            f"(0, {show(vehicle.max_speed)}]"
        )
    forces: Any = None
    if args.forces is not None:
        forces = parse_forces(args.forces, route.n, route.name)
    progress = _Progress(route.n)
    if forces is None:
        bar = progress.bar("profile", None)
        update = None if bar is None else bar.update
        try:
            if args.profile == "flat-out":
                forces = accelerate_cruise_brake(route, vehicle, vehicle.max_speed, progress=update)
            elif args.cruise_speed is not None:
                forces = accelerate_cruise_brake(route, vehicle, args.cruise_speed, progress=update)
            else:
                forces = on_time_profile(route, vehicle, progress=update)
        finally:  # also on Ctrl-C: the bar's line is cleared before the one-line message
            if bar is not None:
                bar.close()
    bar = progress.bar("simulate", route.n)
    use_length = False if args.no_train_length else None
    try:
        traj = simulate(
            forces,
            route,
            vehicle,
            emap,
            progress=None if bar is None else bar.update,
            train_length=use_length,
        )
    except ValueError as err:
        raise UsageError(f"--forces: {err}" if args.forces is not None else str(err)) from None
    finally:
        if bar is not None:
            bar.close()
    late = None if traj.stalled else traj.arrival_time - route.trip_time
    windows = None
    if route.has_windows:
        from limetime_env.windows import check_windows

        windows = check_windows(route, vehicle, train_length=use_length)
    if args.json:
        data = {
            "route": route.name,
            "intervals": route.n,
            "vehicle": vehicle.name,
            "map": emap.name if emap else None,
            "trip_time_s": route.trip_time,
            "late_s": late,
            **traj.to_dict(),
            "window_check": None if windows is None else windows.to_dict(),
        }
        print(json.dumps(data, allow_nan=False))
        return 0
    print(
        f"route {route.name}: {route.length:g} m, {route.n} intervals, deadline "
        f"{route.trip_time:g} s | vehicle {vehicle.name} | map {emap.name if emap else 'none'}"
    )
    bar = progress.bar("table", route.n + 4)
    out = sys.stdout
    for k, line in enumerate(traj.table_lines()):
        out.write(line + "\n")
        if bar is not None and k % 4096 == 4095:
            bar.update(4096)
    if bar is not None:
        bar.close()
    if late is not None:
        verdict = f"{late:.2f} s LATE" if late > 0 else f"{-late:.2f} s early"
        print(f"deadline {route.trip_time:g} s: {verdict}")
    if traj.train_length is not None:
        print(f"speed limits held until the tail has passed (train length {traj.train_length:g} m)")
    if windows is not None:
        verdict = "all can be met" if windows.feasible else "NOT ALL CAN BE MET"
        print(f"windows on the speed limits of {vehicle.name}: {verdict}")
        for line in windows.conflicts + windows.issues:
            print(f"  {line}")
    elif traj.stall_interval == 0 and route.n == 1:
        print(
            "hint: one control interval cannot both start and stop the train; split the route "
            "with --max-interval"
        )
    return 0


def _routes(args: argparse.Namespace) -> int:
    from limetime_env import EfficiencyMap, Route, Vehicle
    from limetime_env.efficiency_map import preset_names as map_names
    from limetime_env.route import preset_names as route_names
    from limetime_env.vehicle import preset_names as vehicle_names

    routes = [Route.preset(n) for n in route_names()]
    vehicles = [Vehicle.preset(n) for n in vehicle_names()]
    maps = [EfficiencyMap.preset(n) for n in map_names()]
    try:
        from limetime_env.ttobench import list_shipped

        shipped = list_shipped()
    except ImportError:
        shipped = {}
    if args.json:
        print(
            json.dumps(
                {
                    "routes": [r.to_dict() for r in routes],
                    "vehicles": [_vehicle_dict(v) for v in vehicles],
                    "maps": [{"name": m.name, "shape": m.shape} for m in maps],
                    "ttobench": shipped,
                },
                allow_nan=False,
            )
        )
        return 0
    print("Route presets (gradients in per mille):")
    for r in routes:
        grads = ",".join(f"{g * 1000:g}" for g in r.gradients)
        meta = r.metadata
        tag = ""
        if meta.get("reconstructed"):
            tag = " [reconstructed, " + (
                "calibrated]" if meta.get("calibrated") else "NOT calibrated]"
            )
        print(
            f"  {r.name:<10} {r.length:>7g} m  {r.n:>3} segs  T={r.trip_time:>5g} s  "
            f"V<={r.speed_limits.max():g} m/s{tag}\n             grades: {grads}"
        )
    print("Vehicle presets:")
    for v in vehicles:
        p = "none" if v.max_traction_power is None else f"{v.max_traction_power / 1e3:g} kW"
        print(
            f"  {v.name:<12} m={v.mass:g} kg rho={v.rho:g} Davis=({v.r0:g}, {v.r1:g}, "
            f"{v.r2:g}) u=[{v.u_min:g}, {v.u_max:g}] N P_max={p} v_max={v.max_speed:.2f} m/s"
        )
    print("Efficiency maps:")
    for m in maps:
        print(f"  {m.name:<14} {m.shape[0]}x{m.shape[1]}  rpm edges {list(m.rpm_edges)}")
    if shipped:
        print("TTOBench (use ttobench:<id>):")
        for kind, ids in shipped.items():
            print(f"  {kind}: {', '.join(ids)}")
    return 0


def _vehicle_dict(v: Any) -> dict[str, Any]:
    """A vehicle's fields for JSON: tuples as lists, infinities as ``null``."""
    out: dict[str, Any] = {}
    for key, value in v.__dict__.items():
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        elif isinstance(value, tuple):
            value = [list(x) if isinstance(x, tuple) else x for x in value]
        out[key] = value
    return out
