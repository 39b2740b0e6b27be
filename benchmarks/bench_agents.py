"""Agents benchmark: vectorised-env throughput and SB3 training speed on LiMETIME-v0.

    python benchmarks/bench_agents.py

Prints the same table every run: environment steps per second of DummyVecEnv against
SubprocVecEnv (the measurement behind ``agents.envs``'s default), then training steps per
second of each algorithm with its tuned hyperparameters (thesis route 1, Table 9 map, torch
with one thread), for a short fixed budget. Compare the rows of one run only: other
processes' load differs between runs.
"""

from __future__ import annotations

import tempfile
import time

import torch

from agents.envs import EnvConfig, measure_vec_envs
from agents.hyperparams import ALGOS
from agents.train import TrainArgs, train

TRAIN_STEPS = {
    "ppo": 20_000,
    "a2c": 20_000,
    "sac": 1_500,
    "td3": 1_500,
    "ddpg": 1_500,
    "tqc": 1_500,
}


def main() -> None:
    torch.set_num_threads(1)
    print("vec env    n_envs   env steps/s")
    for row in measure_vec_envs(EnvConfig(), (1, 4, 8), steps=4000):
        print(f"{row['vec_env']:<10} {row['n_envs']:>6} {row['steps_per_s']:>13}")
    print("\nalgo   steps   train steps/s")
    with tempfile.TemporaryDirectory() as tmp:
        for algo in sorted(ALGOS):
            args = TrainArgs(
                algo=algo,
                out=f"{tmp}/{algo}",
                timesteps=TRAIN_STEPS[algo],
                eval_freq=10**9,
                progress=False,
                expert_reference=False,
            )
            start = time.perf_counter()
            train(args)
            rate = TRAIN_STEPS[algo] / (time.perf_counter() - start)
            print(f"{algo:<6} {TRAIN_STEPS[algo]:>5} {rate:>15.0f}")


if __name__ == "__main__":
    main()
