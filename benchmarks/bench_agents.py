"""Agents benchmark: vectorised-env throughput and SB3 training speed on LiMETIME-v0.

    python benchmarks/bench_agents.py [--sections vec native algos] [--out FILE [--overwrite]]

Prints the same tables every run (thesis route 1, Table 9 map, torch with one thread):

* ``vec``: environment steps per second of DummyVecEnv against SubprocVecEnv (the
  measurement behind ``agents.envs``'s default);
* ``native``: DummyVecEnv over single envs against the native vector env
  (:class:`agents.vec_env.NativeVecEnv`) at 8, 64, 256 and 1024 envs: environment steps per
  second through the VecEnv that SB3 sees (monitor included, random actions), and PPO
  learning steps per second (``model.learn`` after one warm-up rollout, VecNormalize as in
  training); each the best of 3 rounds, the rows interleaved within a round. At each env
  count both kinds run the same PPO sizes (:func:`agents.vec_env.many_env_hyperparams`), so
  the columns differ only in the VecEnv.
  The ``today`` row is ``limetime train --algo ppo`` as it defaults (DummyVecEnv, the YAML's
  8 envs, ``n_steps`` 64, minibatch 256): the ``× today`` column is measured against it
  (target: ≥ 10× for the native rows). CartPole-v1 rows (DummyVecEnv, the same PPO sizes)
  are the reference for the cheapest environment;
* ``algos``: training steps per second of each algorithm with its tuned hyperparameters
  through ``agents.train.train`` (evaluations included), for a short fixed budget.

``--out FILE`` writes the printed text there too (refused if it exists, unless
``--overwrite``). The load average of the machine is printed with the tables: compare rows of
one run only, as other processes' load differs between runs.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import torch

from agents.envs import EnvConfig, make_vec, measure_vec_envs
from agents.hyperparams import ALGOS, algo_kwargs
from agents.train import TrainArgs, resolved_config, train, training_config
from agents.vec_env import make_native_vec
from limetime_env.cliutil import OneLineParser, add_overwrite, atomic_write_text, output_file

TRAIN_STEPS = {
    "ppo": 20_000,
    "a2c": 20_000,
    "sac": 1_500,
    "td3": 1_500,
    "ddpg": 1_500,
    "tqc": 1_500,
}

NATIVE_N_ENVS = (8, 64, 256, 1024)
"""Env counts of the ``native`` table."""

ENV_SECONDS = 1.5
"""Wall time of one environment-throughput measurement (windows of at least 5 vector steps)."""

LEARN_STEPS = 8_192
"""PPO learning steps of one timed window (rounded up to whole rollouts)."""

WINDOWS = 3
"""Rounds of timed windows; each row reports its best, so that other processes' load
disturbs the rows less."""

SECTIONS = ("vec", "native", "algos")


class EnvWindow:
    """Environment steps per second (summed over the ``n`` envs) of ``venv.step`` with
    pre-drawn random actions, one timed window per call."""

    def __init__(self, venv: Any, n: int) -> None:
        rng = np.random.default_rng(0)
        shape = venv.action_space.shape
        self.actions = (
            [rng.integers(0, 2, n) for _ in range(64)]
            if not shape
            else [rng.uniform(-0.2, 1.0, (n, *shape)).astype(np.float32) for _ in range(64)]
        )
        self.venv, self.n, self.steps = venv, n, 0
        venv.reset()

    def __call__(self, seconds: float) -> float:
        """Steps per second over about ``seconds`` (at least 5 vector steps)."""
        done = 0
        start = time.perf_counter()
        while done < 5 or time.perf_counter() - start < seconds:
            self.venv.step(self.actions[self.steps % 64])
            done += 1
            self.steps += 1
        return done * self.n / (time.perf_counter() - start)


class LearnWindow:
    """PPO learning steps per second of ``model``: one warm-up rollout and update at
    construction, then one timed window of whole rollouts and updates (at least
    :data:`LEARN_STEPS` steps) per call."""

    def __init__(self, model: Any) -> None:
        rollout = model.n_steps * model.n_envs
        model.learn(rollout)
        self.model, self.window = model, rollout * math.ceil(LEARN_STEPS / rollout)

    def __call__(self) -> float:
        start = time.perf_counter()
        self.model.learn(self.window, reset_num_timesteps=False)
        return self.window / (time.perf_counter() - start)


def _ppo(params: dict[str, Any], env: Any) -> Any:
    """The PPO of ``params`` on ``env`` (VecNormalize as ``limetime train`` adds it)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    if params.get("normalize"):
        env = VecNormalize(env, **params["normalize"])
    kwargs = algo_kwargs("ppo", params, n_actions=1)
    return PPO(params.get("policy", "MlpPolicy"), env, seed=0, verbose=0, **kwargs)


def native_rows() -> list[tuple[str, int, float, float, str]]:
    """Rows ``(vec env, n_envs, env steps/s, PPO steps/s, PPO sizes)`` of the ``native``
    table, the ``today`` row first: each the best of :data:`WINDOWS` rounds, the rows
    interleaved within each round so that other processes' load falls on all of them."""
    from stable_baselines3.common.env_util import make_vec_env

    specs: list[tuple[str, int, dict[str, Any], Callable[[], Any]]] = []
    today = TrainArgs(algo="ppo", out="-")
    p0 = resolved_config(today)
    config = training_config(today, p0)  # with the YAML's reward shaping, as in training
    specs.append(("today", p0["n_envs"], p0, partial(make_vec, config, p0["n_envs"], 0)))
    for n in NATIVE_N_ENVS:
        params = resolved_config(TrainArgs(algo="ppo", out="-", n_envs=n, vec_env="native"))
        cartpole = {**params, "normalize": None}  # CartPole's rewards need no scaling
        specs += [
            ("dummy", n, params, partial(make_vec, config, n, 0)),
            ("native", n, params, partial(make_native_vec, config, n, 0)),
            ("CartPole-v1", n, cartpole, partial(make_vec_env, "CartPole-v1", n)),
        ]
    envs = [EnvWindow(make(), n) for _, n, _, make in specs]
    learners = [LearnWindow(_ppo(params, make())) for _, _, params, make in specs]
    env_best = [0.0] * len(specs)
    learn_best = [0.0] * len(specs)
    for r in range(WINDOWS):
        for k, (label, n, _, _) in enumerate(specs):
            env_best[k] = max(env_best[k], envs[k](ENV_SECONDS / WINDOWS))
            learn_best[k] = max(learn_best[k], learners[k]())
            print(f"  round {r + 1}: {label} n_envs={n}: {learn_best[k]:,.0f} PPO steps/s")
    rows = []
    for k, (label, n, params, _) in enumerate(specs):
        envs[k].venv.close()
        learners[k].model.get_env().close()
        sizes = (
            f"n_steps {params['n_steps']}, batch {params['batch_size']}, "
            f"epochs {params['n_epochs']}"
        )
        rows.append((label, n, env_best[k], learn_best[k], sizes))
    return rows


def native_table() -> list[str]:
    """The ``native`` table as lines."""
    rows = native_rows()
    today = rows[0][3]
    lines = [
        f"{'vec env':<12} {'n_envs':>6} {'env steps/s':>12} {'PPO steps/s':>12} "
        f"{'x today':>8}  PPO sizes",
        "-" * 78,
    ]
    for label, n, env_rate, rate, sizes in rows:
        lines.append(
            f"{label:<12} {n:>6} {env_rate:>12,.0f} {rate:>12,.0f} {rate / today:>8.1f}  {sizes}"
        )
    return lines


def vec_table() -> list[str]:
    """The ``vec`` table (DummyVecEnv against SubprocVecEnv) as lines."""
    lines = ["vec env    n_envs   env steps/s"]
    for row in measure_vec_envs(EnvConfig(), (1, 4, 8), steps=4000):
        lines.append(f"{row['vec_env']:<10} {row['n_envs']:>6} {row['steps_per_s']:>13}")
    return lines


def algos_table() -> list[str]:
    """The ``algos`` table (each algorithm through ``train``) as lines."""
    lines = ["algo   steps   train steps/s"]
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
            lines.append(f"{algo:<6} {TRAIN_STEPS[algo]:>5} {rate:>15.0f}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """Print the tables of the chosen sections (and write them to ``--out``)."""
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS), help="tables to run"
    )
    parser.add_argument("--out", help="also write the tables to this text file")
    add_overwrite(parser, "the --out file")
    args = parser.parse_args(argv)
    if args.out:
        output_file(args.out, option="--out", overwrite=args.overwrite)
    torch.set_num_threads(1)
    tables = {"vec": vec_table, "native": native_table, "algos": algos_table}
    load = os.getloadavg()
    text: list[str] = []
    for name in SECTIONS:
        if name in args.sections:
            lines = tables[name]()
            print("\n".join(lines) + "\n", flush=True)
            text += [*lines, ""]
    after = os.getloadavg()
    typed = " ".join(["python benchmarks/bench_agents.py", *(argv or sys.argv[1:])])
    footer = (
        f"{typed}\nthesis route 1, Table 9 map, torch 1 thread, {os.cpu_count()} CPUs; load "
        f"average (1 min) {load[0]:.2f} before, {after[0]:.2f} after"
    )
    print(footer)
    if args.out:
        atomic_write_text(args.out, "\n".join([*text, footer]) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
