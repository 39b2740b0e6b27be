"""Supervision of a driver: guards and controllers between its action and ``LiMETIME-v0``.

A learned driver's action goes through these layers, in this order, before the environment's
own train protection (:mod:`limetime_env.envs.rules`) sees it. Each layer moves an action by the
least its rule needs, or leaves it alone:

================ ====================== ==================================================
layer            switch                 rule
================ ====================== ==================================================
``approach``     ``approach_brake`` θ   station-approach controller: once the driver brakes
                 (0 = off)              at least θ of the constant brake that stops the train
                                        at the platform from here, and braking so still
                                        arrives in time, apply that brake to the end
                                        (:func:`approach_action`)
``hold``         ``hold_tolerance`` δ   hold deadband: an action within δ of the one that
                 (0 = off)              re-applies the previous force *is* that action
                                        (:func:`hold_action`)
``arrival_guard`` ``arrival_guard``     in the second-to-last interval, at least the action
                                        after which the exact stop still arrives by the
                                        deadline (:func:`arrival_action`)
``curve_guard``  ``curve_guard``        never end an interval above the braking curve
                                        (:func:`braking_curve`, :func:`curve_action`)
``stop_guard``   ``stop_guard``         in the last interval, never brake more than stopping
                                        exactly at the stopping point needs
                                        (:func:`stop_action`)
================ ====================== ==================================================

Three parts, one per level:

* Pure functions over the simulator's :class:`~limetime_env.simulator.IntervalStepper` (the
  exact interval step, probed directly) and the route's bounds, no Gym: :func:`end_value`,
  :func:`force_to_reach`, :func:`braking_curve`, :func:`constant_stop_force`, and the rules
  above on a :class:`RouteContext` (the arrival probe applies the environment's own
  protection rule, :func:`limetime_env.envs.rules.protect`).
* :class:`SupervisionConfig`, the frozen choice of layers (a run's ``config.yml`` records it
  under ``supervision``).
* Composable Gymnasium wrappers, one per layer (:class:`ApproachController`,
  :class:`HoldDeadband`, :class:`ArrivalGuard`, :class:`BrakingCurveGuard`,
  :class:`StopGuard`), stacked by :func:`supervise`. They only change the action: the
  environment, its reward and its ``interventions`` stay its own. Each step's ``info`` says
  what they did: ``info["supervision"]`` is the layer whose action reached the environment
  (the last one that changed it) or ``None`` for the driver's own action,
  ``info["supervision_layers"]`` every layer that changed it (in order), and
  ``info["supervision_counts"]`` per layer of :data:`SUPERVISION_LAYERS` the steps of the
  episode in which it changed the action. A loop that steps a bare environment itself applies
  the same layers with a :class:`Supervisor`.

The environment's action is a fraction of the force available at the speed the interval starts
with (:func:`limetime_env.envs.rules.action_to_force`); actions reach it as float32, and every
layer hands the next one a float32 action.

>>> import gymnasium as gym
>>> import numpy as np
>>> import limetime_env.envs  # registers LiMETIME-v0
>>> env = supervise(gym.make("LiMETIME-v0", route="thesis-1"), SupervisionConfig())
>>> obs, info = env.reset(seed=0)
>>> info["supervision_counts"]["stop_guard"]
0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from limetime_env.cliutil import show
from limetime_env.envs.course import Course
from limetime_env.envs.rules import ForceEnvelope, action_to_force, protect
from limetime_env.envs.rules import force_to_action as _rules_force_to_action
from limetime_env.route import Route
from limetime_env.simulator import IntervalStepper
from limetime_env.vehicle import Vehicle

SUPERVISION_LAYERS = ("approach", "hold", "arrival_guard", "curve_guard", "stop_guard")
"""The layers, in the order they act on an action (module docstring)."""

BISECTION_STEPS = 48
"""Bisection steps: on a force range of ~1 MN (:func:`force_to_reach`'s stop-short case),
resolution ~4e-9 N; on :func:`braking_curve`'s energy range of ~1250 J/kg, ~4e-12 J/kg."""

CURVE_MARGIN = 1e-6
"""Relative margin below the braking curve: a float32 action is exact to ~6e-8 of the force,
which moves the end energy by ~1e-5 J/kg; aiming 1e-6 (relative) lower keeps full braking able
to meet every later bound."""

ARRIVAL_BISECTION_STEPS = 24
"""Bisection steps of :func:`arrival_action` on an action range of at most 2 (~1e-7)."""

APPROACH_BISECTION_STEPS = 32
"""Bisection steps of :func:`constant_stop_force` on a braking range of ~300 kN: ~1e-4 N."""


# ---------------------------------------------------------------------------- action ↔ force
def available_forces(vehicle: Vehicle, v: float) -> tuple[float, float]:
    """``(traction, braking)`` force available at speed ``v`` [N], both positive (the
    environment's :class:`~limetime_env.envs.rules.ForceEnvelope`)."""
    env = ForceEnvelope.of(vehicle)
    return env.traction(v), env.braking(v)


def force_to_action(vehicle: Vehicle | ForceEnvelope, v: float, force: float) -> float:
    """The action in ``[-1, 1]`` that commands ``force`` [N] at speed ``v`` [m/s] (the
    environment's :func:`~limetime_env.envs.rules.force_to_action`, clipped)."""
    a = _rules_force_to_action(float(force), float(v), vehicle)
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else float(a))


def previous_action(envelope: ForceEnvelope, info: Mapping[str, Any]) -> float | None:
    """The action that re-applies the previous interval's force at the current speed, or
    ``None`` at a trip start without a previous force (node 0, t = 0, no force)."""
    u = float(info.get("u", 0.0))
    if int(info["interval"]) == 0 and float(info["t"]) == 0.0 and u == 0.0:
        return None
    return force_to_action(envelope, float(info["v"]), u)


# ---------------------------------------------------------------------------- exact probes
def end_value(stepper: IntervalStepper, i: int, E0: float, u: float) -> float:
    """Energy per mass [J/kg] at the end of interval ``i``; a stall gives the negative
    distance [m] short of the end, so the value stays monotone in ``u`` and in ``E0`` (not
    :func:`limetime_env.physics.end_energy`, which is the closed form's energy alone)."""
    res = stepper.step(i, E0, u)
    if res.stalled:
        return -(stepper.lengths[i] - res.distance)
    return res.E1


def force_to_reach(
    stepper: IntervalStepper, i: int, E0: float, E1: float, u_lo: float, u_hi: float
) -> float:
    """The constant force in ``[u_lo, u_hi]`` that ends interval ``i`` at :func:`end_value`
    ``E1``; a target out of reach gives the bound that comes closest.

    ``E1 ≥ 0`` is an energy: the simulator's one root-finder,
    :meth:`~limetime_env.simulator.IntervalStepper.force_to` (closed form for thesis-type
    vehicles, else :func:`~limetime_env.simulator.force_root` on the exact step). A negative
    ``E1`` means "stop ``−E1`` metres short of the interval's end": that is not an energy
    with a stall flag, the contract of ``force_root`` (whose lower end may stall and whose
    tolerance is in J/kg), but a distance past the stall, so it is found by bisection on the
    monotone :func:`end_value`, :data:`BISECTION_STEPS` halvings.
    """
    if E1 >= 0.0:
        return stepper.force_to(i, E0, E1, u_lo, u_hi)
    if end_value(stepper, i, E0, u_hi) <= E1:
        return u_hi
    if end_value(stepper, i, E0, u_lo) >= E1:
        return u_lo
    lo, hi = u_lo, u_hi
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if end_value(stepper, i, E0, mid) < E1:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def braking_curve(stepper: IntervalStepper, e_end: float) -> np.ndarray:
    """Largest node energies [J/kg] from which full braking keeps every later speed limit and
    reaches the end with at most ``e_end`` (the classic braking curve, per node).

    Node ``k`` is capped by the limits of both adjacent intervals and the vehicle's maximum
    speed; going backwards, node ``k`` may hold no more energy than full braking over interval
    ``k`` can bring down to the cap of node ``k + 1``. The unknown is the *entry energy*, and
    full braking depends on it (the power limit at the entry speed), so this is a bisection on
    the energy (:data:`BISECTION_STEPS`), not a force root.
    """
    n = stepper.n
    limits = np.asarray(stepper.limits)
    node_cap = np.empty(n + 1)
    node_cap[0] = 0.5 * limits[0] ** 2
    node_cap[n] = min(0.5 * limits[-1] ** 2, e_end)
    node_cap[1:n] = 0.5 * np.minimum(limits[:-1], limits[1:]) ** 2
    cap = node_cap.copy()
    vehicle = stepper.vehicle
    for k in range(n - 1, -1, -1):
        target = cap[k + 1]
        hi = node_cap[k]
        brake = -float(vehicle.brake_force_limit(math.sqrt(2.0 * hi)))
        if end_value(stepper, k, hi, brake) <= target:
            continue
        lo = 0.0
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            u = -float(vehicle.brake_force_limit(math.sqrt(2.0 * mid)))
            if end_value(stepper, k, mid, u) <= target:
                lo = mid
            else:
                hi = mid
        cap[k] = lo * (1.0 - CURVE_MARGIN)
    return cap


def _trip_end(stepper: IntervalStepper, i: int, E0: float, u: float) -> tuple[float, float]:
    """``(end value, duration)`` of intervals ``i..n-1`` under the constant force ``u``: the
    end value is the energy at the stopping point [J/kg], or for a stall the negative distance
    short of it [m] (monotone in ``u``, as :func:`end_value`); the duration is up to the end
    or the stall [s]."""
    E, duration = E0, 0.0
    for k in range(i, stepper.n):
        res = stepper.step(k, E, u)
        duration += res.dt
        if res.stalled:
            return -(stepper.lengths[k] - res.distance) - sum(stepper.lengths[k + 1 :]), duration
        E = res.E1
    return E, duration


def constant_stop_force(
    stepper: IntervalStepper, i: int, E0: float, e_end: float, braking: float
) -> tuple[float, float] | None:
    """The constant braking force [N] that, applied from interval ``i`` to the end, stops the
    train at the stopping point with energy ``e_end``, and the time [s] that takes; ``None``
    when no force in ``[−braking, 0]`` does (coasting already stops short, or full braking
    cannot stop in time).

    A bisection (:data:`APPROACH_BISECTION_STEPS`) on the exact interval steps of the whole
    rest of the trip: the unknown is one force over several intervals, whose end value mixes
    energies and distances short of a stall, and the duration of the accepted force comes from
    the same probes; :func:`~limetime_env.simulator.force_root` solves one interval's energy.
    """
    lo, hi = -float(braking), 0.0
    end_hi, duration = _trip_end(stepper, i, E0, hi)
    if end_hi <= e_end or _trip_end(stepper, i, E0, lo)[0] > e_end:
        return None
    for _ in range(APPROACH_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        end_mid, duration_mid = _trip_end(stepper, i, E0, mid)
        if end_mid < e_end:
            lo = mid
        else:
            hi, duration = mid, duration_mid
    return hi, duration


# ---------------------------------------------------------------------------- route context
class RouteContext:
    """What the layers need about one route: the environment's per-route data
    (:class:`~limetime_env.envs.course.Course`: the exact stepper, the end bounds of
    :func:`~limetime_env.envs.rules.end_bounds`), the deadline, the stop speed and (computed
    when first asked) the braking curve.

    Args:
        route: The route as driven (``env.unwrapped.route``: after splitting).
        vehicle: The vehicle.
        efficiency_map: The map (the stepper's; the layers read no energy), or ``None``.
    """

    def __init__(self, route: Route, vehicle: Vehicle, efficiency_map: Any = None) -> None:
        self.route = route
        self.vehicle = vehicle
        self.course = Course(route, vehicle, efficiency_map, 0, math.nan)
        self.stepper: IntervalStepper = self.course.stepper
        self.envelope = ForceEnvelope.of(vehicle)
        self.n = self.stepper.n
        self.trip_time = float(route.trip_time)
        self.v_end = float(route.v_end)
        self.targets, self.triggers = self.course.targets, self.course.triggers
        self._curve: np.ndarray | None = None

    @classmethod
    def of(cls, env: gym.Env) -> RouteContext:
        """The context of the route ``env`` (wrapped or not) is driving."""
        base: Any = env.unwrapped
        route = getattr(base, "route", None)
        if route is None:
            raise ValueError("supervision needs a LiMETIME-v0 environment after reset()")
        return cls(route, base.vehicle, getattr(base, "efficiency_map", None))

    @property
    def curve(self) -> np.ndarray:
        """:func:`braking_curve` to ``v_end``, per node [J/kg]."""
        if self._curve is None:
            self._curve = braking_curve(self.stepper, 0.5 * self.v_end**2)
        return self._curve


class ContextSlot:
    """The :class:`RouteContext` of an environment's current route, rebuilt only when the
    route changes (one slot, shared by the layers of a stack)."""

    def __init__(self) -> None:
        self._context: RouteContext | None = None

    def bind(self, env: gym.Env) -> RouteContext:
        """The context of ``env``'s current route (the same object while the route is)."""
        base: Any = env.unwrapped
        ctx = self._context
        if ctx is None or ctx.route is not base.route or ctx.vehicle is not base.vehicle:
            ctx = self._context = RouteContext.of(env)
        return ctx

    @property
    def context(self) -> RouteContext:
        """The bound context (after :meth:`bind`)."""
        if self._context is None:
            raise RuntimeError("the supervision layer is used before its environment's reset()")
        return self._context


# ---------------------------------------------------------------------------- the rules
def stop_action(ctx: RouteContext, info: Mapping[str, Any]) -> float | None:
    """In the last interval, the action that brings the train to ``v_end`` exactly at the
    stopping point (the environment's own stop target); ``None`` elsewhere.

    Braking more than this stops the train short of the platform, which the environment
    scores as a stall; braking less is corrected by its stop protection. The stop guard uses
    it as a floor.
    """
    i = int(info["interval"])
    if i != ctx.n - 1:
        return None
    E0 = float(info["E"])
    v = math.sqrt(2.0 * E0)
    traction, braking = ctx.envelope.traction(v), ctx.envelope.braking(v)
    u = ctx.stepper.force_to(i, E0, ctx.targets[i], -braking, traction)
    return force_to_action(ctx.envelope, v, u)


def arrival_time(ctx: RouteContext, info: Mapping[str, Any], action: float) -> float:
    """The arrival time [s] after ``action`` in the second-to-last interval and then the exact
    stop (:func:`stop_action`) in the last one: the exact interval steps of the forces the
    environment's protection lets through (:func:`limetime_env.envs.rules.protect`), for
    float32 actions; ``inf`` for a stall before the last interval."""
    i = int(info["interval"])
    st, env = ctx.stepper, ctx.envelope
    E0, v0 = float(info["E"]), float(info["v"])
    a = float(np.float32(action))
    u, _ = protect(ctx.course, i, E0, action_to_force(a, v0, env), v0, env)
    res = st.step(i, E0, u)
    if res.stalled:  # a stall in this interval: never in time
        return math.inf
    t1 = float(info["t"]) + res.dt
    E1 = res.E1
    v1 = math.sqrt(2.0 * E1)
    last = i + 1
    stop = stop_action(ctx, {"interval": last, "E": E1})
    a_stop = float(np.float32(stop))
    u_stop, _ = protect(ctx.course, last, E1, action_to_force(a_stop, v1, env), v1, env)
    dt = st.step(last, E1, u_stop).dt
    return t1 + (dt if dt < math.inf else 0.0)


def arrival_action(ctx: RouteContext, info: Mapping[str, Any], action: float) -> float | None:
    """In the second-to-last interval, the smallest action ``≥ action`` after which the
    train, stopping exactly in the last interval (:func:`stop_action`), still arrives by the
    deadline; ``None`` elsewhere, or when ``action`` itself arrives in time.

    Why this interval: the last one has no freedom left (one constant force that stops the
    train at the platform), and its duration is ``≈ 2 Δs / v`` for the speed ``v`` it starts
    with, so the arrival time hangs on the second-to-last action: on a 500 m last interval
    entered at 40 km/h, 1 km/h less is 2.5 s later. Each candidate is probed on the exact
    interval steps with the environment's rules (:func:`arrival_time`), and
    :data:`ARRIVAL_BISECTION_STEPS` halvings find the least one. If no action arrives in
    time, full traction (the earliest arrival) is returned.
    """
    i = int(info["interval"])
    if ctx.n < 2 or i != ctx.n - 2:
        return None
    deadline = ctx.trip_time
    lo = float(np.clip(action, -1.0, 1.0))
    if arrival_time(ctx, info, lo) <= deadline:
        return None
    hi = 1.0
    if arrival_time(ctx, info, hi) > deadline:
        return hi
    for _ in range(ARRIVAL_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if arrival_time(ctx, info, mid) <= deadline:
            hi = mid
        else:
            lo = mid
    return hi


def curve_action(ctx: RouteContext, info: Mapping[str, Any], action: float) -> float | None:
    """The largest action ``≤ action`` that ends the interval on or below the braking curve
    (:func:`braking_curve`: from there full braking still keeps every later speed limit and
    stops at the platform); ``None`` when ``action`` already does, and in the last interval
    (the stop guard's, :func:`stop_action`).

    The environment's protection looks one interval ahead only (it meets the bound at the
    interval's end); a train carried above the braking curve reaches a lower limit or the
    platform too fast for full braking: an overspeed or an overrun, the trip failed. This is
    the supervision a real train-protection system applies.
    """
    i = int(info["interval"])
    if i >= ctx.n - 1:
        return None
    cap = float(ctx.curve[i + 1])
    E0 = float(info["E"])
    v = math.sqrt(2.0 * max(E0, 0.0))
    braking = ctx.envelope.braking(v)
    a = float(np.clip(action, -1.0, 1.0))
    u = action_to_force(a, v, ctx.envelope)
    if end_value(ctx.stepper, i, E0, u) <= cap:
        return None
    u = force_to_reach(ctx.stepper, i, E0, cap, -braking, u)
    return min(force_to_action(ctx.envelope, v, u), a)


def approach_action(
    ctx: RouteContext, info: Mapping[str, Any], action: float, share: float, engaged: bool
) -> float | None:
    """The station-approach controller: the action of the constant brake that stops the train
    exactly at the platform from here (:func:`constant_stop_force`), or ``None`` to leave
    ``action`` as it is.

    It takes over (returns a force) when ``engaged`` — it took over earlier in the trip — or
    when the driver's own ``action`` brakes at least ``share`` of that constant brake and
    braking constantly from here still arrives by the deadline. The exact expert's plans end
    with such a constant brake (the comfort term ``λ Σ|Δu|`` charges every change), while a
    network ends its trips with a few uneven brake steps, the last one set by the stop rule
    from wherever the others left the train. Automatic train operation splits the work the
    same way: the driver (or ATO) chooses when to brake, the station-stopping controller how
    hard.
    """
    a = float(np.clip(action, -1.0, 1.0))
    if a >= 0.0 and not engaged:
        return None
    i = int(info["interval"])
    E0 = float(info["E"])
    v = math.sqrt(2.0 * max(E0, 0.0))
    braking = ctx.envelope.braking(v)
    found = constant_stop_force(ctx.stepper, i, E0, 0.5 * ctx.v_end**2, braking)
    if found is None:
        return None
    u, duration = found
    if not engaged:
        if a * braking > share * u:  # brakes less than `share` of the constant brake
            return None
        if float(info["t"]) + duration > ctx.trip_time:
            return None
    return force_to_action(ctx.envelope, v, u)


def hold_action(
    ctx: RouteContext, info: Mapping[str, Any], action: float, tolerance: float
) -> float | None:
    """The hold deadband: the action that re-applies the previous force
    (:func:`previous_action`) when ``action`` is within ``tolerance`` of it, else ``None``.

    The comfort term charges every change of force (0.5 MJ per kN for the thesis vehicle), so
    the last-digit jitter of a network that means "keep the force" would otherwise cost about
    1 % of the objective; train controllers have the same deadband (notches).
    """
    base = previous_action(ctx.envelope, info)
    if base is not None and abs(action - base) <= tolerance:
        return base
    return None


# ---------------------------------------------------------------------------- the config
@dataclass(frozen=True)
class SupervisionConfig:
    """Which layers supervise a driver (module docstring); the defaults are a learned
    driver's: the three guards on, the controller and the deadband off.

    Attributes:
        approach_brake: Share θ in ``[0, 1]`` of the station-approach controller (0 = off).
        hold_tolerance: Hold deadband δ ≥ 0 [action units] (0 = off).
        arrival_guard: The arrival guard.
        curve_guard: The braking-curve guard.
        stop_guard: The stop guard.
    """

    approach_brake: float = 0.0
    hold_tolerance: float = 0.0
    arrival_guard: bool = True
    curve_guard: bool = True
    stop_guard: bool = True

    def __post_init__(self) -> None:
        for name in ("approach_brake", "hold_tolerance"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise TypeError(f"supervision {name} must be a number, got {show(value)}")
            object.__setattr__(self, name, float(value))
        if not 0.0 <= self.approach_brake <= 1.0:
            raise ValueError(
                f"supervision approach_brake must be in [0, 1] (0 = off), "
                f"got {show(self.approach_brake)}"
            )
        if not (math.isfinite(self.hold_tolerance) and self.hold_tolerance >= 0.0):
            raise ValueError(
                f"supervision hold_tolerance must be a number >= 0 (0 = off), "
                f"got {show(self.hold_tolerance)}"
            )
        for name in ("arrival_guard", "curve_guard", "stop_guard"):
            value = getattr(self, name)
            if not isinstance(value, bool | np.bool_):
                raise TypeError(f"supervision {name} must be true or false, got {show(value)}")
            object.__setattr__(self, name, bool(value))

    @classmethod
    def off(cls) -> SupervisionConfig:
        """No layer: the driver alone."""
        return cls(0.0, 0.0, False, False, False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SupervisionConfig:
        """From :meth:`to_dict` data (missing keys take the defaults).

        Raises:
            ValueError: Not a mapping, or an unknown key (the valid ones are listed).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"supervision must be a mapping of layer settings, got {data!r}")
        valid = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            raise ValueError(f"unknown supervision keys {unknown}; valid keys: {valid}")
        return cls(**dict(data))

    @classmethod
    def from_hyperparams(cls, params: Mapping[str, Any]) -> SupervisionConfig:
        """The supervision a run's hyperparameters set (``approach_brake``,
        ``hold_tolerance``; missing or null = off), with the three guards on.

        Raises:
            ValueError: A value that is not a number, or out of range (named, as a
                hyperparameter).
        """
        values: dict[str, float] = {}
        for key in ("approach_brake", "hold_tolerance"):
            value = params.get(key) or 0.0
            try:
                values[key] = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"hyperparameter {key} must be a number, got {value!r}") from None
        try:
            return cls(values["approach_brake"], values["hold_tolerance"])
        except ValueError as err:
            raise ValueError(f"hyperparameter {str(err).removeprefix('supervision ')}") from None

    def to_dict(self) -> dict[str, Any]:
        """YAML/JSON-ready."""
        return dataclasses.asdict(self)

    def layers(self) -> tuple[str, ...]:
        """The layers of :data:`SUPERVISION_LAYERS` that are switched on, in order."""
        on = {
            "approach": self.approach_brake > 0.0,
            "hold": self.hold_tolerance > 0.0,
            "arrival_guard": self.arrival_guard,
            "curve_guard": self.curve_guard,
            "stop_guard": self.stop_guard,
        }
        return tuple(layer for layer in SUPERVISION_LAYERS if on[layer])


# ---------------------------------------------------------------------------- the wrappers
class SupervisionLayer(gym.Wrapper):
    """One layer as a Gymnasium wrapper: :meth:`rule` may replace the action it is handed
    (it reads the state of the last ``info``), the step is recorded in ``info`` (module
    docstring). Subclasses set :attr:`name` and :meth:`rule`.

    Args:
        env: The environment (``LiMETIME-v0``, possibly wrapped).
        slot: The route context, shared by the layers of one stack (default: its own).
    """

    name: ClassVar[str | None] = None

    def __init__(self, env: gym.Env, slot: ContextSlot | None = None) -> None:
        super().__init__(env)
        self.slot = slot if slot is not None else ContextSlot()
        self.count = 0
        self._info: dict[str, Any] = {}

    def rule(self, action: float, info: Mapping[str, Any]) -> float | None:
        """The action this layer applies instead of ``action``, or ``None``."""
        return None

    def restart(self, env: gym.Env) -> None:
        """A new episode of ``env``: bind the route, clear the counts and any state."""
        self.slot.bind(env)
        self.count = 0

    def decide(self, action: np.ndarray, info: Mapping[str, Any]) -> tuple[np.ndarray, bool]:
        """``(action to hand on, whether this layer changed it)``; counts the change."""
        a = float(np.asarray(action).reshape(-1)[0])
        new = self.rule(a, info)
        if new is None:
            return action, False
        out = np.array([new], dtype=np.float32)
        changed = float(out[0]) != a
        self.count += changed
        return out, changed

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.restart(self.env)
        self._info = info
        _record(info, self.name, self.count, False)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        action, changed = self.decide(action, self._info)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._info = info
        _record(info, self.name, self.count, changed)
        return obs, reward, terminated, truncated, info


def _record(info: dict[str, Any], name: str | None, count: int, changed: bool) -> None:
    """Add one layer's step to ``info`` (inner layers record first)."""
    counts = info.setdefault("supervision_counts", dict.fromkeys(SUPERVISION_LAYERS, 0))
    changes = info.get("supervision_layers", ())
    if name is not None:
        counts[name] = count
        if changed:
            changes = (name, *changes)
    info["supervision_layers"] = changes
    info["supervision"] = changes[-1] if changes else None


class SupervisionRecord(SupervisionLayer):
    """No rule: records the ``info`` keys for a stack with every layer off."""


class ApproachController(SupervisionLayer):
    """The station-approach controller at share ``share`` (:func:`approach_action`); once it
    took over it brakes to the end of the trip."""

    name = "approach"

    def __init__(self, env: gym.Env, share: float, slot: ContextSlot | None = None) -> None:
        super().__init__(env, slot)
        self.share = float(SupervisionConfig(approach_brake=share).approach_brake)
        self.engaged = False

    def restart(self, env: gym.Env) -> None:
        super().restart(env)
        self.engaged = False

    def rule(self, action: float, info: Mapping[str, Any]) -> float | None:
        brake = approach_action(self.slot.context, info, action, self.share, self.engaged)
        if brake is not None:
            self.engaged = True
        return brake


class HoldDeadband(SupervisionLayer):
    """The hold deadband of width ``tolerance`` (:func:`hold_action`)."""

    name = "hold"

    def __init__(self, env: gym.Env, tolerance: float, slot: ContextSlot | None = None) -> None:
        super().__init__(env, slot)
        self.tolerance = float(SupervisionConfig(hold_tolerance=tolerance).hold_tolerance)

    def rule(self, action: float, info: Mapping[str, Any]) -> float | None:
        return hold_action(self.slot.context, info, action, self.tolerance)


class ArrivalGuard(SupervisionLayer):
    """The arrival guard (:func:`arrival_action`)."""

    name = "arrival_guard"

    def rule(self, action: float, info: Mapping[str, Any]) -> float | None:
        return arrival_action(self.slot.context, info, action)


class BrakingCurveGuard(SupervisionLayer):
    """The braking-curve guard (:func:`curve_action`)."""

    name = "curve_guard"

    def rule(self, action: float, info: Mapping[str, Any]) -> float | None:
        return curve_action(self.slot.context, info, action)


class StopGuard(SupervisionLayer):
    """The stop guard: in the last interval, never more braking than the exact stop
    (:func:`stop_action`)."""

    name = "stop_guard"

    def rule(self, action: float, info: Mapping[str, Any]) -> float | None:
        floor = stop_action(self.slot.context, info)
        return floor if floor is not None and action < floor else None


def supervise(env: gym.Env, config: SupervisionConfig) -> gym.Env:
    """``env`` wrapped in the layers ``config`` switches on, the first of
    :data:`SUPERVISION_LAYERS` outermost (it acts first); with none, a
    :class:`SupervisionRecord` so that ``info`` still reports zero changes."""
    slot = ContextSlot()
    on = config.layers()
    if not on:
        return SupervisionRecord(env, slot)
    if "stop_guard" in on:
        env = StopGuard(env, slot)
    if "curve_guard" in on:
        env = BrakingCurveGuard(env, slot)
    if "arrival_guard" in on:
        env = ArrivalGuard(env, slot)
    if "hold" in on:
        env = HoldDeadband(env, config.hold_tolerance, slot)
    if "approach" in on:
        env = ApproachController(env, config.approach_brake, slot)
    return env


def layers_of(env: gym.Env) -> list[SupervisionLayer]:
    """The supervision layers of a wrapped environment, outermost (first to act) first."""
    out = []
    while isinstance(env, gym.Wrapper):
        if isinstance(env, SupervisionLayer):
            out.append(env)
        env = env.env
    return out


def is_supervised(env: gym.Env) -> bool:
    """Whether ``env`` has a supervision layer (or record) among its wrappers."""
    return bool(layers_of(env))


class Supervisor:
    """The layers of ``config`` for a loop that steps a bare environment itself (a driver
    recording its own states): :meth:`apply` hands an action through the same layers as
    :func:`supervise`, reading the ``info`` the loop passes.

    Args:
        env: The environment the loop steps (after its ``reset``).
        config: The layers.
    """

    def __init__(self, env: gym.Env, config: SupervisionConfig) -> None:
        self.layers = [layer for layer in layers_of(supervise(env, config)) if layer.name]
        for layer in self.layers:
            layer.restart(env)

    @property
    def counts(self) -> dict[str, int]:
        """Per layer of :data:`SUPERVISION_LAYERS`, the steps in which it changed the
        action since the start."""
        counts = dict.fromkeys(SUPERVISION_LAYERS, 0)
        for layer in self.layers:
            counts[str(layer.name)] = layer.count
        return counts

    def apply(self, action: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """The action after every layer."""
        for layer in self.layers:
            action, _ = layer.decide(action, info)
        return action
