"""Hyperparameters as data: ``agents/hyperparams/<algo>.yml``, keyed by environment id.

Each file holds a ``default`` block and one block per environment id (RL Zoo style); the
environment block overrides the default key by key (shallow: a ``policy_kwargs`` given in the
environment block replaces the default's). Overrides from the command line
(``--hyperparams key=value``, dotted keys for nested values) come last.

Keys read by :mod:`agents` itself (all others go to the algorithm's constructor unchanged):

============== ===========================================================================
key            meaning
============== ===========================================================================
n_timesteps    default training budget (``--timesteps`` overrides)
n_envs         default number of parallel environments (``--n-envs`` overrides)
policy         SB3 policy name, e.g. ``MlpPolicy``
normalize      ``VecNormalize`` arguments (``{norm_obs: false, norm_reward: true}``) or absent
noise_type     ``normal`` or ``ornstein-uhlenbeck`` action noise (TD3, DDPG, SAC, TQC)
noise_std      standard deviation of that noise, in action units
incremental_action  ``{scale: κ, deadzone: z}``: the agent outputs a change of the action
               that holds the force exactly when small (:mod:`agents.wrappers`)
time_pressure  ``true``: append the time-pressure feature to the observation
               (:mod:`agents.features`)
route_preview  ``true``: append the route preview (required speed, rest-of-route and
               distance-window gradients and limits; :mod:`agents.features`)
hold_tolerance action change [action units] below which a learned driver holds the previous
               force exactly at evaluation (:class:`agents.drivers.SB3Driver`)
approach_brake share θ in [0, 1] (0 = off): once the network brakes at least θ of the
               constant brake that stops at the platform from there, a learned driver
               applies that constant brake to the end (:func:`agents.forces.approach_action`)
env_kwargs     extra ``gym.make`` arguments of the *training* environments only, e.g.
               ``{reward_weights: {stall: 1000}}`` (reward shaping); evaluation always uses
               the environment's defaults, so every reported number is on the same scale
============== ===========================================================================

Value conventions: a learning rate or clip range ``lin_<x>`` is a linear schedule from ``x`` to
0; ``policy_kwargs.activation_fn`` is a name (``tanh``, ``relu``, ``elu``, ``leaky_relu``).
"""

from __future__ import annotations

import copy
from importlib import resources
from typing import Any

import numpy as np
import yaml
from sb3_contrib import TQC
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from torch import nn

ENV_ID = "LiMETIME-v0"
"""The environment id the hyperparameter files are keyed by."""

ALGOS: dict[str, type[BaseAlgorithm]] = {
    "a2c": A2C,
    "ddpg": DDPG,
    "ppo": PPO,
    "sac": SAC,
    "td3": TD3,
    "tqc": TQC,
}
"""Algorithm name (``--algo``) → SB3 class."""

OFF_POLICY = frozenset({"ddpg", "sac", "td3", "tqc"})
"""Algorithms with a replay buffer (action noise applies)."""

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "tanh": nn.Tanh,
    "relu": nn.ReLU,
    "elu": nn.ELU,
    "leaky_relu": nn.LeakyReLU,
}
"""Names allowed for ``policy_kwargs.activation_fn``."""

_OWN_KEYS = (
    "n_timesteps",
    "n_envs",
    "policy",
    "normalize",
    "noise_type",
    "noise_std",
    "env_kwargs",
    "incremental_action",
    "time_pressure",
    "route_preview",
    "hold_tolerance",
    "approach_brake",
)


def hyperparams_file(algo: str) -> str:
    """The YAML text of ``agents/hyperparams/<algo>.yml``."""
    _check_algo(algo)
    return resources.files("agents").joinpath(f"hyperparams/{algo}.yml").read_text()


def load_hyperparams(
    algo: str, env_id: str = ENV_ID, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The resolved hyperparameters (plain YAML data) of ``algo`` for ``env_id``.

    Args:
        algo: One of :data:`ALGOS`.
        env_id: Block to apply over ``default``; a missing block means the default alone.
        overrides: ``{key: value}`` applied last; dotted keys (``policy_kwargs.net_arch``)
            set nested values.

    Returns:
        A new dict, safe to modify and to write to ``config.yml``.

    Raises:
        ValueError: Unknown algorithm, or a file without a ``default`` block.
    """
    data = yaml.safe_load(hyperparams_file(algo)) or {}
    if "default" not in data:
        raise ValueError(f"agents/hyperparams/{algo}.yml has no 'default' block")
    params = copy.deepcopy(data["default"])
    params.update(copy.deepcopy(data.get(env_id) or {}))
    for key, value in (overrides or {}).items():
        _set_dotted(params, key, value)
    return params


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``["n_steps=32", "policy_kwargs.net_arch=[8]"]`` → ``{key: YAML value}``.

    Raises:
        ValueError: An item without ``=``.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"hyperparameter override {item!r} must read KEY=VALUE")
        out[key.strip()] = yaml.safe_load(text)
    return out


def algo_kwargs(algo: str, params: dict[str, Any], n_actions: int) -> dict[str, Any]:
    """Constructor arguments for ``ALGOS[algo]`` from resolved hyperparameters.

    Converts the data conventions (schedules, activation names, action noise) into objects
    and drops the keys :mod:`agents` reads itself (see the module docstring).
    """
    kwargs = {k: copy.deepcopy(v) for k, v in params.items() if k not in _OWN_KEYS}
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = _schedule(key, kwargs[key])
    for key in ("n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts"):
        if key in kwargs:
            kwargs[key] = int(kwargs[key])
    policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
    if "activation_fn" in policy_kwargs:
        name = policy_kwargs["activation_fn"]
        if name not in ACTIVATIONS:
            raise ValueError(
                f"policy_kwargs.activation_fn {name!r} is not one of {sorted(ACTIVATIONS)}"
            )
        policy_kwargs["activation_fn"] = ACTIVATIONS[name]
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    noise_type = params.get("noise_type")
    if noise_type is not None:
        if algo not in OFF_POLICY:
            raise ValueError(f"noise_type applies to {sorted(OFF_POLICY)}, not {algo!r}")
        std = float(params.get("noise_std", 0.1)) * np.ones(n_actions)
        mean = np.zeros(n_actions)
        if noise_type == "normal":
            kwargs["action_noise"] = NormalActionNoise(mean, std)
        elif noise_type == "ornstein-uhlenbeck":
            kwargs["action_noise"] = OrnsteinUhlenbeckActionNoise(mean, std)
        else:
            raise ValueError(f"noise_type {noise_type!r} is not 'normal' or 'ornstein-uhlenbeck'")
    return kwargs


def _schedule(key: str, value: Any) -> Any:
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"{key} {value!r}: a string must read 'lin_<initial value>'")
        start = float(value.removeprefix("lin_"))

        def linear(progress_remaining: float) -> float:
            return progress_remaining * start

        return linear
    return float(value)


def _set_dotted(params: dict[str, Any], key: str, value: Any) -> None:
    *parents, last = key.split(".")
    node = params
    for name in parents:
        child = node.get(name)
        if not isinstance(child, dict):
            child = {}
            node[name] = child
        node = child
    node[last] = value


def _check_algo(algo: str) -> None:
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(sorted(ALGOS))}")
