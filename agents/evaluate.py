"""Score drivers on LiMETIME-v0 the same way: one :func:`evaluate_policy`, stable JSON keys.

Every number is measured by the environment (exact dynamics, battery energy from the map), for
agents, the expert and the baselines alike. The yardstick is the **exact expert's plan on the
same route, replayed open-loop through the same environment** (:func:`expert_reference`):
``gap_pct = 100 · (objective − objective_expert) / objective_expert``.

Summary keys (``limetime evaluate --json``; mean over episodes unless said otherwise):

==================== ======== ===============================================================
key                  unit     meaning
==================== ======== ===============================================================
model                –        the ``--model`` string
route                –        route name (``"<k routes>"`` when episodes cover several)
episodes             –        number of episodes
energy_MJ            MJ       battery energy (returned energy counted negative)
comfort_MJ           MJ       ``λ Σ|u_i − u_{i−1}|`` (SPEC §5)
objective_MJ         MJ       energy + comfort (the expert's objective)
arrival_s            s        exact arrival time
deadline_s           s        the route's time limit T
lateness_s           s        ``max(0, arrival − T)``
interventions        –        intervals where train protection changed the force
on_time_rate         –        share of episodes with arrival ≤ T + 1 s that did not fail
failure_rate         –        share of episodes that failed: stalled, overran the stop, or
                              exceeded a limit that full braking could not keep
return               –        episode return with the environment's reward weights
expert_objective_MJ  MJ       the exact expert's objective on the same route(s)
gap_pct              %        mean over the episodes that did not fail of the
                              objective gap to the expert (``null`` if all failed)
==================== ======== ===============================================================

``episodes_detail`` (list) repeats these per episode, with the speed profile
(``positions_m``, ``speeds_mps``, ``times_s`` at the nodes) and the forces (``forces_N``).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from agents.drivers import Driver, PlanDriver, current_route, route_key
from agents.drivers import solve_exact_plan as _solve
from agents.envs import EnvConfig
from limetime_env.route import Route

ON_TIME_TOL_S = 1.0
"""An arrival up to this many seconds after the deadline counts as on time."""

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
)
"""The stable keys of :meth:`Evaluation.summary` (see the module docstring)."""


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluated trip (see the module docstring for the fields)."""

    route: str
    energy_MJ: float
    comfort_MJ: float
    objective_MJ: float
    arrival_s: float
    deadline_s: float
    lateness_s: float
    interventions: int
    on_time: bool
    failed: bool
    episode_return: float
    expert_objective_MJ: float | None = None
    gap_pct: float | None = None
    positions_m: list[float] = field(default_factory=list)
    speeds_mps: list[float] = field(default_factory=list)
    times_s: list[float] = field(default_factory=list)
    forces_N: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class Evaluation:
    """Episodes of one driver."""

    model: str
    episodes: tuple[EpisodeResult, ...]

    def summary(self) -> dict[str, Any]:
        """Means over episodes under :data:`SUMMARY_KEYS`, plus ``episodes_detail``."""
        eps = self.episodes
        routes = sorted({e.route for e in eps})

        def mean(name: str) -> float | None:
            values = [getattr(e, name) for e in eps]
            if name == "gap_pct":  # failed trips have no gap (their objective is not a trip's)
                values = [v for e, v in zip(eps, values, strict=True) if not e.failed]
            if not values or any(v is None for v in values):
                return None
            return float(np.mean(values))

        out: dict[str, Any] = {
            "model": self.model,
            "route": routes[0] if len(routes) == 1 else f"<{len(routes)} routes>",
            "episodes": len(eps),
            "energy_MJ": mean("energy_MJ"),
            "comfort_MJ": mean("comfort_MJ"),
            "objective_MJ": mean("objective_MJ"),
            "arrival_s": mean("arrival_s"),
            "deadline_s": mean("deadline_s"),
            "lateness_s": mean("lateness_s"),
            "interventions": mean("interventions"),
            "on_time_rate": float(np.mean([e.on_time for e in eps])) if eps else None,
            "failure_rate": float(np.mean([e.failed for e in eps])) if eps else None,
            "return": mean("episode_return"),
            "expert_objective_MJ": mean("expert_objective_MJ"),
            "gap_pct": mean("gap_pct"),
        }
        out["episodes_detail"] = [asdict(e) for e in eps]
        return out


def run_episode(
    driver: Driver, env: gym.Env, seed: int | None = None, options: dict[str, Any] | None = None
) -> tuple[EpisodeResult, Route]:
    """Drive one episode; returns its result (without the expert comparison) and its route."""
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
    return _episode_result(route, infos, total), route


def _episode_result(route: Route, infos: list[dict[str, Any]], total: float) -> EpisodeResult:
    """Metrics of an episode from the environment's ``info`` dicts (reset first)."""
    steps = infos[1:]
    last = infos[-1]
    energy = float(last["battery_energy"]) / 1e6
    comfort = float(sum(i["costs"]["comfort"] for i in steps))
    arrival = float(last["t"])
    failed = (
        bool(last.get("stalled", False))
        or float(last.get("overrun", 0.0)) > 0.0
        or any(float(i.get("overspeed", 0.0)) > 0.0 for i in steps)
    )
    interventions = int(sum(bool(i.get("intervention_kind")) for i in steps))
    lateness = max(0.0, arrival - route.trip_time)
    on_time = (not failed) and arrival <= route.trip_time + ON_TIME_TOL_S
    return EpisodeResult(
        route=route.name,
        energy_MJ=energy,
        comfort_MJ=comfort,
        objective_MJ=energy + comfort,
        arrival_s=arrival,
        deadline_s=float(route.trip_time),
        lateness_s=lateness,
        interventions=interventions,
        on_time=on_time,
        failed=failed,
        episode_return=total,
        positions_m=[float(i["position"]) for i in infos],
        speeds_mps=[float(i["v"]) for i in infos],
        times_s=[float(i["t"]) for i in infos],
        forces_N=[float(i["u"]) for i in steps],
    )


class ExpertReferences:
    """The exact expert's objective per route, measured by replaying its plan in the env
    (solved once per route and cached)."""

    def __init__(self, config: EnvConfig, required: bool = True) -> None:
        self.config = config
        self.required = required
        self._cache: dict[Any, EpisodeResult | None] = {}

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
                warnings.warn(f"no expert reference for {route.name!r}: {err}", stacklevel=2)
                self._cache[key] = None
                return None
            driver = PlanDriver(plan, self.config.vehicle_obj(), name="plan")
            env = self.config.make(route=route)
            self._cache[key], _ = run_episode(driver, env)
            env.close()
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
        references: Expert references for ``gap_pct`` (``None``: no comparison).
        seed: Seed of the first reset (episode ``k`` resets with ``seed + k``); ``None``
            continues the environment's random stream.
        name: Model name in the summary (default: ``driver.name``).
    """
    episodes = []
    for k in range(n_episodes):
        result, route = run_episode(driver, env, None if seed is None else seed + k)
        ref = None if references is None else references.get(route)
        if ref is not None:
            gap = 100.0 * (result.objective_MJ - ref.objective_MJ) / abs(ref.objective_MJ)
            result = _with(
                result,
                expert_objective_MJ=ref.objective_MJ,
                gap_pct=None if result.failed else gap,
            )
        episodes.append(result)
    return Evaluation(name or getattr(driver, "name", "driver"), tuple(episodes))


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
    label = name or getattr(driver, "name", "driver")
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
