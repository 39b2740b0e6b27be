"""``limetime train | evaluate | imitate | ensemble | demos | results`` (registered by
:mod:`limetime_env.cli`). Thin: parse, build the typed arguments, call the library.

Registering imports nothing heavy (the standard library, :mod:`limetime_env.cliutil` and
:mod:`agents.results_args`): torch, Stable-Baselines3 and Gymnasium load inside the command
functions, so ``limetime --help``, ``simulate`` and ``solve`` do not pay for them.

Every command checks its options and output paths before it starts any work: a mistake is a
:class:`~limetime_env.cliutil.UsageError` (one line, exit 2), counts use the positive-number
argument types, and no file or run folder is replaced without ``--overwrite``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from limetime_env.cliutil import (
    UsageError,
    add_overwrite,
    nonnegative_float,
    nonnegative_int,
    output_dir,
    output_file,
    positive_float,
    positive_int,
    show,
    unit_interval,
)

ALGO_CHOICES = ("a2c", "ddpg", "ppo", "sac", "td3", "tqc")


def register(sub: Any) -> None:
    """Add the agents' sub-commands to the ``limetime`` parser."""
    _register_train(sub)
    _register_evaluate(sub)
    _register_imitate(sub)
    _register_ensemble(sub)
    _register_demos(sub)
    _register_results(sub)


def env_options(p: argparse.ArgumentParser, route_default: str | None = "thesis-1") -> None:
    """Add the environment options every agents command shares (vehicle, map, env kwargs)."""
    p.add_argument("--vehicle", default="thesis", help="vehicle preset (default: thesis)")
    p.add_argument(
        "--map",
        default="thesis-table9",
        help="efficiency map preset or CSV; 'none' for the literature energy "
        "(default: thesis-table9)",
    )
    p.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=JSON",
        help="extra gym.make argument, e.g. lookahead=3 (repeatable)",
    )


def env_kwargs(items: list[str]) -> dict[str, Any]:
    """``["lookahead=3"]`` → ``{"lookahead": 3}`` (keys are checked against the environment
    by :func:`agents.envs.check_env_kwargs` where the config is built)."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(
                f"--env-kwarg {item!r} must read KEY=JSON, e.g. lookahead=3 or "
                'reward_weights={"stall": 1000}'
            )
        try:
            out[key.strip()] = json.loads(text)
        except ValueError:
            raise UsageError(
                f"--env-kwarg {item!r}: the value {text!r} is not JSON (numbers as 3 or 0.5, "
                'strings in double quotes, mappings as {"stall": 1000})'
            ) from None
    return out


def env_config(args: argparse.Namespace, route: str) -> Any:
    """The checked :class:`agents.envs.EnvConfig` of the options (route, vehicle, map and
    ``--env-kwarg``: unknown names fail here, before any work)."""
    from agents.envs import EnvConfig

    config = EnvConfig(route, args.vehicle, map_option(args.map), env_kwargs(args.env_kwarg))
    config.check()
    return config


def map_option(name: str) -> str | None:
    """The ``--map`` value for the library: ``"none"`` means no map."""
    return None if name.lower() == "none" else name


# ---------------------------------------------------------------------------- train
def _register_train(sub: Any) -> None:
    p = sub.add_parser("train", help="train an SB3 agent on LiMETIME-v0 into a run folder")
    p.add_argument("--algo", choices=ALGO_CHOICES, help="algorithm")
    p.add_argument(
        "--route",
        default="thesis-1",
        help="route name, JSON path, 'random' (a new random route at every reset) or "
        "'random-pool:COUNT[:SEED]' (COUNT random routes drawn once with SEED, default 0; "
        "one picked at every reset)",
    )
    p.add_argument(
        "--timesteps", type=positive_int, help="budget (default: n_timesteps of the YAML)"
    )
    p.add_argument("--seed", type=nonnegative_int, default=0)
    p.add_argument(
        "--n-envs", type=positive_int, help="parallel envs (default: n_envs of the YAML)"
    )
    p.add_argument("--out", help="run folder (default: runs/<algo>-<route>-s<seed>)")
    env_options(p)
    p.add_argument("--init-from", help="run folder whose policy weights start this run")
    p.add_argument(
        "--hyperparams",
        action="append",
        default=[],
        metavar="KEY=YAML",
        help="override a hyperparameter, e.g. n_steps=32 or policy_kwargs.net_arch=[8] "
        "(repeatable)",
    )
    p.add_argument(
        "--vec-env",
        choices=("dummy", "subproc", "native"),
        default="dummy",
        help="dummy: DummyVecEnv over single envs; subproc: SubprocVecEnv; native: the native "
        "vector env, for what it covers (--n-envs default 256; see agents.vec_env)",
    )
    p.add_argument(
        "--eval-freq", type=positive_int, default=20_000, help="env steps between evaluations"
    )
    p.add_argument("--eval-episodes", type=positive_int, default=1)
    p.add_argument("--eval-route", action="append", help="evaluation route (repeatable)")
    p.add_argument("--max-minutes", type=positive_float, help="stop after this wall time")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-expert", action="store_true", help="evaluate without the expert gap")
    supervision_options(
        p,
        "supervision of the run's driver in its evaluations and config.yml "
        "(limetime_env.supervision; default: what the hyperparameters set, guards on)",
    )
    p.add_argument(
        "--from-run",
        help="rerun the arguments stored in this run folder; options typed beside it override "
        "the stored ones (e.g. --seed 1 --out DIR)",
    )
    add_overwrite(p, "the run in a non-empty --out folder (its model, evaluations, summary)")
    p.set_defaults(func=cmd_train, parser=p)


_RENAMED = {  # command-line dests that are not TrainArgs field names
    "map": "efficiency_map",
    "env_kwarg": "env_kwargs",
    "eval_route": "eval_routes",
    "no_progress": "progress",
    "no_expert": "expert_reference",
}


def _typed_options(args: argparse.Namespace) -> set[str]:
    """The dests of the options typed on the command line (argparse's own parsing, abbreviations
    included): with every default set to None, a typed option is the one that is not None."""
    quiet = copy.deepcopy(args.parser)
    quiet.set_defaults(**dict.fromkeys(vars(args)))
    given = vars(quiet.parse_args(args.argv[1:]))  # argv[0] is the sub-command
    return {dest for dest, value in given.items() if value is not None}


def train_args(args: argparse.Namespace) -> Any:
    """The :class:`agents.train.TrainArgs` of parsed ``limetime train`` arguments: with
    ``--from-run DIR`` the stored ones, overridden by the options typed beside it, written to
    ``DIR-rerun`` unless ``--out`` is typed; never into a folder that already holds a run.
    The supervision options (:func:`supervision_from_args`) change the stored supervision, or
    else what the hyperparameters set; without them the run keeps the stored one (``None``:
    its hyperparameters decide)."""
    from agents.hyperparams import check_overrides, parse_overrides
    from agents.train import TrainArgs, check_out_folder, resolved_config, run_supervision

    stored = TrainArgs.from_run(args.from_run) if args.from_run else None
    algo = args.algo or (stored.algo if stored else None)
    if not algo:
        raise ValueError("--algo is required (or --from-run DIR)")
    out = args.out or f"runs/{algo}-{args.route.replace(':', '_')}-s{args.seed}"
    targs = TrainArgs(
        algo=algo,
        out=out,
        route=args.route,
        vehicle=args.vehicle,
        efficiency_map=map_option(args.map),
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        hyperparams=parse_overrides(args.hyperparams),
        init_from=args.init_from,
        vec_env=args.vec_env,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        eval_routes=tuple(args.eval_route) if args.eval_route else None,
        max_minutes=args.max_minutes,
        progress=not args.no_progress,
        env_kwargs=env_kwargs(args.env_kwarg),
        expert_reference=not args.no_expert,
    )
    typed_overrides = targs.hyperparams
    if stored is not None:
        typed = _typed_options(args) - {"from_run", "overwrite", *SUPERVISION_DESTS}
        fields = {_RENAMED.get(dest, dest) for dest in typed}
        changes = {name: getattr(targs, name) for name in fields}
        for name in ("hyperparams", "env_kwargs"):  # typed entries update the stored ones
            if name in changes:
                changes[name] = {**getattr(stored, name), **changes[name]}
        if "out" not in typed:
            changes["out"] = f"{str(args.from_run).rstrip('/')}-rerun"
        targs = dataclasses.replace(stored, **changes)

    def default() -> Any:
        check_overrides(targs.algo, targs.hyperparams)
        return run_supervision(targs, resolved_config(targs))

    supervision = supervision_from_args(
        args, default, typed_overrides, stored.supervision if stored else None
    )
    targs = dataclasses.replace(targs, supervision=supervision, overwrite=bool(args.overwrite))
    check_out_folder(targs.out, targs.overwrite)
    return targs


def cmd_train(args: argparse.Namespace) -> int:
    """``limetime train``."""
    from agents.train import train

    run_dir = train(train_args(args), argv=["limetime", *args.argv])
    summary = json.loads((run_dir / "summary.json").read_text())
    print(f"{run_dir}: {summary_line(summary)}")
    return 0


def summary_line(summary: dict[str, Any]) -> str:
    """The outcome of a run's final evaluation (``summary.json``) in one line: the numbers
    when every trip was on time, else the verdict first (``failed (stalled at 1757.9 m)``,
    ``arrived 12.3 s late``) and the numbers only where completed trips give them."""
    steps = f"{summary.get('timesteps')} steps in {_fmt(summary.get('train_wall_s'), ' s', 0)}"
    objective, gap = summary.get("objective_MJ"), summary.get("gap_pct")
    on_time = summary.get("on_time_rate")
    status = summary.get("status")
    if status == "on time" or (status is None and objective is not None and on_time == 1.0):
        return (
            f"objective {_fmt(objective, ' MJ')}, gap {_fmt(gap, ' %')}, "
            f"on time {on_time:.0%}, {steps}"
        )
    verdict = summary.get("verdict") or (
        "failed (no completed trip)" if objective is None else f"on time {_fmt(on_time, '', 2)}"
    )
    parts = [verdict]
    if objective is not None:
        n = summary.get("n_completed")
        over = f" over {n} completed trip{'s' if n != 1 else ''}" if n is not None else ""
        parts.append(f"objective {_fmt(objective, ' MJ')}{over}, gap {_fmt(gap, ' %')}")
    return ", ".join([*parts, steps])


# ---------------------------------------------------------------------------- evaluate
_SUITE_EXCLUSIVE = {
    "route": "--route",
    "vehicle": "--vehicle",
    "map": "--map",
    "episodes": "--episodes",
    "figure": "--figure",
}
"""Options of ``limetime evaluate`` that a suite sets itself (refused beside ``--suite``)."""


def _register_evaluate(sub: Any) -> None:
    p = sub.add_parser(
        "evaluate", help="score models, the expert and baselines against the exact expert"
    )
    p.add_argument(
        "--model",
        action="append",
        required=True,
        help="expert | plan | plan:FILE | baseline:rule | RUN_DIR | RUN_DIR/best (repeatable)",
    )
    p.add_argument("--route", action="append", help="route (repeatable; default thesis-1)")
    p.add_argument(
        "--suite",
        action="append",
        metavar="NAME",
        help="a fixed evaluation suite (agents/suites/NAME.yml: thesis-2-6, sampler-default, "
        "ttobench-shipped, validation; or a suite file); repeatable; its items set the routes, "
        "vehicles and maps, so --route, --vehicle, --map, --episodes and --figure are refused "
        "beside it",
    )
    p.add_argument(
        "--episodes", type=positive_int, help="episodes per route (default 1; not with --suite)"
    )
    env_options(p)
    p.set_defaults(vehicle=None, map=None)  # typed or not: --suite refuses typed ones
    p.add_argument("--json", action="store_true", help="print the summaries as JSON")
    p.add_argument("--out", help="also write the JSON to this file")
    p.add_argument("--figure", help="write a PNG of the speed profiles to this file")
    p.add_argument("--no-expert", action="store_true", help="skip the expert comparison")
    supervision_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar (--suite)")
    add_overwrite(p, "an existing --figure or --out file")
    p.set_defaults(func=cmd_evaluate, heartbeat=True)


SUPERVISION_DESTS = (
    "no_supervision",
    "no_guards",
    "no_stop_guard",
    "no_arrival_guard",
    "no_curve_guard",
    "hold_tolerance",
    "approach_brake",
)
"""The dests of :func:`supervision_options`."""

HYPERPARAM_LAYERS = {"approach_brake": "--approach-brake", "hold_tolerance": "--hold-tolerance"}
"""Hyperparameters that also set a supervision layer, and the option that sets it."""


def supervision_options(
    p: argparse.ArgumentParser,
    title: str = "supervision of learned drivers (limetime_env.supervision; default: the run's)",
) -> None:
    """Add the options that switch the supervision layers of learned drivers
    (:mod:`limetime_env.supervision`; the run's ``config.yml`` sets them otherwise): the one
    definition of the group, shared by every command that evaluates or records a learned
    driver (``evaluate``, ``train``, ``imitate``, ``ensemble``, ``tune``, ``batch evaluate``,
    ``results --approach-sweep``)."""
    g = p.add_argument_group(title)
    g.add_argument(
        "--no-supervision",
        action="store_true",
        help="the network alone: every supervision layer off",
    )
    g.add_argument(
        "--no-guards",
        action="store_true",
        help="without the arrival and braking-curve guards (the stop guard stays)",
    )
    g.add_argument("--no-stop-guard", action="store_true", help="without the stop guard")
    g.add_argument("--no-arrival-guard", action="store_true", help="without the arrival guard")
    g.add_argument("--no-curve-guard", action="store_true", help="without the braking-curve guard")
    g.add_argument(
        "--hold-tolerance",
        type=nonnegative_float,
        metavar="DELTA",
        help="hold deadband of this width in action units instead of the run's (0 = off)",
    )
    g.add_argument(
        "--approach-brake",
        type=unit_interval,
        metavar="SHARE",
        help="station-approach controller at this share in [0, 1] instead of the run's (0 = off)",
    )


def supervision_changes(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`~limetime_env.supervision.SupervisionConfig` fields the options set
    (:func:`supervision_options`); ``{}`` keeps each run's own.

    Raises:
        UsageError: ``--no-supervision`` beside an option that switches a layer on.
    """
    if args.no_supervision:
        on = [
            f"{flag} {value:g}"
            for flag, value in (
                ("--hold-tolerance", args.hold_tolerance),
                ("--approach-brake", args.approach_brake),
            )
            if value
        ]
        if on:
            raise UsageError(
                f"--no-supervision switches every layer off; drop {' and '.join(on)} "
                "(or --no-supervision)"
            )
        return {
            "approach_brake": 0.0,
            "hold_tolerance": 0.0,
            "arrival_guard": False,
            "curve_guard": False,
            "stop_guard": False,
        }
    changes: dict[str, Any] = {}
    if args.approach_brake is not None:
        changes["approach_brake"] = args.approach_brake
    if args.hold_tolerance is not None:
        changes["hold_tolerance"] = args.hold_tolerance
    if args.no_guards or args.no_arrival_guard:
        changes["arrival_guard"] = False
    if args.no_guards or args.no_curve_guard:
        changes["curve_guard"] = False
    if args.no_stop_guard:
        changes["stop_guard"] = False
    return changes


def supervision_given(args: argparse.Namespace) -> bool:
    """Whether any option of :func:`supervision_options` was given."""
    return any(getattr(args, dest, None) not in (None, False) for dest in SUPERVISION_DESTS)


def supervision_from_args(
    args: argparse.Namespace,
    default: Callable[[], Any],
    hyperparams: dict[str, Any] | None = None,
    stored: Any = None,
) -> Any:
    """The :class:`~limetime_env.supervision.SupervisionConfig` that the options of
    :func:`supervision_options` ask for, or ``stored`` when none is given (``None``: the run's
    hyperparameters decide).

    The options change ``stored`` if a run recorded one (``limetime train --from-run``), else
    ``default()`` (what the run's hyperparameters set; called only when needed).

    Args:
        args: The parsed options.
        default: The supervision the options change when nothing is stored.
        hyperparams: ``--hyperparams`` overrides typed beside the options: a typed
            ``approach_brake`` or ``hold_tolerance`` also changes ``stored`` (it set that
            layer), and one that contradicts its option is refused.
        stored: The supervision a run recorded, or ``None``.

    Raises:
        UsageError: Contradicting options (see :func:`supervision_changes`) or hyperparameters.
    """
    import dataclasses as dc

    from limetime_env.supervision import SupervisionConfig

    changes = supervision_changes(args)
    typed = {k: v for k, v in (hyperparams or {}).items() if k in HYPERPARAM_LAYERS}
    layers = SupervisionConfig.from_hyperparams(typed)  # typed values checked, as hyperparams
    for key in typed:
        if key in changes and changes[key] != getattr(layers, key):
            option = "--no-supervision" if args.no_supervision else HYPERPARAM_LAYERS[key]
            given = "" if args.no_supervision else f" {show(changes[key])}"
            raise UsageError(
                f"--hyperparams {key}={show(typed[key])} contradicts {option}{given}; "
                "give one of them"
            )
    if not changes and (stored is None or not typed):
        return stored
    start = stored if stored is not None else default()
    return dc.replace(start, **{**{k: getattr(layers, k) for k in typed}, **changes})


def supervision_flags(config: Any) -> list[str]:
    """The options of :func:`supervision_options` that give ``config`` whatever the run's
    own supervision is (for the command line that reproduces a run)."""
    from limetime_env.supervision import SupervisionConfig

    if config == SupervisionConfig.off():
        return ["--no-supervision"]
    flags = ["--approach-brake", repr(config.approach_brake)]
    flags += ["--hold-tolerance", repr(config.hold_tolerance)]
    for guard in ("stop_guard", "arrival_guard", "curve_guard"):
        if not getattr(config, guard):
            flags.append(f"--no-{guard.replace('_', '-')}")
    return flags


def apply_supervision(changes: dict[str, Any], driver: Any) -> None:
    """The supervision ``changes`` (fields of
    :class:`~limetime_env.supervision.SupervisionConfig`) on a learned driver's own
    supervision; other drivers have no layers and are left alone."""
    from agents.drivers import SB3Driver

    if changes and isinstance(driver, SB3Driver):
        driver.supervision = dataclasses.replace(driver.supervision, **changes)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``limetime evaluate``: on ``--route`` routes, or on ``--suite`` suites."""
    out = None
    if args.out is not None:
        out = output_file(args.out, option="--out", overwrite=args.overwrite)
    changes = supervision_changes(args)
    if args.suite:
        return _evaluate_suites(args, out, changes)
    from agents.drivers import load_driver
    from agents.evaluate import ExpertReferences, evaluate_on_routes
    from agents.report import comparison_table, speed_profile_figure
    from limetime_env.cliutil import atomic_path

    args.vehicle = args.vehicle or "thesis"
    args.map = args.map or "thesis-table9"
    figure = None
    if args.figure is not None:
        figure = output_file(args.figure, option="--figure", overwrite=args.overwrite)
    routes = args.route or ["thesis-1"]
    config = env_config(args, routes[0])
    for route in routes[1:]:
        if not config.with_route(route).is_random:
            config.with_route(route).route_obj()
    drivers = []
    for spec in args.model:  # every model is loaded before the first is evaluated
        driver = load_driver(spec, config)
        apply_supervision(changes, driver)
        drivers.append((spec, driver))
    refs = None if args.no_expert else ExpertReferences(config)
    evaluations = [
        evaluate_on_routes(driver, config, routes, refs, args.episodes or 1, name=spec)
        for spec, driver in drivers
    ]
    summaries = [e.summary() for e in evaluations]
    text = json.dumps(summaries if len(summaries) > 1 else summaries[0], indent=1, default=float)
    print(text if args.json else comparison_table(summaries))
    if out is not None:
        _write_json(out, text, args.json)
    if figure is not None:
        with atomic_path(figure) as tmp:
            speed_profile_figure(evaluations, config, routes[0], refs, tmp)
        print(f"figure: {figure}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _evaluate_suites(args: argparse.Namespace, out: Path | None, changes: dict[str, Any]) -> int:
    """``limetime evaluate --suite …``: every model on every suite (agents.suites)."""
    typed = [flag for dest, flag in _SUITE_EXCLUSIVE.items() if getattr(args, dest) is not None]
    if typed:
        raise UsageError(
            f"--suite cannot be combined with {', '.join(typed)}: a suite names its own "
            "routes, vehicles and maps, one trip each; drop them (or drop --suite)"
        )
    from agents.envs import check_env_kwargs
    from agents.suites import SuiteRunner, load_suite, suite_table

    suites = [load_suite(name) for name in args.suite]  # unknown names fail before any work
    extra = env_kwargs(args.env_kwarg)
    check_env_kwargs(extra)
    settings = {
        "no_guards": bool(args.no_guards),
        "approach_brake": args.approach_brake,
        "supervision_changes": changes,
    }
    runner = SuiteRunner(
        extra,
        expert=not args.no_expert,
        progress=not args.no_progress,
        configure=lambda driver: apply_supervision(changes, driver),
        settings=settings,
    )
    for suite in suites:  # expand (and check) every suite before the first trip is driven
        suite.items[0].check(extra)
    first = suites[0].items[0]
    for spec in args.model:  # every model is loaded before the first is evaluated
        runner.driver(spec, first)
    results = []
    try:
        for spec in args.model:
            results += [runner.run(spec, suite) for suite in suites]
    except KeyboardInterrupt:  # keep the finished model × suite results
        if out is not None and results:
            _write_json(out, json.dumps(results, indent=1, default=float), True)
        raise
    text = json.dumps(results if len(results) > 1 else results[0], indent=1, default=float)
    print(text if args.json else suite_table(results))
    if out is not None:
        _write_json(out, text, args.json)
    return 0


def _write_json(out: Path, text: str, quiet: bool) -> None:
    """``--out``: the JSON, written atomically; its path on stderr with --json, else stdout
    (after Ctrl-C, the finished results only, always as a list)."""
    from limetime_env.cliutil import atomic_write_text

    atomic_write_text(out, text + "\n")
    print(f"written to {out}", file=sys.stderr if quiet else sys.stdout)


# ---------------------------------------------------------------------------- imitate
def _register_imitate(sub: Any) -> None:
    p = sub.add_parser("imitate", help="behaviour cloning (+ DAgger) from the exact expert")
    p.add_argument(
        "--algo",
        choices=("ppo", "sac", "a2c", "td3", "ddpg", "tqc"),
        default="ppo",
        help="SB3 policy class to clone into (default: ppo)",
    )
    p.add_argument(
        "--route",
        default="thesis-1",
        help="route name, 'random' or 'random-pool:COUNT[:SEED]' (see train --help)",
    )
    env_options(p)
    p.add_argument(
        "--episodes", type=positive_int, default=20, help="expert demonstration episodes"
    )
    p.add_argument("--random-starts", action="store_true", help="start demos at random states")
    p.add_argument(
        "--dagger", type=nonnegative_int, default=0, metavar="ROUNDS", help="DAgger rounds"
    )
    p.add_argument(
        "--dagger-episodes", type=positive_int, default=10, help="learner episodes per round"
    )
    p.add_argument("--epochs", type=positive_int, default=1000)
    p.add_argument("--loss", choices=("mse", "nll"), default="mse")
    p.add_argument(
        "--label-margin",
        type=nonnegative_float,
        default=0.0,
        metavar="SECONDS",
        help="the expert labels plan for the deadline minus this (default 0)",
    )
    p.add_argument("--seed", type=nonnegative_int, default=0)
    p.add_argument("--hyperparams", action="append", default=[], metavar="KEY=YAML")
    supervision_options(
        p,
        "supervision of the clone's driver in the DAgger rounds and its config.yml "
        "(limetime_env.supervision; default: what the hyperparameters set, guards on)",
    )
    p.add_argument("--out", required=True, help="run folder of the clone")
    add_overwrite(p, "the files of a non-empty --out folder")
    p.set_defaults(func=cmd_imitate, heartbeat=True)


def _register_ensemble(sub: Any) -> None:
    p = sub.add_parser(
        "ensemble",
        help="fit fresh networks on a clone's demonstrations; the driver averages them",
    )
    p.add_argument("--from", dest="source", required=True, metavar="DIR", help="a clone run")
    p.add_argument(
        "--members", type=positive_int, default=3, help="networks, at least 2 (default: 3)"
    )
    p.add_argument(
        "--epochs", type=positive_int, default=100, help="epochs per network (default: 100)"
    )
    p.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the first network")
    supervision_options(
        p,
        "supervision of the ensemble's driver, recorded in its config.yml "
        "(limetime_env.supervision; default: the clone's)",
    )
    p.add_argument("--out", required=True, help="run folder of the ensemble")
    add_overwrite(p, "the files of a non-empty --out folder")
    p.set_defaults(func=cmd_ensemble, heartbeat=True)


def cmd_ensemble(args: argparse.Namespace) -> int:
    """``limetime ensemble``."""
    from agents.drivers import config_supervision, run_config
    from agents.imitation import fit_ensemble

    supervision = supervision_from_args(
        args, lambda: config_supervision(run_config(Path(args.source)))
    )
    run_dir = fit_ensemble(
        args.source,
        args.out,
        args.members,
        args.epochs,
        args.seed,
        overwrite=args.overwrite,
        supervision=supervision,
    )
    print(f"ensemble written to {run_dir}")
    return 0


def cmd_imitate(args: argparse.Namespace) -> int:
    """``limetime imitate``."""
    from agents.hyperparams import ENV_ID, check_overrides, load_hyperparams, parse_overrides
    from agents.pipeline import ImitationArgs, imitate
    from limetime_env.supervision import SupervisionConfig

    output_dir(args.out, option="--out", overwrite=args.overwrite)
    overrides = parse_overrides(args.hyperparams)

    def default() -> Any:
        check_overrides(args.algo, overrides)
        return SupervisionConfig.from_hyperparams(load_hyperparams(args.algo, ENV_ID, overrides))

    supervision = supervision_from_args(args, default, overrides)
    run_dir = imitate(
        ImitationArgs(
            algo=args.algo,
            route=args.route,
            vehicle=args.vehicle,
            efficiency_map=map_option(args.map),
            env_kwargs=env_kwargs(args.env_kwarg),
            episodes=args.episodes,
            random_starts=args.random_starts,
            dagger_rounds=args.dagger,
            dagger_episodes=args.dagger_episodes,
            epochs=args.epochs,
            loss=args.loss,
            label_margin_s=args.label_margin,
            seed=args.seed,
            hyperparams=overrides,
            supervision=supervision,
            out=args.out,
            overwrite=args.overwrite,
        )
    )
    print(f"clone written to {run_dir}")
    return 0


# ---------------------------------------------------------------------------- demos
def _register_demos(sub: Any) -> None:
    p = sub.add_parser("demos", help="record closed-loop expert demonstrations (npz / Minari)")
    p.add_argument("--route", default="thesis-1")
    env_options(p)
    p.add_argument("--episodes", type=positive_int, default=10)
    p.add_argument("--random-starts", action="store_true")
    p.add_argument("--seed", type=nonnegative_int, default=0)
    p.add_argument("--out", help="write the pairs to this .npz file")
    p.add_argument(
        "--minari",
        metavar="DATASET_ID",
        help="also export a Minari dataset, e.g. limetime/thesis-1/expert-v0",
    )
    add_overwrite(p, "an existing --out file or --minari dataset")
    p.set_defaults(func=cmd_demos, heartbeat=True)


def cmd_demos(args: argparse.Namespace) -> int:
    """``limetime demos``."""
    from agents.demonstrations import (
        check_minari_target,
        collect_demonstrations,
        export_minari,
    )
    from agents.drivers import PlanOnceExpert
    from agents.pipeline import expert_start_sampler

    if args.out is not None:
        if Path(args.out).suffix != ".npz":
            raise UsageError(f"--out {args.out}: the file name must end in .npz")
        output_file(args.out, option="--out", overwrite=args.overwrite)
    if args.minari:
        if args.env_kwarg:
            raise UsageError("--minari records the environment's defaults; drop --env-kwarg")
        check_minari_target(args.minari, args.overwrite)
    config = env_config(args, args.route)
    expert = PlanOnceExpert(config.vehicle_obj(), config.map_obj())
    starts = expert_start_sampler(config) if args.random_starts else None
    demos = collect_demonstrations(expert, config, args.episodes, args.seed, starts)
    print(f"{len(demos)} pairs from {demos.n_episodes} episodes")
    if args.out:
        demos.save(args.out)
        print(f"written to {args.out}")
    if args.minari:
        path = export_minari(
            expert,
            args.minari,
            args.episodes,
            args.route,
            args.vehicle,
            map_option(args.map),
            args.seed,
            overwrite=args.overwrite,
        )
        print(f"Minari dataset {args.minari} at {path}")
    return 0


# ---------------------------------------------------------------------------- results
def _register_results(sub: Any) -> None:
    p = sub.add_parser("results", help="reproduce the agents' headline results")
    from agents.results_args import add_arguments

    add_arguments(p)
    p.set_defaults(func=cmd_results, heartbeat=True)


def cmd_results(args: argparse.Namespace) -> int:
    """``limetime results``."""
    from agents.results import run_from_args

    return run_from_args(args)


def _fmt(x: float | None, unit: str = "", digits: int = 2) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}{unit}"
