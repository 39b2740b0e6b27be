"""``limetime tune``: hyperparameter search on Optuna, the RL Zoo way, shared through a database.

::

    limetime tune --algo ppo --route random --trials 20 --storage sqlite:///study.db \\
        --timesteps 200000 --out ppo-best.yml

Each trial draws hyperparameters from the algorithm's search space (:data:`SEARCH_SPACES`:
``n_steps``, ``batch_size``, ``gamma``, learning rate and schedule, network, …, as
``--hyperparams`` overrides of the ``LiMETIME-v0`` block of ``agents/hyperparams/<algo>.yml``,
so every key passes :func:`agents.hyperparams.check_hyperparams`), trains with
:func:`agents.train.train` into its own run folder ``<runs>/trial-<number>`` (a full
run folder: ``limetime evaluate --model`` and ``limetime train --from-run`` take it) and is
scored on **validation routes** against the exact expert (:func:`trip_score`; lower is better).
Every evaluation is reported to Optuna (``trial.report``) and the pruner (median by default)
stops trials that trail the others at the same evaluation.

Validation routes: for ``--route random`` (the random-route mixture, :mod:`agents.envs`),
``--val-routes`` of the project's validation routes (:func:`validation_routes`: the mixture
drawn from ``random.validation_seed`` of ``agents/experiments/headline.yml``), neither its
held-out routes nor a thesis route. For a fixed route the route
itself (a single-route driver is only meant for its route; ``docs/tune.md`` says what that
means for the result); ``--eval-route`` (repeatable) names other routes instead.

Every trial trains as ``limetime train`` would with the same options: ``--vec-env`` (``native``:
the native vector environment, ``--n-envs`` default 256, refused before the study opens for
what it does not cover, :mod:`agents.vec_env`) and the supervision options of its evaluations
(``--no-stop-guard``, ``--approach-brake``, …: :func:`agents.cli.supervision_options`). Both
belong to the study's settings when they differ from the defaults.

The study lives in an RDB storage (``--storage``, any SQLAlchemy URL): rerunning the command
adds ``--trials`` more trials to the same study, and any number of machines may run it on one
shared database at the same time. The best complete trial is written (``--out``) as a
``LiMETIME-v0:`` block for ``agents/hyperparams/<algo>.yml`` (or, ``--format rlzoo``, in RL
Zoo's own conventions, :func:`rlzoo_block`) and printed.

Registering imports nothing heavy: Optuna, torch and Stable-Baselines3 load inside the command.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from limetime_env.cliutil import (
    UsageError,
    add_overwrite,
    atomic_write_text,
    nonnegative_int,
    output_file,
    positive_int,
    show,
)

# ----------------------------------------------------------------------------- the score
FAILED_TRIP_PCT = 1000.0
"""Score of a failed trip (stalled, not arrived, overran the stop, over a limit) [%]: ten
times the expert's objective, the most a late trip can score."""

LATE_TRIP_PCT = 100.0
"""Added to a late trip's gap [%] (``max(gap, 0)``): a late trip is worse than any on-time trip
of gap below this, and arriving late can never pay by saving energy."""

LATE_PCT_PER_S = 10.0
"""Added per second of lateness [%/s] (a late trip scores at most :data:`FAILED_TRIP_PCT`)."""


def trip_score(trip: Any) -> float:
    """One evaluated trip (:class:`agents.evaluate.EpisodeResult`) as a number to minimise [%]:
    its ``gap_pct`` to the exact expert when on time; :data:`LATE_TRIP_PCT` +
    :data:`LATE_PCT_PER_S` · lateness more (from a gap of at least 0) when late, capped at
    :data:`FAILED_TRIP_PCT`; :data:`FAILED_TRIP_PCT` when the trip failed.

    Raises:
        ValueError: A completed trip without an expert gap (no reference was given).
    """
    if trip.failed:
        return FAILED_TRIP_PCT
    if trip.gap_pct is None:
        raise ValueError(f"trip on {trip.route!r} has no expert gap to score")
    if trip.on_time:
        return float(trip.gap_pct)
    late = LATE_TRIP_PCT + LATE_PCT_PER_S * float(trip.lateness_s or 0.0)
    return min(FAILED_TRIP_PCT, max(float(trip.gap_pct), 0.0) + late)


def evaluation_score(evaluation: Any) -> float:
    """Mean :func:`trip_score` over an :class:`agents.evaluate.Evaluation`'s trips."""
    scores = [trip_score(e) for e in evaluation.episodes]
    return float(sum(scores) / len(scores))


# ----------------------------------------------------------------------------- search spaces
NET_ARCHS = {"tiny": [64], "small": [64, 64], "medium": [256, 256], "big": [400, 300]}
"""``policy_kwargs.net_arch`` choices by name (Optuna's categorical values are scalars)."""


class Draw:
    """Draws one trial's hyperparameters: each key is an Optuna parameter of the same name,
    except the keys in ``fixed``, which keep their value and are not searched."""

    def __init__(self, trial: Any, fixed: dict[str, Any] | None = None) -> None:
        self.trial = trial
        self.fixed = dict(fixed or {})
        self.params: dict[str, Any] = {}

    def choice(self, key: str, options: list[Any] | dict[str, Any]) -> Any:
        """One of ``options`` (a mapping: one of its values, searched by name)."""
        if key in self.fixed:
            value = self.fixed[key]
        elif isinstance(options, dict):
            value = options[self.trial.suggest_categorical(key, list(options))]
        else:
            value = self.trial.suggest_categorical(key, list(options))
        self.params[key] = value
        return value

    def log_uniform(self, key: str, low: float, high: float) -> float:
        """A number in ``[low, high]``, log-uniform."""
        value = self.fixed.get(key)
        if value is None:
            value = _round(self.trial.suggest_float(key, low, high, log=True))
        self.params[key] = value
        return value

    def uniform(self, key: str, low: float, high: float) -> float:
        """A number in ``[low, high]``, uniform."""
        value = self.fixed.get(key)
        if value is None:
            value = _round(self.trial.suggest_float(key, low, high))
        self.params[key] = value
        return value

    def learning_rate(self, low: float, high: float) -> None:
        """``learning_rate``, constant or ``lin_<x>`` (linear to 0): Optuna parameters
        ``learning_rate`` and ``lr_schedule``."""
        if "learning_rate" in self.fixed:
            self.params["learning_rate"] = self.fixed["learning_rate"]
            return
        rate = _round(self.trial.suggest_float("learning_rate", low, high, log=True))
        schedule = self.trial.suggest_categorical("lr_schedule", ["constant", "linear"])
        self.params["learning_rate"] = f"lin_{rate:g}" if schedule == "linear" else rate

    def gamma(self, base: dict[str, Any]) -> None:
        """``gamma`` (episodes are a few dozen intervals: up to 1, no discount), and the same
        for ``normalize.gamma`` where the block normalises rewards."""
        gamma = self.choice("gamma", [0.98, 0.99, 0.995, 0.999, 1.0])
        if isinstance(base.get("normalize"), dict) and "normalize.gamma" not in self.fixed:
            self.params["normalize.gamma"] = gamma


def _round(x: float) -> float:
    """``x`` to 3 significant digits: the value trained with and written to the YAML block."""
    return float(f"{x:.3g}")


def _on_policy_net(draw: Draw) -> None:
    draw.choice("policy_kwargs.net_arch", {k: NET_ARCHS[k] for k in ("tiny", "small", "medium")})
    draw.choice("policy_kwargs.activation_fn", ["tanh", "relu"])
    draw.choice("policy_kwargs.log_std_init", [-3.0, -2.0, -1.0, 0.0])


def sample_ppo(draw: Draw, base: dict[str, Any], n_envs: int) -> None:
    """PPO: rollout and minibatch sizes, epochs, discount, GAE, rate, clipping, entropy,
    gradient clipping, network (RL Zoo's PPO space, rollouts sized for ~20-step episodes)."""
    n_steps = draw.choice("n_steps", [16, 32, 64, 128, 256, 512])
    batch = draw.choice("batch_size", [16, 32, 64, 128, 256, 512])
    if "batch_size" not in draw.fixed:  # a minibatch no larger than the rollout
        draw.params["batch_size"] = max(2, min(batch, n_steps * n_envs))
    draw.choice("n_epochs", [1, 5, 10, 20])
    draw.gamma(base)
    draw.choice("gae_lambda", [0.8, 0.9, 0.95, 0.98, 1.0])
    draw.learning_rate(1e-5, 3e-3)
    draw.choice("clip_range", [0.1, 0.2, 0.3, 0.4])
    draw.log_uniform("ent_coef", 1e-8, 1e-2)
    draw.uniform("max_grad_norm", 0.3, 2.0)
    _on_policy_net(draw)


def sample_a2c(draw: Draw, base: dict[str, Any], n_envs: int) -> None:
    """A2C: rollout length, discount, GAE, rate, entropy, value weight, gradient clipping,
    optimiser, advantage normalisation, network (RL Zoo's A2C space)."""
    draw.choice("n_steps", [5, 8, 16, 20, 32, 64])
    draw.gamma(base)
    draw.choice("gae_lambda", [0.8, 0.9, 0.95, 0.98, 1.0])
    draw.learning_rate(1e-5, 3e-3)
    draw.log_uniform("ent_coef", 1e-8, 1e-2)
    draw.uniform("vf_coef", 0.1, 1.0)
    draw.uniform("max_grad_norm", 0.3, 2.0)
    draw.choice("use_rms_prop", [True, False])
    draw.choice("normalize_advantage", [False, True])
    _on_policy_net(draw)


def _off_policy(draw: Draw, base: dict[str, Any]) -> None:
    draw.gamma(base)
    draw.learning_rate(1e-5, 3e-3)
    draw.choice("batch_size", [64, 128, 256, 512])
    draw.choice("buffer_size", [10_000, 100_000, 1_000_000])
    draw.choice("learning_starts", [0, 100, 1000])
    freq = draw.choice("train_freq", [1, 4, 8, 16, 32])
    if "gradient_steps" not in draw.fixed:  # one gradient step per collected step
        draw.params["gradient_steps"] = freq if isinstance(freq, int) else 1
    draw.choice("tau", [0.001, 0.005, 0.01, 0.02, 0.05])
    draw.choice("policy_kwargs.net_arch", {k: NET_ARCHS[k] for k in ("small", "medium", "big")})


def sample_sac(draw: Draw, base: dict[str, Any], n_envs: int) -> None:
    """SAC: discount, rate, batch, buffer, warm-up, update ratio, τ, network (entropy
    coefficient tuned by SAC itself, ``auto``)."""
    _off_policy(draw, base)


def sample_tqc(draw: Draw, base: dict[str, Any], n_envs: int) -> None:
    """TQC: SAC's space and the truncated quantiles."""
    _off_policy(draw, base)
    draw.choice("top_quantiles_to_drop_per_net", [0, 1, 2, 3, 5])


def sample_td3(draw: Draw, base: dict[str, Any], n_envs: int) -> None:
    """TD3: SAC's space with exploration noise (kind and standard deviation)."""
    _off_policy(draw, base)
    draw.choice("noise_type", ["normal", "ornstein-uhlenbeck"])
    draw.uniform("noise_std", 0.05, 0.5)


SEARCH_SPACES: dict[str, Callable[[Draw, dict[str, Any], int], None]] = {
    "a2c": sample_a2c,
    "ppo": sample_ppo,
    "sac": sample_sac,
    "td3": sample_td3,
    "tqc": sample_tqc,
}
"""``--algo`` → its search space."""


def sample_hyperparams(
    algo: str, trial: Any, n_envs: int, fixed: dict[str, Any] | None = None
) -> dict[str, Any]:
    """One trial's ``--hyperparams`` overrides (dotted keys) for ``algo``: the search space's
    draws with ``fixed`` applied; an ``optuna.trial.FixedTrial(params)`` replays a trial."""
    from agents.hyperparams import ENV_ID, load_hyperparams

    if algo not in SEARCH_SPACES:
        raise UsageError(f"--algo {algo!r} has no search space; valid: {', '.join(SEARCH_SPACES)}")
    draw = Draw(trial, fixed)
    SEARCH_SPACES[algo](draw, load_hyperparams(algo, ENV_ID), n_envs)
    return {**draw.params, **(fixed or {})}


# ----------------------------------------------------------------------------- the best block
def best_block(algo: str, overrides: dict[str, Any], n_envs: int) -> dict[str, Any]:
    """The ``LiMETIME-v0`` block of ``agents/hyperparams/<algo>.yml`` with ``overrides``
    applied (what :func:`agents.hyperparams.load_hyperparams` resolves with them) and
    ``n_envs`` (the sizes were tuned for it), spelled as the shipped files are, so that RL Zoo
    loads it too: ``policy`` named (RL Zoo reads this block alone), a whole-number
    ``n_timesteps``, and ``policy_kwargs`` that name an activation as RL Zoo's expression
    (:func:`agents.hyperparams.policy_kwargs_text`).

    Raises:
        UsageError: A key or value the project's hyperparameter checks refuse.
    """
    from agents.hyperparams import (
        ENV_ID,
        check_hyperparams,
        load_hyperparams,
        policy_kwargs_text,
        read_blocks,
    )

    default, shipped = read_blocks(algo, ENV_ID)
    resolved = load_hyperparams(algo, ENV_ID, overrides)
    keys = dict.fromkeys([*shipped, *(key.split(".")[0] for key in overrides)])
    block = {k: resolved[k] for k in keys}
    block["n_envs"] = int(n_envs)
    block["policy"] = resolved.get("policy", "MlpPolicy")
    if "n_timesteps" in block:
        block["n_timesteps"] = int(float(block["n_timesteps"]))
    check_hyperparams(algo, {**default, **block})
    kwargs = block.get("policy_kwargs")
    if isinstance(kwargs, dict) and "activation_fn" in kwargs:
        block["policy_kwargs"] = policy_kwargs_text(kwargs)
    return block


_PROJECT_ONLY = (
    "incremental_action",
    "time_pressure",
    "route_preview",
    "hold_tolerance",
    "approach_brake",
)
"""Keys only :mod:`agents` reads (RL Zoo would hand them to the algorithm, which refuses)."""


def rlzoo_block(block: dict[str, Any]) -> dict[str, Any]:
    """``block`` (:func:`best_block`) for RL Zoo (``python -m rl_zoo3.train --conf-file``):
    without the keys only this project reads, ``policy_kwargs`` always as the Python
    expression RL Zoo evaluates (``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``).

    Raises:
        UsageError: A key only this project reads (``time_pressure``, …) is set.
    """
    from agents.hyperparams import policy_kwargs_text

    own = [k for k in _PROJECT_ONLY if block.get(k) not in (None, False, 0, 0.0)]
    if own:
        raise UsageError(
            f"--format rlzoo: {', '.join(own)} are read by limetime only, RL Zoo cannot apply "
            "them; use --format limetime"
        )
    out = {k: copy.deepcopy(v) for k, v in block.items() if k not in _PROJECT_ONLY}
    if isinstance(out.get("policy_kwargs"), dict):
        out["policy_kwargs"] = policy_kwargs_text(out["policy_kwargs"])
    return out


def block_yaml(block: dict[str, Any], header: list[str]) -> str:
    """``LiMETIME-v0:`` and ``block`` as YAML, after ``# `` comment lines ``header``."""
    import yaml

    from agents.hyperparams import ENV_ID

    body = yaml.safe_dump({ENV_ID: block}, sort_keys=False, default_flow_style=None)
    return "".join(f"# {line}\n" for line in header) + body


# ----------------------------------------------------------------------------- the command
def register(sub: Any) -> None:
    """Add ``limetime tune`` to the ``limetime`` parser."""
    from agents.cli import env_options, supervision_options

    p = sub.add_parser(
        "tune", help="hyperparameter search on Optuna (RDB storage, shareable by many machines)"
    )
    p.add_argument("--algo", required=True, help=f"algorithm: {', '.join(SEARCH_SPACES)}")
    p.add_argument("--route", default="random", help="training route, JSON path, or 'random'")
    env_options(p)  # --vehicle, --map, --env-kwarg as limetime train has them
    p.add_argument("--trials", type=positive_int, required=True, help="trials this run adds")
    p.add_argument(
        "--storage",
        required=True,
        help="SQLAlchemy URL of the study's database, e.g. sqlite:///study.db or "
        "postgresql://user:password@host/db (shared by every machine of the study)",
    )
    p.add_argument("--study-name", help="study in the storage (default: <algo>-<route>)")
    p.add_argument("--timesteps", type=positive_int, default=100_000, help="budget per trial")
    p.add_argument(
        "--eval-freq", type=positive_int, help="env steps between evaluations (default: 1/5 budget)"
    )
    p.add_argument(
        "--n-envs",
        type=positive_int,
        help="parallel envs (default: the YAML's; 256 with --vec-env native)",
    )
    p.add_argument(
        "--vec-env",
        choices=("dummy", "subproc", "native"),
        default="dummy",
        help="vector env of every trial, as limetime train --vec-env (native: the native vector "
        "env, for what it covers)",
    )
    p.add_argument("--sampler", choices=("tpe", "random"), default="tpe")
    p.add_argument("--pruner", choices=("median", "none"), default="median")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="training seed of every trial")
    p.add_argument(
        "--sampler-seed",
        type=nonnegative_int,
        help="sampler seed (default: random, so machines sharing a study draw differently)",
    )
    p.add_argument("--val-routes", type=positive_int, default=5, help="random validation routes")
    p.add_argument("--eval-route", action="append", help="evaluate on this route (repeatable)")
    p.add_argument(
        "--hyperparams",
        action="append",
        default=[],
        metavar="KEY=YAML",
        help="fix a hyperparameter for every trial (not searched), e.g. n_epochs=10",
    )
    p.add_argument("--runs", help="folder of the trials' run folders (default: tune/<study>)")
    p.add_argument("--out", help="write the best trial's LiMETIME-v0 block to this YAML file")
    p.add_argument("--format", choices=("limetime", "rlzoo"), default="limetime")
    p.add_argument("--n-jobs", type=positive_int, default=1, help="trials in parallel threads")
    supervision_options(
        p,
        "supervision of every trial's driver in its evaluations (limetime_env.supervision; "
        "default: what the hyperparameters set, guards on)",
    )
    add_overwrite(p, "an existing --out file")
    p.set_defaults(func=cmd_tune, parser=p)


def check_storage(url: str) -> str:
    """The storage URL, checked before any work: an SQLAlchemy URL whose database driver is
    installed; a SQLite file in an existing folder. Returns it with the password hidden.

    Raises:
        UsageError: Naming the URL and what would be valid.
    """
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    valid = "an SQLAlchemy URL such as sqlite:///study.db or postgresql://user:pass@host/db"
    try:
        parsed = make_url(url)
    except ArgumentError:
        raise UsageError(f"--storage {url!r} is not a database URL; give {valid}") from None
    shown = parsed.render_as_string(hide_password=True)
    try:
        parsed.get_dialect().import_dbapi()
    except NoSuchModuleError:
        raise UsageError(
            f"--storage {shown}: unknown database {parsed.drivername!r}; give {valid}"
        ) from None
    except ImportError as err:
        raise UsageError(
            f"--storage {shown}: its database driver {err.name or str(err)!r} is not installed; "
            "pip install it (PostgreSQL: pip install 'psycopg[binary]', or psycopg2-binary "
            "with postgresql+psycopg2://…)"
        ) from None
    if parsed.get_backend_name() == "sqlite":
        if parsed.database in (None, "", ":memory:"):
            raise UsageError(
                f"--storage {shown}: an in-memory database keeps no study; give a file, "
                "e.g. sqlite:///study.db"
            )
        folder = Path(parsed.database).parent
        if not folder.is_dir():
            raise UsageError(f"--storage {shown}: folder {folder} does not exist; create it")
    return shown


# ----------------------------------------------------------------------------- trials
STARTUP_TRIALS = 5
"""Trials the TPE sampler draws at random, and the median pruner lets finish, before either
acts on the study's results."""


class TrialDiverged(RuntimeError):
    """Training raised while learning (a NaN in the policy, a refused rollout): the trial is
    recorded as failed and the study goes on."""


def validation_seed() -> int:
    """Seed of the validation routes of a random-route study: ``random.validation_seed`` of
    the project's experiment (``agents/experiments/headline.yml``, read by
    :func:`agents.experiments.load_experiment`) — random routes of the training mixture on
    which driver settings are chosen, neither its held-out routes nor a thesis route."""
    from agents.experiments import load_experiment

    return load_experiment().random.validation_seed


def validation_routes(config: Any, n: int) -> list[Any]:
    """The project's ``n`` validation routes (:func:`agents.results.validation_routes`, seed
    :func:`validation_seed`) for the vehicle of ``config``."""
    from agents.experiments import load_experiment
    from agents.results import validation_routes as experiment_validation_routes

    experiment = dataclasses.replace(load_experiment(), vehicle=config.vehicle)
    return experiment_validation_routes(experiment, n)


class TrialSetup:
    """What every trial of a study shares: algorithm, environment, budget, evaluation routes,
    the fixed hyperparameters and the folder of the run folders.

    Its :meth:`identity` is stored in the study: a study is only continued with the same one.
    """

    def __init__(self, args: argparse.Namespace, config: Any, fixed: dict[str, Any]) -> None:
        from agents.cli import supervision_from_args
        from agents.envs import EnvConfig
        from agents.train import TrainArgs, resolved_config, run_supervision

        self.algo: str = args.algo
        self.config: EnvConfig = config
        self.timesteps: int = args.timesteps
        self.eval_freq: int = args.eval_freq or max(1, args.timesteps // 5)
        self.seed: int = args.seed
        self.fixed = dict(fixed)
        self.vec_env: str = args.vec_env
        # the n_envs and supervision limetime train resolves for these options
        base = TrainArgs(
            self.algo, "tune", n_envs=args.n_envs, hyperparams=self.fixed, vec_env=self.vec_env
        )
        params = resolved_config(base)
        self.n_envs: int = int(params["n_envs"])
        self.supervision = supervision_from_args(
            args, lambda: run_supervision(base, params), self.fixed
        )
        self.study_name: str = args.study_name or f"{self.algo}-{config.route.replace(':', '_')}"
        self.runs = Path(args.runs or Path("tune") / self.study_name)
        if args.eval_route:
            for name in args.eval_route:
                if EnvConfig(name).is_random:
                    raise UsageError(
                        f"--eval-route {name!r}: give a fixed route (preset, ttobench:<id> or "
                        "JSON file); random validation routes are --val-routes"
                    )
            self.eval_routes: tuple[str, ...] | None = tuple(args.eval_route)
            self.validation: dict[str, Any] = {"routes": list(args.eval_route)}
        elif config.is_random:
            self.eval_routes = tuple(
                str(self.runs / "validation" / f"val-{k}.json") for k in range(args.val_routes)
            )
            self.validation = {"mixture_seed": validation_seed(), "routes": args.val_routes}
        else:
            self.eval_routes = None
            self.validation = {"routes": [config.route]}
        self.val_routes: int = args.val_routes
        self.argv = ["limetime", *getattr(args, "argv", ["tune"])]  # command.txt of each trial

    def identity(self) -> dict[str, Any]:
        """The settings that make trials comparable (stored in the study's user attributes)."""
        return {
            "algo": self.algo,
            "env": self.config.to_dict(),
            "timesteps": self.timesteps,
            "eval_freq": self.eval_freq,
            "n_envs": self.n_envs,
            "seed": self.seed,
            "fixed": self.fixed,
            "validation": self.validation,
            # only where they differ from the defaults, so that older studies continue
            **({"vec_env": self.vec_env} if self.vec_env == "native" else {}),
            **({"supervision": self.supervision.to_dict()} if self.supervision else {}),
        }

    def train_args(self, number: int, overrides: dict[str, Any]) -> Any:
        """The :class:`agents.train.TrainArgs` of trial ``number``."""
        from agents.train import TrainArgs

        return TrainArgs(
            algo=self.algo,
            out=str(self.runs / f"trial-{number:05d}"),
            route=self.config.route,
            vehicle=self.config.vehicle,
            efficiency_map=self.config.efficiency_map,
            timesteps=self.timesteps,
            seed=self.seed,
            n_envs=self.n_envs,
            hyperparams=dict(overrides),
            eval_freq=self.eval_freq,
            eval_routes=self.eval_routes,
            progress=False,
            env_kwargs=dict(self.config.env_kwargs),
            expert_reference=True,
            vec_env=self.vec_env,
            supervision=self.supervision,
        )

    def write_validation_routes(self) -> None:
        """Write the random validation routes as route files (``TrainArgs.eval_routes`` names
        files, so a trial's run folder reproduces itself with ``limetime train --from-run``)."""
        if not (self.config.is_random and self.eval_routes):
            return
        for route, path in zip(
            validation_routes(self.config, self.val_routes), self.eval_routes, strict=True
        ):
            atomic_write_text(path, json.dumps(route.to_dict(), indent=2) + "\n")


class TrialReporter:
    """The ``on_evaluation`` hook of a trial's training (:func:`agents.train.train`): reports
    each evaluation's :func:`evaluation_score` to ``trial`` (step k: the k-th evaluation after
    the starting policy's, which is the same for every trial and not reported) and stops
    training once the pruner says so. An evaluation at the step count of the one before (the
    final evaluation of a policy already scored) is not scored again."""

    def __init__(self, trial: Any) -> None:
        self.trial = trial
        self.scores: list[float] = []
        self.pruned = False
        self._timesteps: int | None = None

    def __call__(self, evaluation: Any, row: dict[str, Any]) -> bool:
        if self.pruned or row["timesteps"] == self._timesteps:
            return not self.pruned
        self._timesteps = row["timesteps"]
        self.scores.append(evaluation_score(evaluation))
        step = len(self.scores) - 1
        if step > 0:
            self.trial.report(self.scores[-1], step=step)
            self.pruned = self.trial.should_prune()
        return not self.pruned


def run_trial(args: Any, refs: Any, trial: Any, argv: list[str] | None = None) -> float:
    """Train one trial into ``args.out`` with :func:`agents.train.train` (a run folder, with
    ``score``, ``trial`` and ``pruned`` added to ``summary.json``), evaluated against the
    study's expert references ``refs`` (solved once for all trials), and return its last
    evaluation's :func:`evaluation_score`. ``argv``: the command as typed (``command.txt``).

    Raises:
        optuna.TrialPruned: The pruner stopped it (its folder keeps the model at that point).
        TrialDiverged: Learning raised.
        UsageError: The trial's folder or arguments are refused (before any training).
    """
    import optuna

    from agents.train import train

    reporter = TrialReporter(trial)
    try:
        run_dir = train(args, argv, references=refs, on_evaluation=reporter)
    except UsageError:
        raise
    except (ValueError, AssertionError, RuntimeError) as err:
        message = " ".join(str(err).split())[:300] or type(err).__name__
        trial.set_user_attr("error", message)
        raise TrialDiverged(message) from err
    summary_file = run_dir / "summary.json"
    summary = json.loads(summary_file.read_text())
    summary.update({"trial": trial.number, "score": reporter.scores[-1], "pruned": reporter.pruned})
    atomic_write_text(summary_file, json.dumps(summary, indent=1, default=float))
    trial.set_user_attr("verdict", summary["verdict"])
    if reporter.pruned:
        raise optuna.TrialPruned(f"pruned at evaluation {len(reporter.scores) - 1}")
    return reporter.scores[-1]


# ----------------------------------------------------------------------------- the study
def open_study(setup: TrialSetup, storage: str, sampler: str, pruner: str, seed: int | None):
    """Create the study in ``storage``, or load it if it exists (``load_if_exists``), with its
    sampler and pruner; a study of other settings (:meth:`TrialSetup.identity`) is refused.

    Raises:
        UsageError: The study exists with other settings.
    """
    import optuna

    samplers = {
        "tpe": lambda: optuna.samplers.TPESampler(n_startup_trials=STARTUP_TRIALS, seed=seed),
        "random": lambda: optuna.samplers.RandomSampler(seed=seed),
    }
    n_evals = max(1, setup.timesteps // setup.eval_freq)
    pruners = {
        "median": lambda: optuna.pruners.MedianPruner(  # spares a trial's first third
            n_startup_trials=STARTUP_TRIALS, n_warmup_steps=n_evals // 3 + 1
        ),
        "none": optuna.pruners.NopPruner,
    }
    study = optuna.create_study(
        storage=storage,
        study_name=setup.study_name,
        sampler=samplers[sampler](),
        pruner=pruners[pruner](),
        direction="minimize",
        load_if_exists=True,
    )
    wanted = json.loads(json.dumps(setup.identity()))  # as the storage returns it
    stored = study.user_attrs.get("limetime")
    if stored is None:
        study.set_user_attr("limetime", wanted)
    elif stored != wanted:
        changed = sorted(k for k in {*stored, *wanted} if stored.get(k) != wanted.get(k))
        diff = "; ".join(
            f"{k} {show(stored.get(k))} there, {show(wanted.get(k))} here" for k in changed
        )
        raise UsageError(
            f"--study-name {setup.study_name}: the study in this storage was run with other "
            f"settings ({diff}); give the same options to continue it, or another --study-name"
        )
    return study


def _trial_line(study: Any, trial: Any) -> None:
    """One line per finished trial: its state, score and search values, and the best so far."""
    state = trial.state.name.lower()
    if trial.value is not None:
        what = f"score {trial.value:.3f} ({trial.user_attrs.get('verdict', '?')})"
    elif trial.intermediate_values:
        step = trial.last_step
        what = f"score {trial.intermediate_values[step]:.3f} at evaluation {step}"
    else:
        what = trial.user_attrs.get("error", "no evaluation")
    try:
        best = study.best_trial
        tail = f"best: trial {best.number}, score {best.value:.3f}"
    except ValueError:
        tail = "no complete trial yet"
    params = ", ".join(f"{k}={show(v)}" for k, v in trial.params.items())
    took = "" if trial.duration is None else f" in {trial.duration.total_seconds():.1f} s"
    print(f"trial {trial.number} {state}{took}: {what} [{params}]; {tail}", flush=True)


def finish(study: Any, setup: TrialSetup, out: Path | None, fmt: str, storage: str) -> int:
    """Print (and write to ``out``) the best complete trial's block; 1 if there is none."""
    from optuna.trial import TrialState

    counts = {s: 0 for s in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)}
    for t in study.get_trials(deepcopy=False):
        if t.state in counts:
            counts[t.state] += 1
    words = {
        TrialState.COMPLETE: "complete",
        TrialState.PRUNED: "pruned",
        TrialState.FAIL: "failed",
    }
    tally = ", ".join(f"{n} {words[s]}" for s, n in counts.items())
    if not counts[TrialState.COMPLETE]:
        print(f"limetime tune: study {setup.study_name}: no complete trial ({tally})", flush=True)
        return 1
    best = study.best_trial
    block = best_block(setup.algo, best.user_attrs["hyperparams"], setup.n_envs)
    if fmt == "rlzoo":
        block = rlzoo_block(block)
    header = [
        f"limetime tune: study {setup.study_name} in {storage} ({tally})",
        f"best: trial {best.number}, score {best.value:.3f} (mean gap to the exact expert [%], "
        "failed trips 1000, late ones penalised)",
        f"on {json.dumps(setup.validation)}, {setup.timesteps} steps per trial; run folder "
        f"{best.user_attrs.get('run')}",
        f"replace the LiMETIME-v0 block of agents/hyperparams/{setup.algo}.yml with this one"
        if fmt == "limetime"
        else f"for python -m rl_zoo3.train --algo {setup.algo} --conf-file THIS_FILE",
    ]
    text = block_yaml(block, header)
    print(text, end="", flush=True)
    if out is not None:
        atomic_write_text(out, text)
        print(f"wrote {out}", flush=True)
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """``limetime tune``: check every option, then add ``--trials`` trials to the study."""
    if args.algo not in SEARCH_SPACES:
        raise UsageError(
            f"--algo {args.algo!r} has no search space; valid: {', '.join(SEARCH_SPACES)}"
        )
    storage = check_storage(args.storage)
    out = output_file(args.out, option="--out", overwrite=args.overwrite) if args.out else None

    import optuna

    from agents.cli import env_config
    from agents.evaluate import ExpertReferences
    from agents.hyperparams import check_overrides, parse_overrides
    from agents.train import check_args, evaluation_routes
    from limetime_env.cliutil import output_dir

    fixed = parse_overrides(args.hyperparams)
    check_overrides(args.algo, fixed)
    config = env_config(args, args.route)
    setup = TrialSetup(args, config, fixed)
    output_dir(setup.runs, option="--runs", overwrite=True)  # writable; trials add folders
    first = setup.train_args(0, fixed)
    written = config.is_random and not args.eval_route  # validation route files, not yet there
    check_args(dataclasses.replace(first, eval_routes=None) if written else first)

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(setup, args.storage, args.sampler, args.pruner, args.sampler_seed)
    setup.write_validation_routes()
    refs = ExpertReferences(config, required=True)
    routes = evaluation_routes(first)
    for route in routes:  # solved once here, shared by every trial of this process
        ref = refs.get(route)
        if ref is None or ref.objective_MJ is None:
            verdict = ref.verdict if ref is not None else "is missing"
            raise UsageError(
                f"validation route {route.name!r}: the exact expert's plan {verdict}, no gap "
                "to score against; choose other routes (--eval-route)"
            )
    print(
        f"study {setup.study_name} in {storage}: {len(study.trials)} trials so far; adding "
        f"{args.trials} ({setup.algo}, {setup.timesteps} steps each, {len(routes)} validation "
        f"route(s), runs in {setup.runs})",
        flush=True,
    )

    def objective(trial: Any) -> float:
        overrides = sample_hyperparams(setup.algo, trial, setup.n_envs, setup.fixed)
        targs = setup.train_args(trial.number, overrides)
        trial.set_user_attr("hyperparams", overrides)
        trial.set_user_attr("run", targs.out)
        return run_trial(targs, refs, trial, setup.argv)

    try:
        study.optimize(
            objective,
            n_trials=args.trials,
            n_jobs=args.n_jobs,
            catch=(TrialDiverged,),
            callbacks=[_trial_line],
        )
    except KeyboardInterrupt:
        finish(study, setup, out, args.format, storage)  # the best so far is kept
        raise
    return finish(study, setup, out, args.format, storage)
