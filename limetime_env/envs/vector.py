"""Native vector environment of ``LiMETIME-v0``: N trains stepped at once with numpy."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from limetime_env import batch
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs import config, rules
from limetime_env.envs.config import RESET_OPTIONS
from limetime_env.envs.course import Course, RouteLike, prepare_course
from limetime_env.envs.observation import bounds, features, write_dynamic, write_position
from limetime_env.envs.rules import (
    SHARED_INFO,
    SPEED_TOL,
    STEP_INFO,
    ForceEnvelope,
    action_to_force,
    costs,
    efficiency,
    protect,
    terminate,
    weigh,
)
from limetime_env.vehicle import Vehicle

__all__ = ["INTERVENTION_KINDS", "SHARED_INFO", "STATE", "STEP_INFO", "LiMETIMEVectorEnv"]

INTERVENTION_KINDS = np.array(rules.INTERVENTION_KINDS)
"""``info["intervention_kind"]`` by intervention code (:data:`limetime_env.envs.rules.KEEP`
… :data:`~limetime_env.envs.rules.FULL_BRAKING`): 0 none, 1 speed limit, 2 stop, 3 full
brake."""

STATE = ("interval", "E", "v", "t", "u_prev", "has_prev", "battery", "wheel", "steps")
"""Rows of the stacked state array (float64, one column per train): node index, kinetic
energy [J/kg], speed [m/s], time [s], previous force [N], whether a previous force exists
(0/1), cumulative battery and wheel energy [J], steps in the episode."""

INTERVAL, ENERGY, SPEED, TIME, FORCE, HAS_FORCE, BATTERY, WHEEL, STEPS = range(len(STATE))


class LiMETIMEVectorEnv(VectorEnv):
    """``num_envs`` independent LiMETIME-v0 trains on one route, stepped together with numpy.

    ## Description

    The same Markov decision process as :class:`~limetime_env.envs.limetime_env.LiMETIMEEnv`
    (its docstring is the specification: observation table, action → force, train
    protection, stall and final-stop rules, reward terms and weights), evaluated for all
    trains at once: the same rules (:mod:`limetime_env.envs.rules`, given arrays) around the
    batched closed form of :mod:`limetime_env.batch`. Step by step
    it equals ``gymnasium.vector.SyncVectorEnv`` over ``num_envs`` single environments with
    ``autoreset_mode=NEXT_STEP`` (tested: observations, rewards, terminations, truncations
    and the info values), at a fraction of the cost: one step of 1024 trains costs about as
    much as 10–15 single-environment steps (``benchmarks/bench_env.py``).

    ## Spaces

    ``single_observation_space`` and ``single_action_space`` are those of the single
    environment (``Box`` of ``12 + 2k`` float32 entries; ``Box(-1, 1, (1,), float32)``);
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
    (``efficiency`` when coasting, ``arrival_time`` before arrival) the array holds NaN.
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

    As the single env: termination on arrival or stall; truncation only after
    ``max_episode_steps`` steps of an episode when it is given (what ``TimeLimit`` adds to a
    single env).

    ## Arguments

    ``num_envs`` and ``max_episode_steps``, then the single env's ``route``, ``vehicle``,
    ``efficiency_map``, ``reward_weights``, ``lookahead``, ``max_interval_length``. Supported:
    one fixed route (preset, ``ttobench:``, :class:`Route`, JSON path) and vehicles with the
    closed form (no linear resistance ``r1``, no power limit — the thesis vehicle), with or
    without a map. A route sampler raises ``NotImplementedError``: routes of different
    lengths would need padded per-train tables, and the sampler's deadline (a minimum
    running time per route) would dominate anyway, so batching would gain nothing over
    ``vectorization_mode="sync"``. Other vehicles raise ``ValueError`` naming the field.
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
        if callable(route) and not isinstance(route, str | Path):
            raise NotImplementedError(
                "the native vector environment drives one fixed route; a route sampler "
                "(routes of different lengths) is not supported: use gym.make_vec(..., "
                "vectorization_mode='sync') for random routes"
            )
        self.vehicle = config.resolve_vehicle(vehicle)
        batch.check_closed_form(self.vehicle)
        self.efficiency_map = config.resolve_efficiency_map(efficiency_map, self.vehicle)
        self.reward_weights = rules.reward_weights(reward_weights)
        self.lookahead = config.count("lookahead", lookahead, minimum=0)
        self.max_interval_length = config.interval_length(max_interval_length)
        self.course: Course = prepare_course(
            route, self.vehicle, self.efficiency_map, self.lookahead, self.max_interval_length
        )
        self._arrays = self.course.arrays
        self._energy = batch.BatchEnergy(self.vehicle, self.efficiency_map)
        self._envelope = ForceEnvelope.of(self.vehicle)
        self._comfort_weight = self.vehicle.comfort_weight
        self._weights = tuple(self.reward_weights[k] for k in rules.REWARD_TERMS)
        low, high = bounds(self.lookahead)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = tuple(f.name for f in features(self.lookahead))
        n = self.num_envs
        self._state = np.zeros((len(STATE), n))
        # Autoresets, like a single env's reset() without options, start from the default.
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
        self._term_masks = {f"_{k}": self._all for k in rules.REWARD_TERMS}

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start trips (see Starting State); returns the observations and the reset info."""
        n = self.num_envs
        if isinstance(seed, list | tuple):
            if len(seed) != n:
                raise ValueError(f"seed list must have {n} entries (num_envs), got {len(seed)}")
            seed = seed[0]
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
        start = self._start if not opts else self._start_state(opts)
        self._state = _frozen(np.where(mask, start, self._state))
        self._autoreset = self._autoreset & ~mask
        self._started = True
        rows = self._state[INTERVAL].astype(np.intp)
        fresh = self._observe(rows, self._state)
        obs = fresh if mask.all() else np.where(mask[:, None], fresh, self._last_obs)
        self._last_obs = obs
        info = self._shared_info(self._state, rows, self._arrays.positions[rows])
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
        c, A, S = self.course, self._arrays, self._state
        # Trains that reset in this step are stepped from their terminal state too (index
        # clamped to the route); their results are replaced by the reset below.
        i = S[INTERVAL].astype(np.intp)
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
        done, stalled, arrived = terminate(c, i, mo.stalled, dist)
        t1 = t0 + np.where(mo.dt < np.inf, mo.dt, 0.0)
        s1 = A.positions[i] + dist
        # Costs and rewards.
        cost = costs(
            c, i, u, u_req, code, u_prev, self._comfort_weight, battery, dist, E1, v1, t1, s1,
            stalled, done,
        )  # fmt: skip
        rewards, reward = weigh(cost, self._weights)
        # The new state (one stacked array; see STATE).
        i1 = i + 1
        if stalled.any():
            i1 = i1 - stalled
        new = np.array(
            [i1, E1, v1, t1, u, self._ones, S[BATTERY] + battery, S[WHEEL] + wheel, S[STEPS] + 1]
        )
        truncated = self._false
        if self.max_episode_steps is not None:
            truncated = new[STEPS] >= self.max_episode_steps
        masks, term_masks = self._all_masks, self._term_masks
        position = s1
        if any_reset:
            # Autoreset (NEXT_STEP): those trains restart and report the reset info.
            keep = ~resetting
            new = np.where(resetting, self._start, new)
            reward = np.where(keep, reward, 0.0)
            done = done & keep
            truncated = truncated & keep
            stalled = stalled & keep
            rows = new[INTERVAL].astype(np.intp)
            position = np.where(keep, s1, A.positions[rows])
            keep = _frozen(keep)
            masks = dict.fromkeys(masks, keep) | {f"_{k}": self._all for k in SHARED_INFO}
            term_masks = dict.fromkeys(term_masks, keep)
        else:
            rows = i1
        self._state = new = _frozen(new)
        # Observe.
        obs = self._observe(rows, new, stalled, s1)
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
        if any_reset:
            info |= self._reset_only_info(resetting)
        return obs.copy(), reward, done, truncated, info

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

    def _start_state(self, opts: Mapping[str, Any]) -> np.ndarray:
        """Start state per train (rows of :data:`STATE`) from the reset options, validated
        as the single env validates them."""
        unknown = sorted(set(opts) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset options {unknown}; valid options: {[*RESET_OPTIONS, 'reset_mask']}"
            )
        c, n = self.course, self.num_envs
        if opts.get("route") is not None:
            raise NotImplementedError(
                "reset option 'route' is not supported by the native vector environment (all "
                "trains share one route); build a new one with gym.make_vec(..., route=...)"
            )
        i0 = self._option("interval", opts, 0, np.int64)
        if ((i0 < 0) | (i0 >= c.n)).any():
            bad_i = i0[(i0 < 0) | (i0 >= c.n)][0]
            raise ValueError(
                f"reset option 'interval' must be in [0, {c.n - 1}], got {int(bad_i)!r}"
            )
        v0 = self._option("speed", opts, c.v_start, np.float64)
        bad = (v0 < 0.0) | (v0 > self._arrays.limits[i0] + SPEED_TOL)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"start speed {float(v0[j])!r} m/s of train {j} must be in [0, "
                f"{self._arrays.limits[i0[j]]:g}] m/s, the speed limit of interval {i0[j]} (route "
                f"{c.route.name!r})"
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
        c = self.course
        obs = np.take(self._arrays.table, rows, axis=0)
        write_dynamic(
            obs,
            state[SPEED],
            state[TIME],
            state[FORCE],
            self.vehicle.max_speed,
            c.trip_time,
            self._envelope,
        )
        if stalled is not None and s1 is not None and stalled.any():
            write_position(obs, s1, c.length, np.flatnonzero(stalled))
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
        c = self.course
        route = np.full(self.num_envs, None, dtype=object)
        route[mask] = c.route
        frozen = _frozen(mask.copy())
        return {
            "trip_time": np.where(mask, c.trip_time, 0.0),
            "minimum_running_time": np.where(mask, c.minimum_running_time, 0.0),
            "route": route,
            "_trip_time": frozen,
            "_minimum_running_time": frozen,
            "_route": frozen,
        }


def _frozen(arr: np.ndarray) -> np.ndarray:
    """``arr``, made read-only (constant arrays shared between steps and info keys)."""
    arr.setflags(write=False)
    return arr
