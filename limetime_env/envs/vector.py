"""Native vector environment of ``LiMETIME-v0``: N trains stepped at once with numpy."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from limetime_env import batch
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs import config, rules
from limetime_env.envs.config import RESET_OPTIONS
from limetime_env.envs.costs import (
    JOURNEY_INFO,
    REWARD_TERMS,
    SHARED_INFO,
    STEP_INFO,
    costs,
    efficiency,
    weigh,
    window_cost,
)
from limetime_env.envs.costs import reward_weights as _reward_weights
from limetime_env.envs.course import Course, CourseArrays, RouteLike, prepare_course
from limetime_env.envs.limetime_env import COURSE_CACHE_SIZE
from limetime_env.envs.observation import (
    EARLIEST,
    JOURNEY_FEATURES,
    LATEST,
    bounds,
    features,
    write_dynamic,
    write_position,
)
from limetime_env.envs.rules import (
    SPEED_TOL,
    ForceEnvelope,
    action_to_force,
    departure,
    protect,
    stop_outcome,
    terminate,
)
from limetime_env.envs.sampler import RandomRouteSampler, RoutePool
from limetime_env.route import Route, resolve_route
from limetime_env.vehicle import Vehicle

__all__ = [
    "INTERVENTION_KINDS",
    "SHARED_INFO",
    "STATE",
    "STEP_INFO",
    "CourseStack",
    "LiMETIMEVectorEnv",
    "TrainCourses",
]

INTERVENTION_KINDS = np.array(rules.INTERVENTION_KINDS)
"""``info["intervention_kind"]`` by intervention code (:data:`limetime_env.envs.rules.KEEP`
… :data:`~limetime_env.envs.rules.ACCELERATION_LIMIT`): 0 none, 1 speed limit, 2 stop, 3 full
brake, 4 acceleration limit."""

STATE = ("interval", "E", "v", "t", "u_prev", "has_prev", "battery", "wheel", "steps")
"""Rows of the stacked state array (float64, one column per train): node index, kinetic
energy [J/kg], speed [m/s], time [s], previous force [N], whether a previous force exists
(0/1), cumulative battery and wheel energy [J], steps in the episode."""

INTERVAL, ENERGY, SPEED, TIME, FORCE, HAS_FORCE, BATTERY, WHEEL, STEPS = range(len(STATE))


class LiMETIMEVectorEnv(VectorEnv):
    """``num_envs`` independent LiMETIME-v0 trains, stepped together with numpy.

    ## Description

    The same Markov decision process as :class:`~limetime_env.envs.limetime_env.LiMETIMEEnv`
    (its docstring is the specification: observation table, action → force, train
    protection, stall and final-stop rules, stops with dwell and missed stops, passing
    windows, acceleration limits, reward terms and weights), evaluated for all trains at
    once: the same rules (:mod:`limetime_env.envs.rules`, given arrays) around the
    batched closed form of :mod:`limetime_env.batch`. Step by step
    it equals ``gymnasium.vector.SyncVectorEnv`` over ``num_envs`` single environments with
    ``autoreset_mode=NEXT_STEP`` (tested: observations, rewards, terminations, truncations
    and the info values), at a fraction of the cost: one step of 1024 trains costs about as
    much as 10–15 single-environment steps (``benchmarks/bench_env.py``).

    ## Spaces

    ``single_observation_space`` and ``single_action_space`` are those of the single
    environment (``Box`` of ``12 + 2k`` float32 entries, ``17 + 2k`` with the journey entries;
    ``Box(-1, 1, (1,), float32)``);
    ``observation_space`` and ``action_space`` are their batches, shape ``(num_envs, ·)``.
    Actions may also be given with shape ``(num_envs,)``. Out-of-range actions are clipped;
    NaN or infinite actions raise ``ValueError`` naming the environment and the value.

    ## Autoreset (Gymnasium 1.x, ``AutoresetMode.NEXT_STEP``)

    When train ``j`` terminates (arrived or stalled) or is truncated at step ``t``, the step
    ``t + 1`` ignores its action and resets it: the returned observation is the start
    observation, its reward is 0, its termination and truncation are ``False``, and its info
    holds the reset info. The reset is the single env's ``reset()`` without options: the
    default start state, whatever options the last explicit ``reset`` had. This is the mode
    of the built-in vector environments and ``SyncVectorEnv``'s default.

    ## Info

    A dict of arrays with one entry per train, in Gymnasium's vector layout: each key ``k``
    comes with a boolean mask ``info["_k"]`` telling which trains report it (nested dicts
    ``rewards`` and ``costs`` likewise). Keys and meaning are those of the single env's step
    info and reset info; trains that reset in this step report the reset keys (``interval``,
    ``position``, ``E``, ``v``, ``t``, ``u``, ``battery_energy``, ``wheel_energy``,
    ``trip_time``, ``minimum_running_time``, ``route``) and have the step-only keys masked
    out (their values there are unspecified). Differences in form, not in value: ``torque``
    and ``rpm`` are ``(num_envs, 2)`` float arrays (min, max) instead of tuples,
    ``intervention_kind`` is a string array, and where the single env reports ``None``
    (``efficiency`` when coasting, ``arrival_time`` before arrival, ``at_stop`` away from a
    stop) the array holds NaN. The journey keys (``at_stop``, ``dwell``, ``missed_stop``:
    :data:`~limetime_env.envs.costs.JOURNEY_INFO`) are reported for the trains whose route
    has a stop or timing point, as the single env reports them; they are absent when no
    route of the environment has one.
    The masks and the state entries (``E``, ``v``, ``t``, ``u``, ``battery_energy``,
    ``wheel_energy``: views of the environment's state) are read-only arrays.

    ## Starting State

    As the single env. ``reset(options=...)`` accepts the single env's keys but ``route``:
    ``interval``, ``speed``, ``time_used`` and ``previous_force``, each a scalar for every
    train or an array of ``num_envs`` values; and Gymnasium's ``reset_mask`` (a boolean
    array) to reset only some trains. ``seed`` (an int, or a list of ``num_envs`` seeds as
    ``SyncVectorEnv`` takes, of which the first is used) seeds ``self.np_random``; on a fixed
    route nothing in a reset is random, so it changes nothing else.

    ## Episode End

    As the single env: termination on arrival, stall or a missed stop (resting at a stop
    does not end an episode); truncation only after
    ``max_episode_steps`` steps of an episode when it is given (what ``TimeLimit`` adds to a
    single env).

    ## Arguments

    ``num_envs`` and ``max_episode_steps``, then the single env's ``route``, ``vehicle``,
    ``efficiency_map``, ``reward_weights``, ``lookahead``, ``max_interval_length`` and its
    keywords ``journey_observation``, ``acceleration_limits``, ``train_length`` (same
    defaults). Supported: one fixed route (preset, ``ttobench:``, :class:`Route`, JSON path),
    a :class:`~limetime_env.envs.sampler.RoutePool` (each route prepared once, a route per
    train: :class:`CourseStack`) or another sampler (a new route prepared at every reset),
    journeys among them (stops, timing points), and vehicles with the closed form (no
    linear resistance ``r1``, no power limit — the thesis vehicle), with their acceleration
    limits, with or without a map. Other vehicles raise ``ValueError`` naming the field.
    Rendering is not offered (``render_mode`` must be None). Note that ``gym.make_vec``
    picks this class whenever no ``vectorization_mode`` is given.

    >>> import gymnasium as gym
    >>> import limetime_env.envs
    >>> envs = gym.make_vec("LiMETIME-v0", num_envs=4, vectorization_mode="vector_entry_point",
    ...                     route="thesis-1", efficiency_map="thesis-table9")
    >>> obs, info = envs.reset(seed=0)
    >>> obs, rewards, terminations, truncations, info = envs.step(np.ones((4, 1), np.float32))
    >>> round(float(info["v"][0]), 2), int(info["interval"][0])
    (22.69, 1)

    ## Version History

    * v0: Initial version (mirrors ``LiMETIME-v0``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        route: RouteLike = "thesis-1",
        vehicle: Vehicle | str = "thesis",
        efficiency_map: EfficiencyMap | str | Path | None = "auto",
        reward_weights: Mapping[str, float] | None = None,
        lookahead: int = 5,
        max_interval_length: float | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        *,
        journey_observation: bool | None = None,
        acceleration_limits: bool = True,
        train_length: bool = True,
    ) -> None:
        self.num_envs = config.count("num_envs", num_envs, minimum=1)
        if render_mode is not None:
            raise ValueError(
                f"the vector environment does not render (render_mode must be None), got "
                f"{render_mode!r}; render a single env: gym.make('LiMETIME-v0', "
                "render_mode='rgb_array')"
            )
        self.render_mode = None
        self.max_episode_steps = None
        if max_episode_steps is not None:
            self.max_episode_steps = config.count("max_episode_steps", max_episode_steps, 1)
        self.vehicle = config.resolve_vehicle(vehicle)
        batch.check_closed_form(self.vehicle)
        self.efficiency_map = config.resolve_efficiency_map(efficiency_map, self.vehicle)
        self.reward_weights = _reward_weights(reward_weights)
        self.lookahead = config.count("lookahead", lookahead, minimum=0)
        self.max_interval_length = config.interval_length(max_interval_length)
        self.acceleration_limits = config.flag("acceleration_limits", acceleration_limits)
        self.train_length = config.flag("train_length", train_length)
        is_sampler = callable(route) and not isinstance(route, Route | str | Path)
        if journey_observation is None:  # the single env's default
            journey_observation = not is_sampler and resolve_route(route).has_windows
        self.journey_observation = config.flag("journey_observation", journey_observation)
        # One fixed route (self.course), or a route per train drawn at every reset from a
        # RoutePool (each route prepared once, here) or another sampler (self._sampler).
        self.course: Course | None = None
        self._sampler: Callable[..., Route] | None = None
        self._pool: RoutePool | None = None
        self._trains: TrainCourses | None = None
        self._option_slots: dict[Any, int] = {}
        self._option_courses: dict[Any, Course] = {}
        if is_sampler:
            self._sampler = route  # type: ignore[assignment]
            self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
            if isinstance(route, RoutePool):
                self._pool = route
                stack = CourseStack([self._prepare(r) for r in route.routes])
                self._trains = TrainCourses(stack, np.zeros(self.num_envs, np.intp))
        else:
            self.course = self._prepare(route)
            self._arrays = self.course.arrays
        self._journey = self.course is not None and self.course.has_point is not None
        self._energy = batch.BatchEnergy(self.vehicle, self.efficiency_map)
        self._envelope = ForceEnvelope.of(self.vehicle)
        self._comfort_weight = self.vehicle.comfort_weight
        self._weights = tuple(self.reward_weights[k] for k in REWARD_TERMS)
        low, high = bounds(self.lookahead, self.journey_observation)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = tuple(
            f.name for f in features(self.lookahead, self.journey_observation)
        )
        n = self.num_envs
        self._state = np.zeros((len(STATE), n))
        # Autoresets, like a single env's reset() without options, start from the default.
        if self.course is not None:
            self._start = _frozen(self._start_state({}))
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = False
        self._last_obs = np.zeros((n, len(low)), np.float32)
        self._all = _frozen(np.ones(n, dtype=bool))
        self._false = _frozen(np.zeros(n, dtype=bool))
        self._ones = _frozen(np.ones(n))
        self._no_kind_names = _frozen(INTERVENTION_KINDS[np.zeros(n, dtype=np.intp)])
        self._all_masks = {f"_{k}": self._all for k in (*SHARED_INFO, *STEP_INFO)}
        self._all_masks |= {"_rewards": self._all, "_costs": self._all}
        self._term_masks = {f"_{k}": self._all for k in REWARD_TERMS}

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start trips (see Starting State); returns the observations and the reset info."""
        n = self.num_envs
        seeds: list[Any] = [None] * n
        if isinstance(seed, list | tuple):
            if len(seed) != n:
                raise ValueError(f"seed list must have {n} entries (num_envs), got {len(seed)}")
            seeds = list(seed)
            seed = seed[0]
        elif seed is not None:
            seeds = [int(seed) + k for k in range(n)]
        super().reset(seed=None if seed is None else int(seed))
        opts = dict(options or {})
        mask = opts.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},) with at least "
                    f"one True entry, got {mask!r}"
                )
            if not self._started and not mask.all():
                raise ValueError("the first reset must reset every environment (no reset_mask)")
        if self._sampler is None:
            start = self._start if not opts else self._start_state(opts)
        else:
            # New routes for the trains reset (each train's generator seeded as SyncVectorEnv
            # seeds its environments); a failed reset leaves the trains to be reset again.
            route = opts.pop("route", None)
            trains = np.flatnonzero(mask)
            for k in trains.tolist():
                if seeds[k] is not None:
                    self._rngs[k] = seeding.np_random(int(seeds[k]))[0]
            try:
                self._draw(trains, route)
                start = self._start_state(opts, mask)
            except BaseException:
                self._started = False
                raise
        self._state = _frozen(np.where(mask, start, self._state))
        self._autoreset = self._autoreset & ~mask
        self._started = True
        rows = self._state[INTERVAL].astype(np.intp)
        view = self._trains
        flat = rows if view is None else rows + view.base
        fresh = self._observe(flat, self._state)
        obs = fresh if mask.all() else np.where(mask[:, None], fresh, self._last_obs)
        self._last_obs = obs
        positions = self._arrays.positions if view is None else view.arrays.positions
        info = self._shared_info(self._state, rows, positions[flat])
        if not mask.all():
            frozen = _frozen(mask.copy())
            info |= {f"_{k}": frozen for k in SHARED_INFO}
        else:
            info |= {f"_{k}": self._all for k in SHARED_INFO}
        info |= self._reset_only_info(mask)
        return obs.copy(), info

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Drive one control interval for every train (the single env's rules, see there)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        resetting = self._autoreset
        any_reset = bool(resetting.any())
        a = self._actions(actions, ignore=resetting if any_reset else None)
        view = self._trains
        if view is None:
            c: Any = self.course
            A = self._arrays
        else:
            if any_reset:  # the restarting trains' new routes (as their single env's reset)
                self._draw(np.flatnonzero(resetting), None)
            c = view
            A = view.arrays
        S = self._state
        # Trains that reset in this step are stepped from their terminal state too (index
        # clamped to the route); their results are replaced by the reset below. With a route
        # per train, ``i`` is the flat index into the stacked arrays (CourseStack).
        i = S[INTERVAL].astype(np.intp)
        if view is not None:
            i += view.base
        if any_reset:
            np.minimum(i, c.last, out=i)
        E0, v0, t0 = S[ENERGY], S[SPEED], S[TIME]
        has_prev = S[HAS_FORCE]
        u_prev = S[FORCE] if has_prev.all() else np.where(has_prev != 0.0, S[FORCE], np.nan)
        # Act: the requested forces, and the forces the protection lets through.
        u_req = action_to_force(a, v0, self._envelope)
        u, code = protect(c, i, E0, u_req, v0, self._envelope)
        # Simulate: the batched twin of the simulator's exact step.
        c0, eta, ph, ds = A.c0[i], A.eta[i], A.phi[i], A.lengths[i]
        mo = batch.linear_motion(E0, u, c0, A.c2[i], c.m_rho, ds, eta=eta, phi_ds=ph)
        E1, v1, dist = mo.E1, mo.v1, mo.distance
        wheel, battery = self._energy.constant_force(u, E0, E1, mo.b, eta, dist)
        t1 = t0 + np.where(mo.dt < np.inf, mo.dt, 0.0)
        journey = self._journey if view is None else view.stack.any_points
        if journey:
            # Journeys: rest and dwell at a stop, or a missed stop (rule 5); a point's windows.
            stalled, E1, v1, dist, t1, missed, window, at_stop, dwell, passing = self._stops(
                c, i, mo, u, t1
            )
            done, stalled, arrived = terminate(c, i, stalled, dist, missed)
            passing &= ~stalled
            if passing.any():
                k = np.flatnonzero(passing)
                window[k] = window_cost(c, i[k], t1[k], t1[k])
        else:
            done, stalled, arrived = terminate(c, i, mo.stalled, dist)
            missed, window = False, 0.0
        s1 = A.positions[i] + dist
        # Costs and rewards.
        cost = costs(
            c, i, u, u_req, code, u_prev, self._comfort_weight, battery, dist, E1, v1, t1, s1,
            stalled, done, window, missed,
        )  # fmt: skip
        rewards, reward = weigh(cost, self._weights)
        # The new state (one stacked array; see STATE).
        i1 = i + 1
        if stalled.any():
            i1 = i1 - stalled
        local = i1 if view is None else i1 - view.base
        new = np.array(
            [local, E1, v1, t1, u, self._ones, S[BATTERY] + battery, S[WHEEL] + wheel, S[STEPS] + 1]
        )
        truncated = self._false
        if self.max_episode_steps is not None:
            truncated = new[STEPS] >= self.max_episode_steps
        masks, term_masks = self._all_masks, self._term_masks
        position = s1
        if any_reset:
            # Autoreset (NEXT_STEP): those trains restart and report the reset info.
            keep = ~resetting
            new = np.where(resetting, self._start if view is None else view.start(), new)
            reward = np.where(keep, reward, 0.0)
            done = done & keep
            truncated = truncated & keep
            stalled = stalled & keep
            rows = new[INTERVAL].astype(np.intp)
            flat = rows if view is None else rows + view.base
            position = np.where(keep, s1, A.positions[flat])
            keep = _frozen(keep)
            masks = dict.fromkeys(masks, keep) | {f"_{k}": self._all for k in SHARED_INFO}
            term_masks = dict.fromkeys(term_masks, keep)
        else:
            rows, flat = local, i1
        self._state = new = _frozen(new)
        # Observe.
        obs = self._observe(flat, new, stalled, s1)
        self._last_obs = obs
        self._autoreset = done | truncated
        # Info.
        info = self._shared_info(new, rows, position)
        info |= {
            "dt": mo.dt,
            "u_requested": u_req,
            "intervention": u - u_req,
            "intervention_kind": np.take(INTERVENTION_KINDS, code)
            if code.any()
            else self._no_kind_names,
            "torque": np.array([u, u]).T * self._energy.torque_per_force,
            "rpm": np.array([np.minimum(v0, v1), np.maximum(v0, v1)]).T
            * self._energy.rpm_per_speed,
            "efficiency": efficiency(wheel, battery),
            "interval_battery_energy": battery,
            "interval_wheel_energy": wheel,
            "overspeed": cost["overspeed"],
            "overrun": cost["overrun"],
            "stalled": stalled,
            "arrived": arrived,
            "arrival_time": np.where(arrived, t1, np.nan),
            "lateness": cost["lateness"],
            "rewards": rewards | term_masks,
            "costs": cost | term_masks,
        }
        info |= masks
        if journey:
            # The journey keys, for the trains whose route has a point (as the single env).
            on = self._all if view is None else view.points
            if any_reset:
                on = on & ~resetting
            on = _frozen(on.copy()) if on is not self._all else on
            values = (at_stop, dwell, missed if type(missed) is np.ndarray else self._false)
            info |= dict(zip(JOURNEY_INFO, values, strict=True))
            info |= {f"_{k}": on for k in JOURNEY_INFO}
        if any_reset:
            info |= self._reset_only_info(resetting)
        return obs.copy(), reward, done, truncated, info

    def _stops(self, c: Any, i: np.ndarray, mo: batch.Motion, u: np.ndarray, t1: np.ndarray) -> Any:
        """The journey rules of a step for the trains that reach a stop or timing point
        (the single env's rule 5): :func:`~limetime_env.envs.rules.stop_outcome` at a stop;
        a train at rest there has ``E = 0``, covered the whole interval and leaves at
        :func:`~limetime_env.envs.rules.departure`, its windows priced by
        :func:`~limetime_env.envs.costs.window_cost`.

        Returns:
            ``(stalled, E1, v1, distance, t1, missed, window, at_stop, dwell, passing)``: the
            step's results after the stops, whether a stop was missed, the seconds outside a
            stop's windows, the stop index (NaN where none) and dwell [s] of the trains at
            rest, and which trains reached a timing point (its window is priced after
            :func:`~limetime_env.envs.rules.terminate`, where the train did not stall).
        """
        A = c.arrays
        n = self.num_envs
        stalled, E1, v1, dist = mo.stalled, mo.E1, mo.v1, mo.distance
        missed: Any = self._false
        window, dwell, at_stop = np.zeros(n), np.zeros(n), np.full(n, np.nan)
        has = A.has_point[i]
        if not has.any():
            return stalled, E1, v1, dist, t1, missed, window, at_stop, dwell, has
        stop = A.stop_at[i]
        at = has & (stop >= 0)
        if at.any():
            k = np.flatnonzero(at)
            rested, miss = stop_outcome(c, i[k], stalled[k], dist[k], E1[k], u[k], v1[k])
            missed = np.zeros(n, dtype=bool)
            missed[k] = miss
            r = k[rested & (mo.dt[k] < np.inf)]
            if r.size:
                ir = i[r]
                stalled, E1, v1, dist = stalled.copy(), E1.copy(), v1.copy(), dist.copy()
                stalled[r], E1[r], v1[r], dist[r] = False, 0.0, 0.0, A.lengths[ir]
                arrival = t1[r]
                leave = departure(c, ir, arrival)
                window[r] = window_cost(c, ir, arrival, leave)
                at_stop[r] = stop[r]
                dwell[r] = leave - arrival
                t1[r] = leave
        return stalled, E1, v1, dist, t1, missed, window, at_stop, dwell, has & ~at

    # ------------------------------------------------------------------ helpers
    def _actions(self, actions: Any, ignore: np.ndarray | None = None) -> np.ndarray:
        """Actions as float64 ``(num_envs,)`` clipped to [−1, 1]; NaN or inf raise (except for
        the trains in ``ignore``, which reset and ignore their action)."""
        a = np.asarray(actions)
        n = self.num_envs
        if a.shape not in ((n, 1), (n,)):
            raise ValueError(f"actions must have shape ({n}, 1) or ({n},), got {a.shape}")
        try:
            a = a.reshape(n).astype(np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"actions must be numbers, got {actions!r}") from None
        bad = ~np.isfinite(a)
        if ignore is not None:
            bad &= ~ignore
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise ValueError(f"actions must be finite, got {a[j]!r} for environment {j}")
        return np.minimum(np.maximum(a, -1.0), 1.0)

    def _start_state(self, opts: Mapping[str, Any], mask: np.ndarray | None = None) -> np.ndarray:
        """Start state per train (rows of :data:`STATE`) from the reset options, validated
        as the single env validates them (the route-dependent checks for the trains in
        ``mask`` only, when given)."""
        unknown = sorted(set(opts) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset options {unknown}; valid options: {[*RESET_OPTIONS, 'reset_mask']}"
            )
        view = self._trains
        c: Any = self.course if view is None else view
        n = self.num_envs
        if opts.get("route") is not None:
            raise NotImplementedError(
                "reset option 'route' is not supported by the native vector environment on "
                "one fixed route (all trains share it); build a new one with "
                "gym.make_vec(..., route=...), or give a RoutePool or sampler as the route"
            )
        i0 = self._option("interval", opts, 0, np.int64)
        count = np.broadcast_to(c.n, (n,))
        bad_i = (i0 < 0) | (i0 >= count)
        if mask is not None:
            bad_i &= mask
        if bad_i.any():
            j = int(np.flatnonzero(bad_i)[0])
            raise ValueError(
                f"reset option 'interval' must be in [0, {count[j] - 1}], got {int(i0[j])!r}"
            )
        if view is None:
            limits = self._arrays.limits[i0]
        else:
            limits = view.arrays.limits[np.minimum(np.maximum(i0, 0), count - 1) + view.base]
        v0 = self._option("speed", opts, c.v_start, np.float64)
        bad = (v0 < 0.0) | (v0 > limits + SPEED_TOL)
        if mask is not None:
            bad &= mask
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            name = c.route.name if view is None else view.route[j].name
            raise ValueError(
                f"start speed {float(v0[j])!r} m/s of train {j} must be in [0, "
                f"{limits[j]:g}] m/s, the speed limit of interval {i0[j]} (route {name!r})"
            )
        t0 = self._option("time_used", opts, 0.0, np.float64)
        if (t0 < 0.0).any():
            raise ValueError(f"time_used must be >= 0 s, got {float(t0[t0 < 0.0][0])!r}")
        has_prev = np.full(n, float(opts.get("previous_force") is not None))
        u_prev = self._option("previous_force", opts, 0.0, np.float64)
        env = self._envelope
        if ((u_prev < -env.max_brake) | (u_prev > env.max_traction)).any():
            raise ValueError(
                f"previous_force must be in [{-env.max_brake:g}, {env.max_traction:g}] N "
                f"(vehicle {self.vehicle.name!r}), got {u_prev!r}"
            )
        zeros = np.zeros(n)
        return np.array([i0, 0.5 * v0 * v0, v0, t0, u_prev, has_prev, zeros, zeros, zeros])

    # ------------------------------------------------------------------ routes per train
    @property
    def routes(self) -> tuple[Route, ...]:
        """The route of each train's current episode (as driven, after splitting)."""
        if self._trains is not None:
            return tuple(self._trains.route)
        if self.course is None:
            raise RuntimeError("no routes before the first reset(): the sampler draws them")
        return (self.course.route,) * self.num_envs

    def _prepare(self, route: RouteLike, t_min: float | None = None) -> Course:
        """The course of ``route``, prepared as the single env prepares it (same train
        length, acceleration limits and journey entries)."""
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

    def _rng(self, train: int) -> np.random.Generator:
        """Train ``train``'s generator: its single env's ``np_random`` (unseeded: random)."""
        rng = self._rngs[train]
        if rng is None:
            rng = self._rngs[train] = seeding.np_random()[0]
        return rng

    def _sampled_course(self, train: int) -> Course:
        """The next route of train ``train``'s sampler draw, as the single env draws it."""
        sampler, rng = self._sampler, self._rng(train)
        t_min = None
        if isinstance(sampler, RandomRouteSampler):
            route = sampler(rng, vehicle=self.vehicle)
            if sampler.vehicle is None or sampler.vehicle == self.vehicle:
                t_min = route.metadata.get("minimum_running_time_s")
        else:
            route = sampler(rng)  # type: ignore[misc]
        if not isinstance(route, Route):
            raise ValueError(f"the route sampler must return a Route, got {route!r}")
        return self._prepare(route, t_min)

    def _option_key(self, route: Any) -> Any:
        """The cache key of a reset option ``route`` (``None`` when it is not hashable)."""
        try:
            return (route, hash(route))
        except TypeError:
            return None

    def _draw(self, trains: np.ndarray, route: Any) -> None:
        """New routes for the trains ``trains`` (ascending indices), drawn in that order as
        their single envs' resets draw them: the reset option ``route`` for all of them
        when given, else the pool's or the sampler's next route from each train's generator.
        """
        n, view = self.num_envs, self._trains
        option, key = None, None
        if route is not None:
            key = self._option_key(route)
            option = self._option_courses.get(key) if key is not None else None
            if option is None:
                option = self._prepare(route)
                if key is not None:
                    if len(self._option_courses) >= COURSE_CACHE_SIZE:
                        self._option_courses.pop(next(iter(self._option_courses)))
                    self._option_courses[key] = option
        if self._pool is not None:
            assert view is not None
            if option is not None:
                slot = self._option_slots.get(key) if key is not None else None
                if slot is None:
                    slot = len(view.stack.courses)
                    view.stack.put(slot, option)
                    if key is not None:
                        self._option_slots[key] = slot
                view.slots[trains] = slot
            else:
                rngs = self._rngs
                gens = [rngs[k] for k in trains.tolist()]
                if None in gens:
                    gens = [self._rng(k) for k in trains.tolist()]
                view.slots[trains] = self._pool.indices(gens)
            view.refresh(trains)
            return
        courses = [self._sampled_course(k) if option is None else option for k in trains.tolist()]
        if view is None:  # the first reset: every train
            stack = CourseStack(courses)
            self._trains = TrainCourses(stack, np.arange(n))
            return
        for k, course in zip(trains.tolist(), courses, strict=True):
            view.stack.put(k, course)
        view.refresh(trains)

    def _option(self, name: str, opts: Mapping[str, Any], default: float, dtype: type) -> Any:
        """One reset option broadcast to ``(num_envs,)``."""
        value = opts.get(name)
        if value is None:
            return np.full(self.num_envs, default, dtype=dtype)
        arr = np.asarray(value)
        if dtype is np.int64 and (
            arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer)
        ):
            raise ValueError(f"reset option {name!r} must be an integer (or array), got {value!r}")
        if dtype is np.float64:
            try:
                arr = arr.astype(np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"reset option {name!r} must be a number, got {value!r}") from None
            if not np.isfinite(arr).all():
                raise ValueError(f"reset option {name!r} must be finite, got {value!r}")
        try:
            return np.broadcast_to(arr, (self.num_envs,)).astype(dtype)
        except ValueError:
            raise ValueError(
                f"reset option {name!r} must be a scalar or have {self.num_envs} entries, got "
                f"shape {arr.shape}"
            ) from None

    def _observe(
        self,
        rows: np.ndarray,
        state: np.ndarray,
        stalled: np.ndarray | None = None,
        s1: np.ndarray | None = None,
    ) -> np.ndarray:
        """Observations: static table ``rows`` (node index; ``N`` after arrival) plus the
        dynamic entries of ``state`` (:func:`~limetime_env.envs.observation.write_dynamic`);
        a stalled train's distance entries show where it stopped (position ``s1``)."""
        view = self._trains
        c: Any = self.course if view is None else view
        obs = np.take(self._arrays.table if view is None else view.arrays.table, rows, axis=0)
        write_dynamic(
            obs,
            state[SPEED],
            state[TIME],
            state[FORCE],
            self.vehicle.max_speed,
            c.trip_time,
            self._envelope,
        )
        if self.journey_observation:
            base = obs.shape[1] - len(JOURNEY_FEATURES)
            windows = (self._arrays if view is None else view.arrays).next_windows[rows]
            t = state[TIME]
            obs[:, base + EARLIEST] = np.clip((windows[:, 0] - t) / c.trip_time, -1.0, 1.0)
            obs[:, base + LATEST] = np.clip((windows[:, 1] - t) / c.trip_time, -1.0, 1.0)
        if stalled is not None and s1 is not None and stalled.any():
            trains = np.flatnonzero(stalled)
            length = c.length if view is None else c.length[trains]
            write_position(obs, s1, length, trains)
            if self.journey_observation:  # the next point's distance from where it stopped
                ahead = (self._arrays if view is None else view.arrays).next_positions
                obs[trains, base] = (ahead[rows[trains]] - s1[trains]) / length
        return obs

    def _shared_info(
        self, state: np.ndarray, rows: np.ndarray, position: np.ndarray
    ) -> dict[str, Any]:
        """The keys that step and reset info share (:data:`SHARED_INFO`), from the state after
        any reset, so that each train reports its own case."""
        return {
            "interval": rows,
            "position": position,
            "E": state[ENERGY],
            "v": state[SPEED],
            "t": state[TIME],
            "u": state[FORCE],
            "battery_energy": state[BATTERY],
            "wheel_energy": state[WHEEL],
        }

    def _reset_only_info(self, mask: np.ndarray) -> dict[str, Any]:
        """The keys only a reset reports, masked to the trains in ``mask``."""
        view = self._trains
        c: Any = self.course if view is None else view
        route = np.full(self.num_envs, None, dtype=object)
        route[mask] = c.route if view is None else c.route[mask]
        frozen = _frozen(mask.copy())
        return {
            "trip_time": np.where(mask, c.trip_time, 0.0),
            "minimum_running_time": np.where(mask, c.minimum_running_time, 0.0),
            "route": route,
            "_trip_time": frozen,
            "_minimum_running_time": frozen,
            "_route": frozen,
        }


# ---------------------------------------------------------------------- routes per train
class CourseStack:
    """The :class:`~limetime_env.envs.course.CourseArrays` of several routes in one table.

    Slot ``r`` holds one :class:`Course` (``n_r`` intervals): its entries sit at the flat
    indices ``r·S … r·S + n_r`` of every array of :attr:`arrays`, ``S`` (:attr:`stride`) being
    at least the longest route's ``n + 1``; the per-interval arrays hold interval ``j`` at
    ``r·S + j``, the per-node arrays (positions, the observation table) node ``j`` there. The
    rest of a slot repeats its last entry (padding that a step never reads: a train's index
    stays within ``r·S … r·S + n_r``). So the rules, given a flat index per train, read every
    train's own route with one fancy index, whatever the routes' lengths.

    Args:
        courses: One course per slot (at least one).
    """

    def __init__(self, courses: Sequence[Course]) -> None:
        if not courses:
            raise ValueError("a CourseStack needs at least one course")
        self.courses = list(courses)
        r = len(self.courses)
        self.n = np.array([c.n for c in self.courses], dtype=np.intp)
        self.trip_time = np.array([c.trip_time for c in self.courses], dtype=float)
        self.v_start = np.array([c.v_start for c in self.courses], dtype=float)
        self.v_end = np.array([c.v_end for c in self.courses], dtype=float)
        self.length = np.array([c.length for c in self.courses], dtype=float)
        self.minimum_running_time = np.array(
            [c.minimum_running_time for c in self.courses], dtype=float
        )
        self.routes = np.empty(r, dtype=object)
        self.routes[:] = [c.route for c in self.courses]
        self.points = np.array([c.has_point is not None for c in self.courses], dtype=bool)
        """Per slot, whether its route has a stop or timing point (the journey info keys)."""
        self.any_points = bool(self.points.any())
        """Whether any slot's route has one (a step then applies the journey rules)."""
        self.numbers_changed = True
        """Whether a slot's numbers changed since :class:`TrainCourses` last read them."""
        self.stride = 0
        self._layout(int(self.n.max()) + 1)

    def _layout(self, stride: int) -> None:
        """Allocate the flat arrays for ``stride`` entries per slot and write every slot."""
        first = self.courses[0].arrays
        self.stride = stride
        size = len(self.courses) * stride
        self._flat = {
            name: np.empty((size, *getattr(first, name).shape[1:]), getattr(first, name).dtype)
            for name in CourseArrays.__dataclass_fields__
        }
        for slot, course in enumerate(self.courses):
            self._write(slot, course)
        self.arrays = CourseArrays(**self._flat)

    def _write(self, slot: int, course: Course) -> None:
        """Copy ``course``'s arrays into slot ``slot`` (padded with their last entry)."""
        lo, hi = slot * self.stride, (slot + 1) * self.stride
        source = course.arrays
        for name, flat in self._flat.items():
            values = getattr(source, name)
            k = len(values)
            flat[lo : lo + k] = values
            flat[lo + k : hi] = values[-1]

    def put(self, slot: int, course: Course) -> None:
        """Hold ``course`` in ``slot`` (``slot == len(courses)`` appends one); the stride
        grows (everything is laid out again) when the course is longer than it allows."""
        if slot == len(self.courses):
            self.courses.append(course)
            self.n = np.append(self.n, 0)
            for name in ("trip_time", "v_start", "v_end", "length", "minimum_running_time"):
                setattr(self, name, np.append(getattr(self, name), 0.0))
            self.routes = np.append(self.routes, np.array([None], dtype=object))
            self.points = np.append(self.points, False)
            grow = True
        else:
            self.courses[slot] = course
            grow = False
        self.n[slot] = course.n
        self.trip_time[slot] = course.trip_time
        self.v_start[slot] = course.v_start
        self.v_end[slot] = course.v_end
        self.length[slot] = course.length
        self.minimum_running_time[slot] = course.minimum_running_time
        self.routes[slot] = course.route
        self.points[slot] = course.has_point is not None
        self.any_points = bool(self.points.any())
        self.numbers_changed = True
        if grow or course.n + 1 > self.stride:
            self._layout(max(course.n + 1, self.stride + (self.stride + 1) // 2))
        else:
            self._write(slot, course)


class TrainCourses:
    """Each train's route, as the rules of :mod:`limetime_env.envs.rules` read a course.

    The rules take a :class:`Course` and an interval index per train; given this object and
    *flat* indices into :attr:`arrays` (``base + i``), they read each train's own route:
    :attr:`last` (the flat index of each train's last interval), :attr:`v_end`,
    :attr:`trip_time` and :attr:`length` are arrays with one entry per train where a course
    has one number; :attr:`points` tells which trains' routes have a stop or timing point.
    :meth:`refresh` recomputes them after trains changed slots or the stack changed. The
    vehicle's numbers (``closed_form``, ``m_rho``, ``c1``, ``acceleration_limits``) are those
    of every course (one vehicle, one preparation).

    Args:
        stack: The routes' data.
        slots: The slot of each train's route.
    """

    def __init__(self, stack: CourseStack, slots: np.ndarray) -> None:
        first = stack.courses[0]
        self.closed_form = first.closed_form
        self.m_rho = first.m_rho
        self.c1 = first.c1
        self.acceleration_limits = first.acceleration_limits
        self.stack = stack
        self.slots = np.asarray(slots, dtype=np.intp).copy()
        self.arrays: CourseArrays = stack.arrays
        self.refresh()

    def refresh(self, trains: np.ndarray | None = None) -> None:
        """Recompute the per-train arrays from :attr:`slots` and the stack: those of the
        trains ``trains`` when the stride has not changed since the last refresh, else all."""
        st = self.stack
        if trains is None or self.arrays is not st.arrays:
            slots = self.slots
            self.arrays = st.arrays
            self._numbers = np.array(
                [st.trip_time, st.v_start, st.v_end, st.length, st.minimum_running_time]
            )
            self.base = slots * st.stride
            self.n = st.n[slots]
            self.last = self.base + self.n - 1
            self._values = self._numbers[:, slots]
            self.route = st.routes[slots]
            self.points = st.points[slots]
            return
        slots = self.slots[trains]
        if st.numbers_changed:  # a slot was rewritten (a sampler's new route)
            self._numbers = np.array(
                [st.trip_time, st.v_start, st.v_end, st.length, st.minimum_running_time]
            )
            st.numbers_changed = False
        self.base[trains] = base = slots * st.stride
        self.n[trains] = n = st.n[slots]
        self.last[trains] = base + n - 1
        self._values[:, trains] = self._numbers[:, slots]
        self.route[trains] = st.routes[slots]
        self.points[trains] = st.points[slots]

    @property
    def trip_time(self) -> np.ndarray:
        """Deadline T [s] per train."""
        return self._values[0]

    @property
    def v_start(self) -> np.ndarray:
        """Start speed [m/s] per train."""
        return self._values[1]

    @property
    def v_end(self) -> np.ndarray:
        """End speed [m/s] per train."""
        return self._values[2]

    @property
    def length(self) -> np.ndarray:
        """Route length L [m] per train."""
        return self._values[3]

    @property
    def minimum_running_time(self) -> np.ndarray:
        """Continuous-control minimum running time [s] per train."""
        return self._values[4]

    def start(self) -> np.ndarray:
        """The default start state of every train on its route (rows of :data:`STATE`): the
        node 0 at ``v_start``, as a single env's ``reset()`` without options."""
        v0 = self.v_start
        zeros = np.zeros(len(v0))
        return np.array([zeros, 0.5 * v0 * v0, v0, zeros, zeros, zeros, zeros, zeros, zeros])


def _frozen(arr: np.ndarray) -> np.ndarray:
    """``arr``, made read-only (constant arrays shared between steps and info keys)."""
    arr.setflags(write=False)
    return arr
