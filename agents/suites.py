"""Evaluation suites: fixed, versioned sets of trips that drivers are scored on.

A suite is data, ``agents/suites/<name>.yml`` (or any YAML/JSON file of the same form)::

    name: thesis-2-6             # how --suite names it
    version: 1                   # raised whenever the items change
    use: test                    # test | validation
    description: >- ...          # what it measures and how its items were chosen
    groups:                      # the items: each group × each of its vehicles
      - routes: [thesis-2, thesis-3]               # route presets / files (resolve_route)
        vehicles: [thesis]                         # vehicle presets
        map: thesis-table9                         # efficiency map preset, or none
      - generator: {kind: sampler, parameters: {}} # RandomRouteSampler(**parameters), or
        seeds: {first: 1000000, count: 20}         # kind: mixture (agents.envs.RouteMixture);
        vehicles: [thesis]                         # route k: the first route drawn from
        map: thesis-table9                         # numpy.random.default_rng(seed k)
      - ttobench: {tracks: [00_reference], max_interval_m: 500, deadline_factor: 1.15}
        vehicles: [ttobench:NL_Intercity_VIRM6]    # deadline: factor × minimum running time
        map: none

An item is one trip: a :class:`~limetime_env.route.Route`, a vehicle and a map
(:class:`SuiteItem`); its ``id`` names the route, and the vehicle when its group has several.
:meth:`Suite.items` expands a suite the same way every time (seeds fixed), and
:meth:`Suite.content_hash` hashes what the items *are* (route data, vehicle parameters, map
cells), so a result names exactly what it ran even if a generator or a preset changed.

Only the suite whose ``use`` is ``validation`` may be looked at to choose models, checkpoints,
hyperparameters or designs; the others are test suites.

:class:`SuiteRunner` scores drivers on a suite: each item is one episode of
:func:`agents.evaluate.evaluate_policy` (the ``--route`` path of ``limetime evaluate``) on the
item's own environment, with the exact expert's replayed plan as the yardstick
(:class:`agents.evaluate.ExpertReferences`), into the per-suite JSON of :func:`suite_result`
(``limetime evaluate --suite NAME``; the table of :func:`suite_table` without ``--json``).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from limetime_env.cliutil import UsageError, show
from limetime_env.route import Route

SUITES_DIR = Path(__file__).with_name("suites")
"""The shipped suite files (``<name>.yml``)."""

USES = ("test", "validation")
"""What a suite may be used for."""

GENERATORS = ("sampler", "mixture")
"""Route generators of a ``generator`` group: :class:`limetime_env.envs.RandomRouteSampler`
(``parameters`` are its keyword arguments) and :class:`agents.envs.RouteMixture` (the training
mixture; no parameters)."""

_GROUP_KINDS = ("routes", "generator", "ttobench")


def shipped_suites() -> list[str]:
    """Names of the suites in :data:`SUITES_DIR`."""
    return sorted(p.stem for p in SUITES_DIR.glob("*.yml"))


@dataclass(frozen=True)
class SuiteItem:
    """One trip of a suite: the route (named by ``id``), the vehicle preset and the map
    (``None``: the vehicle's constant efficiencies)."""

    id: str
    route: Route
    vehicle: str
    efficiency_map: str | None

    def config(self, env_kwargs: Mapping[str, Any] | None = None) -> Any:
        """The :class:`agents.envs.EnvConfig` of this item (its route is passed as the object;
        ``route`` in the config is only a label)."""
        from agents.envs import EnvConfig

        return EnvConfig(self.id, self.vehicle, self.efficiency_map, dict(env_kwargs or {}))

    def check(self, env_kwargs: Mapping[str, Any] | None = None) -> None:
        """Build this item's environment once, so a bad ``--env-kwarg`` value fails before
        any work.

        Raises:
            UsageError: The environment refuses ``env_kwargs`` (naming them).
        """
        try:
            self.config(env_kwargs).make(route=self.route).close()
        except (TypeError, ValueError) as err:
            given = ", ".join(f"{k}={show(v)}" for k, v in (env_kwargs or {}).items())
            raise UsageError(f"--env-kwarg {given or '(none)'}: {err}") from None


@dataclass(frozen=True)
class Group:
    """One group of a suite file, validated: its routes (one source), vehicles and map."""

    kind: str
    spec: Mapping[str, Any]
    vehicles: tuple[str, ...]
    efficiency_map: str | None

    def items(self) -> list[SuiteItem]:
        """The group's items: each route × each vehicle (route first)."""
        from limetime_env.vehicle import Vehicle

        several = len(self.vehicles) > 1
        out = []
        for rid, make in self._route_makers():
            for name in self.vehicles:
                route = make(Vehicle.preset(name))
                item_id = f"{rid}@{name.removeprefix('ttobench:')}" if several else rid
                out.append(
                    SuiteItem(item_id, route.replace(name=item_id), name, self.efficiency_map)
                )
        return out

    def _route_makers(self) -> list[tuple[str, Any]]:
        if self.kind == "routes":
            routes = [_resolve(name) for name in self.spec["routes"]]
            return [(r.name, lambda _vehicle, r=r: r) for r in routes]
        if self.kind == "generator":
            return [
                (f"{self.spec['kind']}-{s}", _generated(self.spec, s)) for s in self.spec["seeds"]
            ]
        spec = self.spec
        return [(f"ttobench:{t}", _ttobench(t, spec)) for t in spec["tracks"]]


def _resolve(name: str) -> Route:
    from limetime_env.route import resolve_route

    return resolve_route(name)


def _generated(spec: Mapping[str, Any], seed: int) -> Any:
    """The maker of generated route ``seed``: the first route drawn from
    ``default_rng(seed)`` for the vehicle (which sets the deadline and caps the limits)."""

    def make(vehicle: Any) -> Route:
        rng = np.random.default_rng(seed)
        if spec["kind"] == "mixture":
            from agents.envs import RouteMixture

            return RouteMixture()(rng, vehicle)
        from limetime_env.envs import RandomRouteSampler

        return RandomRouteSampler(**spec["parameters"])(rng, vehicle)

    return make


def _ttobench(track: str, spec: Mapping[str, Any]) -> Any:
    """The maker of a TTOBench item: first stop to last, deadline ``deadline_factor`` × the
    vehicle's minimum running time rounded to 0.1 s, intervals of at most ``max_interval_m``."""

    def make(vehicle: Any) -> Route:
        from limetime_env.min_time import minimum_running_time

        whole = Route.from_ttobench(track)
        t_min = float(minimum_running_time(whole, vehicle))
        deadline = round(spec["deadline_factor"] * t_min, 1)
        route = Route.from_ttobench(track, trip_time=deadline, max_interval=spec["max_interval_m"])
        meta = {
            **route.metadata,
            "trip_time_source": f"{show(spec['deadline_factor'])} × minimum running time "
            f"{t_min:.1f} s of {vehicle.name} (agents.suites)",
        }
        return route.replace(metadata=meta)

    return make


@dataclass(frozen=True)
class Suite:
    """A validated suite file (see the module docstring)."""

    name: str
    version: int
    use: str
    description: str
    groups: tuple[Group, ...]
    source: str
    file_sha256: str

    @cached_property
    def items(self) -> tuple[SuiteItem, ...]:
        """The suite's trips, expanded deterministically (ids unique).

        Raises:
            ValueError: Two items with the same id, or a route the generator cannot draw.
        """
        out: list[SuiteItem] = []
        for group in self.groups:
            out += group.items()
        seen: set[str] = set()
        for item in out:
            if item.id in seen:
                raise ValueError(f"suite {self.name}: item {item.id!r} appears twice")
            seen.add(item.id)
        return tuple(out)

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of the expanded items: route data, vehicle parameters, map cells."""
        return hashlib.sha256(self._content().encode()).hexdigest()

    def _content(self) -> str:
        from limetime_env.efficiency_map import EfficiencyMap
        from limetime_env.vehicle import Vehicle

        maps: dict[str | None, str | None] = {}
        rows = []
        for item in self.items:
            if item.efficiency_map not in maps:
                emap = item.efficiency_map
                maps[emap] = None if emap is None else EfficiencyMap.load(emap).to_csv()
            rows.append(
                {
                    "id": item.id,
                    "route": item.route.to_dict(),
                    "vehicle": asdict(Vehicle.preset(item.vehicle)),
                    "map": maps[item.efficiency_map],
                }
            )
        data = {"name": self.name, "version": self.version, "items": rows}
        return json.dumps(data, sort_keys=True, default=str)

    def header(self) -> dict[str, Any]:
        """What a result records about the suite it ran."""
        return {
            "name": self.name,
            "version": self.version,
            "use": self.use,
            "description": self.description,
            "items": len(self.items),
            "content_sha256": self.content_hash,
            "file": self.source,
            "file_sha256": self.file_sha256,
        }


def load_suite(name: str) -> Suite:
    """The suite named ``name`` (a shipped one) or stored in the file ``name`` (.yml/.json).

    Raises:
        UsageError: An unknown name, naming the shipped suites.
        ValueError: A file that is not a valid suite (naming the field).
    """
    path = Path(name)
    if path.suffix.lower() not in (".yml", ".yaml", ".json") or not path.is_file():
        path = SUITES_DIR / f"{name}.yml"
    if not path.is_file():
        raise UsageError(
            f"--suite {name}: unknown suite; shipped: {', '.join(shipped_suites())} "
            "(or a suite file .yml/.json)"
        )
    text = path.read_text()
    import yaml

    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f"suite file {path}: not YAML/JSON ({err})") from None
    shipped = path.parent.resolve() == SUITES_DIR.resolve()
    suite = parse_suite(raw, f"agents/suites/{path.name}" if shipped else str(path))
    return Suite(**{**suite, "file_sha256": hashlib.sha256(text.encode()).hexdigest()})


def parse_suite(raw: Any, where: str) -> dict[str, Any]:
    """The validated fields of a suite mapping (all but ``file_sha256``).

    Raises:
        ValueError: Naming ``where``, the field, the value and what is valid.
    """
    if not isinstance(raw, Mapping):
        raise ValueError(f"suite file {where}: must be a mapping with name, version, groups")
    known = {"name", "version", "use", "description", "groups"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"suite file {where}: unknown field(s) {unknown}; valid: {sorted(known)}")
    name = raw.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"suite file {where}: 'name' must be a non-empty string, got {name!r}")
    version = raw.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"suite {name}: 'version' must be an integer >= 1, got {version!r}")
    use = raw.get("use")
    if use not in USES:
        raise ValueError(f"suite {name}: 'use' must be one of {list(USES)}, got {use!r}")
    description = raw.get("description")
    if not isinstance(description, str) or not description.strip():
        raise ValueError(f"suite {name}: 'description' must say what the suite measures")
    groups = raw.get("groups")
    if not isinstance(groups, list) or not groups:
        raise ValueError(f"suite {name}: 'groups' must be a non-empty list, got {groups!r}")
    parsed = tuple(_group(g, f"suite {name}: groups[{k}]") for k, g in enumerate(groups))
    return {
        "name": name,
        "version": version,
        "use": use,
        "description": " ".join(description.split()),
        "groups": parsed,
        "source": where,
    }


def _group(raw: Any, where: str) -> Group:
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where}: must be a mapping, got {raw!r}")
    kinds = [k for k in _GROUP_KINDS if k in raw]
    if len(kinds) != 1:
        raise ValueError(f"{where}: needs exactly one of {list(_GROUP_KINDS)}, got {sorted(raw)}")
    kind = kinds[0]
    unknown = sorted(set(raw) - {kind, "vehicles", "map", "seeds"})
    if unknown or ("seeds" in raw) != (kind == "generator"):
        raise ValueError(
            f"{where}: fields {sorted(raw)}; a group has {kind}, vehicles, map"
            + (" and seeds" if kind == "generator" else " (seeds only with a generator)")
        )
    vehicles = raw.get("vehicles")
    if (
        not isinstance(vehicles, list)
        or not vehicles
        or not all(isinstance(v, str) for v in vehicles)
    ):
        raise ValueError(f"{where}: 'vehicles' must be a list of vehicle presets, got {vehicles!r}")
    emap = raw.get("map")
    if not isinstance(emap, str) or not emap:
        raise ValueError(f"{where}: 'map' must be a map preset or 'none', got {emap!r}")
    spec: dict[str, Any]
    if kind == "routes":
        routes = raw["routes"]
        if (
            not isinstance(routes, list)
            or not routes
            or not all(isinstance(r, str) for r in routes)
        ):
            raise ValueError(f"{where}: 'routes' must be a list of route names, got {routes!r}")
        spec = {"routes": list(routes)}
    elif kind == "generator":
        spec = _generator(raw["generator"], where)
        spec["seeds"] = _seeds(raw["seeds"], where)
    else:
        spec = _ttobench_spec(raw["ttobench"], where)
    return Group(kind, spec, tuple(vehicles), None if emap.lower() == "none" else emap)


def _generator(raw: Any, where: str) -> dict[str, Any]:
    if not isinstance(raw, Mapping) or raw.get("kind") not in GENERATORS:
        raise ValueError(f"{where}: 'generator' needs kind: one of {list(GENERATORS)}, got {raw!r}")
    params = raw.get("parameters") or {}
    if not isinstance(params, Mapping) or set(raw) - {"kind", "parameters"}:
        raise ValueError(f"{where}: 'generator' has kind and parameters (a mapping), got {raw!r}")
    if raw["kind"] == "mixture" and params:
        raise ValueError(f"{where}: the mixture generator takes no parameters, got {dict(params)}")
    if raw["kind"] == "sampler":
        from limetime_env.envs import RandomRouteSampler

        params = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
        if "seed" in params or "vehicle" in params:
            raise ValueError(f"{where}: sampler parameters set seed/vehicle; use seeds, vehicles")
        try:
            RandomRouteSampler(**params)
        except TypeError as err:
            raise ValueError(f"{where}: sampler parameters {dict(params)}: {err}") from None
    return {"kind": raw["kind"], "parameters": dict(params)}


def _seeds(raw: Any, where: str) -> list[int]:
    if isinstance(raw, Mapping) and set(raw) == {"first", "count"}:
        first, count = raw["first"], raw["count"]
        if all(isinstance(x, int) and not isinstance(x, bool) for x in (first, count)):
            if first >= 0 and count >= 1:
                return list(range(first, first + count))
    elif isinstance(raw, list) and raw:
        if all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in raw):
            if len(set(raw)) == len(raw):
                return list(raw)
    raise ValueError(
        f"{where}: 'seeds' must be {{first: >= 0, count: >= 1}} or a list of distinct "
        f"integers >= 0, got {raw!r}"
    )


def _ttobench_spec(raw: Any, where: str) -> dict[str, Any]:
    keys = {"tracks", "max_interval_m", "deadline_factor"}
    if not isinstance(raw, Mapping) or set(raw) != keys:
        raise ValueError(f"{where}: 'ttobench' needs exactly {sorted(keys)}, got {raw!r}")
    tracks = raw["tracks"]
    if not isinstance(tracks, list) or not tracks or not all(isinstance(t, str) for t in tracks):
        raise ValueError(f"{where}: ttobench 'tracks' must be a list of track ids, got {tracks!r}")
    for field_name, minimum in (("max_interval_m", 0.0), ("deadline_factor", 1.0)):
        value = raw[field_name]
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(value) or value <= minimum:
            raise ValueError(
                f"{where}: ttobench {field_name!r} must be a number > {minimum:g}, "
                f"got {show(value)}"
            )
    return {
        "tracks": list(tracks),
        "max_interval_m": float(raw["max_interval_m"]),
        "deadline_factor": float(raw["deadline_factor"]),
    }


# ---------------------------------------------------------------------------- scoring
@dataclass
class SuiteRunner:
    """Scores drivers on suites; expert references and drivers are built once per vehicle
    and map and shared across models and suites of one run.

    Args:
        env_kwargs: Extra ``gym.make`` arguments for every item (recorded in each result).
        expert: Compare with the exact expert's replayed plan (``gap_pct``); without it the
            gaps are ``null``.
        progress: A progress bar on stderr (tqdm; off where stderr is not a terminal).
        configure: Called with every driver once it is loaded (the supervision options of
            ``limetime evaluate`` set the learned drivers' layers there).
        settings: What the caller changed about the drivers (recorded in each result).
    """

    env_kwargs: dict[str, Any] = field(default_factory=dict)
    expert: bool = True
    progress: bool = True
    configure: Callable[[Any], None] | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    _refs: dict[Any, Any] = field(default_factory=dict, repr=False)
    _drivers: dict[Any, Any] = field(default_factory=dict, repr=False)

    def driver(self, spec: str, item: SuiteItem) -> Any:
        """The driver of ``--model spec`` for ``item`` (a learned driver is one object for
        every vehicle; expert, plan and baseline drivers are built for the item's vehicle).

        Raises:
            ValueError: An unknown spec or a missing run folder (:func:`load_driver`).
        """
        from agents.drivers import SB3Driver, load_driver

        if spec in self._drivers:
            return self._drivers[spec]
        key = (spec, item.vehicle, item.efficiency_map)
        if key not in self._drivers:
            driver = load_driver(spec, item.config(self.env_kwargs))
            if self.configure is not None:
                self.configure(driver)
            self._drivers[spec if isinstance(driver, SB3Driver) else key] = driver
            return driver
        return self._drivers[key]

    def references(self, item: SuiteItem) -> Any:
        """The :class:`~agents.evaluate.ExpertReferences` of the item's vehicle and map, never
        raising (a route without a plan keeps its error); ``None`` without the expert."""
        if not self.expert:
            return None
        from agents.evaluate import ExpertReferences

        key = (item.vehicle, item.efficiency_map)
        if key not in self._refs:
            self._refs[key] = ExpertReferences(item.config(self.env_kwargs), False, quiet=True)
        return self._refs[key]

    def run(self, spec: str, suite: Suite) -> dict[str, Any]:
        """:func:`suite_result` of ``--model spec`` on every item of ``suite``."""
        from tqdm import tqdm

        from agents.drivers import SB3Driver

        rows = []
        layers: tuple[str, ...] | None = None
        start = time.perf_counter()
        items = tqdm(
            suite.items,
            desc=f"{suite.name} · {spec}",
            unit="trip",
            disable=None if self.progress else True,
            file=sys.stderr,
        )
        for item in items:
            row, driver = self._drive(spec, item)
            rows.append(row)
            if layers is None and isinstance(driver, SB3Driver):
                layers = driver.supervision.layers()
        wall = time.perf_counter() - start
        settings = {"env_kwargs": dict(self.env_kwargs), "expert_reference": self.expert}
        return suite_result(suite, spec, rows, layers, {**settings, **self.settings}, wall)

    def _drive(self, spec: str, item: SuiteItem) -> tuple[dict[str, Any], Any]:
        """One item: the expert reference first (timed apart), then the driver's trip (a
        driver that raises is recorded as ``status: error``, the suite goes on)."""
        from agents.drivers import current_route
        from agents.evaluate import evaluate_policy

        config = item.config(self.env_kwargs)
        refs = self.references(item)
        env = config.make(route=item.route)
        route = current_route(env)
        t0 = time.perf_counter()
        ref = None if refs is None else refs.get(route)
        t1 = time.perf_counter()
        driver, episode, error = None, None, None
        try:
            driver = self.driver(spec, item)
            episode = evaluate_policy(driver, env, 1, refs, seed=0, name=spec).episodes[0]
        except Exception as err:  # a driver that breaks on one trip fails that trip only
            error = f"{type(err).__name__}: {' '.join(str(err).split())}"
        finally:
            env.close()
        reference_error = None if refs is None else refs.error(route)
        row = _row(item, episode, ref, reference_error, error)
        row["reference_wall_s"] = round(t1 - t0, 3)
        row["wall_s"] = round(time.perf_counter() - t1, 3)
        return row, driver


ERROR = "error"
"""Row status of a trip whose driver raised (counted with the failed trips)."""


def _row(
    item: SuiteItem, e: Any, ref: Any, reference_error: str | None, error: str | None
) -> dict[str, Any]:
    """The per-trip row of :func:`suite_result`."""
    reference = None
    if ref is not None and ref.objective_MJ is not None:
        reference = {"objective_MJ": ref.objective_MJ, "arrival_s": ref.arrival_s}
    row: dict[str, Any] = {
        "id": item.id,
        "vehicle": item.vehicle,
        "map": item.efficiency_map,
        "length_m": float(item.route.length),
        "intervals": int(item.route.n),
        "deadline_s": float(item.route.trip_time),
        "status": ERROR if e is None else e.status,
        "verdict": f"error ({error})" if e is None else e.verdict,
        "gap_pct": None if e is None else e.gap_pct,
        "objective_MJ": None if e is None else e.objective_MJ,
        "energy_MJ": None if e is None else e.energy_MJ,
        "comfort_MJ": None if e is None else e.comfort_MJ,
        "arrival_s": None if e is None else e.arrival_s,
        "lateness_s": None if e is None else e.lateness_s,
        "interventions": None if e is None else e.interventions,
        "reference": reference,
        "reference_error": reference_error,
        "supervision": None if e is None else e.supervision,
        "error": error,
    }
    return row


SUITE_RESULT_KEYS = (
    "suite",
    "model",
    "settings",
    "items",
    "n_on_time",
    "on_time_rate",
    "n_completed",
    "n_failed",
    "status_counts",
    "mean_gap_pct",
    "median_gap_pct",
    "max_gap_pct",
    "n_gap",
    "mean_gap_on_time_pct",
    "n_gap_on_time",
    "objective_MJ",
    "failures",
    "n_no_reference",
    "no_reference",
    "supervision",
    "on_time_tolerance_s",
    "wall_s",
    "rows",
)
"""The keys of :func:`suite_result`, in order."""


def suite_result(
    suite: Suite,
    model: str,
    rows: list[dict[str, Any]],
    layers: tuple[str, ...] | None,
    settings: dict[str, Any],
    wall_s: float,
) -> dict[str, Any]:
    """The JSON of one model on one suite (:data:`SUITE_RESULT_KEYS`).

    ``suite`` is :meth:`Suite.header` (name, version, content hash). Trips: ``items``,
    ``n_on_time`` / ``on_time_rate`` (over every item: a failed trip is not on time),
    ``n_completed`` (on time or late), ``n_failed`` with ``failures`` (id, status, verdict
    of each failed or erroring trip) and ``status_counts``.

    Gaps [%] to the exact expert over the completed trips that have a reference (``n_gap`` of
    them): ``mean_gap_pct``, ``median_gap_pct``, ``max_gap_pct`` (the worst), late trips
    included as in :meth:`agents.evaluate.Evaluation.summary` (a late trip may use less
    energy than the on-time expert), and ``mean_gap_on_time_pct`` over the on-time trips only
    (``n_gap_on_time``); ``objective_MJ`` is the mean objective of the completed trips.
    ``no_reference`` lists the items without an expert objective and why (``n_no_reference``;
    ``null`` and an empty list when no expert was asked for).

    ``supervision``: for drivers with supervision layers, the layers switched on
    (``layers_on``), and per layer the intervals it changed the action in (``actions``, summed
    over trips), the trips it acted in (``trips``) and ``actions_per_trip``; ``null`` for
    drivers without layers. ``rows``: one per item (id, vehicle, map, status, verdict, gap,
    objective, arrival, lateness, the reference or ``null`` with its error, the supervision
    counts, wall times).
    """
    from agents.evaluate import FAILED_STATUSES, ON_TIME, ON_TIME_TOL_S, STATUSES

    failed = [r for r in rows if r["status"] in FAILED_STATUSES or r["status"] == ERROR]
    completed = [r for r in rows if r["status"] not in FAILED_STATUSES and r["status"] != ERROR]
    gaps = [r["gap_pct"] for r in completed if r["gap_pct"] is not None]
    on_time_gaps = [
        r["gap_pct"] for r in completed if r["status"] == ON_TIME and r["gap_pct"] is not None
    ]
    counts = {s: sum(r["status"] == s for r in rows) for s in (*STATUSES, ERROR)}
    objectives = [r["objective_MJ"] for r in completed if r["objective_MJ"] is not None]
    n_on_time = sum(r["status"] == ON_TIME for r in rows)
    missing = [
        {"id": r["id"], "error": r["reference_error"]} for r in rows if r["reference"] is None
    ]
    return {
        "suite": suite.header(),
        "model": model,
        "settings": settings,
        "items": len(rows),
        "n_on_time": n_on_time,
        "on_time_rate": n_on_time / len(rows) if rows else None,
        "n_completed": len(completed),
        "n_failed": len(failed),
        "status_counts": {s: n for s, n in counts.items() if n},
        "mean_gap_pct": float(np.mean(gaps)) if gaps else None,
        "median_gap_pct": float(np.median(gaps)) if gaps else None,
        "max_gap_pct": float(np.max(gaps)) if gaps else None,
        "n_gap": len(gaps),
        "mean_gap_on_time_pct": float(np.mean(on_time_gaps)) if on_time_gaps else None,
        "n_gap_on_time": len(on_time_gaps),
        "objective_MJ": float(np.mean(objectives)) if objectives else None,
        "failures": [{k: r[k] for k in ("id", "status", "verdict")} for r in failed],
        "n_no_reference": len(missing) if settings.get("expert_reference", True) else None,
        "no_reference": missing if settings.get("expert_reference", True) else [],
        "supervision": _supervision(rows, layers),
        "on_time_tolerance_s": ON_TIME_TOL_S,
        "wall_s": round(wall_s, 3),
        "rows": rows,
    }


def _supervision(rows: list[dict[str, Any]], layers: tuple[str, ...] | None) -> Any:
    """Per-layer totals of the rows' supervision counts (``None`` without layers)."""
    counted = [r["supervision"] for r in rows if r["supervision"] is not None]
    if layers is None and not counted:
        return None
    from limetime_env.supervision import SUPERVISION_LAYERS

    actions = {k: sum(c.get(k, 0) for c in counted) for k in SUPERVISION_LAYERS}
    return {
        "layers_on": list(layers or ()),
        "actions": actions,
        "trips": {k: sum(c.get(k, 0) > 0 for c in counted) for k in SUPERVISION_LAYERS},
        "actions_per_trip": {
            k: (actions[k] / len(counted) if counted else None) for k in SUPERVISION_LAYERS
        },
    }


def suite_table(results: list[dict[str, Any]]) -> str:
    """One line per model × suite with the key numbers, then the failed trips and the items
    without a reference, each on its own line."""
    titles = (
        "model",
        "suite",
        "trips",
        "on time",
        "failed",
        "no ref",
        "gap % mean",
        "median",
        "max",
        "on-time mean",
        "supervision (actions per trip)",
    )
    lines = [list(titles)]
    notes = []
    for r in results:
        s = r["suite"]
        lines.append(
            [
                r["model"],
                f"{s['name']} v{s['version']}",
                str(r["items"]),
                f"{r['n_on_time']}/{r['items']}",
                str(r["n_failed"]),
                "n/a" if r["n_no_reference"] is None else str(r["n_no_reference"]),
                _pct(r["mean_gap_pct"]),
                _pct(r["median_gap_pct"]),
                _pct(r["max_gap_pct"]),
                _pct(r["mean_gap_on_time_pct"]),
                _layers_text(r["supervision"]),
            ]
        )
        for f in r["failures"]:
            notes.append(f"  {r['model']} on {s['name']}: {f['id']} {f['verdict']}")
        for f in r["no_reference"]:
            if f["error"] is not None:
                notes.append(f"  {s['name']}: {f['id']} has no expert reference ({f['error']})")
    widths = [max(len(row[c]) for row in lines) for c in range(len(titles))]
    out = []
    for k, row in enumerate(lines):
        cells = [
            cell if c == len(titles) - 1 else (cell.ljust(w) if c < 2 else cell.rjust(w))
            for c, (cell, w) in enumerate(zip(row, widths, strict=True))
        ]
        out.append("  ".join(cells).rstrip())
        if k == 0:
            out.append("  ".join("-" * w for w in widths))
    if notes:
        out += ["", "failed trips and missing references:", *dict.fromkeys(notes)]
    return "\n".join(out)


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{x:+.2f}"


def _layers_text(supervision: dict[str, Any] | None) -> str:
    if supervision is None:
        return "none"
    per_trip = supervision["actions_per_trip"]
    on = supervision["layers_on"]
    parts = [f"{k} {per_trip[k]:.1f}" for k in on if per_trip.get(k) is not None]
    return ", ".join(parts) or "all off"
