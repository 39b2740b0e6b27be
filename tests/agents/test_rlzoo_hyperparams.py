"""RL Baselines3 Zoo reads ``agents/hyperparams/*.yml`` as they are: with its own
``ExperimentManager`` (what ``python -m rl_zoo3.train --algo A --env LiMETIME-v0
--gym-packages limetime_env --conf-file agents/hyperparams/A.yml`` runs), each file's
``LiMETIME-v0`` block parses into the constructor arguments the project builds from it and the
model builds, with no ``-params`` on RL Zoo's command line; so do the blocks ``limetime tune``
writes, in either format."""

from __future__ import annotations

import argparse
import copy
from pathlib import Path
from typing import Any

import gymnasium
import gymnasium.envs.registration as gym_registration
import gymnasium.wrappers.common as gym_wrappers_common
import pytest
import yaml

PLAIN_TIME_LIMIT = gymnasium.wrappers.TimeLimit

pytest.importorskip("rl_zoo3")

from rl_zoo3.exp_manager import ExperimentManager  # noqa: E402
from rl_zoo3.utils import ALGOS as ZOO_ALGOS  # noqa: E402
from stable_baselines3.common.noise import ActionNoise  # noqa: E402

import limetime_env  # noqa: E402, F401  (registers LiMETIME-v0 as --gym-packages does)
from agents.envs import check_env_kwargs  # noqa: E402
from agents.hyperparams import ALGOS, ENV_ID, algo_kwargs, load_hyperparams  # noqa: E402
from agents.train import TrainArgs, resolved_config  # noqa: E402
from agents.tune import best_block, block_yaml, rlzoo_block  # noqa: E402

HYPERPARAMS = Path(__file__).resolve().parents[2] / "agents" / "hyperparams"

ZOO_TIME_LIMIT = gymnasium.wrappers.TimeLimit


def _use_time_limit(cls: type) -> None:
    """Importing RL Zoo replaces gymnasium's ``TimeLimit`` for the whole process (its
    ``gym_patches`` add ``info["TimeLimit.truncated"]``); the patch is kept to this module's
    tests so that the rest of the suite sees gymnasium as it is."""
    gymnasium.wrappers.TimeLimit = cls  # type: ignore[misc]
    gym_wrappers_common.TimeLimit = cls  # type: ignore[misc]
    gym_registration.TimeLimit = cls  # type: ignore[attr-defined]


_use_time_limit(PLAIN_TIME_LIMIT)


@pytest.fixture(autouse=True)
def _rl_zoo_patches():
    _use_time_limit(ZOO_TIME_LIMIT)
    yield
    _use_time_limit(PLAIN_TIME_LIMIT)


def _block(algo: str) -> dict:
    return yaml.safe_load((HYPERPARAMS / f"{algo}.yml").read_text())[ENV_ID]


def _manager(algo: str, tmp_path: Path, conf: Path, **kwargs) -> ExperimentManager:
    return ExperimentManager(
        argparse.Namespace(), algo, ENV_ID, str(tmp_path / "logs"), config=str(conf), **kwargs
    )


def _value(x: Any) -> Any:
    """A constructor argument as data: a schedule by its values at progress 1 and 0.5 (RL Zoo
    makes a constant one of a number), action noise by kind and sigma."""
    if isinstance(x, ActionNoise):
        return type(x).__name__, x._sigma.tolist()
    if callable(x) and not isinstance(x, type):
        return x(1.0), x(0.5)
    return x


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_rl_zoo_reads_the_shipped_block_as_the_project_does(algo: str, tmp_path: Path) -> None:
    zoo = _manager(algo, tmp_path, HYPERPARAMS / f"{algo}.yml")
    hyperparams, _ = zoo.read_hyperparameters()
    assert hyperparams == _block(algo)  # this file's LiMETIME-v0 block, not RL Zoo's own
    kwargs, *_ = zoo._preprocess_hyperparams(copy.deepcopy(hyperparams))
    env = zoo.create_envs(1, no_log=True)
    kwargs = zoo._preprocess_action_noise(kwargs, {}, env)  # noise_type/noise_std → object
    env.close()

    params = load_hyperparams(algo)
    ours = algo_kwargs(algo, params, n_actions=1)
    assert kwargs.pop("policy") == params["policy"]
    assert set(kwargs) == set(ours)
    for key, value in ours.items():
        if key in ("learning_rate", "clip_range") and not callable(value):
            value = (value, value)  # a constant: RL Zoo's ConstantSchedule of it
        assert _value(kwargs[key]) == _value(value), key
    resolved = resolved_config(TrainArgs(algo, "run"))
    assert zoo.n_timesteps == resolved["n_timesteps"] and zoo.n_envs == resolved["n_envs"]
    assert zoo.env_kwargs == resolved["env_kwargs"]
    check_env_kwargs(zoo.env_kwargs)
    assert zoo.normalize is True and zoo.normalize_kwargs == resolved["normalize"]


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_rl_zoo_builds_the_model_of_each_shipped_file_as_is(algo: str, tmp_path: Path) -> None:
    zoo = _manager(algo, tmp_path, HYPERPARAMS / f"{algo}.yml", verbose=0)  # no -params, no -n
    model, _ = zoo.setup_experiment()
    ours = algo_kwargs(algo, load_hyperparams(algo), n_actions=1)["policy_kwargs"]
    assert type(model) is ZOO_ALGOS[algo] and model.gamma == _block(algo)["gamma"]
    assert {k: model.policy_kwargs[k] for k in ours} == ours  # the network, activation included
    assert zoo.n_timesteps == resolved_config(TrainArgs(algo, "run"))["n_timesteps"]
    model.env.close()


@pytest.mark.parametrize("fmt", ["limetime", "rlzoo"])
@pytest.mark.parametrize("algo", ["a2c", "ppo", "sac", "td3", "tqc"])
def test_tune_blocks_train_in_rl_zoo(algo: str, fmt: str, tmp_path: Path) -> None:
    conf = tmp_path / f"{algo}.yml"
    block = best_block(algo, {"policy_kwargs.net_arch": [8]}, n_envs=1)
    if fmt == "rlzoo":
        block = rlzoo_block(block)
    conf.write_text(block_yaml(block, [f"limetime tune --format {fmt}"]))
    zoo = _manager(algo, tmp_path, conf, n_timesteps=0, verbose=0, log_interval=-1)
    model, _ = zoo.setup_experiment()
    assert model.n_envs == 1 and model.policy_kwargs["net_arch"] == [8]
    if algo == "a2c":  # one short run through RL Zoo's own learn
        zoo.n_timesteps = 40
        zoo.learn(model)
        assert model.num_timesteps >= 40
    model.env.close()
