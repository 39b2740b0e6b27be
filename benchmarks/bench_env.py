"""Environment step throughput: LiMETIME-v0 against CartPole-v1, in the same process.

Run ``python benchmarks/bench_env.py [--steps N] [--rounds R]``. Every environment is built with
``gym.make`` (so with Gymnasium's default wrappers) and stepped with pre-drawn seeded actions,
resetting at the end of each episode (reset time included). The rounds are interleaved and
the best round of each row is reported, so that load from other processes on the machine
biases all rows alike. Target: LiMETIME-v0 on thesis route 1 with the Table 9 map
at ≥ 0.5 × CartPole-v1 steps/s.

Rows:

* ``CartPole-v1``: random actions (the baseline).
* ``LiMETIME-v0 random``: actions uniform in [−1, 1] (many episodes end early in a stall).
* ``LiMETIME-v0 driving``: actions uniform in [−0.2, 1], trips mostly driven to the end.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)

TARGET_RATIO = 0.5
"""LiMETIME-v0 must reach this fraction of CartPole-v1's steps per second."""


def steps_per_second(env: gym.Env, actions: list[Any]) -> tuple[float, float]:
    """Steps per second over ``actions`` (resets included) and the mean episode length."""
    env.reset(seed=0)
    episodes = 0
    step = env.step
    reset = env.reset
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = step(action)
        if terminated or truncated:
            reset()
            episodes += 1
    elapsed = time.perf_counter() - start
    return len(actions) / elapsed, len(actions) / max(episodes, 1)


def single_env_rows(steps: int) -> dict[str, tuple[Callable[[], gym.Env], list[Any]]]:
    """Name → (environment factory, pre-drawn actions)."""
    rng = np.random.default_rng(0)

    def limetime() -> gym.Env:
        return gym.make("LiMETIME-v0", route="thesis-1", efficiency_map="thesis-table9")

    return {
        "CartPole-v1": (
            lambda: gym.make("CartPole-v1"),
            [int(a) for a in rng.integers(0, 2, steps)],
        ),
        "LiMETIME-v0 random": (
            limetime,
            list(rng.uniform(-1.0, 1.0, (steps, 1)).astype(np.float32)),
        ),
        "LiMETIME-v0 driving": (
            limetime,
            list(rng.uniform(-0.2, 1.0, (steps, 1)).astype(np.float32)),
        ),
    }


# ------------------------------------------------------------------------- vector environment
VECTOR_NUM_ENVS = 1024
"""Trains stepped together by the native vector environment."""

VECTOR_TARGET = 1_000_000
"""Interval-steps per second the native vector environment must reach at N = 1024."""

VECTOR_WINDOW = 50
"""Vector steps per timed window (50 × 1024 interval-steps): the best of many short windows is
the speed of the code, little disturbed by other processes on the machine."""

VECTOR_WINDOWS = 8
"""Timed windows per round."""

POOL_SIZE = 256
"""Random routes in the pool of the ``random routes`` row (drawn once by the sampler)."""

SAMPLER_WINDOW = 10
"""Vector steps per timed window of the ``drawn at every reset`` row (one window per round)."""


JOURNEY = "ttobench:CH_StGallen_Wil_Journey_01"
"""The route of the ``journey`` row: 394 intervals, a stop at 15 km, three timing points."""


def driving_profiles(k: int, n: int, u_max: float, rng: np.random.Generator) -> np.ndarray:
    """K random trips of N intervals [N]: 4 intervals of 60–100 % traction, cruising at
    0–12 %, the last 3 braking at 10–35 % (no profile stalls on thesis route 1)."""
    forces = np.empty((k, n))
    forces[:, :4] = rng.uniform(0.6, 1.0, (k, 4))
    forces[:, 4 : n - 3] = rng.uniform(0.0, 0.12, (k, n - 7))
    forces[:, n - 3 :] = rng.uniform(-0.35, -0.1, (k, 3))
    return forces * u_max


def vector_env_rows(rounds: int, baseline: float) -> bool:
    """Rows of the native vector environment and of ``simulate_batch``; True if all pass.

    * ``LiMETIME-v0 vector N=1024``: ``gym.make_vec(..., vectorization_mode=
      "vector_entry_point")``, actions uniform in [−0.2, 1] (pre-drawn), autoreset included;
      interval-steps/s (trains × steps per second) in the best of ``rounds ×``
      :data:`VECTOR_WINDOWS` windows, target :data:`VECTOR_TARGET`.
    * ``vector N=1024, random routes``: the same on a route per train, a
      :class:`~limetime_env.envs.sampler.RoutePool` of :data:`POOL_SIZE` routes drawn once by
      ``RandomRouteSampler()`` (3–20 km, 500 m intervals), every autoreset drawing a pool
      route; target :data:`VECTOR_TARGET`.
    * ``vector N=1024, sampler every reset``: the sampler itself as the route, a new random
      route (and its minimum running time) at every autoreset, as the single env draws them;
      one window of :data:`SAMPLER_WINDOW` steps per round (no target: the draws, about 1 ms
      each plus the route's preparation, set the pace).
    * ``vector N=1024, journey``: the same on :data:`JOURNEY` (a stop with dwell and three
      passing windows, the journey observation entries; thesis vehicle and map), no target.
    * ``simulate_batch K=1024`` and ``simulate (scalar)``: exact replay of random force
      profiles (:func:`driving_profiles`) on the same route and map, intervals per second —
      the batched simulator against 64 calls of the scalar one (no target).

    Args:
        rounds: Rounds per row (best kept).
        baseline: CartPole-v1 steps/s, for the ratio column.
    """
    from limetime_env import EfficiencyMap, Route, Vehicle, simulate
    from limetime_env.batch import simulate_batch
    from limetime_env.envs.sampler import RandomRouteSampler, RoutePool

    n = VECTOR_NUM_ENVS
    rng = np.random.default_rng(1)
    envs = gym.make_vec(
        "LiMETIME-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        route="thesis-1",
        efficiency_map="thesis-table9",
    )
    actions = rng.uniform(-0.2, 1.0, (VECTOR_WINDOW, n, 1)).astype(np.float32)
    route = Route.preset("thesis-1")
    vehicle = Vehicle.preset("thesis")
    emap = EfficiencyMap.preset("thesis-table9")
    forces = driving_profiles(n, route.n, vehicle.u_max, rng)
    sampler = RandomRouteSampler()
    kwargs: dict[str, Any] = {
        "vectorization_mode": "vector_entry_point",
        "efficiency_map": "thesis-table9",
    }
    pool = RoutePool.draw(sampler, POOL_SIZE, seed=0, vehicle=vehicle)
    pooled = gym.make_vec("LiMETIME-v0", num_envs=n, route=pool, **kwargs)
    drawn = gym.make_vec("LiMETIME-v0", num_envs=n, route=sampler, **kwargs)
    journey = gym.make_vec("LiMETIME-v0", num_envs=n, route=JOURNEY, **kwargs)
    best = dict.fromkeys(("vector", "pool", "sampler", "journey", "batch", "scalar"), 0.0)
    episodes = dict.fromkeys(("vector", "pool", "sampler", "journey"), 0)
    steps = dict.fromkeys(episodes, 0)
    vectors = {"vector": envs, "pool": pooled, "sampler": drawn, "journey": journey}
    for env in vectors.values():
        env.reset(seed=0)
        for a in actions[:SAMPLER_WINDOW] if env is drawn else actions:  # warm up; episodes
            env.step(a)  # drift apart through the autoresets
    for _ in range(rounds):
        for name, env in vectors.items():
            windows = 1 if name == "sampler" else VECTOR_WINDOWS
            window = actions[:SAMPLER_WINDOW] if name == "sampler" else actions
            for _ in range(windows):
                start = time.perf_counter()
                for a in window:
                    _, _, terminated, truncated, _ = env.step(a)
                    episodes[name] += int(terminated.sum() + truncated.sum())
                best[name] = max(best[name], window.size / (time.perf_counter() - start))
                steps[name] += window.size
        start = time.perf_counter()
        simulate_batch(forces, route, vehicle, emap)
        best["batch"] = max(best["batch"], forces.size / (time.perf_counter() - start))
        start = time.perf_counter()
        for profile in forces[:64]:
            simulate(profile, route, vehicle, emap)
        best["scalar"] = max(best["scalar"], 64 * route.n / (time.perf_counter() - start))
    for env in vectors.values():
        env.close()
    passed = best["vector"] >= VECTOR_TARGET and best["pool"] >= VECTOR_TARGET
    length = {k: f"{steps[k] / max(episodes[k], 1):.1f}" for k in steps}

    def verdict(rate: float) -> str:
        return "PASS" if rate >= VECTOR_TARGET else "FAIL"

    rows = (
        (f"LiMETIME-v0 vector N={n}", best["vector"], length["vector"], verdict(best["vector"])),
        (f"vector N={n}, random routes", best["pool"], length["pool"], verdict(best["pool"])),
        (f"vector N={n}, sampler every reset", best["sampler"], length["sampler"], ""),
        (f"vector N={n}, journey", best["journey"], length["journey"], ""),
        (f"simulate_batch K={n}", best["batch"], "", ""),
        ("simulate (scalar)", best["scalar"], "", ""),
    )
    print("-" * 78)
    for name, rate, ep, mark in rows:
        print(f"{name:<34} {rate:>10,.0f} {ep:>10} {rate / baseline:>10.2f}  {mark}")
    print(
        f"vector rows: interval-steps/s over {n} trains, best of {rounds * VECTOR_WINDOWS} "
        f"windows of {VECTOR_WINDOW} steps (sampler row: {rounds} of {SAMPLER_WINDOW}), target "
        f">= {VECTOR_TARGET:,}/s; random routes: a pool of {POOL_SIZE} drawn by "
        f"RandomRouteSampler(); journey: {JOURNEY}; simulate rows: intervals/s, best of {rounds}"
    )
    return passed


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table; exit status 1 if a LiMETIME row misses the target."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000, help="steps per round and row")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (best kept)")
    args = parser.parse_args(argv)
    rows = single_env_rows(args.steps)
    envs = {name: make() for name, (make, _) in rows.items()}
    best = dict.fromkeys(rows, 0.0)
    lengths = dict.fromkeys(rows, 0.0)
    for _ in range(args.rounds):
        for name, (_, actions) in rows.items():
            rate, length = steps_per_second(envs[name], actions)
            if rate > best[name]:
                best[name], lengths[name] = rate, length
    baseline = best["CartPole-v1"]
    print(f"{'environment':<34} {'steps/s':>10} {'ep. length':>10} {'× CartPole':>10}  target")
    print("-" * 78)
    ok = True
    for name, rate in best.items():
        ratio = rate / baseline
        verdict = "" if name == "CartPole-v1" else ("PASS" if ratio >= TARGET_RATIO else "FAIL")
        ok &= verdict != "FAIL"
        print(f"{name:<34} {rate:>10,.0f} {lengths[name]:>10.1f} {ratio:>10.2f}  {verdict}")
    # ---------------------------------------------------------------- vector environment rows
    ok &= vector_env_rows(args.rounds, baseline)
    # -----------------------------------------------------------------------------------------
    print("-" * 78)
    print(
        f"gym.make, thesis route 1, Table 9 map; best of {args.rounds} interleaved rounds of "
        f"{args.steps:,} steps; target LiMETIME >= {TARGET_RATIO} x CartPole-v1"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
