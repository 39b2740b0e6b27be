"""``limetime simulate`` and ``limetime routes``.

``limetime simulate`` replays a force profile through the exact simulator and prints the
per-interval table (or JSON). Force profiles:

* ``--forces 4e5,4e5,...`` — one value per control interval [N];
* ``--profile NAME`` — a built-in profile: ``accelerate-cruise-brake`` (default: full traction
  until a cruise speed, hold it, full braking to stop at the end — the classic regimes) or
  ``flat-out`` (full traction, then full braking).
"""

from __future__ import annotations

import argparse
import json
import math

PROFILES = ("accelerate-cruise-brake", "flat-out")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` and ``routes`` sub-commands."""
    p = sub.add_parser("simulate", help="replay a force profile through the exact dynamics")
    p.add_argument("--route", default="thesis-1", help="preset, ttobench:<id> or JSON path")
    p.add_argument("--vehicle", default="thesis", help="preset name or ttobench:<train id>")
    p.add_argument(
        "--map", default="thesis-table9", help="efficiency map preset or CSV path, or 'none'"
    )
    p.add_argument("--forces", help="comma-separated force per interval [N]")
    p.add_argument("--profile", choices=PROFILES, default="accelerate-cruise-brake")
    p.add_argument(
        "--cruise-speed",
        type=float,
        help="[m/s] for the profile; default: the lowest cruise speed that meets the deadline",
    )
    p.add_argument("--max-interval", type=float, help="split into intervals of at most [m]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_simulate)

    r = sub.add_parser("routes", help="list the route, vehicle and map presets with their data")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=_routes)


def _resolve(args: argparse.Namespace):
    from limetime_env import EfficiencyMap, Vehicle, resolve_route

    route = resolve_route(args.route)
    if args.max_interval:
        route = route.split(args.max_interval)
    vehicle = Vehicle.preset(args.vehicle)
    emap = None if args.map.lower() == "none" else EfficiencyMap.load(args.map)
    return route, vehicle, emap


def _simulate(args: argparse.Namespace) -> int:
    from limetime_env.profiles import accelerate_cruise_brake, on_time_profile
    from limetime_env.simulator import simulate

    route, vehicle, emap = _resolve(args)
    if args.forces:
        forces = [float(x) for x in args.forces.split(",")]
    elif args.profile == "flat-out":
        forces = accelerate_cruise_brake(route, vehicle, vehicle.max_speed)
    elif args.cruise_speed is not None:
        forces = accelerate_cruise_brake(route, vehicle, args.cruise_speed)
    else:
        forces = on_time_profile(route, vehicle)
    traj = simulate(forces, route, vehicle, emap)
    if args.json:
        print(json.dumps(traj.to_dict()))
        return 0
    print(
        f"route {route.name}: {route.length:g} m, {route.n} intervals, deadline "
        f"{route.trip_time:g} s | vehicle {vehicle.name} | map {emap.name if emap else 'none'}"
    )
    print(traj.table())
    late = traj.arrival_time - route.trip_time
    if math.isfinite(late):
        verdict = f"{late:.2f} s LATE" if late > 0 else f"{-late:.2f} s early"
        print(f"deadline {route.trip_time:g} s: {verdict}")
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
                    "vehicles": [v.__dict__ for v in vehicles],
                    "maps": [{"name": m.name, "shape": m.shape} for m in maps],
                    "ttobench": shipped,
                },
                default=str,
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
