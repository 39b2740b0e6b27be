"""Stable-Baselines3 on the native vector environment: a ``VecEnv`` over ``LiMETIMEVectorEnv``.

``limetime train --vec-env native --n-envs 256`` trains on :class:`NativeVecEnv`, which steps
all trains of one :class:`~limetime_env.envs.vector.LiMETIMEVectorEnv` in one numpy call,
instead of ``DummyVecEnv``'s Python loop over single environments. What SB3 sees is what
``DummyVecEnv`` over the same single environments would give (tested step by step):

* ``step`` returns float32 observations ``(n_envs, obs_dim)``, float32 rewards, bool dones
  (terminated or truncated) and a list of one info dict per environment;
* an environment whose episode ends is reset in the same step (SB3's autoreset): the returned
  observation starts its next episode, and its info holds ``terminal_observation``, the
  observation the single env returns at that end, and ``TimeLimit.truncated``
  (truncated and not terminated);
* ``reset`` uses the seeds of :meth:`seed` and the options of ``set_options`` once, as
  ``DummyVecEnv`` does; autoresets start from the default start state.

Info dicts. Copying every info key of every environment at every step would cost more than
the step itself, so each environment's info holds ``TimeLimit.truncated`` and, in the step
where its episode ends, ``terminal_observation`` and the keys of ``info_keys``
(:data:`EPISODE_INFO_KEYS` by default: arrived, stalled, arrival time, lateness, battery
energy, trip time), with the single env's values (``None`` where it gives ``None``).
``VecMonitor(venv, info_keywords=...)`` can log any of them. The whole step info, a dict of
arrays in Gymnasium's vector layout, is :attr:`NativeVecEnv.vector_info`.

Coverage. The native env covers what :class:`LiMETIMEVectorEnv` covers (its docstring: one
fixed route or a route per environment drawn at every reset — ``--route random``'s sampler, as
each ``DummyVecEnv`` environment draws it for the same seed, or ``--route
random-pool:COUNT[:SEED]``'s pool, each route prepared once — journeys with stops and timing
points, closed-form vehicles such as ``thesis`` (with their acceleration limits), with or
without a map, the reward weights, lookahead, interval-length and journey arguments).
:func:`check_native` refuses anything else with one line naming what is not covered, as do
the per-environment wrappers of the
hyperparameters ``incremental_action``, ``time_pressure`` and ``route_preview``; nothing falls
back to ``DummyVecEnv`` silently.

Hyperparameters for many environments (:func:`many_env_hyperparams`, applied for
``--vec-env native`` before ``--hyperparams`` overrides): ``n_envs`` defaults to
:data:`NATIVE_N_ENVS`; PPO collects ``n_steps = max(32, 4096 / n_envs)`` steps per environment
(at least 1.5 episodes of a 20-interval route; a rollout of ``max(4096, 32 n_envs)``
transitions) and learns from it in 4 minibatches for 5 epochs (the YAML's 10 epochs over
minibatches of 256 would make the learner, not the environment, set the pace; 4 minibatches
and 5 epochs are the usual sizes of massively parallel PPO); A2C keeps its ``n_steps`` (one
update per ``n_steps × n_envs`` transitions); the off-policy algorithms (SAC, TD3, DDPG, TQC;
SB3 fills their replay buffer from all environments) take ``batch_size 1024`` and
``n_envs / 16`` gradient steps per vector step, i.e. each transition is sampled about 64
times, and start learning after at least 4 vector steps. These are sizes that keep the
learner busy, not tuned values.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from agents.envs import EnvConfig
from agents.hyperparams import OFF_POLICY
from limetime_env.cliutil import UsageError, show

VEC_ENV_CHOICES = ("dummy", "subproc", "native")
"""``--vec-env`` choices: SB3's ``DummyVecEnv``/``SubprocVecEnv`` over single environments, or
:class:`NativeVecEnv`."""

NATIVE_N_ENVS = 256
"""Default ``n_envs`` of ``--vec-env native``."""

EPISODE_INFO_KEYS = ("arrived", "stalled", "arrival_time", "lateness", "battery_energy", "t")
"""Step-info keys copied into an environment's info dict when its episode ends."""

NATIVE_COVERAGE = (
    "one fixed route (a preset, ttobench:<id> or a route file) or a route per environment "
    "drawn at every reset (--route random, or random-pool:COUNT[:SEED] for a pool of random "
    "routes prepared once), journeys with stops and timing points, and vehicles with the "
    "closed form (no Davis r1, no power limit: 'thesis'), acceleration limits included, with "
    "or without a map"
)
"""What :class:`~limetime_env.envs.vector.LiMETIMEVectorEnv` covers, for the refusal of
:func:`check_native` (keep in step with its docstring)."""

UNCOVERED_HYPERPARAMS = ("incremental_action", "time_pressure", "route_preview")
"""Hyperparameters that wrap each single environment (``agents.wrappers``, ``agents.features``)
and that the native vector environment does not apply."""

_NONE_AS_NAN = frozenset({"efficiency", "arrival_time", "at_stop"})
"""Vector-info keys holding NaN where the single env reports ``None``."""

_PAIRS = frozenset({"torque", "rpm"})
"""Vector-info keys holding ``(n, 2)`` arrays where the single env reports tuples."""


class NativeVecEnv(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium vector env with ``NEXT_STEP`` autoreset and
    ``reset_mask`` support (:class:`~limetime_env.envs.vector.LiMETIMEVectorEnv`).

    Args:
        env: The vector environment; its trains are SB3's environments.
        info_keys: Step-info keys copied into the info dict of an environment whose episode
            ends (nested dicts such as ``rewards`` or ``costs`` come as dicts of floats).

    Attributes:
        vector_info: The vector env's info of the last step (dict of arrays, Gymnasium's
            layout, before the autoresets of that step).

    Attributes, methods and wrappers. The trains share one environment, so ``get_attr``
    returns the vector env's attribute once per index asked, and ``set_attr`` and
    ``env_method`` act on all trains at once: they refuse indices that are not all of them.
    ``env_is_wrapped`` is ``False`` for every ``gym.Wrapper`` (there are none; episode
    statistics come from ``VecMonitor``).
    """

    def __init__(self, env: VectorEnv, info_keys: Sequence[str] = EPISODE_INFO_KEYS) -> None:
        mode = env.metadata.get("autoreset_mode")
        if mode is not AutoresetMode.NEXT_STEP:
            raise ValueError(
                f"NativeVecEnv needs a vector env with autoreset_mode NEXT_STEP, got {mode!r}"
            )
        obs_space, act_space = env.single_observation_space, env.single_action_space
        for name, space in (("observation", obs_space), ("action", act_space)):
            if not isinstance(space, spaces.Box):
                raise ValueError(f"NativeVecEnv needs a Box {name} space, got {space!r}")
        self.env = env
        self.info_keys = tuple(info_keys)
        self.vector_info: dict[str, Any] = {}
        self._actions: np.ndarray | None = None
        super().__init__(int(env.num_envs), obs_space, act_space)

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> VecEnvObs:
        """Reset every environment with the pending seeds and options (used once)."""
        # VecEnv.seed(s) gives environment j the seed s + j; the vector env takes s.
        seed = self._seeds[0]
        options = _batched_options(self._options)
        obs, info = self.env.reset(seed=seed, options=options)
        self.reset_infos = _per_env(info, info.keys(), range(self.num_envs))
        self._reset_seeds()
        self._reset_options()
        return np.asarray(obs, dtype=self.observation_space.dtype)

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every train; reset those whose episode ended (see the module docstring)."""
        if self._actions is None:
            raise RuntimeError("step_wait() needs step_async(actions) first")
        actions, self._actions = self._actions, None
        obs, reward, terminated, truncated, info = self.env.step(actions)
        self.vector_info = info
        obs = np.asarray(obs, dtype=self.observation_space.dtype)
        dones = np.logical_or(terminated, truncated)
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": False} for _ in range(self.num_envs)]
        if dones.any():
            ended = np.flatnonzero(dones)
            timeouts = (np.asarray(truncated) & ~np.asarray(terminated))[ended].tolist()
            final = _per_env(info, self.info_keys, ended)
            for j, timeout, extra in zip(ended.tolist(), timeouts, final, strict=True):
                extra["terminal_observation"] = obs[j].copy()
                extra["TimeLimit.truncated"] = timeout
                infos[j] = extra
            obs, _ = self.env.reset(options={"reset_mask": dones})
            obs = np.asarray(obs, dtype=self.observation_space.dtype)
        return obs, np.asarray(reward, dtype=np.float32), dones, infos

    def close(self) -> None:
        """Close the vector environment."""
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute ``attr_name``, once per index."""
        value = getattr(self.env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` of the vector env (shared by all trains)."""
        self._all_indices(indices, f"set_attr({attr_name!r})")
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Call ``method_name`` of the vector env once; its result is given for every index."""
        n = self._all_indices(indices, f"env_method({method_name!r})")
        result = getattr(self.env, method_name)(*method_args, **kwargs)
        return [result] * n

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """``False`` for every environment: the trains carry no ``gym.Wrapper``."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No images: the native vector environment does not render."""
        warnings.warn("the native vector environment does not render", stacklevel=2)
        return [None] * self.num_envs

    def _all_indices(self, indices: VecEnvIndices, what: str) -> int:
        """The number of indices, which must name every environment."""
        chosen = sorted(set(self._get_indices(indices)))
        if chosen != list(range(self.num_envs)):
            raise ValueError(
                f"{what}: the {self.num_envs} trains of a native vector env share one "
                f"environment, so it acts on all of them; got indices {show(indices)}"
            )
        return len(chosen)


def _batched_options(options: list[dict[str, Any]]) -> dict[str, Any] | None:
    """SB3's per-environment reset options as one options dict of the vector env: a value
    for all environments, or an array of one value per environment."""
    if not any(options):
        return None
    first = options[0]
    if all(o == first for o in options):
        return dict(first)
    keys = set(first)
    if any(set(o) != keys for o in options):
        raise ValueError(
            "reset options of a native vector env must name the same keys for every "
            f"environment, got {sorted({k for o in options for k in o})} on some only"
        )
    return {k: np.array([o[k] for o in options]) for k in first}


def _per_env(
    info: Mapping[str, Any], keys: Iterable[str], envs: Iterable[int]
) -> list[dict[str, Any]]:
    """Dicts of the single env's form for environments ``envs``, from the vector ``info``:
    only the keys among ``keys`` that it reports for each (its ``_key`` masks)."""
    envs = list(envs)
    rows: list[dict[str, Any]] = [{} for _ in envs]
    for key in keys:
        if key.startswith("_") or key not in info:
            continue
        mask = info.get(f"_{key}")
        value = info[key]
        if isinstance(value, Mapping):
            cols = {k: np.asarray(v)[envs].tolist() for k, v in value.items() if k[:1] != "_"}
            column: list[Any] = [{k: c[r] for k, c in cols.items()} for r in range(len(envs))]
        else:
            column = _values(key, np.asarray(value)[envs] if np.ndim(value) else value, len(envs))
        keep = [True] * len(envs) if mask is None else np.asarray(mask)[envs].tolist()
        for row, ok, item in zip(rows, keep, column, strict=True):
            if ok:
                row[key] = item
    return rows


def _values(key: str, values: Any, count: int) -> list[Any]:
    """Python values of one info key, in the single env's form."""
    if not isinstance(values, np.ndarray):
        return [values] * count
    items = values.tolist()
    if key in _PAIRS:
        return [tuple(x) for x in items]
    if key == "at_stop":  # a stop index
        return [None if math.isnan(x) else int(x) for x in items]
    if key in _NONE_AS_NAN:
        return [None if isinstance(x, float) and math.isnan(x) else x for x in items]
    return items


class EpisodeMonitor(VecMonitor):
    """``VecMonitor`` that visits only the environments whose episode ended (the same
    ``episode`` infos and log rows; SB3's loops over all environments at every step, which
    costs more than a native step of 256 trains)."""

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.episode_returns += rewards
        self.episode_lengths += 1
        ended = np.flatnonzero(dones)
        if ended.size:
            infos = list(infos)
            now = round(time.time() - self.t_start, 6)
            for i in ended.tolist():
                info = infos[i].copy()
                episode = {"r": self.episode_returns[i], "l": self.episode_lengths[i], "t": now}
                for key in self.info_keywords:
                    episode[key] = info[key]
                info["episode"] = episode
                infos[i] = info
                if self.results_writer:
                    self.results_writer.write_row(episode)
            self.episode_count += ended.size
            self.episode_returns[ended] = 0
            self.episode_lengths[ended] = 0
        return obs, rewards, dones, infos


# ---------------------------------------------------------------------------- training
def check_native(config: EnvConfig, params: Mapping[str, Any]) -> None:
    """Refuse a run the native vector env does not cover, in one line that says why.

    Raises:
        UsageError: A hyperparameter of :data:`UNCOVERED_HYPERPARAMS`, or a route, vehicle,
            map or environment argument the vector environment refuses (its reason given).
    """
    wrapped = [k for k in UNCOVERED_HYPERPARAMS if params.get(k)]
    if wrapped:
        raise UsageError(
            f"--vec-env native does not apply the hyperparameters {', '.join(wrapped)} "
            "(per-environment wrappers); use --vec-env dummy, or leave them out"
        )
    env = _vector_env(config, 1)
    env.close()


def _vector_env(config: EnvConfig, n_envs: int) -> VectorEnv:
    """The native vector env of ``config`` (``UsageError`` where it is not covered)."""
    from limetime_env.envs.vector import LiMETIMEVectorEnv

    what = f"route {config.route!r}, vehicle {config.vehicle!r}"
    try:
        source: Any = config.source()
        return LiMETIMEVectorEnv(
            n_envs,
            route=source,
            vehicle=config.vehicle_obj(),
            efficiency_map=config.map_obj(),
            **config.env_kwargs,
        )
    except (NotImplementedError, ValueError, TypeError) as err:
        raise UsageError(
            f"--vec-env native does not cover {what}: {_reason(err)}; it covers "
            f"{NATIVE_COVERAGE}; use --vec-env dummy for this run"
        ) from None


def _reason(err: BaseException) -> str:
    """The vector env's refusal on one line, without its advice (which names Gymnasium calls,
    not ``limetime train`` options)."""
    text = " ".join(str(err).split()) or type(err).__name__
    for advice in ("; use ", ": use "):
        text = text.split(advice)[0]
    return text


def make_native_vec(
    config: EnvConfig, n_envs: int, seed: int, params: Mapping[str, Any] | None = None
) -> VecEnv:
    """``EpisodeMonitor(NativeVecEnv(...))`` with ``n_envs`` trains of ``config``, seeded
    ``seed, seed + 1, …`` at the first reset (as ``make_vec`` seeds its single envs).

    Raises:
        UsageError: Where the native env does not cover the run (:func:`check_native`).
    """
    check_native(config, params or {})
    venv = NativeVecEnv(_vector_env(config, n_envs))
    venv.seed(seed)
    return EpisodeMonitor(venv)


def many_env_hyperparams(
    algo: str, params: Mapping[str, Any], keep: Iterable[str] = ()
) -> dict[str, Any]:
    """``params`` with the sizes for many environments (module docstring) for ``params
    ["n_envs"]`` environments; keys in ``keep`` (the user's own overrides) stay as given, and
    PPO's minibatch is a quarter of the rollout of the ``n_steps`` that holds."""
    out = dict(params)
    n = int(out.get("n_envs", NATIVE_N_ENVS))
    kept = set(keep)
    sized: dict[str, Any] = {}
    if algo == "ppo":
        n_steps = out["n_steps"] if "n_steps" in kept else 4 * math.ceil(max(32, 4096 / n) / 4)
        sized = {"n_steps": n_steps, "n_epochs": 5}
        if isinstance(n_steps, int) and not isinstance(n_steps, bool) and n_steps > 0:
            sized["batch_size"] = max(1, n_steps * n // 4)  # else check_hyperparams refuses it
    elif algo in OFF_POLICY:
        sized = {
            "batch_size": 1024,
            "gradient_steps": max(1, n // 16),
            "learning_starts": max(int(out.get("learning_starts", 0)), 4 * n),
        }
    out.update({k: v for k, v in sized.items() if k not in kept})
    return out
