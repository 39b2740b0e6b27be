"""Seeded random routes for training on many trips: :class:`RandomRouteSampler`, and a fixed
list of routes drawn from at every reset: :class:`RoutePool`.

A sampled route is built the way real lines are described: a length, sections of constant
gradient, sections of constant speed limit (their change points need not coincide; they are
merged), cut into control intervals, and a deadline that is feasible by construction: the
continuous-control minimum running time of the route times a random factor (by default in
``[1.1, 1.5]``, the range of running-time supplements of real timetables and tighter).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from limetime_env.constants import KMH
from limetime_env.envs.course import minimum_running_time
from limetime_env.route import Route, Segment, resolve_route
from limetime_env.vehicle import Vehicle

MAX_DRAWS = 100
"""Drafts tried before giving up on settings the vehicle cannot drive."""


class RandomRouteSampler:
    """Draws realistic random routes: ``sampler(np_random) -> Route``.

    Randomness comes from the generator passed in (the environment's ``np_random``), unless
    ``seed`` is given: then the sampler owns a generator seeded once, and draws the same
    sequence of routes whatever the environment's seed.

    Args:
        vehicle: Vehicle (or preset name) whose minimum running time sets the deadline;
            ``None`` (default) uses the environment's vehicle, or the thesis vehicle when the
            sampler is called on its own.
        length_range: Route length [m], drawn uniformly and rounded to 10 m.
        interval_length: Maximum control-interval length [m]; sections are cut into equal
            intervals no longer than this.
        gradient_section_range: Length [m] of a constant-gradient section, uniform.
        gradient_std: Standard deviation of a section's gradient [-] (normal, mean 0).
        max_gradient: Gradients are clipped to ``±max_gradient`` [-].
        flat_probability: Probability that a gradient section is level.
        limit_section_range: Length [m] of a constant-speed-limit section, uniform.
        speed_limits_kmh: Speed limits to choose from [km/h]; those above the vehicle's maximum
            speed are dropped (the maximum speed itself is used if none is left).
        time_factor_range: Deadline as a multiple of the minimum running time, uniform.
        seed: Seed of the sampler's own generator (see above), or ``None``.

    Raises:
        ValueError: A range that is empty or non-positive, a factor below 1.
    """

    def __init__(
        self,
        vehicle: Vehicle | str | None = None,
        *,
        length_range: tuple[float, float] = (3_000.0, 20_000.0),
        interval_length: float = 500.0,
        gradient_section_range: tuple[float, float] = (400.0, 3_000.0),
        gradient_std: float = 0.006,
        max_gradient: float = 0.02,
        flat_probability: float = 0.3,
        limit_section_range: tuple[float, float] = (1_000.0, 8_000.0),
        speed_limits_kmh: tuple[float, ...] = (60.0, 80.0, 100.0, 120.0, 140.0, 160.0),
        time_factor_range: tuple[float, float] = (1.1, 1.5),
        seed: int | None = None,
    ) -> None:
        self.vehicle = Vehicle.preset(vehicle) if isinstance(vehicle, str) else vehicle
        self.length_range = _range("length_range", length_range, 0.0)
        self.interval_length = _range("interval_length", (interval_length,) * 2, 0.0)[0]
        self.gradient_section_range = _range("gradient_section_range", gradient_section_range, 0.0)
        self.limit_section_range = _range("limit_section_range", limit_section_range, 0.0)
        self.time_factor_range = _range("time_factor_range", time_factor_range, 1.0)
        for name, value in (("gradient_std", gradient_std), ("max_gradient", max_gradient)):
            if not (math.isfinite(value) and 0.0 <= value <= 0.5):
                raise ValueError(f"{name} must be in [0, 0.5], got {value!r}")
        if not 0.0 <= flat_probability <= 1.0:
            raise ValueError(f"flat_probability must be in [0, 1], got {flat_probability!r}")
        limits = tuple(float(x) for x in speed_limits_kmh)
        if not limits or not all(math.isfinite(x) and x > 0 for x in limits):
            raise ValueError(f"speed_limits_kmh must be positive speeds, got {speed_limits_kmh!r}")
        self.gradient_std = float(gradient_std)
        self.max_gradient = float(max_gradient)
        self.flat_probability = float(flat_probability)
        self.speed_limits_kmh = limits
        self.seed = seed
        self._rng = None if seed is None else np.random.default_rng(seed)

    def __repr__(self) -> str:
        name = None if self.vehicle is None else self.vehicle.name
        return (
            f"RandomRouteSampler(vehicle={name!r}, length_range={self.length_range}, "
            f"interval_length={self.interval_length}, seed={self.seed})"
        )

    def __call__(self, np_random: np.random.Generator, vehicle: Vehicle | None = None) -> Route:
        """A new random route.

        Args:
            np_random: Generator to draw from (ignored when the sampler has its own seed).
            vehicle: The environment's vehicle, used when the sampler has none.

        Raises:
            ValueError: :data:`MAX_DRAWS` drafts in a row the vehicle cannot drive (climbs
                beyond its traction, descents beyond its brakes): the settings do not suit it.
        """
        rng = self._rng if self._rng is not None else np_random
        veh = self.vehicle or vehicle or Vehicle.preset("thesis")
        for _ in range(MAX_DRAWS):
            draft = self._draft(rng, veh)
            t_min = minimum_running_time(draft, veh)
            if math.isfinite(t_min):
                break
        else:
            raise ValueError(
                f"{self!r}: {MAX_DRAWS} random routes in a row cannot be driven by vehicle "
                f"{veh.name!r}; lower max_gradient / gradient_std or pick a stronger vehicle"
            )
        factor = float(rng.uniform(*self.time_factor_range))
        trip_time = math.ceil(t_min * factor * 10.0) / 10.0
        return draft.replace(
            trip_time=trip_time,
            description=(
                f"Random route: {draft.length:g} m in {draft.n} sections, deadline {factor:.3f} "
                f"× minimum running time {t_min:.1f} s ({veh.name})."
            ),
            metadata={
                "sampler": repr(self),
                "vehicle": veh.name,
                "minimum_running_time_s": t_min,
                "time_factor": factor,
            },
        ).split(self.interval_length)

    def _draft(self, rng: np.random.Generator, veh: Vehicle) -> Route:
        """Length, gradient sections and speed-limit sections, merged (deadline not yet set)."""
        length = round(float(rng.uniform(*self.length_range)) / 10.0) * 10.0
        grad_cuts = self._sections(rng, length, self.gradient_section_range)
        g_max = self.max_gradient
        grad_values = [
            0.0
            if rng.random() < self.flat_probability
            else round(float(np.clip(rng.normal(0.0, self.gradient_std), -g_max, g_max)), 4)
            for _ in grad_cuts
        ]
        lim_cuts = self._sections(rng, length, self.limit_section_range)
        allowed = [x * KMH for x in self.speed_limits_kmh if x * KMH <= veh.max_speed]
        allowed = allowed or [veh.max_speed]
        lim_values = [float(allowed[int(rng.integers(len(allowed)))]) for _ in lim_cuts]
        segments = _merge(length, grad_cuts, grad_values, lim_cuts, lim_values)
        return Route(name="random", segments=segments, trip_time=1.0)

    @staticmethod
    def _sections(
        rng: np.random.Generator, length: float, section_range: tuple[float, float]
    ) -> list[float]:
        """Change points ``0 = p_0 < p_1 < … < length`` of sections drawn from the range."""
        cuts = [0.0]
        while True:
            nxt = cuts[-1] + round(float(rng.uniform(*section_range)) / 10.0) * 10.0
            if nxt >= length - 10.0:
                break
            cuts.append(nxt)
        return cuts


class RoutePool:
    """A fixed list of routes, one drawn uniformly at every reset: ``pool(np_random) -> Route``.

    Like a sampler it is given as the environment's ``route`` argument; the single and the
    native vector environment draw the same route for the same seed (:meth:`index`: one
    ``random()`` of the generator). The vector environment prepares each route's
    data once, so a reset onto a pool route costs an index, not a route's preparation (a
    :class:`RandomRouteSampler` draw computes a minimum running time, tens of ms):
    :meth:`draw` fills a pool from a sampler once.

    Args:
        routes: Routes, or anything :func:`limetime_env.route.resolve_route` accepts (preset
            names, ``ttobench:<id>``, JSON paths).
        seed: Seed of the pool's own generator (the same sequence of routes whatever the
            environment's seed), or ``None`` to draw from the generator the environment passes.

    Raises:
        ValueError: No routes, or a name that does not resolve (its own message).
    """

    def __init__(self, routes: Sequence[Route | str | Path], seed: int | None = None) -> None:
        if isinstance(routes, str | Path | Route) or not len(routes):
            raise ValueError(f"routes must be a non-empty list of routes, got {routes!r}")
        self.routes = tuple(r if isinstance(r, Route) else resolve_route(r) for r in routes)
        self.seed = seed
        self._rng = None if seed is None else np.random.default_rng(seed)

    @classmethod
    def draw(
        cls,
        sampler: Callable[..., Route],
        count: int,
        seed: int,
        vehicle: Vehicle | None = None,
        pool_seed: int | None = None,
    ) -> RoutePool:
        """A pool of ``count`` routes drawn once from ``sampler`` with a generator seeded
        ``seed`` (``sampler(rng)``, or ``sampler(rng, vehicle)`` when ``vehicle`` is given);
        ``pool_seed`` is the pool's own seed (see the class)."""
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValueError(f"count must be an integer >= 1, got {count!r}")
        rng = np.random.default_rng(seed)
        draws = [sampler(rng) if vehicle is None else sampler(rng, vehicle) for _ in range(count)]
        return cls(draws, seed=pool_seed)

    def __len__(self) -> int:
        return len(self.routes)

    def __repr__(self) -> str:
        names = ", ".join(r.name for r in self.routes[:3]) + (", …" if len(self) > 3 else "")
        return f"RoutePool([{names}] ({len(self)} routes), seed={self.seed})"

    def index(self, np_random: np.random.Generator) -> int:
        """The index of the next route, ``⌊U · len(pool)⌋`` for one ``U = random()`` (uniform
        to within ``len(pool) / 2⁵³``; a third of the cost of ``integers``), from the pool's
        own generator when it has a seed, else from ``np_random``."""
        rng = self._rng if self._rng is not None else np_random
        return int(rng.random() * len(self.routes))

    def indices(self, generators: Sequence[np.random.Generator]) -> list[int]:
        """:meth:`index` for each generator in turn (the draws of many environments' resets,
        in that order)."""
        count = len(self.routes)
        if self._rng is not None:
            own = self._rng
            return [int(own.random() * count) for _ in generators]
        return [int(rng.random() * count) for rng in generators]

    def __call__(self, np_random: np.random.Generator, vehicle: Any = None) -> Route:
        """The next route (:meth:`index`); ``vehicle`` is ignored (the routes are given)."""
        return self.routes[self.index(np_random)]


def _merge(
    length: float,
    grad_cuts: list[float],
    grads: list[float],
    lim_cuts: list[float],
    lims: list[float],
) -> tuple[Segment, ...]:
    """Segments of constant gradient and limit from two sets of change points."""
    points = sorted(set(grad_cuts) | set(lim_cuts))
    ends = points[1:] + [length]
    segments = []
    for start, end in zip(points, ends, strict=True):
        g = grads[int(np.searchsorted(grad_cuts, start, side="right")) - 1]
        v = lims[int(np.searchsorted(lim_cuts, start, side="right")) - 1]
        segments.append(Segment(length=end - start, gradient=g, speed_limit=v))
    return tuple(segments)


def _range(name: str, values: tuple[float, float], minimum: float) -> tuple[float, float]:
    """A validated ``(lo, hi)`` with ``minimum ≤ lo ≤ hi`` (``minimum`` exclusive when 0)."""
    try:
        lo, hi = (float(x) for x in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi), got {values!r}") from None
    ok = math.isfinite(lo) and math.isfinite(hi) and lo <= hi
    ok = ok and (lo > minimum if minimum == 0.0 else lo >= minimum)
    if not ok:
        bound = "> 0" if minimum == 0.0 else f">= {minimum}"
        raise ValueError(f"{name} must be finite with {bound} lo <= hi, got {values!r}")
    return lo, hi
