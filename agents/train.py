"""Train an SB3 agent on LiMETIME-v0 into a self-describing run folder.

Run folder (``--out DIR``)::

    DIR/
      model.zip             final model (SB3 ``save``)
      vecnormalize.pkl      VecNormalize statistics, where ``normalize`` is set
      best_model.zip        best evaluation so far (see :class:`agents.callbacks.EvalHistory`)
      args.json             the :class:`TrainArgs` (``limetime train --from-run DIR`` reruns them)
      config.yml            resolved hyperparameters, environment, versions, n_envs, timesteps,
                            and the supervision of the run's driver (``supervision``:
                            :class:`~limetime_env.supervision.SupervisionConfig`)
      command.txt           the command line that reproduces the run
      evaluations.csv/json  evaluation history (timesteps, objective, gap, on-time rate, ...)
      summary.json          final evaluation (the keys of :mod:`agents.evaluate`), or after
                            Ctrl-C ``{"interrupted": true, "timesteps": …}`` beside the
                            ``model.zip`` of the policy at that moment
      tensorboard/          TensorBoard event files (absent, and said so in config.yml,
                            when tensorboard is not importable)

A run folder is never replaced unless asked (``overwrite``, ``--overwrite``): :func:`train`
checks the folder and every argument (:func:`check_args`) before it builds anything, and
writes each file atomically (a temporary name, then a rename).

Torch runs with one thread (``torch.set_num_threads(1)``): the networks are tiny, and more
threads would compete with the environment for the cores.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import json
import platform
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.callbacks import save_model, save_vec_normalize
from agents.drivers import MEMBERS_DIR, SB3Driver, with_supervision
from agents.envs import EnvConfig, check_env_kwargs, make_vec
from agents.evaluate import Evaluation, ExpertReferences, evaluate_on_routes
from agents.features import ObservationFeatures
from agents.hyperparams import (
    ALGOS,
    ENV_ID,
    algo_kwargs,
    check_hyperparams,
    check_overrides,
    load_hyperparams,
)
from agents.vec_env import (
    NATIVE_N_ENVS,
    VEC_ENV_CHOICES,
    check_native,
    make_native_vec,
    many_env_hyperparams,
)
from agents.wrappers import ActionMap
from limetime_env.cliutil import UsageError, atomic_write_text, output_dir, show
from limetime_env.route import Route
from limetime_env.supervision import SupervisionConfig

DEFAULT_EVAL_FREQ = 20_000
"""Environment steps between evaluations."""


@dataclass(frozen=True)
class TrainArgs:
    """Arguments of one training run (``args.json``).

    Attributes:
        algo: One of :data:`agents.hyperparams.ALGOS`.
        out: Run folder.
        route: Route name or ``random`` (see :mod:`agents.envs`).
        vehicle: Vehicle preset.
        efficiency_map: Map preset or path; ``None`` for the literature energy.
        timesteps: Budget; ``None`` takes ``n_timesteps`` of the hyperparameter file.
        seed: Seed of the algorithm and of the environments.
        n_envs: Parallel environments; ``None`` takes ``n_envs`` of the file.
        hyperparams: Overrides ``{key: value}`` (dotted keys allowed).
        init_from: Run folder whose policy weights start this run (fine-tuning a clone).
        vec_env: ``dummy``, ``subproc`` or ``native`` (:mod:`agents.vec_env`: the native
            vector environment, ``n_envs`` default 256, hyperparameters sized for many envs).
        eval_freq: Environment steps between evaluations.
        eval_episodes: Episodes per evaluation (one per evaluation route for random routes).
        eval_routes: Routes of the evaluation; ``None``: the training route, or for random
            training routes a fixed set drawn with seed ``10_000 + seed``.
        max_minutes: Stop after this wall time (``None``: none).
        progress: Show a progress bar.
        env_kwargs: Further ``gym.make`` arguments.
        expert_reference: Compare evaluations with the exact expert (``gap_pct``).
        supervision: The supervision layers of the run's driver, in its evaluations and in
            its ``config.yml`` (:func:`run_supervision`); ``None``: what the hyperparameters
            ``approach_brake`` and ``hold_tolerance`` set, with the three guards on. Given, it
            replaces what those two hyperparameters set. Training itself is not supervised.
        overwrite: Replace the run in a non-empty ``out`` (not stored in ``args.json``).
    """

    algo: str
    out: str
    route: str = "thesis-1"
    vehicle: str = "thesis"
    efficiency_map: str | None = "thesis-table9"
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    init_from: str | None = None
    vec_env: str = "dummy"
    eval_freq: int = DEFAULT_EVAL_FREQ
    eval_episodes: int = 1
    eval_routes: tuple[str, ...] | None = None
    max_minutes: float | None = None
    progress: bool = True
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    expert_reference: bool = True
    supervision: SupervisionConfig | None = None
    overwrite: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.supervision, dict):  # as args.json stores it
            object.__setattr__(self, "supervision", SupervisionConfig.from_dict(self.supervision))
        elif self.supervision is not None and not isinstance(self.supervision, SupervisionConfig):
            raise UsageError(
                f"supervision must be a SupervisionConfig or its dict, got {show(self.supervision)}"
            )
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algorithm {self.algo!r}; valid: {', '.join(sorted(ALGOS))}")
        if self.eval_routes is not None:
            object.__setattr__(self, "eval_routes", tuple(self.eval_routes))
        for name, least, optional in _COUNTS:
            value = getattr(self, name)
            if value is None and optional:
                continue
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
                what = "a positive integer" if least else "an integer >= 0"
                raise UsageError(f"{name} must be {what}, got {show(value)}")
        minutes = self.max_minutes
        if minutes is not None and not (isinstance(minutes, int | float) and 0 < minutes < np.inf):
            raise UsageError(
                f"max_minutes must be a positive number of minutes, got {show(minutes)}"
            )

    @property
    def env_config(self) -> EnvConfig:
        """The training environment."""
        return EnvConfig(self.route, self.vehicle, self.efficiency_map, dict(self.env_kwargs))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``args.json``; without ``overwrite``, which is about the folder, not
        the run)."""
        data = dataclasses.asdict(self)
        del data["overwrite"]
        data["eval_routes"] = None if self.eval_routes is None else list(self.eval_routes)
        return data

    @classmethod
    def from_run(cls, run_dir: str | Path, **changes: Any) -> TrainArgs:
        """The arguments stored in ``run_dir/args.json``, with ``changes`` applied."""
        path = Path(run_dir) / "args.json"
        if not path.exists():
            raise ValueError(f"{run_dir} is not a run folder: {path} is missing")
        data = json.loads(path.read_text())
        data.pop("overwrite", None)
        data.update(changes)
        return cls(**data)

    def command(self) -> str:
        """The ``limetime train`` command line that reproduces these arguments."""
        parts = ["limetime", "train", "--algo", self.algo, "--route", self.route]
        parts += ["--vehicle", self.vehicle, "--map", self.efficiency_map or "none"]
        if self.timesteps is not None:
            parts += ["--timesteps", str(self.timesteps)]
        parts += ["--seed", str(self.seed)]
        if self.n_envs is not None:
            parts += ["--n-envs", str(self.n_envs)]
        for key, value in self.hyperparams.items():
            parts += [
                "--hyperparams",
                f"{key}={yaml.safe_dump(value, default_flow_style=True)}".strip()
                .removesuffix("...")
                .strip(),
            ]
        if self.init_from:
            parts += ["--init-from", self.init_from]
        parts += ["--vec-env", self.vec_env, "--eval-freq", str(self.eval_freq)]
        parts += ["--eval-episodes", str(self.eval_episodes)]
        for r in self.eval_routes or ():
            parts += ["--eval-route", r]
        if self.max_minutes is not None:
            parts += ["--max-minutes", str(self.max_minutes)]
        for key, value in self.env_kwargs.items():
            parts += ["--env-kwarg", f"{key}={json.dumps(value)}"]
        if not self.expert_reference:
            parts.append("--no-expert")
        if not self.progress:
            parts.append("--no-progress")
        if self.supervision is not None:
            from agents.cli import supervision_flags

            parts += supervision_flags(self.supervision)
        parts += ["--out", self.out]
        return shlex.join(parts)


_COUNTS = (  # (field, least value, None allowed); a clone's args.json has timesteps 0
    ("timesteps", 0, True),
    ("seed", 0, False),
    ("n_envs", 1, True),
    ("eval_freq", 1, False),
    ("eval_episodes", 1, False),
)

RUN_FILES = (
    "model.zip",
    "vecnormalize.pkl",
    "best_model.zip",
    "best_vecnormalize.pkl",
    "summary.json",
    "evaluations.csv",
    "evaluations.json",
    "imitation.json",
    "demonstrations.npz",
)
"""The results a run folder can hold (a training run's, a clone's, an ensemble's, whose
members are ``members/<j>.zip``): :func:`clear_run` removes them when a run replaces another
(``overwrite``), so that nothing of the old run is taken for the new one (a stale
``vecnormalize.pkl`` or ensemble member would change what ``evaluate`` loads)."""


def clear_run(run_dir: str | Path) -> None:
    """Remove :data:`RUN_FILES` and ensemble members from ``run_dir`` (other files stay)."""
    run_dir = Path(run_dir)
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    for member in (run_dir / MEMBERS_DIR).glob("*.zip"):
        member.unlink()


def check_out_folder(out: str | Path, overwrite: bool = False) -> Path:
    """Refuse to train into a folder that holds anything, unless ``overwrite``; an
    interrupted run gets the command that continues it.

    Raises:
        UsageError: Naming the folder, what it holds and what to do.
    """
    run_dir = Path(out)
    if overwrite or not run_dir.is_dir() or not (run_dir / "args.json").exists():
        return output_dir(run_dir, option="--out", overwrite=overwrite)
    summary = _read_summary(run_dir)
    if summary is not None and summary.get("interrupted"):
        done, budget = summary.get("timesteps"), summary.get("n_timesteps")
        left = (
            f" --timesteps {budget - done}"
            if isinstance(done, int) and isinstance(budget, int) and budget > done
            else ""
        )
        raise UsageError(
            f"--out {out} holds an interrupted run ({done} of {budget} steps); continue from its "
            f"policy with `limetime train --from-run {out} --init-from {out}{left} --out "
            f"{str(out).rstrip('/')}-resumed` (policy weights only: optimiser state, replay "
            "buffer and step count start fresh) or pass --overwrite to replace it"
        )
    state = (
        "already holds a run (args.json)"
        if summary
        else "already holds a run (args.json) that did not finish (no summary.json)"
    )
    raise UsageError(
        f"--out {out} {state}; pass --overwrite to replace it or choose another folder"
    )


def _read_summary(run_dir: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def check_args(args: TrainArgs) -> None:
    """Refuse arguments that cannot train, before anything is built or written: unknown
    ``--hyperparams`` keys and impossible values, unknown routes, vehicle, map or
    ``env_kwargs``, a missing ``init_from`` model.

    Raises:
        UsageError: (or the ``ValueError`` of a route, vehicle or map) naming what is wrong.
    """
    if args.timesteps is not None and args.timesteps < 1:
        raise UsageError(f"timesteps must be a positive integer, got {show(args.timesteps)}")
    check_overrides(args.algo, args.hyperparams)
    params = resolved_config(args)
    check_hyperparams(args.algo, params)
    run_supervision(args, params)  # the hyperparameters' layers, named if out of range
    check_env_kwargs(args.env_kwargs)
    config = args.env_config
    config.check()
    shaping = params.get("env_kwargs") or {}
    if shaping:
        check_env_kwargs(shaping, "hyperparameter env_kwargs")
        EnvConfig(
            config.route, config.vehicle, config.efficiency_map, {**config.env_kwargs, **shaping}
        ).check("hyperparameter env_kwargs")
    for route in args.eval_routes or ():
        if not EnvConfig(route).is_random:
            config.with_route(route).route_obj()
    if args.init_from and not (Path(args.init_from) / "model.zip").exists():
        raise UsageError(
            f"--init-from {args.init_from}: {Path(args.init_from) / 'model.zip'} is missing"
        )
    if args.vec_env not in VEC_ENV_CHOICES:
        raise UsageError(f"vec_env {show(args.vec_env)} is not one of {', '.join(VEC_ENV_CHOICES)}")
    if args.vec_env == "native":
        check_native(training_config(args, params), params)


def resolved_config(args: TrainArgs) -> dict[str, Any]:
    """Hyperparameters after defaults, environment block and overrides, plus the run's
    effective ``n_envs`` and ``n_timesteps``; for ``vec_env="native"`` ``n_envs`` defaults to
    :data:`agents.vec_env.NATIVE_N_ENVS` and the sizes of
    :func:`agents.vec_env.many_env_hyperparams` apply under the overrides."""
    params = load_hyperparams(args.algo, ENV_ID, args.hyperparams)
    native = args.vec_env == "native"
    overridden = {key.partition(".")[0] for key in args.hyperparams}
    if native and "n_envs" not in overridden:
        params["n_envs"] = NATIVE_N_ENVS
    if args.n_envs is not None:
        params["n_envs"] = args.n_envs
    if args.timesteps is not None:
        params["n_timesteps"] = args.timesteps
    params["n_envs"] = int(params.get("n_envs", 1))
    if native:
        params = many_env_hyperparams(args.algo, params, keep=overridden)
    params["n_timesteps"] = int(float(params.get("n_timesteps", 100_000)))
    return params


def run_supervision(args: TrainArgs, params: dict[str, Any] | None = None) -> SupervisionConfig:
    """The supervision of the run's driver: ``args.supervision``, else what the resolved
    hyperparameters ``params`` (default: :func:`resolved_config`) set
    (:meth:`~limetime_env.supervision.SupervisionConfig.from_hyperparams`)."""
    if args.supervision is not None:
        return args.supervision
    return SupervisionConfig.from_hyperparams(resolved_config(args) if params is None else params)


def training_config(args: TrainArgs, params: dict[str, Any]) -> EnvConfig:
    """The training environment: the run's, with the hyperparameters' ``env_kwargs``
    (reward shaping) over its own."""
    config = args.env_config
    if not params.get("env_kwargs"):
        return config
    return EnvConfig(
        config.route,
        config.vehicle,
        config.efficiency_map,
        {**config.env_kwargs, **params["env_kwargs"]},
    )


def build_model(args: TrainArgs, params: dict[str, Any], env: Any, tensorboard: str | None):
    """The SB3 algorithm for ``params`` on ``env`` (weights from ``init_from`` if given)."""
    cls = ALGOS[args.algo]
    kwargs = algo_kwargs(args.algo, params, n_actions=int(env.action_space.shape[0]))
    try:
        model = cls(
            params.get("policy", "MlpPolicy"),
            env,
            seed=args.seed,
            verbose=0,
            tensorboard_log=tensorboard,
            **kwargs,
        )
    except (AssertionError, TypeError, ValueError) as err:
        raise UsageError(
            f"the hyperparameters of this {args.algo} run are refused by {cls.__name__}: "
            f"{err or type(err).__name__}"
        ) from None
    if args.init_from:
        load_policy_weights(model, Path(args.init_from))
    return model


def load_policy_weights(model: Any, run_dir: Path) -> None:
    """Copy the policy weights of ``run_dir/model.zip`` into ``model`` (same architecture).

    Only the policy's parameters are loaded (optimiser state starts fresh), so a policy cloned
    by behaviour cloning can be fine-tuned by the same algorithm.

    Raises:
        ValueError: Missing model or mismatched architecture.
    """
    path = run_dir / "model.zip"
    if not path.exists():
        raise ValueError(f"--init-from {run_dir}: {path} is missing")
    from stable_baselines3.common.save_util import load_from_zip_file

    _, params, _ = load_from_zip_file(path, device="cpu")
    if params is None or "policy" not in params:
        raise ValueError(f"--init-from {run_dir}: {path} holds no policy weights")
    try:
        model.policy.load_state_dict(params["policy"])
    except RuntimeError as err:
        raise ValueError(
            f"--init-from {run_dir}: its policy does not match this run's architecture "
            f"(use the same --algo and policy_kwargs): {err}"
        ) from None
    if hasattr(model, "actor_target") and model.actor_target is not None:
        model.actor_target.load_state_dict(model.actor.state_dict())
    if hasattr(model, "critic_target") and model.critic_target is not None:
        model.critic_target.load_state_dict(model.critic.state_dict())


EVAL_ROUTES_RANDOM = 5
"""Evaluation routes drawn for a random-route run (sampler seed ``10_000 + seed``)."""


def evaluation_routes(args: TrainArgs) -> list[Route]:
    """The routes a run is evaluated on while it trains (see :class:`TrainArgs`)."""
    config = args.env_config
    if args.eval_routes:
        return [config.with_route(r).route_obj() for r in args.eval_routes]
    if config.is_random:
        sampler = config.sampler(10_000 + args.seed)
        rng = np.random.default_rng(10_000 + args.seed)
        return [sampler(rng, config.vehicle_obj()) for _ in range(EVAL_ROUTES_RANDOM)]
    return [config.route_obj()]


def make_evaluator(
    args: TrainArgs, references: ExpertReferences | None = None
) -> Callable[[Any], Evaluation]:
    """``model -> Evaluation`` on the run's evaluation routes (:func:`evaluation_routes`),
    with the expert's gap, the driver supervised by :func:`run_supervision`.

    Args:
        args: The run's arguments.
        references: The exact expert's results to compare with (solved once per route and
            cached, so many runs can share them); ``None``: new ones for the run's environment
            when ``args.expert_reference`` is set, else no comparison.
    """
    config = args.env_config
    routes = evaluation_routes(args)
    refs = references
    if refs is None and args.expert_reference:
        refs = ExpertReferences(config, required=False)
    params = resolved_config(args)
    incremental = ActionMap.of(params.get("incremental_action"))
    supervision = run_supervision(args, params)

    def evaluate(model: Any) -> Evaluation:
        vec_normalize = model.get_vec_normalize_env()
        obs_rms = vec_normalize.obs_rms if vec_normalize and vec_normalize.norm_obs else None
        driver = SB3Driver(
            model,
            obs_rms,
            incremental=incremental,
            features=ObservationFeatures.from_params(params),
            supervision=supervision,
            name=args.out,
        )
        return evaluate_on_routes(driver, config, routes, refs, args.eval_episodes)

    return evaluate


def tensorboard_available() -> bool:
    """Whether SB3 can write TensorBoard logs here."""
    return importlib.util.find_spec("tensorboard") is not None


def train(
    args: TrainArgs,
    argv: list[str] | None = None,
    *,
    references: ExpertReferences | None = None,
    on_evaluation: Callable[[Evaluation, dict[str, Any]], bool] | None = None,
) -> Path:
    """Train and write the run folder; returns its path.

    The folder and the arguments are checked first (:func:`check_out_folder`,
    :func:`check_args`); nothing is built or written before. On Ctrl-C (``KeyboardInterrupt``)
    the run keeps what it has: ``model.zip`` of the current policy (and ``vecnormalize.pkl``),
    ``summary.json`` with ``"interrupted": true`` and the steps done; then the interrupt is
    raised again.

    Args:
        args: The run's arguments.
        argv: The command line as typed (recorded in ``command.txt`` next to the canonical one).
        references: The expert's results the evaluations compare with
            (:func:`make_evaluator`); ``None``: new ones for this run.
        on_evaluation: Called after each evaluation while training and after the final one
            (:class:`agents.callbacks.EvalHistory`); returning ``False`` stops training, after
            which the run finishes as at the end of its budget (model saved, final evaluation,
            ``summary.json``). ``limetime tune`` reports to Optuna and prunes through it.

    Raises:
        UsageError: A folder that holds a run (without ``overwrite``) or invalid arguments.
        KeyboardInterrupt: After keeping the interrupted run.
    """
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.callbacks import EvalHistory, ProgressBar

    run_dir = check_out_folder(args.out, args.overwrite)
    check_args(args)
    torch.set_num_threads(1)
    params = resolved_config(args)
    tb = str(run_dir / "tensorboard") if tensorboard_available() else None

    train_config = training_config(args, params)
    if args.vec_env == "native":
        env = make_native_vec(train_config, params["n_envs"], args.seed, params)
    else:
        env = make_vec(
            train_config,
            params["n_envs"],
            args.seed,
            args.vec_env,
            params.get("incremental_action"),
            ObservationFeatures.from_params(params),
        )
    try:
        if params.get("normalize"):
            env = VecNormalize(env, **params["normalize"])
        model = build_model(args, params, env, tb)
    except BaseException:
        env.close()
        raise
    run_dir.mkdir(parents=True, exist_ok=True)
    clear_run(run_dir)  # only with overwrite can it hold an earlier run (weights loaded already)
    _write_metadata(run_dir, args, params, tb, argv)

    evaluate = make_evaluator(args) if references is None else make_evaluator(args, references)
    history = EvalHistory(
        evaluate,
        args.eval_freq,
        run_dir,
        max_wall_s=None if args.max_minutes is None else 60.0 * args.max_minutes,
        on_evaluation=on_evaluation,
    )
    callbacks: list[Any] = [history]
    if args.progress:
        callbacks.append(ProgressBar(params["n_timesteps"], desc=f"{args.algo} {args.route}"))
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=params["n_timesteps"], callback=callbacks, tb_log_name="run")
        wall = time.perf_counter() - start
        save_model(model, run_dir / "model.zip")
        if isinstance(env, VecNormalize):
            save_vec_normalize(env, run_dir / "vecnormalize.pkl")
        final = history.evaluate_now()
        summary = evaluate(model).summary()
    except KeyboardInterrupt:
        for callback in callbacks[1:]:
            callback.close()
        _keep_interrupted(run_dir, model, env, params["n_timesteps"], time.perf_counter() - start)
        raise
    finally:
        with contextlib.suppress(Exception):  # subprocess workers may be gone after Ctrl-C
            env.close()
    summary.update(
        {
            "train_wall_s": round(wall, 2),
            "timesteps": int(model.num_timesteps),
            "interrupted": False,
        }
    )
    summary["final_eval"] = final
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=1, default=float))
    return run_dir


def _keep_interrupted(run_dir: Path, model: Any, env: Any, budget: int, wall: float) -> None:
    """Save the current policy and an ``interrupted`` summary of a run stopped by Ctrl-C."""
    from stable_baselines3.common.vec_env import VecNormalize

    save_model(model, run_dir / "model.zip")
    if isinstance(env, VecNormalize):
        save_vec_normalize(env, run_dir / "vecnormalize.pkl")
    done = int(model.num_timesteps)
    summary = {
        "interrupted": True,
        "timesteps": done,
        "n_timesteps": int(budget),
        "train_wall_s": round(wall, 2),
    }
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=1))
    print(
        f"interrupted after {done} of {budget} steps; {run_dir / 'model.zip'} holds the policy "
        "at that moment",
        file=sys.stderr,
    )


def _write_metadata(
    run_dir: Path,
    args: TrainArgs,
    params: dict[str, Any],
    tensorboard: str | None,
    argv: list[str] | None,
) -> None:
    import gymnasium
    import stable_baselines3
    import torch

    atomic_write_text(run_dir / "args.json", json.dumps(args.to_dict(), indent=1))
    config: dict[str, Any] = {
        "env_id": ENV_ID,
        "algo": args.algo,
        "hyperparams": params,
        "env": args.env_config.to_dict(),
        "tensorboard": tensorboard
        or "not written: tensorboard is not installed "
        "(pip install tensorboard, or the [test] extra)",
        "torch_threads": 1,
        "versions": {
            "python": platform.python_version(),
            "gymnasium": str(gymnasium.__version__),
            "stable_baselines3": str(stable_baselines3.__version__),
            "torch": str(torch.__version__),
        },
    }
    config = with_supervision(config, run_supervision(args, params))
    atomic_write_text(run_dir / "config.yml", yaml.safe_dump(config, sort_keys=False))
    typed = shlex.join(argv) if argv is not None else shlex.join(sys.argv)
    atomic_write_text(
        run_dir / "command.txt",
        f"{args.command()}\n# as typed: {typed}\n# or: limetime train --from-run {run_dir}\n",
    )
