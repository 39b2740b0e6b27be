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
               force exactly at evaluation (the ``hold`` layer of
               :mod:`limetime_env.supervision`)
approach_brake share θ in [0, 1] (0 = off): once the network brakes at least θ of the
               constant brake that stops at the platform from there, a learned driver
               applies that constant brake to the end (the ``approach`` layer,
               :func:`limetime_env.supervision.approach_action`)
env_kwargs     extra ``gym.make`` arguments of the *training* environments only, e.g.
               ``{reward_weights: {stall: 1000}}`` (reward shaping); evaluation always uses
               the environment's defaults, so every reported number is on the same scale
============== ===========================================================================

Value conventions: a learning rate or clip range ``lin_<x>`` is a linear schedule from ``x`` to
0; ``policy_kwargs.activation_fn`` is a name (``tanh``, ``relu``, ``elu``, ``leaky_relu``).
A block may also spell ``policy_kwargs`` as RL Baselines3 Zoo does, a Python expression such as
``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"`` (:func:`policy_kwargs_text`): it is read
back into the mapping above (:func:`parse_policy_kwargs`, which evaluates nothing), so a file
whose environment block names ``policy``, a whole-number ``n_timesteps`` and ``policy_kwargs``
in that spelling is loaded by RL Zoo as it is (``python -m rl_zoo3.train --conf-file``).

Validation, before anything is built: :func:`check_overrides` refuses ``--hyperparams`` keys the
algorithm does not take (its SB3 constructor arguments, the keys above, and for nested keys the
policy's, ``VecNormalize``'s or the environment's arguments), :func:`check_hyperparams` values
that cannot work (``n_steps=-1``, ``learning_rate=abc``, ``gamma=2``, …).
"""

from __future__ import annotations

import ast
import copy
import inspect
import math
from collections.abc import Callable
from importlib import resources
from typing import Any

import numpy as np
import yaml
from sb3_contrib import TQC
from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from torch import nn

from limetime_env.cliutil import UsageError, show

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
    default, block = read_blocks(algo, env_id)
    params = {**default, **block}
    for key, value in (overrides or {}).items():
        _set_dotted(params, key, value)
    return params


def read_blocks(algo: str, env_id: str = ENV_ID) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``default`` block and the ``env_id`` block (empty when missing) of
    ``agents/hyperparams/<algo>.yml``, as new dicts, ``policy_kwargs`` as a mapping.

    Raises:
        ValueError: Unknown algorithm, a file without a ``default`` block, or a
            ``policy_kwargs`` expression :func:`parse_policy_kwargs` refuses.
    """
    data = yaml.safe_load(hyperparams_file(algo)) or {}
    if "default" not in data:
        raise ValueError(f"agents/hyperparams/{algo}.yml has no 'default' block")
    blocks = []
    for name in ("default", env_id):
        block = copy.deepcopy(data.get(name) or {})
        if isinstance(block.get("policy_kwargs"), str):
            where = f"agents/hyperparams/{algo}.yml {name}.policy_kwargs"
            block["policy_kwargs"] = parse_policy_kwargs(block["policy_kwargs"], where)
        blocks.append(block)
    return blocks[0], blocks[1]


_ZOO_ACTIVATIONS = {name: f"nn.{cls.__name__}" for name, cls in ACTIVATIONS.items()}
"""Activation name → how RL Zoo's ``policy_kwargs`` expressions spell it (``nn.Tanh``)."""


def policy_kwargs_text(kwargs: dict[str, Any]) -> str:
    """``policy_kwargs`` as the Python expression RL Zoo evaluates, the activation as a
    ``torch.nn`` class: ``{"net_arch": [64, 64], "activation_fn": "tanh"}`` →
    ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``."""
    parts = []
    for key, value in kwargs.items():
        text = _ZOO_ACTIVATIONS[value] if key == "activation_fn" else repr(value)
        parts.append(f"{key}={text}")
    return f"dict({', '.join(parts)})"


def parse_policy_kwargs(text: str, where: str = "policy_kwargs") -> dict[str, Any]:
    """The mapping :func:`policy_kwargs_text` spells as ``text``: ``dict(key=value, …)`` with
    literal values (numbers, strings, lists, ``True``/``False``/``None``) and the activation
    as ``nn.<Class>`` of :data:`ACTIVATIONS` (read back as its name). Nothing is evaluated.

    Raises:
        ValueError: Naming ``where``, the text and what is valid.
    """
    valid = (
        f"{where} {text!r} must read dict(key=value, ...) with literal values and activation_fn "
        f"one of {', '.join(_ZOO_ACTIVATIONS.values())}"
    )
    try:
        out = _dict_call(ast.parse(text.strip(), mode="eval").body)
    except (ValueError, TypeError, SyntaxError):
        raise ValueError(valid) from None
    if "activation_fn" in out:
        classes = {spelled: name for name, spelled in _ZOO_ACTIVATIONS.items()}
        if out["activation_fn"] not in classes:
            raise ValueError(valid)
        out["activation_fn"] = classes[out["activation_fn"]]
    return out


def _dict_call(node: ast.expr) -> dict[str, Any]:
    """A ``dict(key=value, …)`` call as a dict: each value a literal, a nested ``dict(…)`` or
    (read as its text, e.g. ``"nn.Tanh"``) a dotted name.

    Raises:
        ValueError: Anything else.
    """
    if not (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
        and all(k.arg is not None for k in node.keywords)
    ):
        raise ValueError("not a dict(key=value, ...) call")
    out: dict[str, Any] = {}
    for keyword in node.keywords:
        value = keyword.value
        if isinstance(value, ast.Call):
            out[str(keyword.arg)] = _dict_call(value)
        elif isinstance(value, ast.Attribute) and isinstance(value.value, ast.Name):
            out[str(keyword.arg)] = ast.unparse(value)
        else:
            out[str(keyword.arg)] = ast.literal_eval(value)
    return out


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``["n_steps=32", "policy_kwargs.net_arch=[8]"]`` → ``{key: YAML value}``.

    Raises:
        UsageError: An item without ``=`` or a key, or a value that is not YAML.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(
                f"--hyperparams {item!r} must read KEY=VALUE, e.g. n_steps=32 or "
                "policy_kwargs.net_arch=[8]"
            )
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            problem = getattr(err, "problem", None) or type(err).__name__
            raise UsageError(
                f"--hyperparams {item!r}: the value {text!r} is not YAML ({problem}); "
                "e.g. 32, 3.0e-4, lin_1.0e-3, [64, 64] or {norm_reward: true}"
            ) from None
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


# ----------------------------------------------------------------------------- validation
_NOT_HYPERPARAMS = frozenset(
    {"self", "env", "seed", "verbose", "tensorboard_log", "_init_setup_model", "action_noise"}
)
"""Constructor arguments :mod:`agents` sets itself (``action_noise``: use ``noise_type``)."""

_NESTED_KEYS: dict[str, tuple[str, ...]] = {
    "incremental_action": ("scale", "deadzone"),
}
"""Own keys whose value is a mapping with these keys."""


def valid_keys(algo: str) -> list[str]:
    """The top-level hyperparameter keys of ``algo``: its SB3 constructor arguments (less
    those :mod:`agents` sets itself) and the keys of the module docstring's table."""
    _check_algo(algo)
    names = inspect.signature(ALGOS[algo].__init__).parameters
    return sorted({*(n for n in names if n not in _NOT_HYPERPARAMS), *_OWN_KEYS})


def policy_keys(algo: str, policy: str = "MlpPolicy") -> list[str]:
    """The ``policy_kwargs`` keys of ``algo``'s ``policy`` (its constructor arguments)."""
    cls = ALGOS[algo].policy_aliases.get(policy)
    if cls is None:
        return []
    skip = {"self", "observation_space", "action_space", "lr_schedule"}
    return sorted(n for n in inspect.signature(cls.__init__).parameters if n not in skip)


def _normalize_keys() -> list[str]:
    from stable_baselines3.common.vec_env import VecNormalize

    return sorted(
        n for n in inspect.signature(VecNormalize.__init__).parameters if n not in ("self", "venv")
    )


def _sub_keys(algo: str, key: str, policy: str = "MlpPolicy") -> list[str] | None:
    """The keys allowed inside the mapping ``key`` (``None``: not checked)."""
    if key == "policy_kwargs":
        return policy_keys(algo, policy)
    if key == "normalize":
        return _normalize_keys()
    if key == "env_kwargs":
        from agents.envs import env_kwarg_names

        return env_kwarg_names()
    return list(_NESTED_KEYS[key]) if key in _NESTED_KEYS else None


def check_overrides(algo: str, overrides: dict[str, Any]) -> None:
    """Refuse ``--hyperparams`` keys that ``algo`` does not know.

    Raises:
        UsageError: Naming the key and listing the valid ones.
    """
    top = valid_keys(algo)
    for key in overrides:
        first, _, rest = key.partition(".")
        if first not in top:
            raise UsageError(
                f"--hyperparams {key}: unknown key for {algo}; valid: {', '.join(top)} "
                "(nested: policy_kwargs.<key>, normalize.<key>, env_kwargs.<key>)"
            )
        sub = _sub_keys(algo, first)
        second = rest.partition(".")[0]
        if rest:
            if sub is None:
                raise UsageError(f"--hyperparams {key}: {first} takes no nested keys")
            if second not in sub:
                raise UsageError(
                    f"--hyperparams {key}: unknown {first} key {second!r} for {algo}; "
                    f"valid: {', '.join(sub)}"
                )


def _numeric(x: Any) -> Any:
    """``x``, or the float a string spells (PyYAML reads ``1.0e6`` and ``3.0e-4`` as strings;
    the constructors' conversions accept them)."""
    if isinstance(x, str):
        try:
            return float(x)
        except ValueError:
            return x
    return x


def _is_int(x: Any) -> bool:
    x = _numeric(x)
    if isinstance(x, bool):
        return False
    if isinstance(x, int | np.integer):
        return True
    return isinstance(x, float) and math.isfinite(x) and x == int(x)


def _is_number(x: Any) -> bool:
    x = _numeric(x)
    return not isinstance(x, bool) and isinstance(x, int | float | np.number) and math.isfinite(x)


def _integer(test: Callable[[float], bool]) -> Callable[[Any], bool]:
    return lambda x: _is_int(x) and test(_numeric(x))


def _number(test: Callable[[float], bool]) -> Callable[[Any], bool]:
    return lambda x: _is_number(x) and test(_numeric(x))


def _schedule_ok(x: Any) -> bool:
    if isinstance(x, str) and x.startswith("lin_"):
        x = x.removeprefix("lin_")
    return _number(lambda v: v > 0)(x)


def _rate_ok(x: Any) -> bool:
    """A learning rate: a schedule, or 0 (a frozen policy)."""
    return _schedule_ok(x) or _number(lambda v: v == 0)(x)


def _ent_coef_ok(x: Any) -> bool:
    if isinstance(x, str) and (x == "auto" or x.startswith("auto_")):
        return x == "auto" or _schedule_ok(x.removeprefix("auto_"))
    return _number(lambda v: v >= 0)(x)


def _train_freq_ok(x: Any) -> bool:
    if isinstance(x, list | tuple):
        return len(x) == 2 and _integer(lambda v: v > 0)(x[0]) and x[1] in ("step", "episode")
    return _integer(lambda v: v > 0)(x)


def _net_arch_ok(x: Any) -> bool:
    if isinstance(x, dict):
        return all(_net_arch_ok(v) for v in x.values())
    return isinstance(x, list) and all(_integer(lambda v: v > 0)(n) for n in x)


def _rule(names: tuple[str, ...], test: Callable[[Any], bool], what: str) -> dict[str, Any]:
    return dict.fromkeys(names, (test, what))


_CHECKS: dict[str, tuple[Callable[[Any], bool], str]] = {
    **_rule(
        (
            "n_steps",
            "batch_size",
            "n_epochs",
            "buffer_size",
            "n_envs",
            "n_timesteps",
            "target_update_interval",
            "policy_delay",
            "n_quantiles",
            "n_critics",
        ),
        _integer(lambda v: v > 0),
        "a positive integer",
    ),
    **_rule(
        ("learning_starts", "top_quantiles_to_drop_per_net", "stats_window_size"),
        _integer(lambda v: v >= 0),
        "an integer >= 0",
    ),
    **_rule(
        ("gradient_steps", "sde_sample_freq"),
        _integer(lambda v: v > 0 or v == -1),
        "a positive integer or -1",
    ),
    **_rule(
        ("gamma", "gae_lambda", "tau", "approach_brake"),
        _number(lambda v: 0 <= v <= 1),
        "a number in [0, 1]",
    ),
    **_rule(
        ("vf_coef", "noise_std", "target_policy_noise", "target_noise_clip", "hold_tolerance"),
        _number(lambda v: v >= 0),
        "a number >= 0",
    ),
    **_rule(
        ("max_grad_norm", "rms_prop_eps", "scale"), _number(lambda v: v > 0), "a positive number"
    ),
    **_rule(
        ("target_kl",),
        lambda x: x is None or _number(lambda v: v > 0)(x),
        "a positive number or null",
    ),
    **_rule(
        (
            "normalize_advantage",
            "use_sde",
            "use_rms_prop",
            "optimize_memory_usage",
            "time_pressure",
            "route_preview",
            "use_sde_at_warmup",
            "ortho_init",
            "share_features_extractor",
            "squash_output",
            "full_std",
            "use_expln",
        ),
        lambda x: isinstance(x, bool),
        "true or false",
    ),
    "learning_rate": (_rate_ok, "a number >= 0 or 'lin_<positive number>'"),
    "clip_range": (_schedule_ok, "a positive number or 'lin_<positive number>'"),
    "clip_range_vf": (
        lambda x: x is None or _schedule_ok(x),
        "null, a positive number or 'lin_<positive number>'",
    ),
    "ent_coef": (_ent_coef_ok, "a number >= 0 (SAC/TQC also 'auto' or 'auto_<number>')"),
    "train_freq": (_train_freq_ok, "a positive integer or [n, step|episode]"),
    "noise_type": (
        lambda x: x in (None, "normal", "ornstein-uhlenbeck"),
        "normal, ornstein-uhlenbeck or null",
    ),
    "net_arch": (_net_arch_ok, "a list of positive layer sizes, e.g. [64, 64]"),
    "activation_fn": (lambda x: x in ACTIVATIONS, f"one of {', '.join(ACTIVATIONS)}"),
    "log_std_init": (_is_number, "a finite number"),
    "deadzone": (_number(lambda v: 0 <= v < 1), "a number in [0, 1)"),
}
"""Hyperparameter (and ``policy_kwargs``/``incremental_action`` entry) → (test, what is
valid). Keys not listed are left to the algorithm's constructor."""

_MAPPINGS = ("policy_kwargs", "normalize", "env_kwargs", "incremental_action")


def check_hyperparams(algo: str, params: dict[str, Any]) -> None:
    """Refuse resolved hyperparameters whose keys ``algo`` does not know or whose values
    cannot work (``n_steps=-1``, ``learning_rate=abc``, …), before anything is built.

    Raises:
        UsageError: Naming the key, the value and what is valid.
    """
    top = set(valid_keys(algo))
    policy = params.get("policy", "MlpPolicy")
    if policy not in ALGOS[algo].policy_aliases:
        raise UsageError(
            f"hyperparameter policy {show(policy)} is not one of "
            f"{', '.join(ALGOS[algo].policy_aliases)} for {algo}"
        )
    for key, value in params.items():
        if key not in top:
            raise UsageError(
                f"hyperparameter {key}: unknown key for {algo}; valid: {', '.join(sorted(top))}"
            )
        if key in _MAPPINGS:
            _check_mapping(algo, key, value, policy)
        else:
            _check_value(key, value)


def _check_mapping(algo: str, key: str, value: Any, policy: str) -> None:
    if value is None or value is False:
        return
    if key == "incremental_action" and _is_number(value):
        _check_value("incremental_action.scale", value, "scale")
        return
    if not isinstance(value, dict):
        raise UsageError(
            f"hyperparameter {key} must be a mapping {{key: value}}, got {show(value)}"
        )
    allowed = _sub_keys(algo, key, policy) or []
    for sub, item in value.items():
        if sub not in allowed:
            raise UsageError(
                f"hyperparameter {key}.{sub}: unknown {key} key for {algo}; "
                f"valid: {', '.join(allowed)}"
            )
        if key in ("policy_kwargs", "incremental_action"):
            _check_value(f"{key}.{sub}", item, sub)


def _check_value(name: str, value: Any, short: str | None = None) -> None:
    test, what = _CHECKS.get(short or name, (None, ""))
    if test is not None and not test(value):
        raise UsageError(f"hyperparameter {name} must be {what}, got {show(value)}")
