"""The options of ``limetime results`` / ``python -m agents.results`` and what ``--out`` may be.

Light on purpose (standard library, PyYAML, :mod:`agents.experiments` and
:mod:`limetime_env.cliutil` only: no torch, no Stable-Baselines3, no :mod:`agents.evaluate`), so
that ``limetime --help`` can build this sub-command's parser, and ``--config`` is checked,
without the heavy imports of :mod:`agents.results`.

``--config FILE|NAME`` names the experiment (:mod:`agents.experiments`; default: the shipped
``headline``), ``--profile NAME`` one of its profiles, ``--quick`` its ``quick`` profile. The
supervision options of ``limetime evaluate`` (:func:`agents.cli.supervision_options`) change the
driver of ``--approach-sweep`` (:func:`sweep_supervision`); a results run's drivers are
supervised as its experiment says (their hyperparameters, and the rows that switch layers off).

A results run is resumable: each part writes ``<out>/<part>.json`` only once it has finished,
so ``--out`` may be

* a new or empty folder — a fresh run;
* a folder holding a results run (:data:`RUN_MARKER`, or a ``<part>.json`` of a part) — the
  run is resumed: the parts finished there with the same config are kept, the others run
  (a part named by ``--only`` runs again; the random part reuses its finished DAgger stage);
  ``--overwrite`` runs every requested part again;
* anything else that is not empty — refused unless ``--overwrite`` (files may then be
  replaced, never deleted).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.cli import supervision_changes, supervision_given, supervision_options
from agents.experiments import (
    DEFAULT_EXPERIMENT,
    QUICK_PROFILE,
    ExperimentConfig,
    experiment_file,
    load_experiment,
)
from limetime_env.cliutil import UsageError, add_overwrite, output_dir

PARTS = ("rl", "imitation", "random")
"""The parts of a results run, in the order they run and are reported."""

RUN_MARKER = "results-run.json"
"""The file that marks a folder as a results run (written before the first part starts)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m agents.results`` and ``limetime results``."""
    parser.add_argument(
        "--out",
        default="results",
        help="output folder (default: results); a folder holding a results run is resumed",
    )
    parser.add_argument(
        "--config",
        default=DEFAULT_EXPERIMENT,
        metavar="FILE|NAME",
        help=f"the experiment: a YAML file, or the name of one in agents/experiments "
        f"(default: {DEFAULT_EXPERIMENT})",
    )
    parser.add_argument(
        "--profile", metavar="NAME", help="apply the config's profile NAME (its overrides)"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"the config's {QUICK_PROFILE!r} profile: tiny budgets (a smoke run); "
        f"same as --profile {QUICK_PROFILE}",
    )
    parser.add_argument(
        "--only",
        action="append",
        choices=(*PARTS, "report"),
        help="run only these parts (repeatable), even if finished in --out; 'report' only "
        "prints the parts found in --out",
    )
    parser.add_argument(
        "--approach-sweep",
        metavar="DIR",
        help="instead: the learned driver DIR with its station-approach controller at each of "
        "the config's random.sweep_shares on its random.validation_routes random routes (how "
        "the random clone's share is chosen)",
    )
    supervision_options(
        parser,
        "supervision of the --approach-sweep driver (limetime_env.supervision; default: the "
        "run's; the sweep sets --approach-brake itself)",
    )
    add_overwrite(
        parser,
        "the parts already finished in --out (run them again), or write into a non-empty "
        "folder that holds no results run",
    )


def sweep_supervision(args: argparse.Namespace) -> dict[str, Any]:
    """The supervision changes (:func:`agents.cli.supervision_changes`) of the
    ``--approach-sweep`` driver: ``{}`` unless an option of
    :func:`agents.cli.supervision_options` is given.

    Raises:
        UsageError: A supervision option without ``--approach-sweep`` (a results run's
            supervision is its experiment's), ``--approach-brake`` or ``--no-supervision``
            beside it (the sweep sets the share), or contradicting options.
    """
    if not supervision_given(args):
        return {}
    if not getattr(args, "approach_sweep", None):
        raise UsageError(
            "the supervision options (--no-supervision, --no-stop-guard, ...) apply to "
            "--approach-sweep only: a results run supervises its drivers as its experiment "
            "says (--config); drop them, or evaluate a run folder with limetime evaluate"
        )
    if args.approach_brake is not None or args.no_supervision:
        flag = "--approach-brake" if args.approach_brake is not None else "--no-supervision"
        raise UsageError(
            f"{flag} beside --approach-sweep: the sweep sets the station-approach share itself "
            "(random.sweep_shares of the config); drop it"
        )
    return supervision_changes(args)


def experiment_from_args(args: argparse.Namespace) -> ExperimentConfig:
    """The experiment that ``--config``, ``--profile`` and ``--quick`` name.

    Raises:
        UsageError: ``--config`` is no file and no shipped experiment, ``--quick`` and
            ``--profile`` name different profiles, or the config has no such profile.
        ValueError: The config file has an unknown or missing key or a bad value (the
            message names the file and the key).
    """
    config = getattr(args, "config", None) or DEFAULT_EXPERIMENT
    profile = getattr(args, "profile", None)
    if getattr(args, "quick", False):
        if profile not in (None, QUICK_PROFILE):
            raise UsageError(
                f"--quick is --profile {QUICK_PROFILE}, which contradicts --profile {profile}; "
                "give one of them"
            )
        profile = QUICK_PROFILE
    try:
        path = experiment_file(config)
    except UsageError as err:
        raise UsageError(f"--config {err}") from None
    return load_experiment(path, profile)


def part_record(out: Path, part: str) -> dict[str, Any] | None:
    """The finished part ``part`` in ``out`` (its ``<part>.json``), or ``None`` if there is
    none (not run, interrupted, or not a part's file)."""
    path = Path(out) / f"{part}.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("part") == part else None


def is_results_run(out: Path) -> bool:
    """Whether ``out`` holds a results run (its marker, or a finished part)."""
    out = Path(out)
    return (out / RUN_MARKER).is_file() or any(part_record(out, p) is not None for p in PARTS)


def check_out(out: str | Path, overwrite: bool = False, report_only: bool = False) -> bool:
    """Check ``--out`` before any work (see the module docstring).

    Returns:
        Whether ``out`` already holds a results run (it is then resumed).

    Raises:
        UsageError: ``out`` is a file or not writable; it is a non-empty folder that holds no
            results run and ``overwrite`` is false; or only the report was asked for and
            ``out`` holds no finished part.
    """
    path = Path(out)
    if report_only:
        if not any(part_record(path, p) is not None for p in PARTS):
            raise UsageError(
                f"--out {out}: holds no finished part ({', '.join(f'{p}.json' for p in PARTS)})"
                "; run the parts first, or give the folder of a results run"
            )
        return True
    if path.is_dir() and is_results_run(path):
        output_dir(path, option="--out", overwrite=True)  # a file or unwritable: refused
        return True
    try:
        output_dir(path, option="--out", overwrite=overwrite)
    except UsageError as err:
        if path.is_dir() and not overwrite:
            raise UsageError(
                f"--out {out}: folder is not empty and holds no results run (no {RUN_MARKER} "
                "or part file); pass --overwrite to write into it (its files may be replaced, "
                "never deleted) or choose another folder"
            ) from err
        raise
    return False
