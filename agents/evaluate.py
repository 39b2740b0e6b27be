"""Score drivers on LiMETIME-v0 the same way: one :func:`evaluate_policy`, stable JSON keys.

Every number is measured by the environment (exact dynamics, battery energy from the map), for
agents, the expert and the baselines alike. The yardstick is the **exact expert's plan on the
same route, replayed open-loop through the same environment** (:func:`expert_reference`):
``gap_pct = 100 · (objective − objective_expert) / objective_expert``.

Each trip ends with a :data:`STATUSES` entry. ``"on time"`` and ``"late"`` trips are
*completed*; the others *failed* (the environment's Episode End and ``info`` keys): the train
``"stalled"`` before the stopping point (``info["stalled"]``), ``"not arrived"`` (the episode
was truncated before the stopping point), it ``"overrun"`` the stopping point faster than
``v_end`` (``info["overrun"]``), or it went ``"overspeed"`` above a limit that full braking
could not keep (``info["overspeed"]``). A failed trip is not a trip: its energy, comfort,
objective and gap are ``null``, as are its arrival and lateness when it never reached the
stopping point, and means never count it (``n_failed`` counts it instead). On time is
``arrival ≤ T +`` :data:`ON_TIME_TOL_S`.

Summary keys (``limetime evaluate --json``; mean over episodes unless said otherwise; ``null``
where the value does not exist, never ``NaN``):

===================== ======== ==============================================================
key                   unit     meaning
===================== ======== ==============================================================
model                 –        the ``--model`` string
route                 –        route name (``"<k routes>"`` when episodes cover several)
episodes              –        number of episodes
energy_MJ             MJ       battery energy (returned energy counted negative); mean over
                               the completed trips
comfort_MJ            MJ       ``λ Σ|u_i − u_{i−1}|`` (SPEC §5); over the completed trips
objective_MJ          MJ       energy + comfort (the expert's objective); completed trips
arrival_s             s        exact arrival time; over the completed trips
deadline_s            s        the route's time limit T
lateness_s            s        ``max(0, arrival − T)``; over the completed trips
interventions         –        intervals where train protection changed the force
on_time_rate          –        share of episodes with arrival ≤ T + ``on_time_tolerance_s``
                               that did not fail
failure_rate          –        share of episodes that failed (stalled, not arrived, overran
                               the stop, or exceeded a limit that full braking could not keep)
return                –        episode return with the environment's reward weights
expert_objective_MJ   MJ       the exact expert's objective on the same route(s)
gap_pct               %        the objective gap to the expert, mean over the completed trips
                               (``null`` if every trip failed or no expert was asked for)
status                –        the episodes' common :data:`STATUSES` entry, or ``"mixed"``
status_counts         –        episodes per status (statuses that occur)
n_completed           –        completed trips (on time or late): what the means count
n_failed              –        failed trips (``episodes − n_completed``)
on_time_tolerance_s   s        :data:`ON_TIME_TOL_S`
verdict               –        the outcome in words, e.g. ``failed (stalled at 1757.9 m)``
===================== ======== ==============================================================

``episodes_detail`` (list) repeats the trip keys per episode (with ``status`` and ``verdict``,
where the episode ended — ``end_position_m``, ``end_time_s`` —, the battery energy it used,
``energy_used_MJ``, whatever its status, and the worst ``overspeed_mps`` and ``overrun_mps``),
with the speed profile (``positions_m``, ``speeds_mps``, ``times_s`` at the nodes), the
forces (``forces_N``) and, for drivers with supervision layers
(:class:`agents.drivers.SB3Driver`, driving the environment wrapped in
:func:`limetime_env.supervision.supervise`), ``supervision``: per layer of
:data:`limetime_env.supervision.SUPERVISION_LAYERS` the intervals in which it changed the action
(``info["supervision_counts"]``; all 0 with every layer off, ``null`` for drivers without
layers).

Evaluation suites (fixed, versioned sets of routes, vehicles and maps) are run by
:mod:`agents.suites`.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from agents.drivers import Driver, PlanDriver, current_route, route_key
from agents.drivers import solve_exact_plan as _solve
from agents.envs import EnvConfig
from limetime_env.route import Route
from limetime_env.supervision import SupervisionConfig, is_supervised, supervise

ON_TIME_TOL_S = 1.0
"""The on-time rule of evaluated drivers [s]: a trip arriving at most this long after the
deadline T counts as on time (README, "RL drivers"). Learned drivers time their arrival to
about a second; the exact expert's own plans are checked much tighter, to
``expert.validate.ARRIVAL_TOL`` (0.05 s), by ``limetime solve``. Every verdict and summary
states the tolerance it used (``on_time_tolerance_s``)."""

ON_TIME, LATE = "on time", "late"
STALLED, NOT_ARRIVED, OVERRUN, OVERSPEED = "stalled", "not arrived", "overrun", "overspeed"
STATUSES = (ON_TIME, LATE, STALLED, NOT_ARRIVED, OVERRUN, OVERSPEED)
"""How a trip can end: completed (on time, late) or failed (the rest)."""
FAILED_STATUSES = frozenset({STALLED, NOT_ARRIVED, OVERRUN, OVERSPEED})

SUMMARY_KEYS = (
    "model",
    "route",
    "episodes",
    "energy_MJ",
    "comfort_MJ",
    "objective_MJ",
    "arrival_s",
    "deadline_s",
    "lateness_s",
    "interventions",
    "on_time_rate",
    "failure_rate",
    "return",
    "expert_objective_MJ",
    "gap_pct",
    "status",
    "status_counts",
    "n_completed",
    "n_failed",
    "on_time_tolerance_s",
    "verdict",
)
"""The stable keys of :meth:`Evaluation.summary` (see the module docstring)."""


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluated trip (see the module docstring for the fields).

    Trip numbers that do not exist are ``None``: energy, comfort and objective of a failed
    trip, arrival and lateness of a trip that never reached the stopping point, the gap
    without an expert reference. ``energy_used_MJ`` is the battery energy measured up to
    ``end_position_m`` whatever the status.
    """

    route: str
    energy_MJ: float | None
    comfort_MJ: float | None
    objective_MJ: float | None
    arrival_s: float | None
    deadline_s: float
    lateness_s: float | None
    interventions: int
    on_time: bool
    failed: bool
    episode_return: float
    expert_objective_MJ: float | None = None
    gap_pct: float | None = None
    status: str = ON_TIME
    end_position_m: float | None = None
    end_time_s: float | None = None
    energy_used_MJ: float | None = None
    overspeed_mps: float = 0.0
    overspeed_at_m: float | None = None
    overrun_mps: float = 0.0
    on_time_tolerance_s: float = ON_TIME_TOL_S
    positions_m: list[float] = field(default_factory=list)
    speeds_mps: list[float] = field(default_factory=list)
    times_s: list[float] = field(default_factory=list)
    forces_N: list[float] = field(default_factory=list)
    supervision: dict[str, int] | None = None

    @property
    def verdict(self) -> str:
        """The trip's outcome in words (:func:`episode_verdict`)."""
        return episode_verdict(self)

    def to_dict(self) -> dict[str, Any]:
        """The JSON row of this trip (its fields and ``verdict``)."""
        return {**asdict(self), "verdict": self.verdict}


def episode_verdict(e: EpisodeResult) -> str:
    """``on time``, ``arrived 12.3 s late``, ``failed (stalled at 1757.9 m)``, …"""
    if e.status == ON_TIME:
        return ON_TIME
    if e.status == LATE:
        return f"arrived {_num(e.lateness_s, '.1f')} s late"
    return f"failed ({failure_text(e)})"


def failure_text(e: EpisodeResult) -> str:
    """What went wrong on a failed trip, e.g. ``stalled at 1757.9 m``."""
    at = _num(e.end_position_m, ".1f")
    if e.status == STALLED:
        return f"stalled at {at} m"
    if e.status == NOT_ARRIVED:
        return f"not arrived: ended at {at} m"
    if e.status == OVERRUN:
        return f"overran the stop at {e.overrun_mps:.2f} m/s"
    return f"{e.overspeed_mps:.2f} m/s over a limit at {_num(e.overspeed_at_m, '.1f')} m"


def _num(x: float | None, fmt: str) -> str:
    return "?" if x is None else format(x, fmt)


@dataclass(frozen=True)
class Evaluation:
    """Episodes of one driver."""

    model: str
    episodes: tuple[EpisodeResult, ...]

    def summary(self) -> dict[str, Any]:
        """Means over episodes under :data:`SUMMARY_KEYS`, plus ``episodes_detail``.

        Trip numbers are means over the completed trips (``n_completed``), failures are
        counted apart (``n_failed``); a mean over no trip is ``None``.
        """
        eps = self.episodes
        done = [e for e in eps if not e.failed]
        routes = sorted({e.route for e in eps})

        def mean(name: str, over: list[EpisodeResult] | tuple[EpisodeResult, ...]) -> float | None:
            values = [getattr(e, name) for e in over]
            if not values or any(v is None for v in values):
                return None
            value = float(np.mean(values))
            return value if math.isfinite(value) else None

        counts = Counter(e.status for e in eps)
        out: dict[str, Any] = {
            "model": self.model,
            "route": routes[0] if len(routes) == 1 else f"<{len(routes)} routes>",
            "episodes": len(eps),
            "energy_MJ": mean("energy_MJ", done),
            "comfort_MJ": mean("comfort_MJ", done),
            "objective_MJ": mean("objective_MJ", done),
            "arrival_s": mean("arrival_s", done),
            "deadline_s": mean("deadline_s", eps),
            "lateness_s": mean("lateness_s", done),
            "interventions": mean("interventions", eps),
            "on_time_rate": float(np.mean([e.on_time for e in eps])) if eps else None,
            "failure_rate": float(np.mean([e.failed for e in eps])) if eps else None,
            "return": mean("episode_return", eps),
            "expert_objective_MJ": mean("expert_objective_MJ", eps),
            "gap_pct": mean("gap_pct", done),
            "status": (next(iter(counts)) if len(counts) == 1 else "mixed") if eps else None,
            "status_counts": {s: counts[s] for s in STATUSES if counts[s]},
            "n_completed": len(done),
            "n_failed": len(eps) - len(done),
            "on_time_tolerance_s": ON_TIME_TOL_S,
            "verdict": summary_verdict(eps),
        }
        out["episodes_detail"] = [e.to_dict() for e in eps]
        return out


def summary_verdict(eps: tuple[EpisodeResult, ...] | list[EpisodeResult]) -> str:
    """The outcome of several trips in words: one trip's verdict, or counts with the worst
    lateness and the first failure of each kind (``3 of 5 on time, 1 late (up to 2.1 s),
    1 failed (stalled at 1757.9 m on thesis-4)``)."""
    if not eps:
        return "no trip"
    if len(eps) == 1:
        return eps[0].verdict
    n_on = sum(e.status == ON_TIME for e in eps)
    parts = [f"{n_on} of {len(eps)} on time"]
    late = [e for e in eps if e.status == LATE]
    if late:
        worst = max(e.lateness_s or 0.0 for e in late)
        parts.append(f"{len(late)} late (up to {worst:.1f} s)")
    kinds = []
    for status in STATUSES[2:]:
        failed = [e for e in eps if e.status == status]
        if len(failed) == 1:
            kinds.append(f"{failure_text(failed[0])} on {failed[0].route}")
        elif failed:
            kinds.append(
                f"{len(failed)} {status}, first {failure_text(failed[0])} on {failed[0].route}"
            )
    n_failed = sum(e.failed for e in eps)
    if n_failed:
        parts.append(f"{n_failed} failed ({'; '.join(kinds)})")
    return ", ".join(parts)


def run_episode(
    driver: Driver, env: gym.Env, seed: int | None = None, options: dict[str, Any] | None = None
) -> tuple[EpisodeResult, Route]:
    """Drive one episode; returns its result (without the expert comparison) and its route.

    A driver with a ``supervision`` config (:class:`agents.drivers.SB3Driver`) drives ``env``
    wrapped in its layers (:func:`limetime_env.supervision.supervise`, unless ``env`` is
    supervised already); the result's ``supervision`` is the last ``info``'s per-layer counts.
    """
    supervision = getattr(driver, "supervision", None)
    if isinstance(supervision, SupervisionConfig) and not is_supervised(env):
        env = supervise(env, supervision)  # the wrappers stay open: the caller closes env
    obs, info = env.reset(seed=seed, options=options)
    route = current_route(env)
    driver.reset(env)
    infos = [info]
    total = 0.0
    done = False
    while not done:
        action = driver.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        infos.append(info)
        done = terminated or truncated
    result = _episode_result(route, infos, total)
    counts = infos[-1].get("supervision_counts")
    if counts is None:  # a driver that supervises itself, if any
        counts = getattr(driver, "supervision_counts", None)
    if counts is not None:
        result = _with(result, supervision={k: int(v) for k, v in counts.items()})
    return result, route


def trip_status(infos: list[dict[str, Any]], trip_time: float) -> str:
    """The :data:`STATUSES` entry of an episode from the environment's ``info`` dicts (reset
    first): a stall first, then no arrival, an overrun, an overspeed; else on time or late."""
    steps, last = infos[1:], infos[-1]
    if bool(last.get("stalled", False)):
        return STALLED
    arrival = _arrival_time(last)
    if arrival is None:
        return NOT_ARRIVED
    if float(last.get("overrun", 0.0)) > 0.0:
        return OVERRUN
    if any(float(i.get("overspeed", 0.0)) > 0.0 for i in steps):
        return OVERSPEED
    return ON_TIME if arrival <= trip_time + ON_TIME_TOL_S else LATE


def _arrival_time(last: dict[str, Any]) -> float | None:
    """The exact arrival time in the episode's last ``info``, ``None`` if the train never
    reached the stopping point."""
    if "arrival_time" in last:
        arrival = last["arrival_time"]
        return None if arrival is None else float(arrival)
    arrived = last.get("arrived", not last.get("stalled", False))
    return float(last["t"]) if arrived else None


def _episode_result(route: Route, infos: list[dict[str, Any]], total: float) -> EpisodeResult:
    """Metrics of an episode from the environment's ``info`` dicts (reset first)."""
    steps = infos[1:]
    last = infos[-1]
    status = trip_status(infos, route.trip_time)
    failed = status in FAILED_STATUSES
    energy = float(last.get("battery_energy", 0.0)) / 1e6
    comfort = float(sum(i["costs"]["comfort"] for i in steps))
    arrival = _arrival_time(last)
    over = [(float(i.get("overspeed", 0.0)), float(i["position"])) for i in steps]
    worst_over = max(over, default=(0.0, None))
    interventions = int(sum(bool(i.get("intervention_kind")) for i in steps))
    return EpisodeResult(
        route=route.name,
        energy_MJ=None if failed else energy,
        comfort_MJ=None if failed else comfort,
        objective_MJ=None if failed else energy + comfort,
        arrival_s=arrival,
        deadline_s=float(route.trip_time),
        lateness_s=None if arrival is None else max(0.0, arrival - route.trip_time),
        interventions=interventions,
        on_time=status == ON_TIME,
        failed=failed,
        episode_return=total,
        status=status,
        end_position_m=float(last["position"]),
        end_time_s=float(last["t"]),
        energy_used_MJ=energy,
        overspeed_mps=worst_over[0],
        overspeed_at_m=worst_over[1] if worst_over[0] > 0.0 else None,
        overrun_mps=float(last.get("overrun", 0.0)),
        positions_m=[float(i["position"]) for i in infos],
        speeds_mps=[float(i["v"]) for i in infos],
        times_s=[float(i["t"]) for i in infos],
        forces_N=[float(i["u"]) for i in steps],
    )


class ExpertReferences:
    """The exact expert's objective per route, measured by replaying its plan in the env
    (solved once per route and cached).

    When the references are not ``required``, a route without one keeps the reason in
    :meth:`error` (the expert's message, or the failed replay's verdict).
    """

    def __init__(self, config: EnvConfig, required: bool = True, quiet: bool = False) -> None:
        self.config = config
        self.required = required
        self.quiet = quiet
        self._cache: dict[Any, EpisodeResult | None] = {}
        self._errors: dict[Any, str] = {}

    def error(self, route: Route) -> str | None:
        """Why ``route`` has no reference objective (``None`` if it has one or was not asked)."""
        return self._errors.get(route_key(route))

    def get(self, route: Route) -> EpisodeResult | None:
        """The replayed plan's :class:`EpisodeResult` on ``route``.

        Returns ``None`` instead of raising when the expert cannot solve (not installed, or
        no plan) and the references are not ``required``.
        """
        key = route_key(route)
        if key not in self._cache:
            try:
                plan = _solve(route, self.config.vehicle_obj(), self.config.map_obj())
            except Exception as err:  # the expert is optional while training
                if self.required:
                    raise
                self._errors[key] = f"{type(err).__name__}: {err}"
                if not self.quiet:
                    warnings.warn(f"no expert reference for {route.name!r}: {err}", stacklevel=2)
                self._cache[key] = None
                return None
            driver = PlanDriver(plan, self.config.vehicle_obj(), name="plan")
            env = self.config.make(route=route)
            ref, _ = run_episode(driver, env)
            env.close()
            if ref.failed:
                self._errors[key] = f"the exact expert's plan replayed {ref.verdict}"
                if not self.quiet:
                    warnings.warn(
                        f"the exact expert's plan replayed on {route.name!r} {ref.verdict}: "
                        "no objective to compare with",
                        stacklevel=2,
                    )
            self._cache[key] = ref
        return self._cache[key]


def evaluate_policy(
    driver: Driver,
    env: gym.Env,
    n_episodes: int = 1,
    references: ExpertReferences | None = None,
    seed: int | None = None,
    name: str | None = None,
) -> Evaluation:
    """Run ``n_episodes`` episodes of ``driver`` on ``env`` and compare with the expert.

    Args:
        driver: The driver (see :mod:`agents.drivers`).
        env: The environment; with a random-route sampler each episode drives a new route.
        n_episodes: Number of episodes.
        references: Expert references for ``gap_pct`` (``None``: no comparison; a failed
            trip, or a reference whose replay failed, has no gap).
        seed: Seed of the first reset (episode ``k`` resets with ``seed + k``); ``None``
            continues the environment's random stream.
        name: Model name in the summary (default: ``driver.name``).
    """
    episodes = []
    for k in range(n_episodes):
        result, route = run_episode(driver, env, None if seed is None else seed + k)
        ref = None if references is None else references.get(route)
        expert = None if ref is None else ref.objective_MJ
        if expert is not None:
            own = result.objective_MJ  # None for a failed trip: no gap
            gap = None if own is None or expert == 0.0 else 100.0 * (own - expert) / abs(expert)
            result = _with(result, expert_objective_MJ=expert, gap_pct=gap)
        episodes.append(result)
    label = name if name else getattr(driver, "name", "driver")
    return Evaluation(label, tuple(episodes))


def evaluate_on_routes(
    driver: Driver,
    config: EnvConfig,
    routes: list[str] | list[Route],
    references: ExpertReferences | None = None,
    n_episodes: int = 1,
    name: str | None = None,
) -> Evaluation:
    """:func:`evaluate_policy` on each route in turn, pooled into one :class:`Evaluation`."""
    episodes: list[EpisodeResult] = []
    label = name if name else getattr(driver, "name", "driver")
    for r in routes:
        route = r if isinstance(r, Route) else config.with_route(r).route_obj()
        env = config.make(route=route)
        episodes += evaluate_policy(driver, env, n_episodes, references, seed=0).episodes
        env.close()
    return Evaluation(label, tuple(episodes))


def _with(result: EpisodeResult, **changes: Any) -> EpisodeResult:
    data = asdict(result)
    data.update(changes)
    return EpisodeResult(**data)
