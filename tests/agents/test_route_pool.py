"""``--route random-pool:COUNT[:SEED]``: a pool of random routes drawn once, for the dummy and the
native vector env alike, and its validation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from agents.envs import EnvConfig, RouteMixture, make_vec
from agents.vec_env import NATIVE_COVERAGE, make_native_vec
from limetime_env.cli import main
from limetime_env.cliutil import UsageError
from limetime_env.envs.sampler import RoutePool

torch.set_num_threads(1)


def test_the_pool_is_drawn_once_from_the_mixture_with_its_seed() -> None:
    config = EnvConfig("random-pool:4:3")
    assert config.is_pool and config.is_random and config.pool_spec() == (4, 3)
    pool = config.source()
    assert isinstance(pool, RoutePool) and len(pool) == 4 and pool.seed is None
    assert pool is EnvConfig("random-pool:4:3").pool()  # one pool per process and word
    again = RoutePool.draw(RouteMixture(), 4, 3, vehicle=config.vehicle_obj())
    assert pool.routes == again.routes
    other = EnvConfig("random-pool:4").pool()  # SEED defaults to 0
    assert EnvConfig("random-pool:4").pool_spec() == (4, 0) and other.routes != pool.routes
    assert isinstance(config.sampler(5), RouteMixture)  # fresh routes for evaluation
    env = config.make(seed=0)
    seen = set()
    for k in range(12):
        _, info = env.reset(seed=k)
        seen.add(info["route"].trip_time)
    assert seen <= {r.trip_time for r in pool.routes} and len(seen) >= 2


@pytest.mark.parametrize(
    "word",
    ["random-pool", "random-pool:0", "random-pool:x", "random-pool:3:-1", "random-pool:3:1:2"],
)
def test_a_bad_pool_word_names_the_value_and_the_form(word: str) -> None:
    with pytest.raises(UsageError) as info:
        EnvConfig(word).check()
    message = str(info.value)
    assert repr(word) in message and "random-pool:COUNT[:SEED]" in message
    assert "\n" not in message


def test_native_and_dummy_vec_envs_drive_the_same_pool() -> None:
    config = EnvConfig("random-pool:6:1")
    native = make_native_vec(config, 4, seed=2)
    dummy = make_vec(config, 4, seed=2)
    assert np.array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for step in range(60):
        actions = np.clip(rng.normal(0.4, 0.6, (4, 1)), -1, 1).astype(np.float32)
        o1, r1, d1, _ = native.step(actions)
        o2, r2, d2, _ = dummy.step(actions)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-7, err_msg=f"step {step}")
        np.testing.assert_allclose(r1, r2, rtol=1e-6, atol=1e-6, err_msg=f"step {step}")
        assert d1.tolist() == d2.tolist(), step
        ended += int(d1.sum())
    assert ended >= 4  # autoresets onto pool routes were compared too
    assert "random-pool:COUNT[:SEED]" in NATIVE_COVERAGE and "journeys" in NATIVE_COVERAGE
    native.close()
    dummy.close()


def test_cli_trains_natively_on_a_pool_and_refuses_a_bad_word(tmp_path: Path, capsys) -> None:
    run = tmp_path / "run"
    argv = (
        "train --algo ppo --route random-pool:8:0 --vec-env native --n-envs 16 --timesteps 512 "
        "--no-expert --no-progress --eval-freq 100000 --hyperparams policy_kwargs.net_arch=[8] "
        "--hyperparams n_epochs=1 --out"
    ).split()
    assert main([*argv, str(run)]) == 0
    assert json.loads((run / "summary.json").read_text())["timesteps"] >= 512
    assert json.loads((run / "args.json").read_text())["route"] == "random-pool:8:0"
    capsys.readouterr()
    bad = tmp_path / "bad"
    code = main(["train", "--algo", "ppo", "--route", "random-pool:0", "--vec-env", "native",
                 "--no-progress", "--out", str(bad)])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("limetime train: error: route 'random-pool:0' must read")
    assert "\n" not in err and not bad.exists()
