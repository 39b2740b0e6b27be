"""Hyperparameters as data: every file loads, overrides apply, conventions convert."""

from __future__ import annotations

from typing import Any

import pytest
from stable_baselines3.common.noise import ActionNoise
from torch import nn

from agents.hyperparams import (
    ALGOS,
    ENV_ID,
    algo_kwargs,
    hyperparams_file,
    load_hyperparams,
    parse_overrides,
    parse_policy_kwargs,
    policy_kwargs_text,
)


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_every_file_has_default_and_env_block(algo: str) -> None:
    import yaml

    data = yaml.safe_load(hyperparams_file(algo))
    assert "default" in data and ENV_ID in data
    params = load_hyperparams(algo)
    assert params["policy"] == "MlpPolicy"
    kwargs = algo_kwargs(algo, params, n_actions=1)
    for own in ("n_timesteps", "n_envs", "normalize", "env_kwargs", "incremental_action"):
        assert own not in kwargs


def test_env_block_overrides_default_and_overrides_come_last() -> None:
    default_only = load_hyperparams("ppo", env_id="no-such-env")
    tuned = load_hyperparams("ppo")
    assert default_only["gamma"] == 0.99 and tuned["gamma"] == 1.0
    params = load_hyperparams("ppo", overrides={"policy_kwargs.net_arch": [8], "n_steps": 16})
    assert params["policy_kwargs"]["net_arch"] == [8]
    assert params["policy_kwargs"]["activation_fn"] == "tanh"  # sibling keys kept
    assert params["n_steps"] == 16


def test_conventions_become_objects() -> None:
    params = load_hyperparams("ppo", overrides={"learning_rate": "lin_1e-3"})
    kwargs = algo_kwargs("ppo", params, n_actions=1)
    assert kwargs["learning_rate"](1.0) == pytest.approx(1e-3)
    assert kwargs["learning_rate"](0.5) == pytest.approx(5e-4)
    assert kwargs["policy_kwargs"]["activation_fn"] is nn.Tanh
    td3 = algo_kwargs("td3", load_hyperparams("td3"), n_actions=1)
    assert td3["action_noise"] is not None


def test_parse_overrides_reads_yaml_values() -> None:
    assert parse_overrides(["n_steps=32", "policy_kwargs.net_arch=[8, 8]", "gamma=0.9"]) == {
        "n_steps": 32,
        "policy_kwargs.net_arch": [8, 8],
        "gamma": 0.9,
    }


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: parse_overrides(["n_steps"]), "KEY=VALUE"),
        (lambda: load_hyperparams("dqn"), "unknown algorithm"),
        (lambda: algo_kwargs("ppo", {"learning_rate": "cos_1"}, 1), "lin_"),
        (lambda: algo_kwargs("ppo", {"policy_kwargs": {"activation_fn": "gelu"}}, 1), "gelu"),
        (lambda: algo_kwargs("ppo", {"noise_type": "normal"}, 1), "noise_type"),
    ],
)
def test_bad_hyperparameters_say_what_is_wrong(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()


def _comparable(value: Any) -> Any:
    """``value`` as plain data: mappings as ordered ``(key, value)`` lists (the key order is
    part of ``config.yml``), classes by qualified name, action noise by kind, mean and sigma,
    schedules by their values at progress 1 and 0.5."""
    if isinstance(value, dict):
        return [(k, _comparable(v)) for k, v in value.items()]
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    if isinstance(value, ActionNoise):
        return (type(value).__name__, value._mu.tolist(), value._sigma.tolist())
    if callable(value):
        return ("schedule", value(1.0), value(0.5))
    return value


RESOLVED = {
    "a2c": {
        "kwargs": [
            ("n_steps", 20),
            ("gamma", 1.0),
            ("gae_lambda", 0.95),
            ("learning_rate", ("schedule", 0.0007, 0.00035)),
            ("ent_coef", 0.0),
            (
                "policy_kwargs",
                [
                    ("net_arch", [64, 64]),
                    ("activation_fn", "torch.nn.modules.activation.Tanh"),
                    ("log_std_init", -1.0),
                ],
            ),
        ],
        "resolved": [
            ("policy", "MlpPolicy"),
            ("n_envs", 8),
            ("n_steps", 20),
            ("gamma", 1.0),
            ("gae_lambda", 0.95),
            ("learning_rate", "lin_7.0e-4"),
            ("ent_coef", 0.0),
            (
                "policy_kwargs",
                [("net_arch", [64, 64]), ("activation_fn", "tanh"), ("log_std_init", -1.0)],
            ),
            ("n_timesteps", 1000000),
            ("env_kwargs", [("reward_weights", [("stall", 1000.0)])]),
            ("normalize", [("norm_obs", False), ("norm_reward", True), ("gamma", 1.0)]),
        ],
    },
    "ddpg": {
        "kwargs": [
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("policy_kwargs", [("net_arch", [64, 64])]),
            ("action_noise", ("NormalActionNoise", [0.0], [0.2])),
        ],
        "resolved": [
            ("policy", "MlpPolicy"),
            ("n_envs", 1),
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("noise_type", "normal"),
            ("noise_std", 0.2),
            ("policy_kwargs", [("net_arch", [64, 64])]),
            ("n_timesteps", 100000),
            ("env_kwargs", [("reward_weights", [("stall", 1000.0)])]),
            ("normalize", [("norm_obs", False), ("norm_reward", True), ("gamma", 1.0)]),
        ],
    },
    "ppo": {
        "kwargs": [
            ("n_steps", 64),
            ("batch_size", 256),
            ("n_epochs", 10),
            ("gamma", 1.0),
            ("gae_lambda", 0.95),
            ("learning_rate", ("schedule", 0.001, 0.0005)),
            ("clip_range", 0.2),
            ("ent_coef", 0.0),
            (
                "policy_kwargs",
                [
                    ("net_arch", [64, 64]),
                    ("activation_fn", "torch.nn.modules.activation.Tanh"),
                    ("log_std_init", -1.0),
                ],
            ),
        ],
        "resolved": [
            ("policy", "MlpPolicy"),
            ("n_envs", 8),
            ("n_steps", 64),
            ("batch_size", 256),
            ("n_epochs", 10),
            ("gamma", 1.0),
            ("gae_lambda", 0.95),
            ("learning_rate", "lin_1.0e-3"),
            ("clip_range", 0.2),
            ("ent_coef", 0.0),
            (
                "policy_kwargs",
                [("net_arch", [64, 64]), ("activation_fn", "tanh"), ("log_std_init", -1.0)],
            ),
            ("n_timesteps", 1000000),
            ("env_kwargs", [("reward_weights", [("stall", 1000.0)])]),
            ("normalize", [("norm_obs", False), ("norm_reward", True), ("gamma", 1.0)]),
        ],
    },
    "sac": {
        "kwargs": [
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("tau", 0.01),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("ent_coef", "auto"),
            ("policy_kwargs", [("net_arch", [64, 64])]),
        ],
        "resolved": [
            ("policy", "MlpPolicy"),
            ("n_envs", 1),
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("tau", 0.01),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("ent_coef", "auto"),
            ("policy_kwargs", [("net_arch", [64, 64])]),
            ("n_timesteps", 100000),
            ("env_kwargs", [("reward_weights", [("stall", 1000.0)])]),
            ("normalize", [("norm_obs", False), ("norm_reward", True), ("gamma", 1.0)]),
        ],
    },
    "td3": {
        "kwargs": [
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("policy_kwargs", [("net_arch", [64, 64])]),
            ("action_noise", ("NormalActionNoise", [0.0], [0.2])),
        ],
        "resolved": [
            ("policy", "MlpPolicy"),
            ("n_envs", 1),
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("noise_type", "normal"),
            ("noise_std", 0.2),
            ("policy_kwargs", [("net_arch", [64, 64])]),
            ("n_timesteps", 100000),
            ("env_kwargs", [("reward_weights", [("stall", 1000.0)])]),
            ("normalize", [("norm_obs", False), ("norm_reward", True), ("gamma", 1.0)]),
        ],
    },
    "tqc": {
        "kwargs": [
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("tau", 0.01),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("ent_coef", "auto"),
            ("top_quantiles_to_drop_per_net", 2),
            ("policy_kwargs", [("net_arch", [64, 64]), ("n_critics", 2), ("n_quantiles", 25)]),
        ],
        "resolved": [
            ("policy", "MlpPolicy"),
            ("n_envs", 1),
            ("buffer_size", 200000),
            ("learning_starts", 1000),
            ("batch_size", 256),
            ("gamma", 1.0),
            ("tau", 0.01),
            ("learning_rate", 0.001),
            ("train_freq", 1),
            ("gradient_steps", 1),
            ("ent_coef", "auto"),
            ("policy_kwargs", [("net_arch", [64, 64]), ("n_critics", 2), ("n_quantiles", 25)]),
            ("n_timesteps", 100000),
            ("top_quantiles_to_drop_per_net", 2),
            ("env_kwargs", [("reward_weights", [("stall", 1000.0)])]),
            ("normalize", [("norm_obs", False), ("norm_reward", True), ("gamma", 1.0)]),
        ],
    },
}
"""What the shipped files resolve to: the constructor arguments (:func:`algo_kwargs`) and the
run's hyperparameters (:func:`agents.train.resolved_config`, written to ``config.yml``), as
they were before the files were spelled for RL Zoo too."""


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_shipped_files_resolve_to_the_pinned_hyperparameters(algo: str) -> None:
    from agents.train import TrainArgs, resolved_config

    kwargs = algo_kwargs(algo, load_hyperparams(algo), n_actions=1)
    assert _comparable(kwargs) == RESOLVED[algo]["kwargs"]
    assert _comparable(resolved_config(TrainArgs(algo, "run"))) == RESOLVED[algo]["resolved"]


def test_rl_zoo_policy_kwargs_are_read_back_without_evaluating() -> None:
    kwargs = {"net_arch": [64, 64], "activation_fn": "leaky_relu", "log_std_init": -1.0}
    text = policy_kwargs_text(kwargs)
    assert text == "dict(net_arch=[64, 64], activation_fn=nn.LeakyReLU, log_std_init=-1.0)"
    assert parse_policy_kwargs(text) == kwargs
    assert parse_policy_kwargs("dict(net_arch=dict(pi=[8], vf=[8]), ortho_init=False)") == {
        "net_arch": {"pi": [8], "vf": [8]},
        "ortho_init": False,
    }
    for bad in (
        "dict(activation_fn=nn.GELU)",  # not an activation of ACTIVATIONS
        "dict(net_arch=__import__('os').getcwd())",  # a call: never evaluated
        "{'net_arch': [8]}",
        "dict([8])",
        "dict(net_arch=[8]",
    ):
        with pytest.raises(ValueError, match="must read dict"):
            parse_policy_kwargs(bad, "policy_kwargs")
