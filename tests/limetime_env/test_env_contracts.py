"""LiMETIME-v0 honours the Gymnasium and Stable-Baselines3 contracts."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from limetime_env.envs import ENV_ID, LiMETIMEEnv, RandomRouteSampler

SMALL_SAMPLER = RandomRouteSampler(length_range=(2_000.0, 4_000.0))


def rollout(env: gym.Env, seed: int, steps: int = 60) -> list:
    """Seeded random actions through several episodes; everything the env returns."""
    rng = np.random.default_rng(seed)
    out = []
    obs, info = env.reset(seed=seed)
    out.append((obs.copy(), info["v"], info["t"]))
    for _ in range(steps):
        action = rng.uniform(-0.3, 1.0, size=(1,)).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs.copy(), reward, terminated, info["v"], info["t"], info["u"]))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs.copy(), info["v"], info["route"].length))
    return out


@pytest.mark.parametrize(
    "kwargs",
    [
        {"route": "thesis-1"},
        {"route": "thesis-4", "efficiency_map": None, "render_mode": "rgb_array"},
        {"route": SMALL_SAMPLER, "render_mode": "ansi", "lookahead": 2},
    ],
)
def test_gymnasium_env_checker_passes_without_warnings(kwargs):
    env = gym.make(ENV_ID, **kwargs).unwrapped  # through make: the checker can see the spec
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env)


def test_sb3_env_checker_passes_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(LiMETIMEEnv(route="thesis-2"), warn=True)
        sb3_check_env(LiMETIMEEnv(route=SMALL_SAMPLER), warn=True)


def test_step_returns_python_types():
    env = gym.make(ENV_ID, route="thesis-1")
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([0.5], dtype=np.float32))
    assert type(reward) is float
    assert type(terminated) is bool and type(truncated) is bool
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    for key in ("E", "v", "t", "u", "battery_energy", "wheel_energy", "lateness"):
        assert type(info[key]) is float, key
    assert type(info["interval"]) is int and type(info["stalled"]) is bool


def test_seeded_rollouts_are_deterministic():
    a = rollout(gym.make(ENV_ID, route=SMALL_SAMPLER), seed=7)
    b = rollout(gym.make(ENV_ID, route=SMALL_SAMPLER), seed=7)
    c = rollout(gym.make(ENV_ID, route=SMALL_SAMPLER), seed=8)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]
    assert any(
        len(x) != len(y) or not np.array_equal(x[0], y[0]) for x, y in zip(a, c, strict=False)
    )


def test_sampler_with_its_own_seed_ignores_the_env_seed():
    sampler = RandomRouteSampler(seed=3, length_range=(2_000.0, 4_000.0))
    env = LiMETIMEEnv(route=sampler)
    first = env.reset(seed=0)[1]["route"]
    again = LiMETIMEEnv(route=RandomRouteSampler(seed=3, length_range=(2_000.0, 4_000.0)))
    assert again.reset(seed=99)[1]["route"] == first


def test_pickle_round_trip_mid_episode_continues_identically():
    env = LiMETIMEEnv(route="thesis-2", render_mode="rgb_array")
    env.reset(seed=1)
    for a in (1.0, 0.8, 0.2):
        env.step(np.array([a], dtype=np.float32))
    env.render()  # a figure exists now; pickling must still work
    clone = pickle.loads(pickle.dumps(env))
    for a in (0.0, -0.1, 0.3):
        x = env.step(np.array([a], dtype=np.float32))
        y = clone.step(np.array([a], dtype=np.float32))
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4] and x[4]["t"] == y[4]["t"]
    assert clone.render().shape == (360, 640, 3)


def test_pickle_with_sampler_and_gym_make_wrappers():
    env = gym.make(ENV_ID, route=SMALL_SAMPLER)
    env.reset(seed=5)
    env.step(np.array([1.0], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    x = env.reset(seed=11)
    y = clone.reset(seed=11)
    np.testing.assert_array_equal(x[0], y[0])
    assert x[1]["route"] == y[1]["route"]


def _vec_rollout(venv, steps=45):
    venv.seed(0)
    venv.reset()
    total = np.zeros(venv.num_envs)
    dones = 0
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs, reward, done, infos = venv.step(rng.uniform(0.0, 1.0, (venv.num_envs, 1)))
        assert obs.shape == (venv.num_envs, *venv.observation_space.shape)
        total += reward
        dones += int(done.sum())
    venv.close()
    return total, dones


def test_sb3_make_vec_env_dummy():
    venv = make_vec_env(ENV_ID, n_envs=2, env_kwargs={"route": "thesis-1"}, vec_env_cls=DummyVecEnv)
    total, dones = _vec_rollout(venv)
    assert dones >= 2 and np.isfinite(total).all()


def test_sb3_make_vec_env_subproc():
    venv = make_vec_env(
        ENV_ID,
        n_envs=2,
        env_kwargs={"route": "thesis-1"},
        vec_env_cls=SubprocVecEnv,
        vec_env_kwargs={"start_method": "fork"},
    )
    total, dones = _vec_rollout(venv)
    assert dones >= 2 and np.isfinite(total).all()
    # The same seeds in-process give the same returns (DummyVecEnv keeps rewards in float32).
    ref = make_vec_env(ENV_ID, n_envs=2, env_kwargs={"route": "thesis-1"}, vec_env_cls=DummyVecEnv)
    np.testing.assert_allclose(_vec_rollout(ref)[0], total, rtol=1e-6)


def test_make_by_module_path_without_prior_import():
    code = (
        "import gymnasium as gym; "
        "env = gym.make('limetime_env:LiMETIME-v0', route='thesis-1'); "
        "print(env.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "(22,)" in out.stdout


def test_register_envs_is_idempotent():
    from limetime_env.envs.registration import register_envs

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_envs()
        register_envs()
    assert gym.spec(ENV_ID).vector_entry_point == "limetime_env.envs.vector:LiMETIMEVectorEnv"


@pytest.mark.parametrize("mode", ["rgb_array", "ansi"])
def test_render_modes(mode):
    env = gym.make(ENV_ID, route="thesis-1", render_mode=mode)
    env.reset(seed=0)
    first = env.render()
    for _ in range(5):
        env.step(np.array([0.7], dtype=np.float32))
    frame = env.render()
    if mode == "rgb_array":
        assert frame.shape == (360, 640, 3) and frame.dtype == np.uint8
        assert not np.array_equal(first, frame)
    else:
        assert isinstance(frame, str) and "interval 5/20" in frame
    env.close()


def test_render_without_mode_warns_and_returns_none():
    env = LiMETIMEEnv(route="thesis-1")
    env.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_sb3_ppo_smoke_trains_for_64_steps():
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gym.make(ENV_ID, route="thesis-1")
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=64,
        batch_size=32,
        n_epochs=1,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [8]},
    )
    model.learn(total_timesteps=64)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(action)
