"""The agents' headline results, reproducible by one command::

    limetime results --out results                 # or: python -m agents.results --out results
    limetime results --out smoke --quick           # the same with the quick profile's budgets
    limetime results --config my.yml --out mine    # another experiment file

The experiment is data: ``--config`` names a YAML file or a shipped experiment
(:mod:`agents.experiments`; default ``headline``), resolved with its profile into one
:class:`agents.experiments.ExperimentConfig`; each part records that resolved config in its
JSON. Three parts, each writing ``<out>/<part>.json`` and its run folders; the command then
prints one table from every part found in ``<out>`` (so parts may also run separately, e.g.
``--only rl --only imitation`` and ``--only random`` in two processes, then ``--only report``):

* ``rl`` — one route: an algorithm trained **from scratch** within a wall-time cap, evaluated
  with the deterministic policy; the checkpoint kept is the best evaluation during training
  (all episodes on time first, then the lowest objective) — the run folder also holds the
  final one.
* ``imitation`` — behaviour cloning on expert demonstrations (the route start and random start
  states near the expert's path), then DAgger rounds in which the expert restarts from states
  the clone visited; then PPO fine-tuning of the DAgger clone.
* ``random`` — a clone trained on **random routes only** (:class:`agents.envs.RouteMixture`)
  with the features and driver settings of its hyperparameters (time pressure, route preview:
  :mod:`agents.features`; the station-approach controller,
  :func:`agents.forces.approach_action`, whose share ``--approach-sweep`` compares on
  :func:`validation_routes`): pretrained on routes of the fast map-less exact expert, then
  expert demonstrations and DAgger rounds with the map, the labels aimed
  ``label_margin_s`` early; then fresh networks fit on all the aggregated labels, whose mean
  action drives (:func:`agents.imitation.fit_ensemble`). Evaluated on the config's
  ``eval_routes``, which it never saw, and on held-out random routes
  (:func:`held_out_routes`), the DAgger network alone and the rule-based driver alongside. A
  finished DAgger stage in ``<out>/dagger-random`` with the same arguments is reused
  (:func:`finished_clone`).

The run is resumable: a part writes its JSON only once finished, and ``--out`` on the folder of
a results run keeps the parts finished there with the same config and runs the others
(:mod:`agents.results_args`, which also holds the options; ``--overwrite`` runs finished parts
again, ``--only`` runs the parts it names). Every file is written atomically.

Every number is measured by :func:`agents.evaluate.evaluate_policy` in the environment, with
the exact expert's replayed plan as yardstick (``gap_pct``). The best-checkpoint choice of the
``rl`` and fine-tuning runs uses their training route, which is also their evaluation route (a
single fixed route is the task there). Learned drivers keep the stop, arrival and
braking-curve guards of :class:`agents.drivers.SB3Driver`; rows marked "stop guard only" show
them without the latter two. A row whose trips failed says so (``failed (stalled at …)``,
``n_failed``); its means count only the completed trips (:class:`agents.evaluate.Evaluation`).
How the shipped values were reached, and the runs behind them: ``docs/results/README.md``.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from agents.envs import EnvConfig
from agents.evaluate import ON_TIME_TOL_S, Evaluation, ExpertReferences, evaluate_on_routes
from agents.experiments import ExperimentConfig, load_experiment, part_view
from agents.report import comparison_table, speed_profile_figure
from agents.results_args import (
    PARTS,
    RUN_MARKER,
    add_arguments,
    check_out,
    experiment_from_args,
    part_record,
    sweep_supervision,
)
from limetime_env._validate import json_ready
from limetime_env.cliutil import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    OneLineParser,
    UsageError,
    atomic_write_text,
    show,
)
from limetime_env.route import Route

__all__ = ["PARTS", "add_arguments", "finished_clone", "report", "run_results"]


# ------------------------------------------------------------------- the runs of each part
STOP_GUARD_ONLY: dict[str, Any] = {"arrival_guard": False, "curve_guard": False}
"""A learned driver's supervision changes of the rows "stop guard only"."""

NO_HOLD: dict[str, Any] = {"hold_tolerance": 0.0}
"""... of the rows "no hold deadband"."""

NO_APPROACH: dict[str, Any] = {"approach_brake": 0.0}
"""... of the rows "no approach controller"."""


def rl_args(config: ExperimentConfig, out: Path) -> Any:
    """The :class:`agents.train.TrainArgs` of the ``rl`` part's run in ``out``."""
    from agents.train import TrainArgs

    rl = config.rl
    return TrainArgs(
        algo=rl.algo,
        out=str(out / f"{rl.algo}-{rl.route}"),
        route=rl.route,
        vehicle=config.vehicle,
        efficiency_map=config.efficiency_map,
        timesteps=rl.timesteps,
        seed=rl.seed,
        eval_freq=rl.eval_freq,
        max_minutes=rl.max_minutes,
        progress=False,
        overwrite=True,  # the part's own folder (check_out vetted --out)
    )


class _DaggerRounds(TypedDict, total=False):
    """The DAgger options of :class:`agents.pipeline.ImitationArgs` (empty for a BC clone)."""

    dagger_rounds: int
    dagger_episodes: int


def clone_args(config: ExperimentConfig, out: Path, dagger: bool) -> Any:
    """The :class:`agents.pipeline.ImitationArgs` of the ``imitation`` part's DAgger clone
    (``<out>/dagger-<route>``) or, ``dagger=False``, its BC clone (``<out>/bc-<route>``)."""
    from agents.pipeline import ImitationArgs

    part = config.imitation
    rounds: _DaggerRounds = (
        {"dagger_rounds": part.dagger_rounds, "dagger_episodes": part.dagger_episodes}
        if dagger
        else {}
    )
    return ImitationArgs(
        out=str(out / f"{'dagger' if dagger else 'bc'}-{part.route}"),
        route=part.route,
        vehicle=config.vehicle,
        efficiency_map=config.efficiency_map,
        episodes=part.episodes,
        random_starts=True,
        epochs=part.epochs,
        seed=part.seed,
        hyperparams=copy.deepcopy(part.hyperparams),
        overwrite=True,
        **rounds,
    )


def finetune_args(config: ExperimentConfig, out: Path, init_from: Path) -> Any:
    """The :class:`agents.train.TrainArgs` of the PPO fine-tuning of the clone ``init_from``."""
    from agents.train import TrainArgs

    part, stage = config.imitation, config.imitation.finetune
    return TrainArgs(
        algo="ppo",
        out=str(out / f"ppo-finetune-{part.route}"),
        route=part.route,
        vehicle=config.vehicle,
        efficiency_map=config.efficiency_map,
        seed=part.seed,
        init_from=str(init_from),
        hyperparams=copy.deepcopy(stage.hyperparams),
        timesteps=stage.timesteps,
        eval_freq=stage.eval_freq,
        max_minutes=stage.max_minutes,
        progress=False,
        overwrite=True,
    )


def random_clone_args(config: ExperimentConfig, out: Path) -> Any:
    """The :class:`agents.pipeline.ImitationArgs` of the ``random`` part's DAgger stage
    (``<out>/dagger-random``): what :func:`finished_clone` compares to reuse it."""
    from agents.pipeline import ImitationArgs

    part = config.random
    return ImitationArgs(
        out=str(out / "dagger-random"),
        route="random",
        vehicle=config.vehicle,
        efficiency_map=config.efficiency_map,
        episodes=part.episodes,
        random_starts=False,  # every route is new: its start is the state to learn
        dagger_rounds=part.dagger_rounds,
        dagger_episodes=part.dagger_episodes,
        label_margin_s=part.label_margin_s,
        epochs=part.epochs,
        seed=part.seed,
        hyperparams=copy.deepcopy(part.hyperparams),
        demo_minutes=part.demo_minutes,
        round_minutes=part.round_minutes,
        pretrain_episodes=part.pretrain_episodes,
        pretrain_epochs=part.pretrain_epochs,
        overwrite=True,
    )


# ---------------------------------------------------------------------------------- parts
def part_rl(out: Path, config: ExperimentConfig) -> dict[str, Any]:
    """The config's algorithm from scratch on its route within the wall-time cap."""
    from agents.train import train

    args = rl_args(config, out)
    start = time.perf_counter()
    run_dir = train(args)
    wall = time.perf_counter() - start
    env = args.env_config
    refs = ExpertReferences(env)
    keep: list[Evaluation] = []
    algo, route = config.rl.algo, [config.rl.route]
    best = f"{run_dir}/best"
    rows = [
        _evaluate(best, env, route, refs, f"{algo} (best eval)", keep),
        _evaluate(
            best,
            env,
            route,
            refs,
            f"{algo} (best eval), stop guard only",
            supervision=STOP_GUARD_ONLY,
        ),
        _evaluate(str(run_dir), env, route, refs, f"{algo} (final)", keep),
    ]
    for spec in ("expert", "plan", "plan:limetime", "baseline:rule"):
        try:
            kept = keep if spec in ("expert", "baseline:rule") else None
            rows.append(_evaluate(spec, env, route, refs, spec, kept))
        except Exception as err:  # a baseline that cannot run must not sink the results
            print(f"baseline {spec} skipped: {err}")
    summary = json.loads((run_dir / "summary.json").read_text())
    return {
        "part": "rl",
        "algo": algo,
        "train_wall_s": summary["train_wall_s"],
        "part_wall_s": round(wall, 1),
        "timesteps": summary["timesteps"],
        "figures": _figures(keep, env, route, refs, out, "rl"),
        "rows": rows,
    }


def part_imitation(out: Path, config: ExperimentConfig) -> dict[str, Any]:
    """BC, then BC + DAgger, then PPO fine-tuning of the DAgger clone, on the config's route."""
    from agents.pipeline import imitate
    from agents.train import train

    route = [config.imitation.route]
    env = EnvConfig(route[0], config.vehicle, config.efficiency_map)
    refs = ExpertReferences(env)
    walls = {}
    start = time.perf_counter()
    dg_dir = imitate(clone_args(config, out, dagger=True))
    walls["dagger_wall_s"] = round(time.perf_counter() - start, 1)
    keep: list[Evaluation] = []
    rows = [_evaluate(str(dg_dir), env, route, refs, "bc+dagger", keep)]
    start = time.perf_counter()
    bc_dir = imitate(clone_args(config, out, dagger=False))
    walls["bc_wall_s"] = round(time.perf_counter() - start, 1)
    rows.append(_evaluate(str(bc_dir), env, route, refs, "bc", keep))
    rows.append(
        _evaluate(str(dg_dir), env, route, refs, "bc+dagger, no hold deadband", supervision=NO_HOLD)
    )
    rows.append(
        _evaluate(
            str(dg_dir), env, route, refs, "bc+dagger, stop guard only", supervision=STOP_GUARD_ONLY
        )
    )
    start = time.perf_counter()
    ft_dir = train(finetune_args(config, out, dg_dir))
    walls["finetune_wall_s"] = round(time.perf_counter() - start, 1)
    rows.append(_evaluate(f"{ft_dir}/best", env, route, refs, "bc+dagger+ppo (best eval)", keep))
    figures = _figures(keep, env, route, refs, out, "imitation")
    return {"part": "imitation", **walls, "figures": figures, "rows": rows}


def part_random(out: Path, config: ExperimentConfig) -> dict[str, Any]:
    """A clone trained on random routes only (BC + DAgger, then an ensemble refit on the
    aggregated labels), evaluated on the config's ``eval_routes`` and on held-out random
    routes.

    The DAgger stage (``<out>/dagger-random``, most of the time) is reused when that folder
    already holds a finished run with exactly these arguments (:func:`random_clone_args`)."""
    from agents.imitation import fit_ensemble
    from agents.pipeline import imitate

    part = config.random
    start = time.perf_counter()
    args = random_clone_args(config, out)
    run_dir = Path(args.out)
    reused = finished_clone(run_dir, args)
    if reused:
        print(f"reusing the finished DAgger run in {run_dir} (same arguments)")
    else:
        imitate(args)
    info = json.loads((run_dir / "imitation.json").read_text())
    ens_start = time.perf_counter()
    ens_dir = fit_ensemble(
        run_dir,
        out / "ensemble-random",
        members=part.ensemble_members,
        epochs=part.ensemble_epochs,
        seed=part.seed,
        overwrite=True,
    )
    ens_wall = time.perf_counter() - ens_start
    routes = list(part.eval_routes)
    env = EnvConfig(routes[0], config.vehicle, config.efficiency_map)
    refs = ExpertReferences(env)
    ens, single = str(ens_dir), str(run_dir)
    names = _routes_label(routes)
    keep: list[Evaluation] = []
    rows = [_evaluate(ens, env, routes, refs, f"ensemble-random (routes {names})", keep)]
    rows.append(
        _evaluate(ens, env, routes, refs, "ensemble, stop guard only", supervision=STOP_GUARD_ONLY)
    )
    rows.append(
        _evaluate(ens, env, routes, refs, "ensemble, no hold deadband", supervision=NO_HOLD)
    )
    rows.append(
        _evaluate(
            ens, env, routes, refs, "ensemble, no approach controller", supervision=NO_APPROACH
        )
    )
    for route in routes:
        rows.append(_evaluate(ens, env, [route], refs, "ensemble-random"))
    rows.append(_evaluate(single, env, routes, refs, "dagger-random (one network)", keep))
    rows.append(
        _evaluate(
            single,
            env,
            routes,
            refs,
            "dagger-random, no approach controller",
            supervision=NO_APPROACH,
        )
    )
    rows.append(_evaluate("baseline:rule", env, routes, refs, f"baseline:rule ({names})", keep))
    held_out = held_out_routes(config)
    label = f"({len(held_out)} held-out random)"
    rows.append(_evaluate(ens, env, held_out, refs, f"ensemble-random {label}"))
    rows.append(
        _evaluate(
            ens,
            env,
            held_out,
            refs,
            f"ensemble {label}, stop guard only",
            supervision=STOP_GUARD_ONLY,
        )
    )
    rows.append(_evaluate(single, env, held_out, refs, f"dagger-random {label}"))
    rows.append(_evaluate("baseline:rule", env, held_out, refs, f"baseline:rule {label}"))
    figures = _figures(keep, env, routes, refs, out, "random")
    return {
        "part": "random",
        "dagger_wall_s": info["wall_s"],
        "dagger_reused": reused,
        "ensemble_wall_s": round(ens_wall, 1),
        "wall_s": round(time.perf_counter() - start, 1),
        "pairs": info["history"][-1]["pairs"],
        "episodes": info["history"][-1]["episodes"],
        "ensemble_members": part.ensemble_members,
        "figures": figures,
        "rows": rows,
    }


def _routes_label(routes: list[str]) -> str:
    """``2-6`` for thesis routes 2 to 6 in order, else the names joined by commas."""
    numbers = [r.removeprefix("thesis-") for r in routes]
    if len(routes) > 1 and all(
        n.isdigit() and n != r for n, r in zip(numbers, routes, strict=True)
    ):
        first, last = int(numbers[0]), int(numbers[-1])
        if [int(n) for n in numbers] == list(range(first, last + 1)):
            return f"{first}-{last}"
    return ", ".join(routes)


def finished_clone(run_dir: Path, args: Any) -> bool:
    """Whether ``run_dir`` holds a finished clone (model, demonstrations, ``imitation.json``)
    made with exactly the arguments ``args`` (:class:`agents.pipeline.ImitationArgs`; its
    ``overwrite`` is about the folder, not the clone, and is not compared; a field the
    recorded arguments lack, as written before it existed, counts as its default)."""
    files = ("model.zip", "demonstrations.npz", "args.json", "imitation.json")
    if not all((run_dir / f).exists() for f in files):
        return False
    try:
        recorded = json.loads((run_dir / "imitation.json").read_text()).get("args")
    except (OSError, ValueError, AttributeError):
        return False
    if not isinstance(recorded, dict):
        return False
    wanted = json.loads(json.dumps(asdict(args), default=str))
    defaults = json.loads(json.dumps(asdict(type(args)(out=args.out)), default=str))
    recorded = {k: v for k, v in {**defaults, **recorded}.items() if k != "overwrite"}
    return recorded == {k: v for k, v in wanted.items() if k != "overwrite"}


def held_out_routes(config: ExperimentConfig) -> list[Route]:
    """The config's ``random.held_out_routes`` random routes of the training mixture, from a
    generator the training never uses (``random.held_out_seed``): how the random-route clone
    does inside its own distribution, beside the ``eval_routes`` outside it."""
    part = config.random
    return _mixture_routes(part.held_out_routes, part.held_out_seed, config.vehicle)


def validation_routes(config: ExperimentConfig, n: int | None = None) -> list[Route]:
    """``n`` (default: the config's ``random.validation_routes``) random routes of the
    training mixture (seed ``random.validation_seed``) for choosing driver settings
    (:func:`approach_sweep`): neither the evaluation routes nor the held-out ones."""
    part = config.random
    count = part.validation_routes if n is None else n
    return _mixture_routes(count, part.validation_seed, config.vehicle)


def _mixture_routes(n: int, seed: int, vehicle: str) -> list[Route]:
    from agents.envs import RouteMixture
    from limetime_env.vehicle import Vehicle

    mixture, train = RouteMixture(seed=seed), Vehicle.preset(vehicle)
    return [mixture(np.random.default_rng(0), train) for _ in range(n)]


def approach_sweep(
    spec: str,
    shares: list[float] | None = None,
    n_routes: int | None = None,
    config: ExperimentConfig | None = None,
    supervision: dict[str, Any] | None = None,
) -> str:
    """The table of a learned driver (run folder ``spec``) with its station-approach
    controller at each of ``shares`` (default: the config's ``random.sweep_shares``; 0 = off;
    :func:`limetime_env.supervision.approach_action`) on :func:`validation_routes` — how the
    random clone's ``approach_brake`` is chosen; ``supervision`` changes the driver's other
    layers (fields of :class:`~limetime_env.supervision.SupervisionConfig`) for every row::

        limetime results --approach-sweep DIR [--no-stop-guard ...]
    """
    import torch

    torch.set_num_threads(1)
    config = config or load_experiment()
    env = EnvConfig(config.random.eval_routes[0], config.vehicle, config.efficiency_map)
    refs = ExpertReferences(env)
    routes = validation_routes(config, n_routes)
    rows = []
    for share in config.random.sweep_shares if shares is None else shares:
        label = f"approach_brake {share:g}"
        changes = {**(supervision or {}), "approach_brake": share}
        row = _evaluate(spec, env, routes, refs, label, supervision=changes)
        rows.append(row)
    return comparison_table(rows)


def _evaluate(
    spec: str,
    config: EnvConfig,
    routes: list[str] | list[Route],
    refs: ExpertReferences,
    label: str,
    keep: list[Evaluation] | None = None,
    supervision: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The summary row of ``spec`` (its evaluation appended to ``keep`` for the figures);
    ``supervision`` changes a learned driver's own supervision (fields of
    :class:`~limetime_env.supervision.SupervisionConfig`, e.g. :data:`STOP_GUARD_ONLY`), to
    show what its layers do."""
    from agents.cli import apply_supervision
    from agents.drivers import load_driver

    driver = load_driver(spec, config)
    apply_supervision(supervision or {}, driver)
    evaluation = evaluate_on_routes(driver, config, routes, refs, 1, name=label)
    if keep is not None:
        keep.append(evaluation)
    summary = evaluation.summary()
    summary.pop("episodes_detail")
    summary["spec"] = spec
    return summary


def _figures(
    evaluations: list[Evaluation],
    config: EnvConfig,
    routes: list[str],
    refs: Any,
    out: Path,
    part: str,
) -> list[str]:
    """One speed-profile PNG per route: ``<out>/<part>-<route>.png``."""
    return [
        str(speed_profile_figure(evaluations, config, r, refs, out / f"{part}-{r}.png").name)
        for r in routes
    ]


_PART_FUNCS: dict[str, Callable[[Path, ExperimentConfig], dict[str, Any]]] = {
    "rl": part_rl,
    "imitation": part_imitation,
    "random": part_random,
}


def check_config(config: ExperimentConfig) -> None:
    """Resolve the config's vehicle, map and named routes before any work.

    Raises:
        ValueError: One of them does not resolve (the message names the file and the key).
    """
    from limetime_env.efficiency_map import EfficiencyMap
    from limetime_env.route import resolve_route
    from limetime_env.vehicle import Vehicle

    routes = {
        "rl.route": config.rl.route,
        "imitation.route": config.imitation.route,
        **{f"random.eval_routes[{i}]": r for i, r in enumerate(config.random.eval_routes)},
    }
    names: dict[str, tuple[Callable[[Any], Any], Any]] = {
        "vehicle": (Vehicle.preset, config.vehicle),
        "efficiency_map": (EfficiencyMap.load, config.efficiency_map),
        **{key: (resolve_route, r) for key, r in routes.items() if not EnvConfig(r).is_random},
    }
    for key, (resolve, value) in names.items():
        if value is None:
            continue
        try:
            resolve(value)
        except (ValueError, KeyError, OSError) as err:
            message = " ".join(str(err).split())
            raise ValueError(
                f"{config.file}: {key} {show(value)} does not resolve: {message}"
            ) from None


def run_results(
    out: Path,
    quick: bool = False,
    only: list[str] | None = None,
    overwrite: bool = False,
    config: ExperimentConfig | None = None,
) -> str:
    """Run the parts (all, or ``only``) of ``config``, then print and return the table of every
    part found.

    ``config`` defaults to the shipped headline experiment, with its ``quick`` profile where
    ``quick`` (which is ignored when ``config`` is given). ``out`` is checked first
    (:func:`agents.results_args.check_out`): a new or empty folder, or one holding a results
    run, which is resumed — without ``only``, a part finished there with the same config is
    kept (``overwrite``: run again); a part named in ``only`` runs.

    Raises:
        UsageError: ``out`` cannot hold a results run (see ``check_out``), or a finished part
            to keep was made with another config (another profile, e.g. ``--quick`` or not).
        ValueError: The config's vehicle, map or a route does not resolve.
    """
    out = Path(out)
    if config is None:
        config = load_experiment(profile="quick" if quick else None)
    to_run = [p for p in dict.fromkeys(only or PARTS) if p != "report"]
    check_out(out, overwrite, report_only=not to_run)
    if to_run:
        check_config(config)
    if not only and not overwrite:
        kept = {p: data for p in to_run if (data := part_record(out, p)) is not None}
        for name, data in kept.items():
            _check_kept(out, name, data, config)
        for name in kept:
            print(f"{name}: finished in {out / f'{name}.json'}, kept (--overwrite runs it again)")
        to_run = [p for p in to_run if p not in kept]
    if to_run:
        import torch

        torch.set_num_threads(1)
        out.mkdir(parents=True, exist_ok=True)
        marker = {
            "quick": config.quick,
            "config": config.label,
            "config_file": config.file,
            "parts": list(PARTS),
            "command": "python -m agents.results",
        }
        atomic_write_text(out / RUN_MARKER, json.dumps(marker, indent=1) + "\n")
    for name in to_run:
        result = {**_PART_FUNCS[name](out, config), "quick": config.quick}
        result["config"] = config.record()
        text = json.dumps(json_ready(result), indent=1, default=float, allow_nan=False)
        atomic_write_text(out / f"{name}.json", text)
    text = report(out)
    print(text)
    atomic_write_text(out / "results.md", text + "\n")
    return text


def _check_kept(out: Path, name: str, data: dict[str, Any], config: ExperimentConfig) -> None:
    """Refuse to keep the finished part ``name`` (its JSON ``data``) when it was made with
    another config than ``config`` (a part written before configs were recorded: another
    ``--quick``)."""
    was_quick = bool(data.get("quick", False))
    recorded = data.get("config")
    if isinstance(recorded, dict):
        there, here = _flat(part_view(recorded, name)), _flat(config.part_view(name))
        differs = [k for k in dict.fromkeys([*there, *here]) if there.get(k) != here.get(k)]
        if not differs:
            return
        key = differs[0]
        detail = f" ({key}: {show(there.get(key))} there, {show(here.get(key))} here)"
    elif was_quick == config.quick:
        return
    else:
        detail = ""
    if was_quick != config.quick:
        made = "with --quick" if was_quick else "without --quick"
    else:
        made = f"with another config{'' if recorded is None else ' ' + _label(recorded)}"
    raise UsageError(
        f"--out {out}: its finished part {name} was run {made}{detail}; pass --overwrite to "
        "run it again with this config, --only to pick the parts to run, or choose another "
        "folder"
    )


def _label(record: dict[str, Any]) -> str:
    name, profile = record.get("name", "?"), record.get("profile")
    return str(name) if profile is None else f"{name}:{profile}"


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings as ``{"a.b": leaf}``; hyperparameter names keep their dots."""
    if isinstance(value, dict) and not prefix.endswith("hyperparams."):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix.rstrip("."): value}


def report(out: Path) -> str:
    """The table of every part in ``out`` and the headline numbers against the targets of
    the config each part recorded (the shipped headline config for a part that recorded
    none)."""
    lines = []
    shipped: ExperimentConfig | None = None
    for name in PARTS:
        data = part_record(out, name)
        if data is None:
            continue
        recorded = data.get("config")
        section = recorded.get(name) if isinstance(recorded, dict) else None
        if not isinstance(section, dict):
            shipped = shipped or load_experiment()
            section = asdict(getattr(shipped, name))
        extra = {k: v for k, v in data.items() if k not in ("rows", "part", "config")}
        if isinstance(recorded, dict):
            extra["config"] = _label(recorded)
        lines.append(f"== {name}: {section['title']}  {json.dumps(extra)}")
        lines.append(comparison_table(data["rows"]))
        lines.append(headline(data["rows"][0], float(section["target_gap_pct"])))
        lines.append("")
    return "\n".join(lines)


def headline(row: dict[str, Any], target_pct: float) -> str:
    """The verdict line of a part's first row against its gap target: met only when every
    trip is on time and the mean gap (over the completed trips) is within the target."""
    gap, on_time = row.get("gap_pct"), row.get("on_time_rate") or 0.0
    ok = gap is not None and gap <= target_pct and on_time >= 1.0
    episodes, failed = row.get("episodes"), row.get("n_failed")
    if failed is None and row.get("failure_rate") is not None and episodes is not None:
        failed = round(row["failure_rate"] * episodes)  # a row written before n_failed
    if gap is None:
        gap_text = "n/a (every trip failed)" if failed and failed == episodes else "n/a"
    elif failed:
        gap_text = f"{gap:+.2f} % over the {episodes - failed} completed trips"
    else:
        gap_text = f"{gap:+.2f} %"
    tol = row.get("on_time_tolerance_s", ON_TIME_TOL_S)
    text = (
        f"-> {row['model']}: gap {gap_text} (target <= {target_pct:g} %), "
        f"on time (<= T + {tol:g} s) {on_time:.0%}"
    )
    if failed:
        text += f", {failed} of {episodes} failed"
    verdict = row.get("verdict")
    if verdict and verdict != "on time":
        text += f" [{verdict}]"
    return f"{text}: {'MET' if ok else 'NOT MET'}"


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.results``."""
    parser = OneLineParser(
        prog="python -m agents.results",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_from_args(args)
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted (finished parts are kept)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ValueError as err:  # UsageError and the library's validation errors
        print(f"{parser.prog}: error: {' '.join(str(err).split())}", file=sys.stderr)
        return EXIT_USAGE


def run_from_args(args: argparse.Namespace) -> int:
    """Run what the options of :func:`add_arguments` ask for (the config resolved first)."""
    config = experiment_from_args(args)
    changes = sweep_supervision(args)
    if args.approach_sweep:
        print(approach_sweep(args.approach_sweep, config=config, supervision=changes))
        return 0
    run_results(
        Path(args.out), only=args.only, overwrite=getattr(args, "overwrite", False), config=config
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
