"""The SB3 adapter of the native vector env: the VecEnv contract, equality with DummyVecEnv over
single environments, VecMonitor/VecNormalize, SB3 algorithms on it, and ``--vec-env native``."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import A2C, PPO, SAC
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from agents.envs import EnvConfig
from agents.vec_env import (
    EPISODE_INFO_KEYS,
    NATIVE_N_ENVS,
    EpisodeMonitor,
    NativeVecEnv,
    check_native,
    make_native_vec,
    many_env_hyperparams,
)
from limetime_env.cli import main
from limetime_env.cliutil import UsageError
from limetime_env.envs.vector import LiMETIMEVectorEnv

torch.set_num_threads(1)

ENV = {"route": "thesis-1", "efficiency_map": "thesis-table9"}


def _pair(n: int, **kwargs) -> tuple[NativeVecEnv, DummyVecEnv]:
    """The adapter and DummyVecEnv over ``n`` single envs, same route and arguments."""
    steps = kwargs.pop("max_episode_steps", None)
    native = NativeVecEnv(LiMETIMEVectorEnv(n, max_episode_steps=steps, **ENV, **kwargs))
    dummy = DummyVecEnv(
        [
            lambda: gym.make("LiMETIME-v0", max_episode_steps=steps, **ENV, **kwargs)
            for _ in range(n)
        ]
    )
    return native, dummy


def _actions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Mostly traction, some braking: episodes that arrive and episodes that stall."""
    return np.clip(rng.normal(0.3, 0.6, (n, 1)), -1, 1).astype(np.float32)


def test_reset_and_step_follow_the_vecenv_contract() -> None:
    venv = NativeVecEnv(LiMETIMEVectorEnv(3, **ENV))
    obs = venv.reset()
    assert obs.shape == (3, *venv.observation_space.shape) and obs.dtype == np.float32
    assert venv.observation_space.shape == (22,) and venv.action_space.shape == (1,)
    assert all(venv.observation_space.contains(o) for o in obs)
    assert len(venv.reset_infos) == 3 and venv.reset_infos[0]["interval"] == 0
    obs, rewards, dones, infos = venv.step(np.ones((3, 1), np.float32))
    assert obs.shape == (3, 22) and obs.dtype == np.float32
    assert rewards.shape == (3,) and rewards.dtype == np.float32
    assert dones.shape == (3,) and dones.dtype == np.bool_
    assert isinstance(infos, list) and len(infos) == 3
    assert all(info == {"TimeLimit.truncated": False} for info in infos)
    assert venv.vector_info["interval"].tolist() == [1, 1, 1]
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    venv.close()


def test_episodes_equal_dummy_vec_env_step_by_step() -> None:
    """Observations, rewards, dones, terminal observations and the episode-end info keys equal
    those of DummyVecEnv over single envs, through several autoresets."""
    n = 4
    native, dummy = _pair(n)
    assert np.array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(7)
    ends = {"arrived": 0, "stalled": 0}
    for step in range(60):
        actions = _actions(rng, n)
        o1, r1, d1, i1 = native.step(actions)
        o2, r2, d2, i2 = dummy.step(actions)
        np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-7, err_msg=f"step {step}")
        np.testing.assert_allclose(r1, r2, rtol=1e-6, err_msg=f"step {step}")
        assert d1.tolist() == d2.tolist(), step
        for j in range(n):
            assert i1[j]["TimeLimit.truncated"] == i2[j]["TimeLimit.truncated"]
            if not d1[j]:
                assert "terminal_observation" not in i1[j]
                continue
            np.testing.assert_allclose(
                i1[j]["terminal_observation"], i2[j]["terminal_observation"], rtol=1e-6, atol=1e-7
            )
            for key in EPISODE_INFO_KEYS:
                expected = i2[j][key]
                if expected is None:
                    assert i1[j][key] is None, key
                else:
                    assert i1[j][key] == pytest.approx(expected, rel=1e-9, abs=1e-9), key
            ends["arrived" if i2[j]["arrived"] else "stalled"] += 1
    assert ends["arrived"] >= 2 and ends["stalled"] >= 2, ends  # both kinds of end were seen


def test_truncation_sets_time_limit_truncated_as_dummy_vec_env() -> None:
    native, dummy = _pair(2, max_episode_steps=3)
    native.reset(), dummy.reset()
    actions = np.full((2, 1), 0.5, np.float32)
    for _ in range(2):
        assert not native.step(actions)[2].any()
        dummy.step(actions)
    o1, _, d1, i1 = native.step(actions)
    o2, _, d2, i2 = dummy.step(actions)
    assert d1.tolist() == d2.tolist() == [True, True]
    assert [i["TimeLimit.truncated"] for i in i1] == [True, True]
    assert [i["TimeLimit.truncated"] for i in i2] == [True, True]
    np.testing.assert_allclose(i1[0]["terminal_observation"], i2[0]["terminal_observation"], 1e-6)
    np.testing.assert_allclose(o1, o2, rtol=1e-6)  # both reset to the start


def test_seeds_and_options_are_used_at_the_next_reset_only() -> None:
    native, dummy = _pair(2)
    assert native.seed(5) == [5, 6]
    native.set_options({"speed": 10.0})
    dummy.set_options({"speed": 10.0})
    np.testing.assert_allclose(native.reset(), dummy.reset(), rtol=1e-6)
    assert native.reset_infos[1]["v"] == pytest.approx(10.0)
    assert native._options == [{}, {}] and native._seeds == [None, None]
    native.set_options([{"speed": 5.0}, {"speed": 8.0}])
    native.reset()
    assert [info["v"] for info in native.reset_infos] == [5.0, 8.0]
    native.set_options([{"speed": 5.0}, {"interval": 2}])
    with pytest.raises(ValueError, match="same keys"):
        native.reset()


def test_attributes_and_methods_act_on_the_shared_environment() -> None:
    venv = NativeVecEnv(LiMETIMEVectorEnv(3, **ENV))
    assert venv.get_attr("lookahead") == [5, 5, 5]
    assert venv.get_attr("lookahead", indices=[1]) == [5]
    assert venv.has_attr("course") and not venv.has_attr("no_such_attribute")
    venv.set_attr("note", "all")
    assert venv.env.note == "all"
    with pytest.raises(ValueError, match="share one environment"):
        venv.set_attr("note", "one", indices=[0])
    venv.reset()
    obs, _ = venv.env_method("reset")[0]
    assert len(venv.env_method("reset")) == 3 and obs.shape == (3, 22)
    with pytest.raises(ValueError, match="share one environment"):
        venv.env_method("reset", indices=0)
    assert venv.env_is_wrapped(Monitor) == [False, False, False]
    assert venv.render_mode is None


def test_refuses_a_vector_env_that_resets_in_the_same_step() -> None:
    env = gym.vector.SyncVectorEnv(
        [lambda: gym.make("LiMETIME-v0", **ENV)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    with pytest.raises(ValueError, match="NEXT_STEP"):
        NativeVecEnv(env)


def test_episode_monitor_equals_vec_monitor() -> None:
    fast = EpisodeMonitor(NativeVecEnv(LiMETIMEVectorEnv(4, **ENV)), info_keywords=("arrived",))
    sb3 = VecMonitor(NativeVecEnv(LiMETIMEVectorEnv(4, **ENV)), info_keywords=("arrived",))
    fast.reset(), sb3.reset()
    rng = np.random.default_rng(3)
    episodes = 0
    for _ in range(30):
        actions = _actions(rng, 4)
        _, _, d1, i1 = fast.step(actions)
        _, _, d2, i2 = sb3.step(actions)
        for a, b in zip(i1, i2, strict=True):
            assert ("episode" in a) == ("episode" in b)
            if "episode" in a:
                episodes += 1
                assert (a["episode"]["r"], a["episode"]["l"], a["episode"]["arrived"]) == (
                    b["episode"]["r"],
                    b["episode"]["l"],
                    b["episode"]["arrived"],
                )
    assert episodes >= 4 and fast.episode_count == sb3.episode_count == episodes


def test_vec_normalize_equals_its_dummy_vec_env_twin() -> None:
    native, dummy = _pair(3)
    n1, n2 = VecNormalize(native, gamma=1.0), VecNormalize(dummy, gamma=1.0)
    np.testing.assert_allclose(n1.reset(), n2.reset(), rtol=1e-5, atol=1e-6)
    rng = np.random.default_rng(11)
    ended = 0
    for _ in range(30):
        actions = _actions(rng, 3)
        o1, r1, d1, i1 = n1.step(actions)
        o2, r2, d2, i2 = n2.step(actions)
        np.testing.assert_allclose(o1, o2, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(r1, r2, rtol=1e-4, atol=1e-5)
        for j in np.flatnonzero(d1):
            ended += 1
            np.testing.assert_allclose(
                i1[j]["terminal_observation"], i2[j]["terminal_observation"], rtol=1e-4, atol=1e-5
            )
    assert ended >= 3
    np.testing.assert_allclose(n1.obs_rms.mean, n2.obs_rms.mean, rtol=1e-5, atol=1e-6)


def test_check_native_refuses_what_is_not_covered_in_one_line() -> None:
    for config, words in (
        (EnvConfig(vehicle="gpops-virm6"), "r1"),
        (EnvConfig(env_kwargs={"render_mode": "rgb_array"}), "render"),
    ):
        with pytest.raises(UsageError, match="--vec-env native does not cover") as info:
            check_native(config, {})
        assert words in str(info.value) and "\n" not in str(info.value)
        assert "it covers one fixed route" in str(info.value)
    with pytest.raises(UsageError, match="incremental_action"):
        check_native(EnvConfig(), {"incremental_action": 0.2})
    check_native(EnvConfig(), {})
    check_native(EnvConfig(efficiency_map=None, env_kwargs={"lookahead": 2}), {})
    check_native(EnvConfig("random"), {})  # a route per environment, drawn at every reset


def test_many_env_hyperparams_size_rollouts_and_keep_overrides() -> None:
    ppo = many_env_hyperparams("ppo", {"n_envs": 256, "n_steps": 64, "batch_size": 256})
    assert (ppo["n_steps"], ppo["batch_size"]) == (32, 2048)
    assert many_env_hyperparams("ppo", {"n_envs": 8})["n_steps"] * 8 >= 4096
    small = many_env_hyperparams("ppo", {"n_envs": 7})
    assert small["n_steps"] * 7 % small["batch_size"] == 0
    kept = many_env_hyperparams("ppo", {"n_envs": 256, "n_steps": 8}, keep={"n_steps"})
    assert kept["n_steps"] == 8 and kept["batch_size"] == 512
    sac = many_env_hyperparams("sac", {"n_envs": 256, "learning_starts": 1000})
    assert (sac["gradient_steps"], sac["batch_size"], sac["learning_starts"]) == (16, 1024, 1024)
    assert many_env_hyperparams("a2c", {"n_envs": 256, "n_steps": 20})["n_steps"] == 20


def test_ppo_256_envs_smoke() -> None:
    env = VecNormalize(make_native_vec(EnvConfig(), NATIVE_N_ENVS, seed=0), gamma=1.0)
    model = PPO(
        "MlpPolicy", env, n_steps=8, batch_size=1024, n_epochs=1, seed=0,
        policy_kwargs={"net_arch": [8]},
    )  # fmt: skip
    model.learn(4096)
    assert model.num_timesteps == 4096
    assert len(model.ep_info_buffer) > 0  # episodes recorded through EpisodeMonitor
    env.close()


@pytest.mark.parametrize("cls", [A2C, SAC])
def test_a2c_and_off_policy_sac_train_on_many_envs(cls) -> None:
    env = make_native_vec(EnvConfig(), 16, seed=0)
    extra = {"n_steps": 4} if cls is A2C else {"learning_starts": 32, "batch_size": 32}
    model = cls("MlpPolicy", env, seed=0, policy_kwargs={"net_arch": [8]}, **extra)
    model.learn(256)
    assert model.num_timesteps == 256
    if cls is SAC:
        assert model.replay_buffer.n_envs == 16 and model.replay_buffer.size() > 0


def test_cli_trains_on_the_native_vec_env(tmp_path: Path, capsys) -> None:
    run = tmp_path / "run"
    argv = (
        "train --algo ppo --route thesis-1 --vec-env native --n-envs 32 --timesteps 1024 "
        "--no-expert --no-progress --eval-freq 100000 --hyperparams policy_kwargs.net_arch=[8] "
        "--hyperparams n_epochs=1 --out"
    ).split()
    assert main([*argv, str(run)]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["timesteps"] >= 1024
    args = json.loads((run / "args.json").read_text())
    assert args["vec_env"] == "native" and args["n_envs"] == 32
    assert "--vec-env native" in (run / "command.txt").read_text()
    capsys.readouterr()
    code = main(["train", "--algo", "ppo", "--vehicle", "gpops-virm6", "--vec-env", "native",
                 "--no-progress", "--out", str(tmp_path / "general")])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("limetime train: error: --vec-env native does not cover route")
    assert "\n" not in err and not (tmp_path / "general").exists()
