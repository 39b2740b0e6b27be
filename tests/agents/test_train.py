"""Smoke training: 64 steps per algorithm with tiny networks, and the run folder contract."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from agents.drivers import load_driver
from agents.hyperparams import ALGOS
from agents.train import TrainArgs, train


def _args(algo: str, out: Path, tiny, **changes) -> TrainArgs:
    base = dict(
        algo=algo,
        out=str(out),
        timesteps=64,
        seed=0,
        hyperparams=tiny(algo),
        eval_freq=32,
        progress=False,
        expert_reference=False,
    )
    base.update(changes)
    return TrainArgs(**base)


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_64_steps_per_algorithm(algo: str, tmp_path: Path, tiny) -> None:
    run = train(_args(algo, tmp_path / algo, tiny))
    for name in (
        "model.zip",
        "args.json",
        "config.yml",
        "command.txt",
        "summary.json",
        "evaluations.csv",
        "evaluations.json",
        "best_model.zip",
    ):
        assert (run / name).exists(), name
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["hyperparams"]["policy_kwargs"]["net_arch"] == [8]
    assert config["hyperparams"]["n_timesteps"] == 64
    history = json.loads((run / "evaluations.json").read_text())
    assert [row["timesteps"] for row in history][:1] == [history[0]["timesteps"]]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["timesteps"] >= 64
    driver = load_driver(str(run), _args(algo, run, tiny).env_config)
    assert driver.name == str(run)


def test_run_folder_reproduces_itself(tmp_path: Path, tiny) -> None:
    args = _args("ppo", tmp_path / "a", tiny)
    run = train(args)
    again = TrainArgs.from_run(run, out=str(tmp_path / "b"))
    assert again == TrainArgs(**{**args.to_dict(), "out": str(tmp_path / "b")})
    command = (run / "command.txt").read_text().splitlines()[0]
    assert command.startswith("limetime train --algo ppo --route thesis-1")
    assert "--timesteps 64" in command and "--no-expert" in command
    rerun = train(again)
    first = json.loads((run / "evaluations.json").read_text())
    second = json.loads((rerun / "evaluations.json").read_text())
    assert [r["mean_return"] for r in first] == [r["mean_return"] for r in second]


def test_tensorboard_logs_when_installed(tmp_path: Path, tiny) -> None:
    pytest.importorskip("tensorboard")
    run = train(_args("a2c", tmp_path / "tb", tiny))
    assert any((run / "tensorboard").rglob("events.out.tfevents.*"))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_fine_tuning_starts_from_the_given_policy(tmp_path: Path, tiny, algo: str) -> None:
    import torch

    from agents.hyperparams import ALGOS

    source = train(_args(algo, tmp_path / "src", tiny))
    frozen = {**tiny(algo), "learning_rate": 0.0}
    tuned = train(
        _args(algo, tmp_path / "ft", tiny, init_from=str(source), timesteps=1, hyperparams=frozen)
    )
    a = ALGOS[algo].load(source / "model.zip").policy.state_dict()
    b = ALGOS[algo].load(tuned / "model.zip").policy.state_dict()
    keys = [k for k in a if algo != "sac" or k.startswith("actor.")]  # SAC: the acting part
    assert keys and all(torch.equal(a[k], b[k]) for k in keys)


def test_bad_arguments(tmp_path: Path, tiny) -> None:
    with pytest.raises(ValueError, match="unknown algorithm"):
        TrainArgs(algo="dqn", out=str(tmp_path))
    with pytest.raises(ValueError, match="not a run folder"):
        TrainArgs.from_run(tmp_path)
    with pytest.raises(ValueError, match="model.zip is missing"):
        train(_args("ppo", tmp_path / "x", tiny, init_from=str(tmp_path)))


def test_native_vec_env_defaults_are_sized_for_many_envs(tmp_path: Path) -> None:
    from agents.train import resolved_config

    native = resolved_config(TrainArgs(algo="ppo", out=str(tmp_path), vec_env="native"))
    assert (native["n_envs"], native["n_steps"], native["batch_size"]) == (256, 32, 2048)
    assert native["n_epochs"] == 5
    typed = TrainArgs(
        algo="ppo", out=str(tmp_path), vec_env="native", n_envs=64, hyperparams={"n_steps": 16}
    )
    params = resolved_config(typed)
    assert (params["n_envs"], params["n_steps"], params["batch_size"]) == (64, 16, 256)
    kept = resolved_config(TrainArgs(**{**typed.to_dict(), "hyperparams": {"n_epochs": 2}}))
    assert kept["n_epochs"] == 2
    dummy = resolved_config(TrainArgs(algo="ppo", out=str(tmp_path)))
    assert (dummy["n_envs"], dummy["n_steps"], dummy["batch_size"]) == (8, 64, 256)
    sac = resolved_config(TrainArgs(algo="sac", out=str(tmp_path), vec_env="native"))
    assert (sac["n_envs"], sac["gradient_steps"]) == (256, 16)


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "tqc"])
def test_native_vec_env_trains_each_kind_of_algorithm(algo: str, tmp_path: Path, tiny) -> None:
    hyperparams = {**tiny(algo), "n_envs": 4}
    run = train(_args(algo, tmp_path / algo, tiny, vec_env="native", hyperparams=hyperparams))
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["hyperparams"]["n_envs"] == 4
    assert json.loads((run / "summary.json").read_text())["timesteps"] >= 64
    assert (run / "vecnormalize.pkl").exists()  # VecNormalize over the adapter, saved
    assert load_driver(str(run), _args(algo, run, tiny).env_config).name == str(run)


def test_native_vec_env_refuses_uncovered_runs_before_writing(tmp_path: Path, tiny) -> None:
    from limetime_env.cliutil import UsageError

    out = tmp_path / "random"
    with pytest.raises(UsageError, match="--vec-env native does not cover .*gpops-virm6"):
        train(_args("ppo", out, tiny, vec_env="native", vehicle="gpops-virm6"))
    with pytest.raises(UsageError, match="time_pressure"):
        hyperparams = {**tiny("ppo"), "time_pressure": True}
        train(_args("ppo", out, tiny, vec_env="native", hyperparams=hyperparams))
    assert not out.exists()
    with pytest.raises(ValueError, match="vec_env 'ray' is not one of dummy, subproc, native"):
        train(_args("ppo", out, tiny, vec_env="ray"))
