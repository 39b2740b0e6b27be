"""Hyperparameters as data: every file loads, overrides apply, conventions convert."""

from __future__ import annotations

import pytest
from torch import nn

from agents.hyperparams import (
    ALGOS,
    ENV_ID,
    algo_kwargs,
    hyperparams_file,
    load_hyperparams,
    parse_overrides,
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
