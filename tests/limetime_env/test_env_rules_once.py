"""The MDP is stated once: both environments call the rules of ``limetime_env.envs.rules``,
whose float and array forms agree, so N single envs and the vector env step alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from limetime_env import Vehicle
from limetime_env.envs import LiMETIMEEnv, costs, rules
from limetime_env.envs.course import prepare_course
from limetime_env.envs.vector import LiMETIMEVectorEnv

RTOL = 1e-12
"""Relative agreement of the vector env with the single env (a few ulps: numpy's and libm's
expm1/log1p may round differently)."""

THESIS = Vehicle.preset("thesis")


def _close(got: float, want: float | None, where: str) -> None:
    if want is None:
        assert math.isnan(got), f"{where}: {got} where the single env has None"
        return
    assert math.isclose(got, want, rel_tol=RTOL), f"{where}: {got} != {want}"


def _compare_info(vec: dict, j: int, single: dict, where: str) -> None:
    for key, want in single.items():
        if key in ("rewards", "costs"):
            assert tuple(want) == costs.REWARD_TERMS, where
            assert vec[f"_{key}"][j], where
            for term, value in want.items():
                assert vec[key][f"_{term}"][j], f"{where}: mask of {key}/{term}"
                _close(float(vec[key][term][j]), value, f"{where}: {key}/{term}")
            continue
        assert vec[f"_{key}"][j], f"{where}: mask of {key}"
        got = vec[key][j]
        if key == "route":
            assert got == want, where
        elif key in ("intervention_kind", "stalled", "arrived"):
            assert got == want, f"{where}: {key} {got!r} != {want!r}"
        elif key in ("torque", "rpm"):
            for g, w in zip(got, want, strict=True):
                _close(float(g), w, f"{where}: {key}")
        else:
            _close(float(got), want, f"{where}: {key}")


@pytest.mark.parametrize("route", [f"thesis-{k}" for k in range(1, 7)])
def test_vector_env_equals_single_envs_on_the_thesis_routes(route: str) -> None:
    n, steps = 4, 60
    rng = np.random.default_rng(sum(map(ord, route)))
    vec = LiMETIMEVectorEnv(num_envs=n, route=route)
    singles = [LiMETIMEEnv(route=route) for _ in range(n)]
    obs_v, info_v = vec.reset(seed=0)
    done = [False] * n
    for j, env in enumerate(singles):
        obs, info = env.reset(seed=0)
        assert tuple(info) == costs.RESET_INFO
        np.testing.assert_array_equal(obs_v[j], obs)
        _compare_info(info_v, j, info, f"{route} reset, train {j}")
    kinds: set[str] = set()
    ends: set[str] = set()
    for k in range(steps):
        # Random trips: start under traction, then cruise, coast and brake at random; full
        # traction (speed limits, the final stop) and full braking (stalls) now and then.
        actions = rng.uniform(-0.15, 0.25, (n, 1)).astype(np.float32)
        actions[info_v["interval"] < 2] = rng.uniform(0.3, 1.0)
        actions[rng.random(n) < 0.15] = 1.0
        actions[rng.random(n) < 0.03] = -1.0
        actions[(info_v["interval"] == 0) & (rng.random(n) < 0.1)] = -0.5  # a stall at once
        obs_v, reward_v, term_v, trunc_v, info_v = vec.step(actions)
        for j, env in enumerate(singles):
            where = f"{route} step {k}, train {j}"
            if done[j]:  # NEXT_STEP autoreset: the vector env resets this train now
                obs, info = env.reset()
                reward, terminated = 0.0, False
                assert not info_v["_dt"][j], where
            else:
                obs, reward, terminated, truncated, info = env.step(actions[j])
                assert not truncated
                kinds.add(info["intervention_kind"])
            np.testing.assert_array_equal(obs_v[j], obs, err_msg=where)
            _close(float(reward_v[j]), reward, f"{where}: reward")
            assert bool(term_v[j]) == terminated and not trunc_v[j], where
            _compare_info(info_v, j, info, where)
            if terminated:
                ends.add("arrived" if info["arrived"] else "stalled")
            done[j] = terminated
    assert ends == {"arrived", "stalled"} and len(kinds) >= 2  # and some intervention


def test_step_info_keys_are_the_rules_keys() -> None:
    env = LiMETIMEEnv(route="thesis-1")
    env.reset()
    *_, info = env.step(np.array([0.5], np.float32))
    assert set(info) == {*costs.SHARED_INFO, *costs.STEP_INFO, "rewards", "costs"}
    assert len(info) == len(costs.SHARED_INFO) + len(costs.STEP_INFO) + 2


# ---------------------------------------------------------------------------- float = array
@pytest.fixture(scope="module")
def course():
    """Thesis route 2 without a map, three intervals of lookahead."""
    return prepare_course("thesis-2", THESIS, None, 3, None)


def _trains(course, seed: int, n: int = 400):
    rng = np.random.default_rng(seed)
    i = rng.integers(0, course.n, n).astype(np.intp)
    i[: n // 4] = course.last  # the final stop
    limits = np.array(course.limits)[i]
    v0 = rng.uniform(0.0, 1.05, n) * limits
    v0[rng.random(n) < 0.1] = 0.0
    a = rng.uniform(-1.0, 1.0, n)
    a[rng.random(n) < 0.3] = 1.0
    return i, v0, 0.5 * v0 * v0, a


@pytest.mark.parametrize("seed", [0, 1])
def test_each_rule_gives_the_same_numbers_for_floats_and_arrays(course, seed: int) -> None:
    """``protect``, ``terminate``, ``costs``, ``weigh``, ``efficiency`` and the envelope:
    the array form equals the float form train by train (bit for bit: the same operations)."""
    env = rules.ForceEnvelope.of(THESIS)
    i, v0, E0, a = _trains(course, seed)
    u_req = rules.action_to_force(a, v0, env)
    u, protected = rules.protect(course, i, E0, u_req, v0, env)
    assert {rules.KEEP, rules.SPEED_LIMIT, rules.FINAL_STOP} <= set(protected.tolist())
    rng = np.random.default_rng(seed + 10)
    n = len(i)
    # Stand-ins for a step's outcome (the rules only combine them).
    stalled = rng.random(n) < 0.2
    dist = np.where(stalled, rng.uniform(0.0, 1.0, n), 1.0) * np.array(course.lengths)[i]
    dist[:5] = np.array(course.lengths)[i[:5]] - 0.004  # halted within 1 cm of the stop
    E1 = np.where(stalled, 0.0, rng.uniform(0.0, 1500.0, n))
    v1 = np.sqrt(2.0 * E1)
    t1 = rng.uniform(0.0, 1.5 * course.trip_time, n)
    s1 = np.array(course.positions)[i] + dist
    battery = rng.normal(0.0, 2e6, n)
    wheel = battery * rng.uniform(0.5, 1.2, n)
    wheel[:3] = 0.0
    u_prev = rng.uniform(-3e5, 4e5, n)
    u_prev[rng.random(n) < 0.1] = np.nan  # no previous force
    code = protected.copy()
    code[rng.random(n) < 0.1] = rules.FULL_BRAKING  # overspeed and overrun terms
    terminated, stalled_a, arrived = rules.terminate(course, i, stalled, dist)
    cost = costs.costs(
        course, i, u, u_req, code, u_prev, 500.0, battery, dist, E1, v1, t1, s1,
        stalled_a, terminated,
    )  # fmt: skip
    weights = tuple(float(w) for w in rng.uniform(0.1, 10.0, len(costs.REWARD_TERMS)))
    rewards, reward = costs.weigh(cost, weights)
    eff = costs.efficiency(wheel, battery)
    for j in range(n):
        ij = int(i[j])
        assert rules.action_to_force(float(a[j]), float(v0[j]), env) == u_req[j]
        assert rules.protect(course, ij, float(E0[j]), float(u_req[j]), float(v0[j]), env) == (
            u[j],
            protected[j],
        )
        ends = rules.terminate(course, ij, bool(stalled[j]), float(dist[j]))
        assert ends == (terminated[j], stalled_a[j], arrived[j])
        prev = None if math.isnan(u_prev[j]) else float(u_prev[j])
        one = costs.costs(
            course, ij, float(u[j]), float(u_req[j]), int(code[j]), prev, 500.0,
            float(battery[j]), float(dist[j]), float(E1[j]), float(v1[j]), float(t1[j]),
            float(s1[j]), ends[1], ends[0],
        )  # fmt: skip
        assert one == {k: cost[k][j] for k in costs.REWARD_TERMS}
        r_one, total = costs.weigh(one, weights)
        assert r_one == {k: rewards[k][j] for k in costs.REWARD_TERMS}
        assert total == reward[j]
        e = costs.efficiency(float(wheel[j]), float(battery[j]))
        assert (e is None and math.isnan(eff[j])) or e == eff[j]
    assert cost["stall"].any() and cost["lateness"].any() and cost["overspeed"].any()
    assert terminated[:5].all() and not stalled_a[:5].any()


def test_envelope_with_power_limits_takes_floats_and_arrays() -> None:
    env = rules.ForceEnvelope(4e5, 2e6, 2e5, 1e6, 1e5)
    v = np.array([0.0, 1.0, 5.0, 30.0])
    a = np.array([1.0, -0.5, 0.3, -1.0])
    u = rules.action_to_force(a, v, env)
    assert u.tolist() == [
        rules.action_to_force(float(x), float(s), env) for x, s in zip(a, v, strict=True)
    ]
    assert env.traction(v).tolist() == [env.traction(float(s)) for s in v]
    assert env.braking(v).tolist() == [env.braking(float(s)) for s in v]
    fractions = rules.force_fraction(np.array([5e5, 1e5, -1.5e5, -4e5]), env)
    assert fractions.tolist() == [1.0, 0.25, -0.5, -1.0]


def test_the_journey_and_acceleration_rules_give_the_same_numbers_for_floats_and_arrays() -> None:
    """Acceleration limits in ``protect``, ``stop_outcome``, ``departure``, ``window_cost``
    and the missed-stop terms of ``terminate`` and ``costs``: array form = float form."""
    import dataclasses

    from limetime_env.route import Route, Segment, Stop, TimingPoint

    vehicle = dataclasses.replace(
        THESIS, name="thesis-limited", max_acceleration=0.5, max_deceleration=0.4
    )
    route = Route(
        "toy-journey",
        tuple(Segment(500.0, 0.01 * (k % 3 - 1), 25.0) for k in range(8)),
        trip_time=600.0,
        stops=(Stop(2000.0, min_dwell=30.0, arrival_latest=200.0, departure_earliest=150.0),),
        timing_points=(TimingPoint(3000.0, earliest=250.0, latest=260.0),),
    )
    course = prepare_course(route, vehicle, None, 3, None, acceleration_limits=True)
    assert course.acceleration_limits == (0.5, 0.4)
    env = rules.ForceEnvelope.of(vehicle)
    i, v0, E0, a = _trains(course, 3)
    u_req = rules.action_to_force(a, v0, env)
    u, code = rules.protect(course, i, E0, u_req, v0, env)
    assert {rules.ACCELERATION_LIMIT, rules.FINAL_STOP, rules.KEEP} <= set(code.tolist())
    lo, hi = rules.acceleration_force_range(course, i, v0, env)
    n = len(i)
    rng = np.random.default_rng(4)
    stalled = rng.random(n) < 0.2
    dist = np.where(stalled, rng.uniform(0.99, 1.0, n), 1.0) * np.array(course.lengths)[i]
    E1 = np.where(stalled, 0.0, rng.choice([0.0, 1e-4, 0.5, 50.0], n))
    v1 = np.sqrt(2.0 * E1)
    t1 = rng.uniform(0.0, 400.0, n)
    s1 = np.array(course.positions)[i] + dist
    stop = np.array(course.stop_at)[i] >= 0
    rested, missed = rules.stop_outcome(course, i, stalled, dist, E1, u, v1)
    missed = missed & stop
    leave = np.where(stop, rules.departure(course, i, t1), t1)
    window = costs.window_cost(course, i, t1, leave)
    terminated, stalled_a, arrived = rules.terminate(course, i, stalled, dist, missed)
    cost = costs.costs(
        course, i, u, u_req, code, np.full(n, np.nan), 0.0, np.zeros(n), dist, E1, v1, t1, s1,
        stalled_a, terminated, window, missed,
    )  # fmt: skip
    for j in range(n):
        ij, f = int(i[j]), float
        assert rules.protect(course, ij, f(E0[j]), f(u_req[j]), f(v0[j]), env) == (u[j], code[j])
        assert rules.acceleration_force_range(course, ij, f(v0[j]), env) == (lo[j], hi[j])
        if stop[j]:
            one = rules.stop_outcome(
                course, ij, bool(stalled[j]), f(dist[j]), f(E1[j]), f(u[j]), f(v1[j])
            )
            assert one == (rested[j], missed[j])
            assert rules.departure(course, ij, f(t1[j])) == leave[j]
        assert costs.window_cost(course, ij, f(t1[j]), f(leave[j])) == window[j]
        ends = rules.terminate(course, ij, bool(stalled[j]), f(dist[j]), bool(missed[j]))
        assert ends == (terminated[j], stalled_a[j], arrived[j])
        one_cost = costs.costs(
            course, ij, f(u[j]), f(u_req[j]), int(code[j]), None, 0.0, 0.0, f(dist[j]),
            f(E1[j]), f(v1[j]), f(t1[j]), f(s1[j]), ends[1], ends[0], f(window[j]),
            bool(missed[j]),
        )  # fmt: skip
        assert one_cost == {k: cost[k][j] for k in costs.REWARD_TERMS}
    assert rested.any() and missed.any() and window.any() and cost["missed_stop"].any()
