"""``limetime batch solve | demos | evaluate``: the same work on many routes, one JSONL row per
route, in-process or on Ray (:mod:`limetime_env.executor`).

``--routes`` names the routes: a folder of route JSON files, a glob (``routes/*.json``), a
comma list of route names (``thesis-1,thesis-2,ttobench:<id>``, JSON paths) or ``random:N``
(N routes of :class:`~limetime_env.envs.sampler.RandomRouteSampler` with ``--seed``, drawn in
order, so ``random:200`` starts with the routes of ``random:100``). Every row carries its
route's document under ``route_json``: ``Route.from_dict(row["route_json"])`` is the route
the row was computed on.

* ``batch solve`` takes ``limetime solve``'s options (``--seed`` is the route seed here; the
  HiGHS seed is ``--solver-seed``) and writes per route the object ``limetime solve --json``
  prints, plus ``item``, ``item_s`` and ``route_json``.
* ``batch evaluate --model SPEC`` (repeatable) writes per route and model the summary
  ``limetime evaluate --json`` prints for that route alone; the supervision options of
  ``limetime evaluate`` (``--no-supervision``, ``--no-stop-guard``, …) change each learned
  driver's own supervision the same way (the changes are in the header's options).
* ``batch demos`` records expert demonstrations per route (``limetime demos``) into
  ``<out stem>-demos/<route>-<item>.npz`` beside the JSONL and writes a row with the file name
  and the number of pairs.

Rows, resume and backends are the executor's: one row per item, a rerun with the same
``--out`` skips finished items and redoes a torn last line, a failing item becomes a row
with ``status: "error"`` and the batch goes on (exit status 1 at the end if any item
failed), a file of another batch is refused without ``--overwrite``, ``--workers N`` runs on
a local Ray runtime, ``--address`` on a cluster, and without Ray everything runs in-process.
Torch and Stable-Baselines3 load only inside ``evaluate`` and ``demos`` work.
"""

from __future__ import annotations

import argparse
import glob
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from limetime_env.cliutil import (
    EXIT_INTERRUPTED,
    UsageError,
    add_overwrite,
    nonnegative_int,
    positive_int,
    show,
)

RANDOM_PREFIX = "random:"
"""``--routes random:N``: N routes of the random-route sampler."""

GLOB_CHARS = "*?["
"""A ``--routes`` value with one of these is a glob pattern."""


def register(sub: Any) -> None:
    """Add ``batch`` (with ``solve``, ``demos`` and ``evaluate``) to the ``limetime`` parser."""
    p = sub.add_parser(
        "batch",
        help="solve, record demonstrations or evaluate on many routes (JSONL rows, resumable, "
        "on Ray when installed)",
        description="The same work on many routes, one JSONL row per route; a rerun with the "
        "same --out continues; in-process, on a local Ray runtime (--workers N) or on a Ray "
        "cluster (--address).",
    )
    work = p.add_subparsers(dest="batch_work", required=True, metavar="WORK")
    _register_solve(work)
    _register_evaluate(work)
    _register_demos(work)


def _batch_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--routes",
        required=True,
        help="folder of route JSON files, glob, comma list of routes (thesis-1,ttobench:<id>,"
        "file.json) or random:N",
    )
    p.add_argument("--out", required=True, help="JSONL file of the rows (.jsonl)")
    p.add_argument(
        "--seed",
        type=nonnegative_int,
        default=0,
        help="seed of the random:N routes (default 0)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="items at once: 1 (default) in this process; N > 1 on a local Ray runtime with "
        "N CPUs; with --address at most N (default: the cluster's CPUs)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="Ray cluster to run on: auto (the one started on this machine), HOST:PORT or "
        "ray://HOST:10001",
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="run the items of earlier error rows again"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_overwrite(p, "a --out file of another batch")


# ----------------------------------------------------------------------------- routes
def parse_routes(text: str, seed: int = 0, vehicle: str = "thesis") -> list[Any]:
    """The routes ``--routes`` names, in order: a comma list whose parts are each a folder of
    route JSON files, a glob, ``random:N`` or a route name (preset, ``ttobench:<id>``, JSON
    path); see the module docstring.

    Raises:
        UsageError: An empty list, a folder or glob without route JSON files, a malformed
            ``random:N``, or a route that cannot be read (its own message, prefixed).
    """
    option = f"--routes {show(text)}"
    parts = [part.strip() for part in str(text).split(",") if part.strip()]
    if not parts:
        raise UsageError(
            f"{option}: no route named; give a folder, a glob, route names such as "
            "thesis-1,thesis-2, or random:N"
        )
    routes: list[Any] = []
    for part in parts:
        routes += _routes_of(part, seed, vehicle, option)
    return routes


def _routes_of(part: str, seed: int, vehicle: str, option: str) -> list[Any]:
    from limetime_env.route import resolve_route

    if part.startswith(RANDOM_PREFIX) or part == "random":
        return _random_routes(part, seed, vehicle, option)
    if any(c in part for c in GLOB_CHARS):
        paths = sorted(Path(q) for q in glob.glob(part, recursive=True))
        paths = [p for p in paths if p.suffix == ".json" and p.is_file()]
        if not paths:
            raise UsageError(f"{option}: no route JSON file (*.json) matches {part!r}")
        return [_load(resolve_route, str(p), option) for p in paths]
    folder = Path(part)
    if folder.is_dir():
        paths = sorted(p for p in folder.iterdir() if p.suffix == ".json" and p.is_file())
        if not paths:
            raise UsageError(f"{option}: folder {part} holds no route JSON file (*.json)")
        return [_load(resolve_route, str(p), option) for p in paths]
    return [_load(resolve_route, part, option)]


def _load(resolve: Callable[[str], Any], name: str, option: str) -> Any:
    try:
        return resolve(name)
    except (ValueError, TypeError, OSError) as err:
        raise UsageError(f"{option}: {' '.join(str(err).split())}") from None


def _random_routes(spec: str, seed: int, vehicle: str, option: str) -> list[Any]:
    import numpy as np

    from limetime_env.envs.sampler import RandomRouteSampler

    match = re.fullmatch(r"random:(\d+)", spec)
    if match is None or int(match.group(1)) < 1:
        raise UsageError(
            f"{option}: give random:N with N a positive number of routes, e.g. random:100 "
            "(their seed is --seed)"
        )
    sampler = RandomRouteSampler(vehicle, seed=seed)  # owns a generator seeded once
    rng = np.random.default_rng(seed)  # required by the call, not drawn from
    return [sampler(rng).replace(name=f"random-s{seed}-{k}") for k in range(int(match.group(1)))]


def _items(kind: str, routes: list[Any], options: dict[str, Any], **extra: Any) -> list[Any]:
    """One :class:`~limetime_env.executor.Item` per route (the route travels as its JSON
    document; the item id hashes the work, the document and the options)."""
    from limetime_env.executor import Item, canonical_json, item_id

    items = []
    for route in routes:
        doc = _route_doc(route, canonical_json)
        payload = {"route": doc, "options": options, **extra}
        items.append(
            Item(
                item_id(kind, doc, options, extra),
                payload,
                {"route": doc["name"], "route_json": doc},
            )
        )
    return items


def _route_doc(route: Any, canonical: Callable[[Any], str]) -> dict[str, Any]:
    """The route's JSON document, as read back (``from_dict`` then ``to_dict``: a document
    whose float values survive the round trip unchanged)."""
    import json

    from limetime_env.route import Route

    once = json.loads(canonical(route.to_dict()))
    return json.loads(canonical(Route.from_dict(once, source=route.name).to_dict()))


def _route(payload: dict[str, Any]) -> Any:
    from limetime_env.route import Route

    doc = payload["route"]
    return Route.from_dict(doc, source=f"route {doc.get('name')!r}")


# ----------------------------------------------------------------------------- running
def _run(
    args: argparse.Namespace,
    kind: str,
    items: list[Any],
    options: dict[str, Any],
    fn: Callable[[Any], Any],
    finish: Callable[..., Any] | None = None,
) -> int:
    from limetime_env.executor import read_rows, run_items

    try:
        summary = run_items(
            items,
            fn,
            args.out,
            header={"work": kind, "options": options},
            workers=args.workers,
            address=args.address,
            progress=not args.no_progress,
            overwrite=args.overwrite,
            retry_failed=args.retry_failed,
            finish=finish,
            command=["limetime", *getattr(args, "argv", [])],
            desc=f"batch {kind}",
        )
    except KeyboardInterrupt:
        try:
            kept = f"{len(read_rows(args.out))} rows kept in {args.out}"
        except (OSError, ValueError):
            kept = f"the rows written so far are kept in {args.out}"
        print(
            f"limetime batch {kind}: interrupted; {kept}: rerun the same command to continue",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(f"batch {kind}: {summary.line()}")
    if summary.failed or summary.failed_before:
        print(
            f"limetime batch {kind}: {summary.failed + summary.failed_before} items failed "
            f'(status "error" rows in {args.out}); --retry-failed runs them again',
            file=sys.stderr,
        )
        return 1
    return 0


def _check_common(args: argparse.Namespace, header: dict[str, Any]) -> Path:
    """``--out``, ``--workers``/``--address``, checked before any work."""
    from limetime_env.executor import check_backend, check_out

    if Path(args.out).suffix != ".jsonl":
        raise UsageError(f"--out {args.out}: the file name must end in .jsonl")
    check_backend(args.workers, args.address)
    return check_out(args.out, header, overwrite=args.overwrite)


# ----------------------------------------------------------------------------- solve
def _register_solve(work: Any) -> None:
    from expert.cli import add_solve_options

    p = work.add_parser("solve", help="limetime solve on every route: its --json object per row")
    _batch_options(p)
    add_solve_options(p, seed_option="--solver-seed")  # --seed: the seed of the routes
    p.set_defaults(func=cmd_solve)


def solve_work_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options of every item of a ``batch solve`` (stored in the JSONL header, hashed into
    each item's id): formulation, vehicle, map and the :func:`expert.solve` arguments, as
    ``limetime solve`` builds them (:func:`expert.cli.solve_options`)."""
    from expert.cli import solve_options

    efficiency_map, options = solve_options(args)
    return {
        "formulation": args.formulation,
        "vehicle": args.vehicle,
        "map": efficiency_map,
        "solve": options,
    }


def cmd_solve(args: argparse.Namespace) -> int:
    """``limetime batch solve``."""
    from limetime_env.efficiency_map import EfficiencyMap
    from limetime_env.vehicle import Vehicle

    options = solve_work_options(args)
    Vehicle.preset(args.vehicle)  # a bad name fails here, before any work
    if options["map"] is not None:
        EfficiencyMap.load(options["map"])
    routes = parse_routes(args.routes, args.seed, args.vehicle)
    _check_common(args, {"work": "solve", "options": options})
    return _run(args, "solve", _items("solve", routes, options), options, solve_item)


def solve_item(payload: dict[str, Any]) -> dict[str, Any]:
    """One ``batch solve`` item: solve, replay exactly, the ``limetime solve --json`` object."""
    from expert import solve, validate
    from expert.cli import solve_json
    from limetime_env._validate import json_ready

    opts = payload["options"]
    plan = solve(
        _route(payload),
        opts["vehicle"],
        opts["map"],
        formulation=opts["formulation"],
        **opts["solve"],
    )
    return json_ready(solve_json(plan, validate(plan)))


# ----------------------------------------------------------------------------- evaluate
def _env_arguments(p: argparse.ArgumentParser) -> None:
    from agents.cli import env_options

    env_options(p)


def _env_options_of(args: argparse.Namespace) -> dict[str, Any]:
    from agents.cli import env_kwargs, map_option

    return {
        "vehicle": args.vehicle,
        "map": map_option(args.map),
        "env_kwargs": env_kwargs(args.env_kwarg),
    }


def _config(options: dict[str, Any], route: str | None = None) -> Any:
    """The :class:`agents.envs.EnvConfig` of the options (on ``route`` when given: a JSON
    path; else the default route, which the callers replace per episode)."""
    from agents.envs import EnvConfig

    fields = (options["vehicle"], options["map"], dict(options["env_kwargs"]))
    return EnvConfig(route, *fields) if route is not None else EnvConfig("thesis-1", *fields)


def _register_evaluate(work: Any) -> None:
    p = work.add_parser(
        "evaluate", help="limetime evaluate per route and model: its summary per row"
    )
    _batch_options(p)
    p.add_argument(
        "--model",
        action="append",
        required=True,
        help="expert | plan | plan:FILE | baseline:rule | RUN_DIR | RUN_DIR/best (repeatable)",
    )
    p.add_argument("--episodes", type=positive_int, default=1, help="episodes per route")
    _env_arguments(p)
    p.add_argument("--no-expert", action="store_true", help="skip the expert comparison")
    from agents.cli import supervision_options

    supervision_options(p)
    p.set_defaults(func=cmd_evaluate)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``limetime batch evaluate``."""
    from agents.cli import supervision_changes
    from agents.drivers import load_driver

    options = _env_options_of(args) | {
        "episodes": args.episodes,
        "expert": not args.no_expert,
        "supervision": supervision_changes(args),
    }
    config = _config(options)
    config.check()
    routes = parse_routes(args.routes, args.seed, args.vehicle)
    _check_common(args, {"work": "evaluate", "options": options})
    models = list(dict.fromkeys(args.model))
    for spec in models:  # every model loads before the first item runs
        load_driver(spec, config)
    items = [it for spec in models for it in _items("evaluate", routes, options, model=spec)]
    return _run(args, "evaluate", items, options, evaluate_item)


_DRIVERS: dict[str, Any] = {}
"""Drivers loaded in this process, by model and options (a worker reuses them)."""


def _driver(spec: str, options: dict[str, Any]) -> Any:
    """The driver of ``spec``; a learned one with the options' supervision changes
    (:func:`agents.cli.supervision_changes`) on its own supervision."""
    from agents.cli import apply_supervision
    from agents.drivers import load_driver
    from limetime_env.executor import canonical_json

    key = canonical_json([spec, options])
    if key not in _DRIVERS:
        driver = load_driver(spec, _config(options))
        apply_supervision(options.get("supervision") or {}, driver)
        _DRIVERS[key] = driver
    return _DRIVERS[key]


def evaluate_item(payload: dict[str, Any]) -> dict[str, Any]:
    """One ``batch evaluate`` item: one model on one route, the evaluation summary."""
    import warnings

    import torch

    from agents.evaluate import ExpertReferences, evaluate_on_routes
    from limetime_env._validate import json_ready

    torch.set_num_threads(1)
    opts, spec = payload["options"], payload["model"]
    config = _config(opts)
    refs = ExpertReferences(config) if opts["expert"] else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        evaluation = evaluate_on_routes(
            _driver(spec, opts), config, [_route(payload)], refs, opts["episodes"], name=spec
        )
    row = json_ready(evaluation.summary())
    if caught:
        row["warnings"] = [" ".join(str(w.message).split()) for w in caught]
    return row


# ----------------------------------------------------------------------------- demos
def _register_demos(work: Any) -> None:
    p = work.add_parser(
        "demos", help="limetime demos per route: one .npz per route beside the JSONL"
    )
    _batch_options(p)
    _env_arguments(p)
    p.add_argument("--episodes", type=positive_int, default=10, help="episodes per route")
    p.add_argument("--random-starts", action="store_true", help="random start states")
    p.set_defaults(func=cmd_demos)


def demos_folder(out: str | Path) -> Path:
    """The folder of ``batch demos``' ``.npz`` files: ``<out stem>-demos`` beside ``out``."""
    out = Path(out)
    return out.parent / f"{out.stem}-demos"


def cmd_demos(args: argparse.Namespace) -> int:
    """``limetime batch demos``."""
    from limetime_env.executor import read_header

    options = _env_options_of(args) | {
        "episodes": args.episodes,
        "random_starts": args.random_starts,
        "seed": args.seed,
    }
    _config(options).check()
    routes = parse_routes(args.routes, args.seed, args.vehicle)
    out = _check_common(args, {"work": "demos", "options": options})
    folder = demos_folder(out)
    fresh = args.overwrite or not out.exists() or read_header(out) is None
    if fresh and folder.is_dir() and any(folder.iterdir()) and not args.overwrite:
        raise UsageError(
            f"--out {args.out}: folder {folder} already holds files of another batch; pass "
            "--overwrite to replace them or choose another --out"
        )

    def finish(item: Any, row: dict[str, Any]) -> dict[str, Any]:
        from limetime_env.cliutil import atomic_write_bytes

        data = row.pop("npz")
        safe = re.sub(r"[^A-Za-z0-9._-]+", "_", str(item.meta["route"]))
        path = folder / f"{safe}-{item.id}.npz"
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, data)
        return {**row, "file": path.relative_to(out.parent).as_posix()}

    return _run(args, "demos", _items("demos", routes, options), options, demos_item, finish)


def demos_item(payload: dict[str, Any]) -> dict[str, Any]:
    """One ``batch demos`` item: closed-loop expert demonstrations on one route, returned as
    the bytes of their ``.npz`` file (written by the batch's own process)."""
    import json
    import tempfile
    import warnings

    import torch

    from agents.demonstrations import collect_demonstrations
    from agents.drivers import PlanOnceExpert
    from agents.pipeline import expert_start_sampler

    torch.set_num_threads(1)
    opts = payload["options"]
    with tempfile.TemporaryDirectory(prefix="limetime-batch-") as tmp:
        route_file = Path(tmp) / "route.json"
        route_file.write_text(json.dumps(payload["route"]))
        config = _config(opts, str(route_file))
        expert = PlanOnceExpert(config.vehicle_obj(), config.map_obj())
        starts = expert_start_sampler(config) if opts["random_starts"] else None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            demos = collect_demonstrations(expert, config, opts["episodes"], opts["seed"], starts)
        npz = demos.save(Path(tmp) / "demos.npz").read_bytes()
    row: dict[str, Any] = {
        "route": payload["route"]["name"],
        "status": "ok",
        "pairs": len(demos),
        "episodes": demos.n_episodes,
        "npz": npz,
    }
    if caught:
        row["warnings"] = [" ".join(str(w.message).split()) for w in caught]
    return row
