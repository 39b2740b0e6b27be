"""``LiMETIME-v0``: energy-optimal driving of an electric train, one control interval per step."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs import config, observation, rendering, rules
from limetime_env.envs.config import RESET_OPTIONS
from limetime_env.envs.costs import REWARD_TERMS, costs, efficiency, weigh, window_cost
from limetime_env.envs.costs import reward_weights as _reward_weights
from limetime_env.envs.course import Course, RouteLike, prepare_course
from limetime_env.envs.observation import write_dynamic, write_journey, write_position
from limetime_env.envs.rules import (
    INTERVENTION_KINDS,
    SPEED_TOL,
    ForceEnvelope,
    action_to_force,
    departure,
    protect,
    stop_outcome,
    terminate,
)
from limetime_env.envs.sampler import RandomRouteSampler
from limetime_env.route import Route, resolve_route
from limetime_env.vehicle import Vehicle

__all__ = ["COURSE_CACHE_SIZE", "RESET_OPTIONS", "LiMETIMEEnv"]

_INF = math.inf
N_JOURNEY_DISTANCE = len(observation.JOURNEY_FEATURES)
"""How far from the end of an observation the journey block (its first entry: the next
point's distance) starts."""

COURSE_CACHE_SIZE = 16
"""Routes given through ``reset(options={"route": ...})`` whose precomputed data is kept."""


class LiMETIMEEnv(gym.Env[np.ndarray, np.ndarray]):
    """Drive an electric train over a route, segment by segment, on as little battery energy as
    possible while keeping the deadline, the speed limits, the stops and the final stop.

    ## Description

    The LiMETIME problem (thesis; SPEC §1) as a Markov decision process. One episode is one trip
    over a :class:`~limetime_env.route.Route`; one step is one *control interval* (a segment,
    or a piece of one when ``max_interval_length`` is given) over which the force is constant,
    as in the thesis. Each step goes through the exact nonlinear dynamics of the simulator
    (:class:`~limetime_env.simulator.IntervalStepper`, SPEC §3) and counts battery energy with
    the torque × RPM efficiency map along the true speed (SPEC §4), so the return of a replayed
    MILP plan equals minus that plan's exact objective and agents and experts are scored on the
    same scale. A train-protection layer keeps every episode well defined (Transition Dynamics).

    ## Observation Space

    ``Box(low, high, (12 + 2k,), float32)``, ``k = lookahead``, at node ``i`` (the start of
    interval ``i``; ``i = N`` at the end). ``v_max`` is the vehicle's maximum speed, ``T`` the
    deadline, ``L`` the route length, ``V_i = min(segment limit, v_max)``.

    | Num        | Observation          | Formula                             | Unit | Min | Max |
    |------------|----------------------|-------------------------------------|------|-----|-----|
    | 0          | speed                | v / v_max (clipped ¹)               | m/s  | 0   | 2   |
    | 1          | time used            | t / T (clipped ²)                   | s    | 0   | 2   |
    | 2          | time left            | (T − t) / T (clipped ²)             | s    | −1  | 1   |
    | 3          | previous force       | u_prev / u_max, or / F_brake,max ³  | N    | −1  | 1   |
    | 4          | distance done        | s / L                               | m    | 0   | 1   |
    | 5          | distance left        | (L − s) / L                         | m    | 0   | 1   |
    | 6          | interval length      | Δs_i / L (0 at the end)             | m    | 0   | 1   |
    | 7          | route length         | L / 100 km (clipped at 1)           | m    | 0   | 1   |
    | 8          | schedule speed       | (L / T) / v_max ⁴                   | m/s  | 0   | 1   |
    | 9          | speed limit          | V_i / v_max (v_end / v_max at end)  | m/s  | 0   | 1   |
    | 10         | speed bound at end   | min(V_i, V_i+1) / v_max; v_end ⁵    | m/s  | 0   | 1   |
    | 11         | gradient             | g_i / 0.04 (clipped, 0 at the end)  | –    | −1  | 1   |
    | 12 … 11+k  | speed limit ahead j  | V_i+j / v_max (v_end past the end)  | m/s  | 0   | 1   |
    | 12+k … 11+2k | gradient ahead j   | g_i+j / 0.04 (clipped, 0 past end)  | –    | −1  | 1   |

    ¹ Above 1 only after an overspeed that full braking could not prevent. ² Saturates when the
    train is more than 100 % late. ³ The applied force of the previous interval as a fraction of
    the vehicle's absolute limits (the previous action for vehicles without a power limit); 0
    at reset unless ``options["previous_force"]`` is given. ⁴ ≤ 1 because the deadline is at
    least the minimum running time ≥ L / v_max. ⁵ For the last interval the stop speed v_end.
    Gradients beyond ±40 ‰ saturate. Entry names: :attr:`observation_names`.

    With ``journey_observation`` (default: on for a fixed route with stops or timing points)
    five entries follow, ``Box(…, (17 + 2k,))``, about the next stop or timing point ``p``
    ahead of node ``i`` (a stop counts with its arrival window):

    | Num          | Observation          | Formula                          | Unit | Min | Max |
    |--------------|----------------------|----------------------------------|------|-----|-----|
    | 12+2k        | next point distance  | (s_p − s) / L                    | m    | 0   | 1   |
    | 13+2k        | next point is a stop | 1 stop, 0 timing point           | –    | 0   | 1   |
    | 14+2k        | window opens         | (earliest_p − t) / T (clipped)   | s    | −1  | 1   |
    | 15+2k        | window closes        | (latest_p − t) / T (clipped)     | s    | −1  | 1   |
    | 16+2k        | minimum dwell        | min_dwell_p / T (0 for a point)  | s    | 0   | 1   |

    An open bound is ``∓inf`` and clips to the most permissive value (−1 for the earliest, 1
    for the latest). With no point ahead the padding is an open point at the end of the route:
    ``(L − s)/L, 0, −1, 1, 0``. The layout does not depend on the route: a route without points
    under ``journey_observation=True`` gets the padding everywhere; the thesis routes keep the
    ``12 + 2k`` layout by default (the models trained on them still load).

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the force as a fraction of what is available at the speed
    ``v0`` the interval starts with: ``a ≥ 0`` → ``u = a · min(u_max, P_traction / v0)``,
    ``a < 0`` → ``u = a · (min(F_regen, P_regen / v0) + F_friction)``. The force is constant
    over the interval (the simulator applies a power envelope along it). Out-of-range actions
    are clipped to ``[−1, 1]``; NaN or infinite actions raise ``ValueError``.
    :meth:`force_to_action` gives the action of a force.

    ## Transition Dynamics

    From ``E0 = v0²/2`` at node i with requested force ``u_req``, the exact step
    ``E1(u) = IntervalStepper.step(i, E0, u)``; for thesis-type vehicles (SPEC §3)
    ``E1 = E0 + (b + η E0) φ(η, Δs)``, ``b = (u − c0_i)/(mρ)``, ``η = −2 c2_i/(mρ)``,
    ``φ = (e^{ηΔs} − 1)/η``, time ``t = ∫ ds / v``. ``E1`` is non-decreasing in ``u`` and
    ``E(s)`` is monotone within an interval, so the speed bound at the end node is the bound of
    the whole interval. Rules (:mod:`limetime_env.envs.rules`):

    1. *Speed limit (train protection).* The bound at the end of interval ``i < N−1`` is
       ``V̄_i = min(V_i, V_i+1)``: the train enters the next segment at or below its limit. If
       ``u_req`` would end above ``V̄_i`` (by more than 1e-6 m/s), the force is lowered to the
       one whose trajectory ends exactly at ``V̄_i`` (closed form, or a bracketed root of the
       exact step), removing traction and adding braking as needed: ``info["intervention"]``
       is the change ``u − u_req`` [N], ``info["intervention_kind"] == "speed_limit"``. If even
       full braking ends above ``V̄_i``, full braking is applied (``"full_brake"``) and the
       excess is reported as ``info["overspeed"]`` [m/s]. The protection looks one node ahead
       only: braking in time for a limit or the stop further ahead is the driver's job.
    2. *Final stop.* In the last interval the bound is ``v_end`` (0 for a stop): the braking
       needed to reach exactly ``v_end`` at the stopping point is applied
       (``"stop"``) when ``u_req`` would arrive faster; when full braking cannot, it is applied
       and the train overruns (``info["overrun"]``, the speed at the stopping point above
       ``v_end`` [m/s]). Arriving below ``v_end > 0`` is allowed.
    3. *Stall.* A train that comes to a standstill before the end of an interval (or cannot
       start) has failed: the episode terminates. A halt at most 1 cm short of the final
       stopping point counts as arriving.
    4. *Deadline.* The exact arrival time is ``info["arrival_time"]``; ``info["lateness"]`` is
       ``max(0, t_arrival − T)``.
    5. *Stops* (``route.stops``; ``docs/real-lines.md``). A stop is not the end of an episode:
       the train must come to rest at the stop's node, by the simulator's rule — it stalls at
       most 1 cm (``STOP_POSITION_TOL``) before the node, or reaches it with
       ``E ≤ 1 cm · |dE/ds|`` while decelerating. Then ``E = 0``, the clock jumps to the
       departure ``Stop.departure_time(arrival) = max(arrival + min_dwell,
       departure_earliest)`` (``info["dwell"]``, ``info["at_stop"]``) and the next step starts
       from rest. A train that reaches the node faster has *missed* the stop: the episode
       terminates as a failure (``info["missed_stop"]``). The protection (rule 1) treats
       every stop as an end: the bound at the end of the interval into the stop is 0, and
       before it the stop's braking curve — the highest speed from which full braking still
       stops there (``rules.stop_caps``) — so no action passes a stop at speed (a missed stop
       needs a start state beyond the curve, e.g. a ``reset`` option). Braking for a stop is
       reported as ``"stop"``.
    6. *Acceleration limits* (``vehicle.max_acceleration``/``max_deceleration``, kept unless
       ``acceleration_limits=False``). Before rule 1 the requested force is clipped so that
       the acceleration of the command at the interval's start,
       ``(u − c0_i − c1 v0 − c2_i v0²)/(mρ)``, lies in ``[−D, A]`` (the quantity the
       simulator reports and the exact expert bounds; at the start node it is the extreme
       of the interval, :func:`~limetime_env.envs.rules.acceleration_force_range`), reported
       as ``"acceleration_limit"``; the protection's full braking is then the strongest one
       within ``D``.
    7. *Train length* (``vehicle.length``, applied unless ``train_length=False``): the route
       is driven with the limits of ``Route.for_train_length(length)`` — a limit holds until
       the tail has left its section — as in the simulator and the expert.

    ## Reward

    ``r = −Σ_k w_k c_k`` over the named costs ``c_k`` (weights: ``reward_weights``, defaults
    :data:`~limetime_env.envs.costs.DEFAULT_REWARD_WEIGHTS`); ``info["rewards"]`` holds each
    weighted term ``−w_k c_k`` (their sum is the reward), ``info["costs"]`` the raw ``c_k``.

    | Term         | Cost c_k                                              | Unit   | w_k |
    |--------------|-------------------------------------------------------|--------|-----|
    | energy       | battery energy of the interval (regeneration < 0)     | MJ     | 1   |
    | comfort      | λ · abs(u_i − u_i−1), λ = vehicle.comfort_weight (*)  | MJ     | 1   |
    | lateness     | max(0, t − T) at the end (at a stall: time so far)    | s      | 10  |
    | intervention | protection's force change × Δs: abs(u − u_req) Δs     | MJ     | 0.1 |
    | overspeed    | speed above the bound full braking could not prevent  | m/s    | 100 |
    | stall        | 1 + remaining distance in km, at a stall              | 1 + km | 100 |
    | overrun      | speed above v_end at the stopping point               | m/s    | 100 |
    | window       | seconds outside a timing point's or a stop's windows  | s      | 10  |
    | missed_stop  | 1 + remaining distance in km, at a missed stop        | 1 + km | 100 |

    (*) 0 at the first step unless ``options["previous_force"]`` is given. λ [m = J/N] is the
    vehicle's objective convention (SPEC §5: 500 m for the thesis vehicle, 0 — energy only —
    for the others), the same field the expert's default comfort weight reads. With the
    default weights and map the return of an episode that replays a feasible plan's forces is
    ``−(E_battery + λ Σ|Δu|) / 1 MJ``, minus the plan's objective (SPEC §5).

    ## Info

    After ``reset``: the state at the start node — ``interval`` (the next interval to drive),
    ``position`` [m], ``E`` [J/kg], ``v`` [m/s], ``t`` [s], ``u`` (previous force [N], or 0) —
    and ``route``, ``trip_time``, ``minimum_running_time`` [s]. After ``step``: the same state
    keys at the new node (``u``: the force applied, after any intervention), ``u_requested``
    and ``intervention`` [N], ``intervention_kind`` (``""``, ``"speed_limit"``, ``"stop"``,
    ``"full_brake"``), ``torque`` [N·m] and ``rpm`` as (min, max) over the interval,
    ``efficiency`` (wheel/battery in traction, battery/wheel braking, ``None`` coasting),
    ``dt`` [s], ``interval_battery_energy``, ``interval_wheel_energy`` and the cumulative
    ``battery_energy``, ``wheel_energy`` [J], ``overspeed``, ``overrun`` [m/s], ``stalled``,
    ``arrived``, ``arrival_time`` [s] (``None`` before arrival), ``lateness`` [s], ``rewards``
    and ``costs``. On a route with stops or timing points also ``at_stop`` (the index of the
    stop the train came to rest at, else ``None``), ``dwell`` [s] and ``missed_stop``.

    ## Starting State

    At rest (``v = route.v_start``, usually 0) at the start of the route, ``t = 0``, no previous
    force. ``reset(options=...)`` may set ``route`` (anything the ``route`` argument accepts
    but a sampler), ``interval`` (start node 0 … N−1), ``speed`` [m/s] (at most that
    interval's limit), ``time_used`` [s] and ``previous_force`` [N] — the closed-loop expert
    and DAgger start anywhere. Unknown keys raise ``ValueError`` listing the valid ones. With a
    sampler a new route is drawn from ``self.np_random`` at every reset.

    ## Episode End

    *Termination*: the train reaches the end of the last interval (arrived, possibly overrun:
    ``info["arrived"]``), it stalls (``info["stalled"]``), or it passes a stop without
    stopping (``info["missed_stop"]``). Resting at a stop does not end the episode.
    *Truncation*: never by the environment itself (an episode has at most N steps); a
    ``TimeLimit`` wrapper may add one.

    ## Arguments

    * ``route``: preset name (``"thesis-1"`` … ``"thesis-6"``), ``"ttobench:<id>"``,
      :class:`Route`, JSON path, or a sampler ``sampler(np_random) -> Route`` called at every
      reset (:class:`~limetime_env.envs.sampler.RandomRouteSampler`). A deadline below the
      route's minimum running time raises ``ValueError`` (here or at reset).
    * ``vehicle``: preset name or :class:`Vehicle` (default ``"thesis"``).
    * ``efficiency_map``: preset name, CSV path, :class:`EfficiencyMap`, or ``None`` (the
      vehicle's constant efficiencies: the literature energy for the thesis vehicle). The
      default ``"auto"`` is the vehicle's ``default_map`` (``"thesis-table9"`` for the thesis
      vehicle, ``None`` for the others).
    * ``reward_weights``: dict of term → weight overriding the defaults (unknown terms raise).
    * ``lookahead``: number ``k`` of intervals ahead in the observation (default 5).
    * ``max_interval_length``: split segments into control intervals of at most this many
      metres (default ``None``: the route's segments).
    * ``render_mode``: ``"rgb_array"`` (speed profile against the limits, 640 × 360) or
      ``"ansi"`` (text).
    * ``journey_observation``: add the journey entries (Observation Space); default
      ``None``: on for a fixed route with stops or timing points, off otherwise (a sampler,
      the thesis routes). Fixed per environment: a route given at reset keeps the layout.
    * ``acceleration_limits``: keep the vehicle's acceleration limits (rule 6; default
      ``True``, no effect for a vehicle without them).
    * ``train_length``: drive the limits for the vehicle's length (rule 7; default ``True``,
      no effect for a vehicle without one).

    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import limetime_env.envs  # registers LiMETIME-v0 (so does ``import limetime_env``)
    >>> env = gym.make("LiMETIME-v0", route="thesis-1", efficiency_map="thesis-table9")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(np.array([1.0], dtype=np.float32))
    >>> round(info["v"], 2), info["interval"]
    (22.69, 1)

    ## Version History

    * v0: Initial version. Later, without a new version: stops, windows, acceleration
      limits and train length (rules 5–7, the ``window`` and ``missed_stop`` terms and the
      opt-in journey entries); routes without stops or windows and vehicles without limits
      or length step exactly as before, with the same observation space.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        route: RouteLike | Callable[[np.random.Generator], Route] = "thesis-1",
        vehicle: Vehicle | str = "thesis",
        efficiency_map: EfficiencyMap | str | Path | None = "auto",
        reward_weights: Mapping[str, float] | None = None,
        lookahead: int = 5,
        max_interval_length: float | None = None,
        render_mode: str | None = None,
        *,
        journey_observation: bool | None = None,
        acceleration_limits: bool = True,
        train_length: bool = True,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.vehicle = config.resolve_vehicle(vehicle)
        self.efficiency_map = config.resolve_efficiency_map(efficiency_map, self.vehicle)
        self.reward_weights = _reward_weights(reward_weights)
        self.lookahead = config.count("lookahead", lookahead, minimum=0)
        self.max_interval_length = config.interval_length(max_interval_length)
        self.acceleration_limits = config.flag("acceleration_limits", acceleration_limits)
        self.train_length = config.flag("train_length", train_length)
        is_sampler = callable(route) and not isinstance(route, Route | str | Path)
        if journey_observation is None:
            journey_observation = not is_sampler and (
                isinstance(route, Route | str | Path) and resolve_route(route).has_windows
            )
        self.journey_observation = config.flag("journey_observation", journey_observation)
        self._envelope = ForceEnvelope.of(self.vehicle)
        self._comfort_weight = self.vehicle.comfort_weight
        self._v_max = self.vehicle.max_speed
        self._weights = tuple(self.reward_weights[k] for k in REWARD_TERMS)
        low, high = observation.bounds(self.lookahead, self.journey_observation)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_names = tuple(
            f.name for f in observation.features(self.lookahead, self.journey_observation)
        )
        self._sampler: Callable[..., Route] | None = None
        self._fixed: Course | None = None
        self._cache: dict[Any, Course] = {}
        if is_sampler:
            self._sampler = route  # type: ignore[assignment]
        else:
            self._fixed = self._prepare(route)  # type: ignore[arg-type]
        self._course: Course | None = self._fixed
        if self._fixed is not None:
            self._fixed_start = self._fixed.rows[0].copy()
            write_dynamic(
                self._fixed_start,
                self._fixed.v_start,
                0.0,
                0.0,
                self._v_max,
                self._fixed.trip_time,
                self._envelope,
            )
            if self._fixed.next_windows is not None:
                write_journey(
                    self._fixed_start, 0.0, self._fixed.trip_time, self._fixed.next_windows[0]
                )
        self._renderer = rendering.Renderer()
        self._history: list[tuple[float, float]] | None = None  # (s, v) per node, to render
        self._done = True

    # ------------------------------------------------------------------ public helpers
    @property
    def route(self) -> Route | None:
        """The route of the current episode, as driven (``None`` before the first reset with a
        sampler)."""
        return None if self._course is None else self._course.route

    @property
    def course(self) -> Course | None:
        """Precomputed data of the current route (stepper, bounds, observation table)."""
        return self._course

    def force_to_action(self, u: float, speed: float | None = None) -> float:
        """The action that commands force ``u`` [N] at ``speed`` [m/s] (default: the current
        speed). Not clipped: outside ``[−1, 1]`` the force is not available at that speed."""
        v = self._v if speed is None else float(speed)
        return rules.force_to_action(float(u), v, self._envelope)

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a trip (see Starting State); returns the observation and the state info."""
        super().reset(seed=seed)
        if options is None and self._fixed is not None:  # the default start: always the same
            course, i0, v0, t0, u_prev = self._fixed, 0, self._fixed.v_start, 0.0, None
            obs = self._fixed_start.copy()
        else:
            course, i0, v0, t0, u_prev = self._start(options)
            obs = course.rows[i0].copy()
            write_dynamic(obs, v0, t0, u_prev or 0.0, self._v_max, course.trip_time, self._envelope)
            if course.next_windows is not None:
                write_journey(obs, t0, course.trip_time, course.next_windows[i0])
        self._course = course
        self._i, self._v, self._E, self._t, self._u_prev = i0, v0, 0.5 * v0 * v0, t0, u_prev
        self._battery = self._wheel = 0.0
        self._done = False
        self._status = "running"
        s0 = course.positions[i0]
        self._history = None if self.render_mode is None else [(s0, v0)]
        info = {
            "interval": i0,
            "position": s0,
            "E": self._E,
            "v": v0,
            "t": t0,
            "u": u_prev or 0.0,
            "battery_energy": 0.0,
            "wheel_energy": 0.0,
            "trip_time": course.trip_time,
            "minimum_running_time": course.minimum_running_time,
            "route": course.route,
        }
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Drive one control interval (see Transition Dynamics and Reward)."""
        if self._done:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        a = _action_value(action)
        c: Course = self._course  # type: ignore[assignment]
        env = self._envelope
        i, E0, v0, u_prev = self._i, self._E, self._v, self._u_prev
        # Act: the requested force, and the force the protection lets through (rules 1, 2).
        u_req = action_to_force(a, v0, env)
        u, code = protect(c, i, E0, u_req, v0, env)
        # Simulate: the exact step (the simulator's, the one source of truth for the dynamics).
        E1, dt, dist, stalled, wheel, battery, _, torque = c.stepper.step(i, E0, u)
        t1 = self._t + (dt if dt < _INF else 0.0)
        # Journeys: rest and dwell at a stop, or a missed stop (rule 5); a point's windows.
        window, at_stop, dwell, missed = 0.0, None, 0.0, False
        point = c.has_point is not None and c.has_point[i]
        if point and c.stop_at is not None and c.stop_at[i] >= 0:
            rested, missed = stop_outcome(c, i, stalled, dist, E1, u, math.sqrt(2.0 * E1))
            if rested and dt < _INF:
                stalled, dist, E1 = False, c.lengths[i], 0.0
                leave = departure(c, i, t1)
                window = window_cost(c, i, t1, leave)
                at_stop, dwell, t1 = c.stop_at[i], leave - t1, leave
            point = False
        terminated, stalled, arrived = terminate(c, i, stalled, dist, missed)
        if point and not stalled:
            window = window_cost(c, i, t1, t1)
        s1 = c.positions[i] + dist
        v1 = math.sqrt(2.0 * E1)
        # Costs and reward.
        cost = costs(
            c, i, u, u_req, code, u_prev, self._comfort_weight, battery, dist, E1, v1, t1, s1,
            stalled, terminated, window, missed,
        )  # fmt: skip
        rewards, reward = weigh(cost, self._weights)
        # The new state.
        i1 = i if stalled else i + 1
        self._i, self._E, self._v, self._t, self._u_prev = i1, E1, v1, t1, u
        self._battery += battery
        self._wheel += wheel
        if self._history is not None:
            self._history.append((s1, v1))
        if terminated:
            self._done = True
            self._status = (
                "stalled"
                if stalled
                else "missed_stop"
                if missed
                else ("overrun" if cost["overrun"] else "arrived")
            )
        # Observe.
        obs = c.rows[i1].copy()
        write_dynamic(obs, v1, t1, u, self._v_max, c.trip_time, env)
        if c.next_windows is not None:
            write_journey(obs, t1, c.trip_time, c.next_windows[i1])
        if stalled:
            write_position(obs, s1, c.length)
            if c.journey:
                obs[-N_JOURNEY_DISTANCE] = (c.next_positions[i1] - s1) / c.length
        # Info.
        k_rpm = c.rpm_per_speed
        info = {
            "interval": i1,
            "position": s1,
            "E": E1,
            "v": v1,
            "t": t1,
            "dt": dt,
            "u": u,
            "u_requested": u_req,
            "intervention": u - u_req,
            "intervention_kind": INTERVENTION_KINDS[code],
            "torque": torque,
            "rpm": (v0 * k_rpm, v1 * k_rpm) if v0 <= v1 else (v1 * k_rpm, v0 * k_rpm),
            "efficiency": efficiency(wheel, battery),
            "interval_battery_energy": battery,
            "interval_wheel_energy": wheel,
            "battery_energy": self._battery,
            "wheel_energy": self._wheel,
            "overspeed": cost["overspeed"],
            "overrun": cost["overrun"],
            "stalled": stalled,
            "arrived": arrived,
            "arrival_time": t1 if arrived else None,
            "lateness": cost["lateness"],
            "rewards": rewards,
            "costs": cost,
        }
        if c.has_point is not None:
            info["at_stop"], info["dwell"], info["missed_stop"] = at_stop, dwell, missed
        return obs, reward, terminated, False, info

    def render(self) -> str | np.ndarray | None:
        """The current frame: text (``"ansi"``) or a ``(360, 640, 3)`` uint8 image."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or "
                "'ansi' to the constructor (gym.make(..., render_mode=...))"
            )
            return None
        c = self._course
        if c is None:
            raise RuntimeError("nothing to render before the first reset()")
        history = self._history or [(c.positions[0], c.v_start)]
        state = rendering.RenderState(
            route_name=c.route.name,
            positions=c.positions,
            limits=c.limits,
            v_end=c.v_end,
            trip_time=c.trip_time,
            history_s=tuple(s for s, _ in history),
            history_v=tuple(v for _, v in history),
            interval=getattr(self, "_i", 0),
            t=getattr(self, "_t", 0.0),
            u=getattr(self, "_u_prev", None) or 0.0,
            battery=getattr(self, "_battery", 0.0),
            status=getattr(self, "_status", "running"),
        )
        if self.render_mode == "ansi":
            return rendering.ansi(state)
        return self._renderer.rgb_array(state)

    def close(self) -> None:
        """Release the figure of ``rgb_array`` rendering."""
        self._renderer.close()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = rendering.Renderer()  # a matplotlib figure does not pickle
        return state

    # ------------------------------------------------------------------ internals
    def _start(self, options: Any) -> tuple[Course, int, float, float, float | None]:
        """The course and start state ``(course, i0, v0, t0, u_prev)`` of ``reset(options)``,
        each option checked."""
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(
                f"reset options must be a dict or None, got {type(options).__name__}; valid "
                f"keys: {list(RESET_OPTIONS)}"
            )
        opts: Mapping[str, Any] = {} if options is None else options
        if opts:
            unknown = sorted(set(opts) - set(RESET_OPTIONS))
            if unknown:
                raise ValueError(
                    f"unknown reset options {unknown}; valid options: {list(RESET_OPTIONS)}"
                )
        if opts.get("route") is not None:
            course = self._option_course(opts["route"])
        elif self._sampler is not None:
            course = self._sampled_course()
        else:
            course = self._fixed  # type: ignore[assignment]
        assert course is not None
        i0 = 0 if opts.get("interval") is None else _interval(opts["interval"], course.n)
        v0 = course.v_start if opts.get("speed") is None else _number("speed", opts["speed"])
        if v0 < 0.0 or v0 > course.limits[i0] + SPEED_TOL:
            raise ValueError(
                f"start speed {v0!r} m/s must be in [0, {course.limits[i0]:g}] m/s, the speed "
                f"limit of interval {i0} (route {course.route.name!r})"
            )
        t0 = 0.0 if opts.get("time_used") is None else _number("time_used", opts["time_used"])
        if t0 < 0.0:
            raise ValueError(f"time_used must be >= 0 s, got {t0!r}")
        u_prev = opts.get("previous_force")
        if u_prev is not None:
            u_prev = _number("previous_force", u_prev)
            env = self._envelope
            if not -env.max_brake <= u_prev <= env.max_traction:
                raise ValueError(
                    f"previous_force must be in [{-env.max_brake:g}, {env.max_traction:g}] N "
                    f"(vehicle {self.vehicle.name!r}), got {u_prev!r}"
                )
        return course, i0, v0, t0, u_prev

    def _prepare(self, route: RouteLike, t_min: float | None = None) -> Course:
        return prepare_course(
            route,
            self.vehicle,
            self.efficiency_map,
            self.lookahead,
            self.max_interval_length,
            t_min,
            train_length=self.train_length,
            acceleration_limits=self.acceleration_limits,
            journey=self.journey_observation,
        )

    def _option_course(self, route: Any) -> Course:
        try:
            key = (route, hash(route))
        except TypeError:
            return self._prepare(route)
        course = self._cache.get(key)
        if course is None:
            if len(self._cache) >= COURSE_CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            course = self._cache[key] = self._prepare(route)
        return course

    def _sampled_course(self) -> Course:
        sampler = self._sampler
        t_min = None
        if isinstance(sampler, RandomRouteSampler):
            route = sampler(self.np_random, vehicle=self.vehicle)
            if sampler.vehicle is None or sampler.vehicle == self.vehicle:
                t_min = route.metadata.get("minimum_running_time_s")
        else:
            route = sampler(self.np_random)  # type: ignore[misc]
        if not isinstance(route, Route):
            raise ValueError(f"the route sampler must return a Route, got {route!r}")
        return self._prepare(route, t_min)


def _action_value(action: Any) -> float:
    """The action as a float clipped to [−1, 1]; NaN or infinite raise ``ValueError``."""
    try:
        a = float(action.item()) if type(action) is np.ndarray else float(np.asarray(action).item())
    except (TypeError, ValueError):
        raise ValueError(f"action must be a single number (shape (1,)), got {action!r}") from None
    if -1.0 <= a <= 1.0:
        return a
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {action!r}")
    return -1.0 if a < -1.0 else 1.0


def _number(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"reset option {name!r} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"reset option {name!r} must be finite, got {value!r}")
    return x


def _interval(value: Any, n: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= value < n:
        raise ValueError(
            f"reset option 'interval' must be an integer in [0, {n - 1}], got {value!r}"
        )
    return int(value)
