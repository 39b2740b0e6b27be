"""Learning from the expert, end to end: demonstrations → behaviour cloning → DAgger → clone.

Demonstrations are expert episodes from the route start and from random start states near the
expert's trajectory (:func:`expert_start_sampler`), each solved once (:class:`PlanOnceExpert`).
DAgger rounds restart the expert from states the learner visited (``labelling="tail"``).

``limetime imitate`` calls :func:`imitate`; ``limetime train --init-from DIR`` then fine-tunes
the clone with PPO or SAC.

:func:`imitate` checks its arguments and the run folder before any work and keeps each part
as it finishes (``demonstrations.npz`` once collected, the clone after behaviour cloning and
after every DAgger round, each file written atomically), so Ctrl-C loses at most the part in
progress; ``imitation.json`` then says ``"finished": false`` and which parts are kept.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.demonstrations import collect_demonstrations, random_start
from agents.drivers import PlanOnceExpert
from agents.envs import EnvConfig
from agents.evaluate import ExpertReferences
from agents.features import ObservationFeatures
from agents.hyperparams import ENV_ID, check_hyperparams, check_overrides, load_hyperparams
from agents.imitation import (
    BCConfig,
    DaggerConfig,
    action_error,
    behaviour_cloning,
    dagger,
    new_model,
    save_clone,
)
from agents.train import clear_run
from agents.wrappers import ActionMap
from limetime_env.cliutil import UsageError, atomic_write_text, output_dir, show
from limetime_env.route import Route
from limetime_env.supervision import SupervisionConfig


@dataclass(frozen=True)
class ImitationArgs:
    """Arguments of ``limetime imitate`` (stored in the clone's ``imitation.json``).

    ``supervision`` supervises the learner in the DAgger rounds and is recorded in the
    clone's ``config.yml`` (:func:`clone_supervision`; ``None``: what the hyperparameters
    ``approach_brake`` and ``hold_tolerance`` set, with the three guards on; given, it replaces
    what those two set). ``overwrite`` lets :func:`imitate` write into a non-empty ``out``
    (files are replaced)."""

    out: str
    algo: str = "ppo"
    route: str = "thesis-1"
    vehicle: str = "thesis"
    efficiency_map: str | None = "thesis-table9"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: int = 20
    random_starts: bool = True
    dagger_rounds: int = 0
    dagger_episodes: int = 10
    dagger_states: int | None = 5
    action_noise: float = 0.05
    start_spread: float = 0.15
    label_margin_s: float = 0.0
    demo_minutes: float | None = None
    round_minutes: float | None = None
    pretrain_episodes: int = 0
    pretrain_rounds: int = 0
    pretrain_epochs: int = 100
    epochs: int = 1000
    loss: str = "mse"
    seed: int = 0
    hyperparams: dict[str, Any] = field(default_factory=dict)
    supervision: SupervisionConfig | None = None
    overwrite: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.supervision, dict):  # as imitation.json stores it
            object.__setattr__(self, "supervision", SupervisionConfig.from_dict(self.supervision))
        elif self.supervision is not None and not isinstance(self.supervision, SupervisionConfig):
            raise UsageError(
                f"supervision must be a SupervisionConfig or its dict, got {show(self.supervision)}"
            )
        for name, least in _COUNTS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
                what = "a positive integer" if least else "an integer >= 0"
                raise UsageError(f"{name} must be {what}, got {show(value)}")
        margin = self.label_margin_s
        if (
            isinstance(margin, bool)
            or not isinstance(margin, int | float)
            or not 0 <= margin < np.inf
        ):
            raise UsageError(f"label_margin_s must be a number of seconds >= 0, got {show(margin)}")

    @property
    def env_config(self) -> EnvConfig:
        """The environment of the demonstrations."""
        return EnvConfig(self.route, self.vehicle, self.efficiency_map, dict(self.env_kwargs))


_COUNTS = {  # field -> least value
    "episodes": 1,
    "dagger_rounds": 0,
    "dagger_episodes": 1,
    "epochs": 1,
    "pretrain_episodes": 0,
    "pretrain_rounds": 0,
    "pretrain_epochs": 1,
    "seed": 0,
}


def clone_supervision(args: ImitationArgs, params: dict[str, Any]) -> SupervisionConfig:
    """The supervision of the clone's driver: ``args.supervision``, else what the resolved
    hyperparameters ``params`` set."""
    if args.supervision is not None:
        return args.supervision
    return SupervisionConfig.from_hyperparams(params)


def expert_start_sampler(
    config: EnvConfig, references: ExpertReferences | None = None, spread: float = 0.25
) -> Callable[[np.random.Generator, Route], dict[str, Any]]:
    """Random start states around the exact expert's trajectory on each route."""
    refs = references or ExpertReferences(config)

    def sample(rng: np.random.Generator, route: Route) -> dict[str, Any]:
        try:
            ref = refs.get(route)
        except Exception:  # no expert trajectory: draw around the schedule instead
            ref = None
        return random_start(rng, route, ref, spread)

    return sample


def imitate(args: ImitationArgs, log: Callable[[str], None] = print) -> Path:
    """Demonstrations from the closed-loop expert, BC, optional DAgger; writes the clone.

    Raises:
        UsageError: A non-empty ``out`` without ``overwrite``, or invalid hyperparameters,
            route, vehicle, map or ``env_kwargs`` (checked before any work).
        KeyboardInterrupt: After keeping the parts already finished (module docstring).
    """
    run_dir = output_dir(args.out, option="--out", overwrite=args.overwrite)
    check_overrides(args.algo, args.hyperparams)
    params = load_hyperparams(args.algo, ENV_ID, args.hyperparams)
    check_hyperparams(args.algo, params)
    clone_supervision(args, params)  # the hyperparameters' layers, named if out of range
    config = args.env_config
    config.check()
    clear_run(run_dir)  # an earlier run's results (only with overwrite can there be any)
    progress = _Progress(run_dir, args, log, clone_supervision(args, params))
    try:
        return _imitate(args, params, progress, log)
    except KeyboardInterrupt:
        progress.interrupted()
        raise


class _Progress:
    """The parts of an :func:`imitate` run finished so far, kept in its run folder."""

    def __init__(
        self,
        run_dir: Path,
        args: ImitationArgs,
        log: Callable[[str], None],
        supervision: SupervisionConfig,
    ) -> None:
        self.run_dir, self.args, self.log = run_dir, args, log
        self.supervision = supervision
        self.pairs: int | None = None  # pairs in demonstrations.npz
        self.clone_part: str | None = None  # the part the saved clone finished
        self.start = time.perf_counter()

    def demonstrations(self, demos: Any) -> None:
        """Keep the demonstrations (``demonstrations.npz``)."""
        demos.save(self.run_dir / "demonstrations.npz")
        self.pairs = len(demos)

    def clone(self, model: Any, demos: Any, history: list[dict[str, Any]], part: str) -> None:
        """Keep the clone as it stands after ``part``, and its demonstrations so far."""
        demos.save(self.run_dir / "demonstrations.npz")
        self.pairs, self.clone_part = len(demos), part
        self.save(model, history, finished=False)

    def save(self, model: Any, history: list[dict[str, Any]], finished: bool) -> Path:
        """Write the clone's run folder (``save_clone``) with the history so far."""
        args = self.args
        run_dir = save_clone(
            model,
            self.run_dir,
            args.algo,
            args.env_config,
            method="dagger" if args.dagger_rounds else "bc",
            details={
                "args": asdict(args),
                "history": history,
                "wall_s": round(time.perf_counter() - self.start, 2),
                "finished": finished,
            },
            hyperparams=args.hyperparams,
            supervision=self.supervision,
        )
        atomic_write_text(run_dir / "command.txt", _command(args) + "\n")
        return run_dir

    def interrupted(self) -> None:
        """Say what an interrupted run kept."""
        if self.pairs is None:
            self.log(
                f"interrupted before the demonstrations were complete; {self.run_dir} is empty"
            )
            return
        kept = f"demonstrations.npz ({self.pairs} pairs)"
        if self.clone_part is not None:
            kept += (
                f" and the clone after {self.clone_part} (model.zip; imitation.json: unfinished)"
            )
        self.log(f"interrupted; {self.run_dir} keeps {kept}")


def _imitate(
    args: ImitationArgs,
    params: dict[str, Any],
    progress: _Progress,
    log: Callable[[str], None],
) -> Path:
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    config = args.env_config
    mapping = ActionMap.of(params.get("incremental_action"))
    features = ObservationFeatures.from_params(params)
    expert = PlanOnceExpert(
        config.vehicle_obj(), config.map_obj(), deadline_margin=args.label_margin_s
    )
    refs = ExpertReferences(config)
    starts = expert_start_sampler(config, refs, args.start_spread) if args.random_starts else None
    budget = None if args.demo_minutes is None else 60.0 * args.demo_minutes
    start = time.perf_counter()
    # From the route start the expert is deterministic: one episode per fixed route suffices.
    n_plain = args.episodes if config.is_random else 1
    demos = collect_demonstrations(
        expert, config, n_plain, args.seed, None, max_seconds=budget, features=features
    )
    if starts is not None:
        left = None if budget is None else max(budget - (time.perf_counter() - start), 0.0)
        demos = demos + collect_demonstrations(
            expert,
            config,
            args.episodes,
            args.seed + 1,
            starts,
            max_seconds=left,
            features=features,
        )
    log(
        f"demonstrations: {len(demos)} pairs, {demos.n_episodes} episodes, "
        f"{time.perf_counter() - start:.1f} s"
    )
    progress.demonstrations(demos)
    model = new_model(args.algo, config, args.hyperparams, seed=args.seed)
    bc = BCConfig(epochs=args.epochs, loss=args.loss, seed=args.seed)
    history: list[dict[str, Any]] = []
    if args.pretrain_episodes > 0:
        history.append(pretrain(model, args, mapping, features, log))
    if args.dagger_rounds > 0:

        def keep_round(aggregated: Any, rounds: list[dict[str, Any]]) -> None:
            done = rounds[-1]["round"]
            part = "behaviour cloning (DAgger round 0)" if done == 0 else f"DAgger round {done}"
            progress.clone(model, aggregated, history + rounds, part)

        cfg = DaggerConfig(
            iterations=args.dagger_rounds,
            episodes_per_iteration=args.dagger_episodes,
            action_noise=args.action_noise,
            random_starts=args.random_starts,
            labelling="tail",
            states_per_episode=args.dagger_states,
            max_seconds_per_round=None if args.round_minutes is None else 60 * args.round_minutes,
            bc=bc,
        )
        demos, rounds = dagger(
            model,
            expert,
            config,
            demos,
            cfg,
            starts,
            args.seed,
            log,
            mapping,
            features,
            supervision=progress.supervision,
            on_round=keep_round,
        )
        history += rounds
    else:
        losses = behaviour_cloning(model, demos, bc, mapping)
        history.append(
            {
                "round": 0,
                "pairs": len(demos),
                "final_loss": losses[-1],
                "action_rmse": action_error(model, demos, mapping),
            }
        )
        log(f"behaviour cloning: action RMSE {history[-1]['action_rmse']:.4f}")
    demos.save(progress.run_dir / "demonstrations.npz")
    return progress.save(model, history, finished=True)


def pretrain(
    model: Any,
    args: ImitationArgs,
    mapping: ActionMap | None,
    features: ObservationFeatures,
    log: Callable[[str], None],
) -> dict[str, Any]:
    """Clone the literature-energy expert first (BC + ``pretrain_rounds`` DAgger rounds).

    The exact formulation *without* the map solves far faster than with it, so it covers many
    more routes and learner states; its plans have the same structure (accelerate, cruise,
    coast, brake, and catch up when late), which the map expert's demonstrations then refine.
    They are not optimal under the map, so they only pretrain.
    """
    start = time.perf_counter()
    config = args.env_config
    teacher = PlanOnceExpert(
        config.vehicle_obj(),
        None,
        name="expert (no map)",
        deadline_margin=args.label_margin_s,
    )
    demos = collect_demonstrations(
        teacher, config, args.pretrain_episodes, args.seed + 7, features=features
    )
    bc = BCConfig(epochs=args.pretrain_epochs, loss=args.loss, seed=args.seed)
    cfg = DaggerConfig(
        iterations=args.pretrain_rounds,
        episodes_per_iteration=max(args.pretrain_episodes // 4, 1),
        action_noise=args.action_noise,
        labelling="tail",
        states_per_episode=args.dagger_states,
        bc=bc,
    )
    demos, _ = dagger(
        model, teacher, config, demos, cfg, None, args.seed + 7, log, mapping, features
    )
    row = {
        "round": "pretrain",
        "pairs": len(demos),
        "episodes": demos.n_episodes,
        "action_rmse": action_error(model, demos, mapping),
        "wall_s": round(time.perf_counter() - start, 1),
    }
    log(
        f"pretraining on the map-less expert: {len(demos)} pairs, {demos.n_episodes} episodes, "
        f"action RMSE {row['action_rmse']:.4f}, {row['wall_s']} s"
    )
    return row


def _command(args: ImitationArgs) -> str:
    import shlex

    parts = [
        "limetime",
        "imitate",
        "--algo",
        args.algo,
        "--route",
        args.route,
        "--vehicle",
        args.vehicle,
        "--map",
        args.efficiency_map or "none",
        "--episodes",
        str(args.episodes),
        "--dagger",
        str(args.dagger_rounds),
        "--dagger-episodes",
        str(args.dagger_episodes),
        "--epochs",
        str(args.epochs),
        "--loss",
        args.loss,
        "--label-margin",
        f"{args.label_margin_s:g}",
        "--seed",
        str(args.seed),
        "--out",
        args.out,
    ]
    if args.random_starts:
        parts.append("--random-starts")
    for key, value in args.hyperparams.items():
        parts += ["--hyperparams", f"{key}={json.dumps(value)}"]
    if args.supervision is not None:
        from agents.cli import supervision_flags

        parts += supervision_flags(args.supervision)
    return shlex.join(parts)
