"""Environment construction for training and evaluation: one :class:`EnvConfig`, one rule.

A route is named as everywhere in the project (:func:`limetime_env.resolve_route`: a preset such
as ``thesis-1``, ``ttobench:<id>`` or a JSON file), as ``random`` (``random:<seed>`` for a
fixed sampler seed): a :class:`RouteMixture` of the environment's ``RandomRouteSampler`` that
draws a new route at every reset, or as ``random-pool:COUNT[:SEED]``: a
:class:`~limetime_env.envs.sampler.RoutePool` of ``COUNT`` routes drawn once from the same
mixture with a generator seeded ``SEED`` (default 0), one of them picked at every reset (a
pick costs an index where a draw costs a route's construction and minimum running time; the
native vector env prepares each pool route once). Every environment of a run gets the same
pool. ``--map none`` gives the literature energy (no map).

Vectorisation. :func:`make_vec` builds a ``DummyVecEnv`` unless told otherwise: an environment
step is far cheaper than SubprocVecEnv's inter-process round trip, so the subprocesses cost
more than they parallelise; ``--vec-env subproc`` remains available for expensive environments
(e.g. TTOBench vehicles without a closed form). :func:`measure_vec_envs` measures both
(``python -m agents.envs``; ``benchmarks/bench_agents.py`` prints the table).
"""

from __future__ import annotations

import functools
import inspect
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from agents.hyperparams import ENV_ID
from limetime_env.cliutil import UsageError, show
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.route import Route, resolve_route
from limetime_env.vehicle import Vehicle

if TYPE_CHECKING:
    from limetime_env.envs.sampler import RoutePool

RANDOM = "random"
"""Route name that selects the random-route sampler."""

RANDOM_POOL = "random-pool"
"""Route word that selects a pool of random routes, ``random-pool:COUNT[:SEED]``."""

POOL_FORM = "random-pool:COUNT[:SEED] (COUNT >= 1 routes, SEED >= 0, e.g. random-pool:256:0)"
"""The valid form of the pool word, for error messages."""

VEC_ENV_CLASSES: dict[str, type[DummyVecEnv] | type[SubprocVecEnv]] = {
    "dummy": DummyVecEnv,
    "subproc": SubprocVecEnv,
}
"""``--vec-env`` choices."""


@dataclass(frozen=True)
class EnvConfig:
    """Everything needed to build the environment of a run.

    Attributes:
        route: Route name (see the module docstring) or ``random``/``random:<seed>``.
        vehicle: Vehicle preset name (``thesis``, ``gpops-virm6``, ``ttobench:<id>``).
        efficiency_map: Map preset or CSV path; ``None`` for the literature energy.
        env_kwargs: Further keyword arguments of ``gym.make("LiMETIME-v0", ...)``.
    """

    route: str = "thesis-1"
    vehicle: str = "thesis"
    efficiency_map: str | None = "thesis-table9"
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def is_random(self) -> bool:
        """Whether the route is drawn at random at each reset (``random``, or a pool)."""
        return self.route == RANDOM or self.route.startswith(RANDOM + ":") or self.is_pool

    @property
    def is_pool(self) -> bool:
        """Whether the route is a pool of random routes (``random-pool:COUNT[:SEED]``)."""
        return self.route == RANDOM_POOL or self.route.startswith(RANDOM_POOL + ":")

    def pool_spec(self) -> tuple[int, int]:
        """``(COUNT, SEED)`` of a ``random-pool:COUNT[:SEED]`` route (SEED 0 when left out).

        Raises:
            UsageError: Not of that form (naming the value and the valid form).
        """
        parts = self.route.split(":")
        ok = parts[0] == RANDOM_POOL and len(parts) in (2, 3)
        ok = ok and all(p.isascii() and p.isdigit() for p in parts[1:]) and int(parts[1]) >= 1
        if not ok:
            raise UsageError(f"route {self.route!r} must read {POOL_FORM}")
        return int(parts[1]), int(parts[2]) if len(parts) == 3 else 0

    def pool(self) -> RoutePool:
        """The pool of a ``random-pool:COUNT[:SEED]`` route: ``COUNT`` routes of the
        :class:`RouteMixture` drawn for the configured vehicle by a generator seeded ``SEED``
        (the same routes every time: built once per process, :func:`random_pool`)."""
        count, seed = self.pool_spec()
        return random_pool(count, seed, self.vehicle)

    def source(self, seed: int | None = None) -> Route | RouteMixture | RoutePool:
        """What the environment's ``route`` argument gets: the fixed route, the pool, or the
        sampler (``seed`` as in :meth:`sampler`)."""
        if self.is_pool:
            return self.pool()
        return self.sampler(seed) if self.is_random else self.route_obj()

    def vehicle_obj(self) -> Vehicle:
        """The :class:`Vehicle`."""
        return Vehicle.preset(self.vehicle)

    def map_obj(self) -> EfficiencyMap | None:
        """The :class:`EfficiencyMap`, or ``None``."""
        return None if self.efficiency_map is None else EfficiencyMap.load(self.efficiency_map)

    def route_obj(self) -> Route:
        """The fixed :class:`Route` (not for random routes)."""
        if self.is_random:
            raise ValueError("a random-route config has no fixed route; call sampler() instead")
        return resolve_route(self.route)

    def sampler(self, seed: int | None = None) -> RouteMixture:
        """The random-route sampler (``random:<seed>`` fixes its seed; else ``seed``, and
        ``None`` draws from the environment's ``np_random``); for a pool, the mixture its
        routes come from (``seed`` as for ``random``: evaluation routes are drawn fresh)."""
        _, _, text = self.route.partition(":")
        return RouteMixture(seed=int(text) if text and not self.is_pool else seed)

    def with_route(self, route: str) -> EnvConfig:
        """The same config on another route."""
        return EnvConfig(route, self.vehicle, self.efficiency_map, dict(self.env_kwargs))

    def make(self, seed: int | None = None, route: Route | None = None) -> gym.Env:
        """A single environment (``route`` overrides the configured one)."""
        import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)

        source: Route | RouteMixture | RoutePool | None = route
        if source is None:
            source = self.source(seed)
        env = gym.make(
            ENV_ID,
            route=source,
            vehicle=self.vehicle_obj(),
            efficiency_map=self.map_obj(),
            **self.env_kwargs,
        )
        if seed is not None:
            env.reset(seed=seed)
            env.action_space.seed(seed)
        return env

    def check(self, option: str = "--env-kwarg") -> None:
        """Resolve the vehicle, map and route (or the random sampler) and build the
        environment once, so that a bad name or ``env_kwargs`` entry fails here, before any
        work, with a message that names it.

        Raises:
            UsageError: Unknown ``env_kwargs`` key, unparsable ``random:<seed>`` or
                ``random-pool:COUNT[:SEED]``, or a value the environment refuses (named by
                ``option``).
            ValueError: Unknown route, vehicle or map (their own messages).
        """
        check_env_kwargs(self.env_kwargs, option)
        if self.is_pool:
            self.pool_spec()
        elif self.is_random:
            _, _, text = self.route.partition(":")
            if text and not text.isdigit():
                raise UsageError(
                    f"route {self.route!r}: the seed of random:<seed> must be an integer >= 0"
                )
        route = None if self.is_random else self.route_obj()
        self.vehicle_obj()
        self.map_obj()
        try:
            env = self.make(route=route)
        except (TypeError, ValueError) as err:
            given = ", ".join(f"{k}={show(v)}" for k, v in self.env_kwargs.items())
            raise UsageError(f"{option} {given or '(none)'}: {err}") from None
        env.close()

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-ready."""
        return {
            "route": self.route,
            "vehicle": self.vehicle,
            "efficiency_map": self.efficiency_map,
            "env_kwargs": dict(self.env_kwargs),
        }


@functools.lru_cache(maxsize=8)
def random_pool(count: int, seed: int, vehicle: str) -> RoutePool:
    """``count`` routes of :class:`RouteMixture` drawn once for vehicle preset ``vehicle`` by
    a generator seeded ``seed``, as a :class:`~limetime_env.envs.sampler.RoutePool` that
    draws from the environment's generator (cached: every environment of a run, and the
    check before it, share one pool)."""
    from limetime_env.envs.sampler import RoutePool

    return RoutePool.draw(RouteMixture(), count, seed, vehicle=Vehicle.preset(vehicle))


_SET_BY_CONFIG = ("route", "vehicle", "efficiency_map")
"""``gym.make`` arguments an :class:`EnvConfig` sets from its own fields."""


def env_kwarg_names() -> list[str]:
    """The ``gym.make("LiMETIME-v0", ...)`` arguments ``env_kwargs`` may set (the
    environment's constructor arguments less those :class:`EnvConfig` sets itself)."""
    from limetime_env.envs.limetime_env import LiMETIMEEnv

    names = inspect.signature(LiMETIMEEnv.__init__).parameters
    return sorted(n for n in names if n not in ("self", *_SET_BY_CONFIG))


def check_env_kwargs(kwargs: dict[str, Any], option: str = "--env-kwarg") -> None:
    """Refuse ``env_kwargs`` keys the environment does not take.

    Raises:
        UsageError: Naming the key and the valid ones.
    """
    valid = env_kwarg_names()
    for key in kwargs:
        if key in _SET_BY_CONFIG:
            raise UsageError(
                f"{option} {key}: set by its own option (--route, --vehicle, --map), "
                "not as an environment argument"
            )
        if key not in valid:
            raise UsageError(
                f"{option} {key}: unknown LiMETIME-v0 argument; valid: {', '.join(valid)}"
            )


class RouteMixture:
    """Random routes for generalist drivers: :class:`RandomRouteSampler` s that differ in their
    control-interval length, gradient spread and speed-limit layout, one drawn per route.

    The environment's sampler draws from one interval length, one gradient spread and
    deadlines of 1.1–1.5 times the minimum running time; a driver meant for any line must also
    see shorter and longer intervals, level lines and sustained climbs, lines with one speed
    limit throughout and lines with many, and tight and slack timetables (5 % to 140 %
    running-time supplement). The ranges (:data:`MIXTURE_RANGES`) were set wide enough to
    contain the thesis routes' deadline factors (1.08–1.96 of the minimum running time),
    interval lengths (400–750 m), gradients (up to ±10.2 ‰) held over sections of up to 6 km,
    and their single 180 km/h limit; no thesis route itself, nor its grade profile, is ever
    drawn or used for training.

    Args:
        seed: Seed of an own generator (same routes whatever the environment's seed), or
            ``None`` to draw from the generator the environment passes.
    """

    def __init__(self, seed: int | None = None) -> None:
        from limetime_env.envs import RandomRouteSampler

        r = MIXTURE_RANGES
        self.samplers = tuple(
            RandomRouteSampler(
                length_range=r["length_range"],
                interval_length=ds,
                gradient_section_range=r["gradient_section_range"],
                gradient_std=std,
                max_gradient=r["max_gradient"],
                limit_section_range=limit_sections,
                speed_limits_kmh=r["speed_limits_kmh"],
                time_factor_range=r["time_factor_range"],
            )
            for ds in r["interval_lengths"]
            for std in r["gradient_stds"]
            for limit_sections in r["limit_section_ranges"]
        )
        self.seed = seed
        self._rng = None if seed is None else np.random.default_rng(seed)

    def __repr__(self) -> str:
        return f"RouteMixture(seed={self.seed})"

    def __call__(self, np_random: np.random.Generator, vehicle: Vehicle | None = None) -> Route:
        """A new random route."""
        rng = self._rng if self._rng is not None else np_random
        sampler = self.samplers[int(rng.integers(len(self.samplers)))]
        return sampler(rng, vehicle)


MIXTURE_RANGES: dict[str, Any] = {
    "length_range": (5_000.0, 16_000.0),
    "interval_lengths": (400.0, 500.0, 600.0, 750.0),
    "gradient_section_range": (400.0, 6_000.0),
    "gradient_stds": (0.002, 0.005, 0.008),
    "max_gradient": 0.012,
    "limit_section_ranges": ((1_000.0, 8_000.0), (20_000.0, 20_000.0)),
    "speed_limits_kmh": (80.0, 100.0, 120.0, 140.0, 160.0, 180.0),
    "time_factor_range": (1.05, 2.4),
}
"""Ranges of :class:`RouteMixture`: lengths [m], interval lengths [m], gradient-section lengths
[m], gradient standard deviations and bound [-], speed-limit section lengths [m] (the second,
longer than any route, gives one limit for the whole line), limits [km/h], deadline over
minimum running time [-]."""


def make_vec(
    config: EnvConfig,
    n_envs: int,
    seed: int,
    vec_env: str = "dummy",
    incremental_action: Any = None,
    features: Any = None,
) -> VecEnv:
    """``n_envs`` monitored copies of the environment, seeded ``seed, seed+1, …``
    (wrapped in :class:`agents.features.FeatureWrapper` for ``features`` and
    :class:`agents.wrappers.IncrementalAction` when asked).

    Raises:
        ValueError: Unknown ``vec_env`` kind.
    """
    if vec_env not in VEC_ENV_CLASSES:
        raise ValueError(f"vec_env {vec_env!r} is not one of {sorted(VEC_ENV_CLASSES)}")
    factory = _Factory(config)
    from agents.wrappers import ActionMap

    wrap = _Wrap(ActionMap.of(incremental_action), features or None)
    return make_vec_env(
        factory, n_envs=n_envs, seed=seed, vec_env_cls=VEC_ENV_CLASSES[vec_env], wrapper_class=wrap
    )


@dataclass
class _Wrap:
    """The agent-side wrappers of a run (picklable, for SubprocVecEnv)."""

    mapping: Any
    features: Any

    def __call__(self, env: gym.Env) -> gym.Env:
        if self.features:
            from agents.features import FeatureWrapper

            env = FeatureWrapper(env, self.features)
        if self.mapping is not None:
            from agents.wrappers import IncrementalAction

            env = IncrementalAction(env, self.mapping.scale, self.mapping.deadzone)
        return env


@dataclass
class _Factory:
    """Picklable ``env_id`` callable for ``make_vec_env`` (SubprocVecEnv needs pickling)."""

    config: EnvConfig

    def __call__(self, **kwargs: Any) -> gym.Env:
        return self.config.make()


def measure_vec_envs(
    config: EnvConfig, n_envs_list: tuple[int, ...] = (1, 4, 8), steps: int = 2000
) -> list[dict[str, Any]]:
    """Environment steps per second (summed over envs) of DummyVecEnv and SubprocVecEnv."""
    rows = []
    for kind in VEC_ENV_CLASSES:
        for n in n_envs_list:
            venv = make_vec(config, n, seed=0, vec_env=kind)
            rng = np.random.default_rng(0)
            venv.reset()
            start = time.perf_counter()
            for _ in range(steps // n):
                venv.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
            rate = (steps // n) * n / (time.perf_counter() - start)
            venv.close()
            rows.append({"vec_env": kind, "n_envs": n, "steps_per_s": round(rate)})
    return rows


if __name__ == "__main__":
    import torch

    torch.set_num_threads(1)
    for row in measure_vec_envs(EnvConfig()):
        print(f"{row['vec_env']:>8} n_envs={row['n_envs']:>2} {row['steps_per_s']:>8} steps/s")
