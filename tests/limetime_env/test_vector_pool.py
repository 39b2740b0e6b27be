"""A route per train in the native vector environment: a route pool or a sampler, padded to the
longest route, each autoreset drawing a new route, equal to single LiMETIME-v0 environments
step by step."""

from __future__ import annotations

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from limetime_env import Route
from limetime_env.envs.course import prepare_course
from limetime_env.envs.registration import ENV_ID
from limetime_env.envs.sampler import RandomRouteSampler, RoutePool
from limetime_env.envs.vector import CourseStack, LiMETIMEVectorEnv
from limetime_env.vehicle import Vehicle

TOL = 1e-9
"""Absolute and relative tolerance on every float (observations included)."""

THESIS_POOL = [f"thesis-{k}" for k in range(1, 7)] + ["ttobench:CH_StGallen_Wil"]
"""Thesis routes 1–6 (17–21 intervals) and a 391-interval TTOBench line, one pool."""

SHORT = RandomRouteSampler(length_range=(2_000.0, 6_000.0))
"""Random routes of 4–12 intervals (cheap to draw, many episodes per test)."""


class Pick:
    """A plain sampler callable (neither a pool nor a RandomRouteSampler): routes of growing
    length, so that the stack's stride grows during an episode of the others."""

    def __init__(self) -> None:
        self.routes = (Route.preset("thesis-1"), Route.preset("thesis-3").split(300.0))

    def __call__(self, np_random: np.random.Generator) -> Route:
        return self.routes[int(np_random.random() < 0.3)]


def single_envs(n: int, **kwargs) -> SyncVectorEnv:
    return SyncVectorEnv(
        [lambda: gym.make(ENV_ID, **kwargs) for _ in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )


def as_float(values: np.ndarray) -> np.ndarray:
    if values.dtype == object:
        return np.array([math.nan if x is None else x for x in values], dtype=float)
    return values.astype(float)


def assert_info_equal(got: dict, ref: dict, where: str) -> None:
    """Every key of the reference info, with its mask, equal to TOL where reported."""
    for key, value in ref.items():
        if key.startswith("_"):
            continue
        mask = ref[f"_{key}"]
        np.testing.assert_array_equal(got[f"_{key}"], mask, err_msg=f"{where}: mask of {key}")
        if not mask.any():
            continue
        if isinstance(value, dict):
            assert_info_equal(got[key], value, f"{where}: {key}")
            continue
        mine, theirs = got[key][mask], value[mask]
        if key in ("torque", "rpm"):
            theirs = np.array([list(x) for x in theirs], dtype=float)
        if key == "route":
            assert all(a == b for a, b in zip(mine, theirs, strict=True)), f"{where}: route"
        elif key == "intervention_kind" or theirs.dtype == bool or mine.dtype == bool:
            np.testing.assert_array_equal(mine, theirs, err_msg=f"{where}: {key}")
        else:
            np.testing.assert_allclose(
                np.asarray(mine, dtype=float), as_float(theirs), rtol=TOL, atol=TOL,
                equal_nan=True, err_msg=f"{where}: {key}",
            )  # fmt: skip


def run_both(n: int, steps: int, seed: int, low: float = -0.3, **kwargs) -> dict:
    """Step the vector env and SyncVectorEnv alike; compare everything; count what happened."""
    rng = np.random.default_rng(seed)
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    ref = single_envs(n, **kwargs)
    obs_v, info_v = vec.reset(seed=seed)
    obs_r, info_r = ref.reset(seed=seed)
    np.testing.assert_allclose(obs_v, obs_r, rtol=TOL, atol=TOL)
    assert_info_equal(info_v, info_r, "reset")
    seen = {"ended": 0, "routes": set(), "stalled": 0}
    for route in info_v["route"]:
        seen["routes"].add((route.name, route.length, route.trip_time))
    for k in range(steps):
        actions = rng.uniform(low, 1.0, (n, 1)).astype(np.float32)
        actions[rng.random(n) < 0.2] = 1.0
        out_v, out_r = vec.step(actions), ref.step(actions)
        where = f"seed {seed}, step {k}"
        np.testing.assert_allclose(out_v[0], out_r[0], rtol=TOL, atol=TOL, err_msg=where)
        np.testing.assert_allclose(out_v[1], out_r[1], rtol=TOL, atol=TOL, err_msg=where)
        np.testing.assert_array_equal(out_v[2], out_r[2], err_msg=f"{where}: terminations")
        np.testing.assert_array_equal(out_v[3], out_r[3], err_msg=f"{where}: truncations")
        assert_info_equal(out_v[4], out_r[4], where)
        assert vec.observation_space.contains(out_v[0]), where
        info = out_v[4]
        seen["ended"] += int(out_v[2].sum() + out_v[3].sum())
        seen["stalled"] += int(info["stalled"][info["_stalled"]].sum())
        if "route" in info:  # trains reset in this step
            seen["routes"] |= {
                (r.name, r.length, r.trip_time) for r in info["route"][info["_route"]]
            }
    seen["env"] = vec.unwrapped
    vec.close()
    ref.close()
    return seen


@pytest.mark.parametrize("seed", [0, 1])
def test_random_routes_equal_single_envs(seed: int) -> None:
    """A new random route for every train at every autoreset, as each single env draws it."""
    seen = run_both(6, 60, seed, route=SHORT, low=-0.6)
    assert seen["ended"] >= 20 and len(seen["routes"]) >= 20 and seen["stalled"] > 0


def test_thesis_and_ttobench_pool_equals_single_envs() -> None:
    seen = run_both(6, 80, 3, route=RoutePool(THESIS_POOL), efficiency_map="thesis-table9")
    assert seen["ended"] >= 6
    assert {"thesis-1", "thesis-2", "ttobench:CH_StGallen_Wil"} <= {r[0] for r in seen["routes"]}
    assert seen["env"]._trains.stack.stride == 392  # padded to the longest route


def test_pool_without_map_split_intervals_and_a_seeded_pool() -> None:
    names = ["thesis-2", "thesis-5", "ttobench:00_var_gradient_plus_5"]
    vec = LiMETIMEVectorEnv(4, route=RoutePool(names, seed=4), max_interval_length=500.0)
    ref = single_envs(4, route=RoutePool(names, seed=4), max_interval_length=500.0)
    _, info_v = vec.reset(seed=0)
    _, info_r = ref.reset(seed=0)  # the pool's own seed: the same routes, whatever the seed
    assert_info_equal(info_v, info_r, "reset")
    seen = run_both(
        4, 40, 5, route=RoutePool(names), efficiency_map=None, max_interval_length=500.0
    )
    assert "ttobench:00_var_gradient_plus_5" in {r[0] for r in seen["routes"]}
    assert seen["env"]._trains.stack.stride == 99  # 48.5 km in intervals of at most 500 m


def test_plain_sampler_with_a_growing_stride() -> None:
    seen = run_both(5, 60, 6, route=Pick(), low=0.0, max_episode_steps=25)
    stack = seen["env"]._trains.stack
    assert seen["ended"] >= 5 and len(seen["routes"]) == 2 and stack.stride > 22


def test_seeded_sampler_draws_in_train_order() -> None:
    """A sampler with its own seed (one generator for all trains, as the single envs share
    the object) is drawn in train order, as SyncVectorEnv resets its environments."""
    sampler = RandomRouteSampler(length_range=(2_000.0, 4_000.0), seed=9)
    twin = RandomRouteSampler(length_range=(2_000.0, 4_000.0), seed=9)
    vec = LiMETIMEVectorEnv(3, route=sampler)
    ref = single_envs(3, route=twin)
    _, info_v = vec.reset(seed=0)
    _, info_r = ref.reset(seed=0)
    assert_info_equal(info_v, info_r, "reset")
    for k in range(30):
        actions = np.full((3, 1), 0.6 if k % 7 else -1.0, np.float32)
        out_v, out_r = vec.step(actions), ref.step(actions)
        assert_info_equal(out_v[4], out_r[4], f"step {k}")


def test_a_pool_of_one_route_is_the_fixed_route_bit_for_bit() -> None:
    rng = np.random.default_rng(8)
    fixed = LiMETIMEVectorEnv(5, route="thesis-4")
    pooled = LiMETIMEVectorEnv(5, route=RoutePool(["thesis-4"]))
    a, b = fixed.reset(seed=2), pooled.reset(seed=2)
    np.testing.assert_array_equal(a[0], b[0])
    for _ in range(50):
        actions = rng.uniform(-1.0, 1.0, (5, 1)).astype(np.float32)
        a, b = fixed.step(actions), pooled.step(actions)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        for key in ("E", "t", "battery_energy", "interval", "position", "lateness"):
            np.testing.assert_array_equal(a[4][key], b[4][key], err_msg=key)


def test_reset_options_route_option_and_reset_mask_with_seeds() -> None:
    n = 4
    pool = RoutePool(["thesis-1", "thesis-6"])
    vec = LiMETIMEVectorEnv(n, route=pool)
    ref = single_envs(n, route=pool)
    opts = {"interval": np.array([0, 2, 5, 1]), "speed": np.array([0.0, 10.0, 20.0, 5.0])}
    obs_v, info_v = vec.reset(seed=[3, 4, 5, 6], options=opts)
    for j in range(n):  # per-train options: each single env reset on its own
        o, inf = ref.envs[j].reset(
            seed=3 + j, options={"interval": int(opts["interval"][j]), "speed": opts["speed"][j]}
        )
        np.testing.assert_allclose(obs_v[j], o, rtol=TOL, atol=TOL)
        assert info_v["route"][j] == inf["route"] and info_v["position"][j] == inf["position"]
    for sampler_env in (vec, LiMETIMEVectorEnv(n, route=SHORT)):
        sampler_env.reset(seed=1)
        obs, info = sampler_env.reset(options={"route": "thesis-3", "reset_mask": np.array(
            [True, False, True, False])})  # fmt: skip
        single = gym.make(ENV_ID, route="thesis-3")
        o, _ = single.reset()
        np.testing.assert_allclose(obs[[0, 2]], [o, o], rtol=TOL, atol=TOL)
        assert [r.name for r in info["route"][info["_route"]]] == ["thesis-3", "thesis-3"]
        _, _, _, _, step = sampler_env.step(np.full((n, 1), 0.5, np.float32))
        _, _, _, _, one = single.step(np.array([0.5], np.float32))
        assert step["E"][0] == pytest.approx(one["E"], rel=TOL)
    # A partial reset with an int seed reseeds the trains reset as SyncVectorEnv does.
    vec = LiMETIMEVectorEnv(n, route=SHORT)
    ref = single_envs(n, route=SHORT)
    vec.reset(seed=0)
    ref.reset(seed=0)
    mask = np.array([False, True, True, False])
    obs_v, info_v = vec.reset(seed=11, options={"reset_mask": mask.copy()})
    obs_r, info_r = ref.reset(seed=11, options={"reset_mask": mask.copy()})
    np.testing.assert_allclose(obs_v, obs_r, rtol=TOL, atol=TOL)
    assert_info_equal(info_v, info_r, "partial reset")


def test_bad_options_name_the_train_and_its_route() -> None:
    vec = LiMETIMEVectorEnv(2, route=RoutePool(["thesis-1", "thesis-2"]))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"'interval' must be in \[0, \d+\], got 40"):
        vec.reset(options={"interval": 40})
    with pytest.raises(RuntimeError, match="reset"):  # a failed reset must be redone
        vec.step(np.zeros((2, 1), np.float32))
    with pytest.raises(ValueError, match=r"start speed 99\.0 m/s of train 0 .*route 'thesis-"):
        vec.reset(options={"speed": 99.0})
    with pytest.raises(ValueError, match="non-empty list of routes"):
        RoutePool([])
    with pytest.raises(ValueError, match="Vehicle.r1"):
        LiMETIMEVectorEnv(2, route=SHORT, vehicle="gpops-virm6")


def test_course_stack_pads_and_grows() -> None:
    thesis = Vehicle.preset("thesis")
    short, long = (
        prepare_course(name, thesis, None, 2, length)
        for name, length in (("thesis-1", None), ("thesis-1", 250.0))
    )
    stack = CourseStack([short, short])
    assert stack.stride == short.n + 1
    stack.put(1, long)
    assert stack.stride >= long.n + 1
    for slot, course in ((0, short), (1, long)):
        lo = slot * stack.stride
        np.testing.assert_array_equal(stack.arrays.c0[lo : lo + course.n], course.arrays.c0)
        np.testing.assert_array_equal(
            stack.arrays.table[lo : lo + course.n + 1], course.arrays.table
        )
    stack.put(2, short)  # a new slot
    assert len(stack.courses) == 3 and stack.n.tolist() == [short.n, long.n, short.n]


def test_pickled_copy_draws_the_same_routes() -> None:
    vec = LiMETIMEVectorEnv(3, route=SHORT)
    vec.reset(seed=4)
    copy = pickle.loads(pickle.dumps(vec))
    for _ in range(20):
        actions = np.full((3, 1), 0.7, np.float32)
        a, b = vec.step(actions), copy.step(actions)
        np.testing.assert_array_equal(a[0], b[0])
        assert [r.name for r in vec.routes] == [r.name for r in copy.routes]
