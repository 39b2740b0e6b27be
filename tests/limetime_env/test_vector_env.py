"""The native vector environment equals N single LiMETIME-v0 environments, step by step."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from limetime_env import Route, Segment, Vehicle
from limetime_env.envs.registration import ENV_ID, VECTOR_ENTRY_POINT
from limetime_env.envs.vector import LiMETIMEVectorEnv

RTOL = 1e-10
"""Relative tolerance on float results: the batched closed form differs from the scalar one by
a few ulps (numpy's and libm's expm1/log1p may round differently), never more."""

# A route on which the speed limits bite (limits below what full traction reaches), with
# gradients both ways, a curve and a tunnel, and a drop from 30 to 12 m/s after a 150 m
# interval that full braking cannot absorb (overspeed): every protection rule is exercised.
HILLY = Route(
    name="hilly",
    segments=(
        Segment(length=400.0, gradient=0.0, speed_limit=22.0),
        Segment(length=500.0, gradient=0.012, speed_limit=25.0),
        Segment(length=450.0, gradient=-0.015, speed_limit=18.0, curve_radius=350.0),
        Segment(length=600.0, gradient=0.0, speed_limit=30.0, tunnel_cross_section=50.0),
        Segment(length=150.0, gradient=0.0, speed_limit=30.0),
        Segment(length=300.0, gradient=-0.02, speed_limit=12.0),
        Segment(length=500.0, gradient=0.005, speed_limit=28.0),
        Segment(length=350.0, gradient=0.0, speed_limit=20.0),
    ),
    trip_time=290.0,
)


def single_envs(n: int, **kwargs) -> SyncVectorEnv:
    """The reference: N single environments, Gymnasium's NEXT_STEP autoreset."""
    return SyncVectorEnv(
        [lambda: gym.make(ENV_ID, **kwargs) for _ in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )


def vector_env(n: int, **kwargs) -> gym.vector.VectorEnv:
    return gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def as_float(values: np.ndarray) -> np.ndarray:
    """A reference info array as floats (``None`` — the single env's "no value" — as NaN)."""
    if values.dtype == object:
        return np.array([math.nan if x is None else x for x in values], dtype=float)
    return values.astype(float)


def assert_info_equal(got: dict, ref: dict, where: str) -> None:
    """Every key of the reference info is in ``got`` with the same mask and masked values."""
    for key, value in ref.items():
        if key.startswith("_"):
            continue
        assert key in got, f"{where}: info key {key!r} missing"
        mask = ref[f"_{key}"]
        np.testing.assert_array_equal(got[f"_{key}"], mask, err_msg=f"{where}: mask of {key}")
        if not mask.any():
            continue
        if isinstance(value, dict):
            assert_info_equal(got[key], value, f"{where}: {key}")
            continue
        mine = got[key][mask]
        theirs = value[mask]
        if key in ("torque", "rpm"):
            theirs = np.array([list(x) for x in theirs], dtype=float)
        if key == "route":
            assert all(a == b for a, b in zip(mine, theirs, strict=True)), f"{where}: route"
        elif key == "intervention_kind" or theirs.dtype == bool or mine.dtype == bool:
            np.testing.assert_array_equal(mine, theirs, err_msg=f"{where}: {key}")
        else:
            np.testing.assert_allclose(
                np.asarray(mine, dtype=float),
                as_float(theirs),
                rtol=RTOL,
                atol=1e-9,
                equal_nan=True,
                err_msg=f"{where}: {key}",
            )


def run_both(n: int, steps: int, seed: int, action_low: float = -1.2, **kwargs) -> tuple[int, int]:
    """Step the vector env and the reference with the same random actions; compare all.

    Returns the number of episodes that ended and of interventions seen (for coverage checks).
    """
    rng = np.random.default_rng(seed)
    vec, ref = vector_env(n, **kwargs), single_envs(n, **kwargs)
    obs_v, info_v = vec.reset(seed=seed)
    obs_r, info_r = ref.reset(seed=seed)
    np.testing.assert_allclose(obs_v, obs_r, rtol=1e-6, atol=1e-7)
    assert_info_equal(info_v, info_r, "reset")
    ended = interventions = overspeed = 0
    kinds: set[str] = set()
    for k in range(steps):
        actions = rng.uniform(action_low, 1.2, (n, 1)).astype(np.float32)
        actions[rng.random(n) < 0.25] = 1.0  # full traction: speed limits, final stop
        actions[rng.random(n) < 0.05] = 0.0
        out_v, out_r = vec.step(actions), ref.step(actions)
        where = f"seed {seed}, step {k}"
        assert out_v[0].dtype == np.float32 and out_v[0].shape == out_r[0].shape
        np.testing.assert_allclose(out_v[0], out_r[0], rtol=1e-6, atol=1e-7, err_msg=where)
        np.testing.assert_allclose(out_v[1], out_r[1], rtol=RTOL, atol=1e-12, err_msg=where)
        np.testing.assert_array_equal(out_v[2], out_r[2], err_msg=f"{where}: terminations")
        np.testing.assert_array_equal(out_v[3], out_r[3], err_msg=f"{where}: truncations")
        assert_info_equal(out_v[4], out_r[4], where)
        assert vec.observation_space.contains(out_v[0]), where
        ended += int(out_v[2].sum() + out_v[3].sum())
        info = out_v[4]
        stepped = info["_intervention_kind"]
        kinds |= set(info["intervention_kind"][stepped].tolist())
        interventions += int((info["intervention_kind"][stepped] != "").sum())
        overspeed += int((info["overspeed"][stepped] > 0).sum())
    vec.close()
    ref.close()
    return ended, interventions, kinds, overspeed


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_equals_single_envs_with_map(seed: int) -> None:
    ended, *_ = run_both(6, 70, seed, route="thesis-1", efficiency_map="thesis-table9")
    assert ended >= 6  # several episode boundaries crossed (autoreset)


def test_equals_single_envs_without_map() -> None:
    run_both(6, 70, 3, route="thesis-2", efficiency_map=None)


def test_equals_single_envs_where_protection_bites() -> None:
    """Speed limits, final-stop braking, full braking and stalls on a hilly route."""
    ended, interventions, kinds, overspeed = run_both(
        6, 60, 4, route=HILLY, efficiency_map="thesis-table2", action_low=-0.6
    )
    assert ended >= 6 and interventions >= 20
    assert kinds >= {"speed_limit", "stop", "full_brake"} and overspeed > 0


def test_equals_single_envs_with_options() -> None:
    """Reward weights, lookahead, split intervals and a friction-braking vehicle."""
    vehicle = Vehicle.preset("thesis").replace(
        max_regen_force=2.0e5, max_friction_brake_force=1.0e5
    )
    run_both(
        5,
        50,
        5,
        route="thesis-4",
        vehicle=vehicle,
        efficiency_map="thesis-table9",
        reward_weights={"comfort": 0.5, "intervention": 2.0},
        lookahead=2,
        max_interval_length=400.0,
    )


def test_truncation_with_max_episode_steps() -> None:
    n, rng = 4, np.random.default_rng(6)
    vec = vector_env(n, route="thesis-1", max_episode_steps=7)
    ref = single_envs(n, route="thesis-1", max_episode_steps=7)
    vec.reset(seed=0)
    ref.reset(seed=0)
    truncated = 0
    for _ in range(30):
        actions = rng.uniform(0.0, 1.0, (n, 1)).astype(np.float32)
        out_v, out_r = vec.step(actions), ref.step(actions)
        np.testing.assert_array_equal(out_v[3], out_r[3])
        np.testing.assert_array_equal(out_v[2], out_r[2])
        np.testing.assert_allclose(out_v[1], out_r[1], rtol=RTOL)
        truncated += int(out_v[3].sum())
    assert truncated > 0


def test_reset_options_and_reset_mask() -> None:
    n = 4
    opts = {"interval": 3, "speed": 12.0, "time_used": 40.0, "previous_force": 1.0e5}
    vec = vector_env(n, route="thesis-1")
    ref = single_envs(n, route="thesis-1")
    obs_v, info_v = vec.reset(seed=1, options=dict(opts))
    obs_r, info_r = ref.reset(seed=1, options=dict(opts))
    np.testing.assert_allclose(obs_v, obs_r, rtol=1e-6)
    assert_info_equal(info_v, info_r, "reset with options")
    actions = np.full((n, 1), 0.3, np.float32)
    for k in range(25):  # through an autoreset, which starts from the default state
        out_v, out_r = vec.step(actions), ref.step(actions)
        np.testing.assert_allclose(out_v[0], out_r[0], rtol=1e-6, err_msg=f"step {k}")
        np.testing.assert_allclose(out_v[1], out_r[1], rtol=RTOL, err_msg=f"step {k}")
        assert_info_equal(out_v[4], out_r[4], f"step {k}")
    mask = np.array([True, False, True, False])
    obs_v, info_v = vec.reset(options={"reset_mask": mask.copy()})
    obs_r, info_r = ref.reset(options={"reset_mask": mask.copy()})
    np.testing.assert_allclose(obs_v, obs_r, rtol=1e-6)
    assert_info_equal(info_v, info_r, "partial reset")


def test_per_train_reset_options() -> None:
    """Arrays of start states, one per train, equal single envs reset one by one."""
    speeds = np.array([0.0, 5.0, 20.0])
    intervals = np.array([0, 4, 9])
    vec = vector_env(3, route="thesis-2")
    obs, _ = vec.reset(options={"speed": speeds, "interval": intervals})
    _, _, _, _, info = vec.step(np.full((3, 1), 0.5, np.float32))
    for j in range(3):
        env = gym.make(ENV_ID, route="thesis-2")
        o, _ = env.reset(options={"speed": float(speeds[j]), "interval": int(intervals[j])})
        np.testing.assert_allclose(obs[j], o, rtol=1e-6)
        _, _, _, _, single = env.step(np.array([0.5], np.float32))
        assert info["E"][j] == pytest.approx(single["E"], rel=RTOL)
        assert info["battery_energy"][j] == pytest.approx(single["battery_energy"], rel=RTOL)


def test_registered_as_vector_entry_point() -> None:
    spec = gym.spec(ENV_ID)
    assert spec.vector_entry_point == VECTOR_ENTRY_POINT
    envs = gym.make_vec(
        ENV_ID,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        route="thesis-1",
        efficiency_map="thesis-table9",
    )
    assert isinstance(envs.unwrapped, LiMETIMEVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (3, *envs.single_observation_space.shape)
    obs, _ = envs.reset(seed=0)
    obs, rewards, terminated, truncated, info = envs.step(np.ones((3, 1), np.float32))
    assert rewards.dtype == np.float64 and terminated.dtype == bool and truncated.dtype == bool
    assert info["v"] == pytest.approx(np.full(3, info["v"][0]))
    assert round(float(info["v"][0]), 2) == 22.69 and int(info["interval"][0]) == 1


def test_bad_input() -> None:
    envs = LiMETIMEVectorEnv(num_envs=2, route="thesis-1")
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 1), np.float32))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"environment 1"):
        envs.step(np.array([[0.1], [np.nan]], np.float32))
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ValueError, match="valid options"):
        envs.reset(options={"speeed": 3.0})
    with pytest.raises(ValueError, match="interval"):
        envs.reset(options={"interval": 99})
    with pytest.raises(NotImplementedError, match="route"):
        envs.reset(options={"route": "thesis-2"})
    thesis = Vehicle.preset("thesis")
    with pytest.raises(ValueError, match=r"Vehicle\.r1"):
        LiMETIMEVectorEnv(num_envs=2, vehicle=thesis.replace(r1=5.0))
    with pytest.raises(ValueError, match=r"Vehicle\.max_traction_power"):
        LiMETIMEVectorEnv(num_envs=2, vehicle=thesis.replace(max_traction_power=5e6))
    with pytest.raises(ValueError, match="must return a Route"):  # a sampler is covered
        LiMETIMEVectorEnv(num_envs=2, route=lambda rng: "thesis-1").reset(seed=0)
    with pytest.raises(ValueError, match="num_envs"):
        LiMETIMEVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="render"):
        LiMETIMEVectorEnv(num_envs=2, render_mode="rgb_array")


def test_out_of_range_actions_are_clipped() -> None:
    envs = LiMETIMEVectorEnv(num_envs=2, route="thesis-1")
    envs.reset(seed=0)
    _, _, _, _, info = envs.step(np.array([[5.0], [1.0]], np.float32))
    assert info["u_requested"][0] == info["u_requested"][1] == Vehicle.preset("thesis").u_max


def test_pickled_copy_continues_identically() -> None:
    import pickle

    envs = LiMETIMEVectorEnv(num_envs=4, route="thesis-1")
    envs.reset(seed=0)
    envs.step(np.ones((4, 1), np.float32))
    copy = pickle.loads(pickle.dumps(envs))
    actions = np.array([[0.3], [-0.2], [1.0], [0.0]], np.float32)
    a, b = envs.step(actions), copy.step(actions)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
