"""Drivers: anything that picks an action from the observation and the environment's ``info``.

The evaluation loop (:func:`agents.evaluate.evaluate_policy`) talks to one small protocol,
:class:`Driver` (``reset(env)`` at the start of an episode, ``act(obs, info)`` per interval), so
SB3 models, the closed-loop expert, a replayed plan and the rule-based driver are scored by the
same code. :func:`load_driver` turns a ``--model`` string into a driver:

================== ==============================================================
``--model``        driver
================== ==============================================================
``expert``         closed-loop exact expert (:class:`expert.ExpertPolicy`), re-solving each
                   interval from the current state
``plan``           the exact expert's plan, solved on the fly per route, replayed open-loop
``plan:FILE``      a plan file (``limetime solve --json`` output) replayed open-loop
``plan:NAME``      the plan of formulation NAME (``literature``, ``limetime``, …) solved on
                   the fly and replayed open-loop
``baseline:rule``  the rule-based driver, tuned per route (:mod:`agents.baselines`)
``DIR``            a run folder of ``limetime train`` (``model.zip``; ``DIR/best`` for
                   ``best_model.zip``)
================== ==============================================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypedDict

import numpy as np

from agents.baselines import PlanDriver, RuleBasedDriver, tune_rule_based
from agents.envs import EnvConfig
from agents.features import ObservationFeatures
from agents.wrappers import ActionMap, base_action
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.route import Route
from limetime_env.supervision import (
    SUPERVISION_LAYERS,
    SupervisionConfig,
    Supervisor,
    force_to_action,
    is_supervised,
)
from limetime_env.vehicle import Vehicle

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm


class Driver(Protocol):
    """What the evaluation loop needs from a policy."""

    name: str

    def reset(self, env: Any) -> None:
        """Called after each ``env.reset``; ``env`` gives access to the current route."""

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action (shape ``(1,)``) for this interval."""


def current_route(env: Any) -> Route:
    """The route of the episode that ``env`` (wrapped or not) is driving."""
    return env.unwrapped.route


class SB3Driver:
    """An SB3 model: observation → action. Observations are normalised with the run's
    VecNormalize statistics and extended by its :mod:`agents.features`; the network's output
    is mapped to the environment's action by the run's :class:`~agents.wrappers.ActionMap` if
    it used one.

    ``supervision`` names the layers of :mod:`limetime_env.supervision` that supervise the
    network (the run's ``config.yml``; by default the stop, arrival and braking-curve guards,
    without the station-approach controller and the hold deadband). The driver does not apply
    them itself where the environment is wrapped: :func:`agents.evaluate.run_episode` drives
    ``limetime_env.supervision.supervise(env, driver.supervision)``. A loop that steps a bare
    environment (DAgger's learner states) gets the same layers from the driver
    (:class:`~limetime_env.supervision.Supervisor`, bound at :meth:`reset`). Why each layer
    exists:

    * stop guard: braking a hair more than the exact stop halts the train short of the
      platform — a stall, the trip failed — and a network's action is never exact to the 2e-5
      that 1 cm in 500 m asks for;
    * arrival guard: the last interval's duration hangs on the speed it is entered with (1 km/h
      less at 40 km/h costs 2.5 s over 500 m), so a network's small speed error there decides
      punctuality within the 1 s tolerance;
    * braking-curve guard: the environment's protection looks one interval ahead only;
    * hold deadband: the comfort term charges every change of force, so the jitter of a
      network that means "keep the force" costs about 1 % of the objective;
    * station-approach controller: the network chooses when to brake, the controller how hard.

    The layers report nothing to the environment: its ``interventions`` count stays its own.
    The constructor keywords ``hold_tolerance``, ``approach_brake``, ``stop_guard``,
    ``arrival_guard`` and ``curve_guard`` change those fields of ``supervision``; afterwards
    ``supervision`` is the one place that says which layers act (assign a new config to
    change them).
    """

    def __init__(
        self,
        model: Any,
        obs_rms: Any = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        deterministic: bool = True,
        incremental: ActionMap | None = None,
        features: ObservationFeatures | None = None,
        supervision: SupervisionConfig | None = None,
        name: str = "sb3",
        *,
        hold_tolerance: float | None = None,
        approach_brake: float | None = None,
        stop_guard: bool | None = None,
        arrival_guard: bool | None = None,
        curve_guard: bool | None = None,
    ) -> None:
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.deterministic = deterministic
        self.incremental = incremental
        self.features = features if features is not None else ObservationFeatures()
        self.name = name
        given: dict[str, Any] = {
            "hold_tolerance": hold_tolerance,
            "approach_brake": approach_brake,
            "stop_guard": stop_guard,
            "arrival_guard": arrival_guard,
            "curve_guard": curve_guard,
        }
        changes = {k: v for k, v in given.items() if v is not None}
        self.supervision = replace(supervision or SupervisionConfig(), **changes)
        self._env: Any = None
        self._supervisor: Supervisor | None = None

    def __repr__(self) -> str:
        return f"SB3Driver(name={self.name!r}, supervision={self.supervision!r})"

    def reset(self, env: Any) -> None:
        """Start of an episode (the incremental action reads the env's previous force); a
        bare environment gets the driver's own :class:`Supervisor`."""
        self._env = env
        self._supervisor = None if is_supervised(env) else Supervisor(env, self.supervision)

    def supervision_layers(self) -> tuple[str, ...]:
        """The layers of :data:`SUPERVISION_LAYERS` that are switched on."""
        return self.supervision.layers()

    @property
    def supervision_counts(self) -> dict[str, int]:
        """Per layer, the intervals of the episode in which the driver's own supervisor
        changed the action (all 0 where the environment supervises)."""
        if self._supervisor is None:
            return dict.fromkeys(SUPERVISION_LAYERS, 0)
        return self._supervisor.counts

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """``model.predict`` on the (normalised) observation, mapped to the environment's
        action by the run's :class:`~agents.wrappers.ActionMap` if it used one (then the
        driver's own supervisor, on a bare environment)."""
        if self.features:
            obs = self.features.augment(obs, self._env, info)
        action = self._predict(obs)
        if self.incremental is not None:
            a = self.incremental.absolute(base_action(self._env, info), float(action[0]))
            action = np.array([a], dtype=np.float32)
        if self._supervisor is not None:
            action = self._supervisor.apply(action, info)
        return action

    def _predict(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_rms is not None:
            obs = np.clip(
                (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon),
                -self.clip_obs,
                self.clip_obs,
            ).astype(np.float32)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32).reshape(-1)


MEMBERS_DIR = "members"
"""Folder of an ensemble run holding its members after the first (``<j>.zip``)."""


@dataclass(frozen=True)
class EnsembleModel:
    """SB3 models whose deterministic actions are averaged (an ensemble clone,
    :func:`agents.imitation.fit_ensemble`); quacks like a model for :class:`SB3Driver`."""

    members: tuple[Any, ...]

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The mean of the members' (clipped) actions."""
        actions = [np.asarray(m.predict(obs, deterministic=deterministic)[0]) for m in self.members]
        return np.mean(actions, axis=0).astype(np.float32), None


@dataclass
class ExpertDriver:
    """The closed-loop exact expert: re-solves from the state in ``info`` every interval
    (:class:`expert.ExpertPolicy`, one per route, shared with :func:`solve_exact_plan` so its
    models, cuts and warm starts are reused).

    ``deadline_margin`` [s] > 0 makes it a *labeller that aims early*: it plans for the
    deadline ``T − margin`` (used for demonstrations, :class:`agents.pipeline.ImitationArgs`);
    evaluation always uses 0."""

    vehicle: Vehicle
    efficiency_map: EfficiencyMap | None
    name: str = "expert"
    deadline_margin: float = 0.0
    _policy: Any = field(default=None, repr=False)

    def reset(self, env: Any) -> None:
        """Pick the expert of the episode's route."""
        route = current_route(env)
        if self.deadline_margin > 0.0:
            route = route.with_trip_time(route.trip_time - self.deadline_margin)
        self._policy = expert_policy(route, self.vehicle, self.efficiency_map)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The first action of the plan re-solved from the current state."""
        return np.asarray(self._policy.predict_from_info(info), dtype=np.float32).reshape(-1)

    def tail_forces(self, info: dict[str, Any]) -> np.ndarray:
        """The whole re-solved plan from the current state (forces of the remaining
        intervals) — the labels of every state along the expert's own continuation."""
        self._policy.predict_from_info(info)
        return np.asarray(self._policy.last.forces, dtype=float)


@dataclass
class PlanOnceExpert:
    """The exact expert, solved once per episode from its start state and then followed.

    Along its own trajectory this is the closed-loop expert (principle of optimality: a
    re-solve from a state on the optimal path returns the rest of the same plan, within the
    cut and MIP tolerances), at one solve per episode instead of one per interval — how
    demonstrations are recorded when the expert drives itself. Off its own path (DAgger) use
    :class:`ExpertDriver`.
    """

    vehicle: Vehicle
    efficiency_map: EfficiencyMap | None
    name: str = "expert"
    deadline_margin: float = 0.0
    _expert: ExpertDriver | None = field(default=None, repr=False)
    _plan: np.ndarray | None = field(default=None, repr=False)
    _start: int = field(default=0, repr=False)

    def reset(self, env: Any) -> None:
        """New episode: plan at the first action."""
        if self._expert is None:
            self._expert = ExpertDriver(
                self.vehicle, self.efficiency_map, deadline_margin=self.deadline_margin
            )
        self._expert.reset(env)
        self._plan = None

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The plan's action for the current interval."""
        k = int(info["interval"])
        if self._plan is None or k - self._start >= len(self._plan):
            # First action, or the plan ran out: the expert's fallback from a state with no
            # plan at all (not even a minimum-time one) is one force long — re-solve from here.
            assert self._expert is not None, "reset() creates the expert"
            self._plan = self._expert.tail_forces(info)
            self._start = k
        u = float(self._plan[k - self._start])
        return np.array([force_to_action(self.vehicle, float(info["v"]), u)], dtype=np.float32)


@dataclass
class PerRouteDriver:
    """Builds a route-specific driver (a tuned rule-based driver, a solved plan) at reset,
    cached per route."""

    build: Any
    name: str
    _cache: dict[Any, Any] = field(default_factory=dict, repr=False)
    _current: Any = field(default=None, repr=False)

    def reset(self, env: Any) -> None:
        """Build (or reuse) the driver of the episode's route."""
        route = current_route(env)
        key = route_key(route)
        if key not in self._cache:
            self._cache[key] = self.build(route)
        self._current = self._cache[key]
        self._current.reset(env)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The route's driver's action."""
        return self._current.act(obs, info)


def route_key(route: Route) -> Any:
    """A hashable identity of a route's data (for caches keyed by route)."""
    return (
        route.name,
        route.trip_time,
        tuple(route.lengths),
        tuple(route.gradients),
        tuple(route.speed_limits),
        route.v_start,
        route.v_end,
    )


EXPERT_CACHE_SIZE = 64
"""Closed-loop experts kept (one per route; each holds its HiGHS models)."""

_EXPERTS: dict[Any, Any] = {}


def expert_policy(route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None) -> Any:
    """The :class:`expert.ExpertPolicy` of ``route`` (cached, so warm starts carry over)."""
    key = (route_key(route), vehicle, None if efficiency_map is None else efficiency_map.name)
    if key not in _EXPERTS:
        from expert.policy import ExpertPolicy

        if len(_EXPERTS) >= EXPERT_CACHE_SIZE:
            _EXPERTS.pop(next(iter(_EXPERTS)))
        _EXPERTS[key] = ExpertPolicy(route, vehicle, efficiency_map)
    return _EXPERTS[key]


def solve_exact_plan(
    route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None
) -> np.ndarray:
    """The exact expert's plan for ``route`` on the environment's control intervals: the
    forces [N] of :meth:`expert.ExpertPolicy.solve_from` at the route start (cached).

    This is the exact formulation (exact time through tangent cuts, battery energy with the
    map's cells) solved over the *same* intervals the environment and the agents control, so
    the yardstick is the best any driver of those intervals can do (within the cut and MIP
    tolerances).
    """
    key = (route_key(route), vehicle, None if efficiency_map is None else efficiency_map.name)
    if key not in _PLAN_CACHE:
        policy = expert_policy(route, vehicle, efficiency_map)
        decision = policy.solve_from(0, route.v_start, 0.0, None)
        if not decision.feasible:
            raise ValueError(f"the exact expert finds no on-time plan for route {route.name!r}")
        _PLAN_CACHE[key] = np.asarray(decision.forces, dtype=float)
    return _PLAN_CACHE[key]


_PLAN_CACHE: dict[Any, np.ndarray] = {}


def formulation_plan(
    formulation: str, route: Route, vehicle: Vehicle, efficiency_map: EfficiencyMap | None
) -> np.ndarray:
    """The forces of ``expert.solve(route, ..., formulation=formulation)`` — e.g. the thesis's
    ``limetime`` plan, whose PWA time model makes it late when replayed exactly.

    Raises:
        ValueError: An unknown formulation, or a plan on other control intervals than the
            route's (it cannot be replayed interval by interval).
    """
    import expert

    if formulation not in expert.FORMULATIONS:
        raise ValueError(
            f"plan:{formulation} is neither a plan file nor a formulation "
            f"({', '.join(sorted(expert.FORMULATIONS))})"
        )
    plan = expert.solve(route, vehicle, efficiency_map, formulation=formulation)
    # Work-around: after expert.solve, ExpertPolicy's single-thread HiGHS runs in the same
    # process report the exact model infeasible unless HiGHS's global scheduler is reset.
    import highspy

    highspy.Highs.resetGlobalScheduler(True)
    forces = np.asarray(plan.forces, dtype=float)
    if len(forces) != route.n:
        raise ValueError(
            f"plan:{formulation} has {len(forces)} control intervals, route {route.name!r} "
            f"{route.n}; use --model plan for the exact expert on the route's own intervals"
        )
    return forces


def plan_forces(plan: Any) -> np.ndarray:
    """The force per interval [N] of a :class:`~expert.Plan` or of its JSON dict."""
    if isinstance(plan, dict):
        for key in ("forces_N", "u_N", "forces"):
            if key in plan:
                return np.asarray(plan[key], dtype=float)
        raise ValueError(f"plan JSON has no force list; keys: {sorted(plan)}")
    for attr in ("forces", "u"):
        if hasattr(plan, attr):
            return np.asarray(getattr(plan, attr), dtype=float)
    raise ValueError(f"cannot read the forces of {type(plan).__name__}")


def load_driver(spec: str, config: EnvConfig) -> Driver:
    """The driver named by a ``--model`` string (see the module docstring).

    Raises:
        ValueError: An unknown spec, a missing file or run folder.
    """
    vehicle, emap = config.vehicle_obj(), config.map_obj()
    if spec == "expert":
        return ExpertDriver(vehicle, emap)
    if spec == "plan":
        return PerRouteDriver(
            lambda r: PlanDriver(solve_exact_plan(r, vehicle, emap), vehicle),
            name="plan",
        )
    if spec.startswith("plan:"):
        path = Path(spec.removeprefix("plan:"))
        if not path.exists() and path.suffix != ".json":
            return PerRouteDriver(
                lambda r: PlanDriver(formulation_plan(str(path), r, vehicle, emap), vehicle),
                name=spec,
            )
        if not path.exists():
            raise ValueError(f"--model {spec}: plan file {path} does not exist")
        return PlanDriver(plan_forces(json.loads(path.read_text())), vehicle, name=spec)
    if spec.startswith("baseline:"):
        kind = spec.removeprefix("baseline:")
        if kind != "rule":
            raise ValueError(f"--model {spec}: unknown baseline {kind!r}; valid: rule")

        def build(route: Route) -> RuleBasedDriver:
            return tune_rule_based(
                route,
                vehicle,
                emap,
                n_speeds=10,
                bisection_steps=20,
                traction_shares=(1.0, 0.5, 0.25),
            )

        return PerRouteDriver(build, name=spec)
    return load_run_driver(spec)


def load_run_driver(spec: str) -> SB3Driver:
    """An :class:`SB3Driver` from a run folder (``DIR`` or ``DIR/best``)."""
    from agents.hyperparams import ALGOS

    path = Path(spec)
    best = path.name == "best" and not (path / "args.json").exists()
    run_dir = path.parent if best else path
    args_file = run_dir / "args.json"
    if not args_file.exists():
        raise ValueError(
            f"--model {spec!r} is not 'expert', 'plan', 'plan:FILE', 'baseline:rule' or a run "
            f"folder (no {args_file})"
        )
    algo = json.loads(args_file.read_text())["algo"]
    model_file = run_dir / ("best_model.zip" if best else "model.zip")
    if not model_file.exists():
        raise ValueError(f"--model {spec!r}: {model_file} is missing")
    model: BaseAlgorithm | EnsembleModel = ALGOS[algo].load(model_file, device="cpu")
    members = sorted((run_dir / MEMBERS_DIR).glob("*.zip"), key=lambda p: int(p.stem))
    if members and not best:
        model = EnsembleModel((model, *(ALGOS[algo].load(p, device="cpu") for p in members)))
    norm_file = run_dir / ("best_vecnormalize.pkl" if best else "vecnormalize.pkl")
    obs_rms = None
    if norm_file.exists():
        import pickle

        with norm_file.open("rb") as fh:
            vec_normalize = pickle.load(fh)
        if vec_normalize.norm_obs:
            obs_rms = vec_normalize.obs_rms
    config = run_config(run_dir)
    params = config.get("hyperparams") or {}
    incremental = ActionMap.of(params.get("incremental_action"))
    return SB3Driver(
        model,
        obs_rms,
        incremental=incremental,
        features=ObservationFeatures.from_params(params),
        supervision=config_supervision(config),
        name=str(spec),
    )


class DriverOptions(TypedDict):
    """The :class:`SB3Driver` options a run's hyperparameters set (:func:`driver_options`)."""

    hold_tolerance: float
    approach_brake: float


def driver_options(params: dict[str, Any]) -> DriverOptions:
    """The :class:`SB3Driver` options a run's hyperparameters set (hold deadband,
    station-approach controller; :meth:`SupervisionConfig.from_hyperparams`)."""
    cfg = SupervisionConfig.from_hyperparams(params)
    return {"hold_tolerance": cfg.hold_tolerance, "approach_brake": cfg.approach_brake}


SUPERVISION_KEY = "supervision"
"""The section of a run's ``config.yml`` that records its :class:`SupervisionConfig`."""


def config_supervision(config: dict[str, Any]) -> SupervisionConfig:
    """The supervision a run's ``config.yml`` data records: its ``supervision`` section
    (:meth:`SupervisionConfig.from_dict`), else what its hyperparameters set
    (:meth:`SupervisionConfig.from_hyperparams`: a run folder without the section).

    Raises:
        ValueError: A section with unknown keys or bad values (named).
    """
    section = config.get(SUPERVISION_KEY)
    if section is not None:
        return SupervisionConfig.from_dict(section)
    return SupervisionConfig.from_hyperparams(config.get("hyperparams") or {})


def with_supervision(config: dict[str, Any], supervision: SupervisionConfig) -> dict[str, Any]:
    """``config`` (a run's ``config.yml`` data) with its ``supervision`` section set."""
    return {**config, SUPERVISION_KEY: supervision.to_dict()}


def run_config(run_dir: Path) -> dict[str, Any]:
    """A run's ``config.yml`` data, or ``{}``."""
    path = run_dir / "config.yml"
    if not path.exists():
        return {}
    import yaml

    return yaml.safe_load(path.read_text()) or {}
