"""Experiment definitions as data: a YAML file per experiment, loaded into a frozen config.

``agents/experiments/<name>.yml`` ships the experiments of ``limetime results`` (``headline``:
the agents' headline results). A file holds the vehicle and map, one section per part
(:class:`RLPart`, :class:`ImitationPart`, :class:`RandomPart`; every key required) and
``profiles``: named overrides of those values, merged key by key (``quick``: tiny budgets for a
smoke run). :func:`load_experiment` resolves a name or a path and a profile into one
:class:`ExperimentConfig`; an unknown or missing key, or a value of the wrong kind, is a
``ValueError`` naming the file, the key and the value.

Light on purpose (PyYAML and the standard library): ``limetime results --config`` is checked
before torch loads.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from limetime_env.cliutil import UsageError, show

__all__ = [
    "DEFAULT_EXPERIMENT",
    "QUICK_PROFILE",
    "ExperimentConfig",
    "FinetuneStage",
    "ImitationPart",
    "RLPart",
    "RandomPart",
    "load_experiment",
    "shipped_experiments",
]

EXPERIMENTS_DIR = Path(__file__).resolve().parent
"""Where the shipped experiment files live."""

DEFAULT_EXPERIMENT = "headline"
"""The experiment ``limetime results`` runs without ``--config``."""

QUICK_PROFILE = "quick"
"""The profile ``--quick`` selects."""

_HYPERPARAMS_DIR = EXPERIMENTS_DIR.parent / "hyperparams"


# ------------------------------------------------------------------------------------ checks
# Each field names its check in its metadata; a check returns the value in its stored form.
def _text(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _Bad("a non-empty string")
    return value


def _count(least: int) -> Any:
    def check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise _Bad("a positive integer" if least else "an integer >= 0")
        return value

    return check


def _number(positive: bool, none: bool = False) -> Any:
    what = "a positive finite number" if positive else "a finite number >= 0"
    what += " or null" if none else ""

    def check(value: Any) -> float | None:
        if value is None and none:
            return None
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
            or value < 0
            or (positive and value == 0)
        ):
            raise _Bad(what)
        return float(value)

    return check


def _algo(value: Any) -> str:
    names = sorted(p.stem for p in _HYPERPARAMS_DIR.glob("*.yml"))
    if value not in names:
        raise _Bad(f"one of {', '.join(names)}")
    return str(value)


def _map_name(value: Any) -> str | None:
    if value is None:
        return None
    return _text(value)


def _routes(value: Any) -> tuple[str, ...]:
    if not isinstance(value, list | tuple) or not value:
        raise _Bad("a non-empty list of route names")
    return tuple(_text(v) for v in value)


def _shares(value: Any) -> tuple[float, ...]:
    what = "a non-empty list of numbers in [0, 1]"
    if not isinstance(value, list | tuple) or not value:
        raise _Bad(what)
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 1:
            raise _Bad(what)
    return tuple(float(v) for v in value)


def _hyperparams(value: Any) -> dict[str, Any]:
    if not isinstance(value, dict) or not all(isinstance(k, str) and k for k in value):
        raise _Bad("a mapping of hyperparameter names (dotted keys allowed) to values")
    return copy.deepcopy(value)


class _Bad(Exception):
    """A value failed its check; the argument says what would be valid."""


class _FieldError(ValueError):
    """A field of a config failed its check (:meth:`_Checked.__post_init__`)."""

    def __init__(self, owner: str, name: str, valid: str, value: Any) -> None:
        super().__init__(f"{owner}.{name} must be {valid}, got {show(value)}")
        self.name, self.valid, self.value = name, valid, value


def _spec(check: Any) -> Any:
    return field(metadata={"check": check})


class _Checked:
    """Checks every field that names a check on construction, storing the checked form
    (tuples for lists, floats for numbers); a nested section must be of its class."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(typing.cast(Any, self)):
            if "check" not in f.metadata:
                continue
            value, check = getattr(self, f.name), f.metadata["check"]
            if check is None:
                section = _SECTIONS[f.name]
                if not isinstance(value, section):
                    raise _FieldError(type(self).__name__, f.name, section.__name__, value)
                continue
            try:
                object.__setattr__(self, f.name, check(value))
            except _Bad as bad:
                raise _FieldError(type(self).__name__, f.name, str(bad), value) from None


# ----------------------------------------------------------------------------------- configs
@dataclass(frozen=True)
class RLPart(_Checked):
    """``rl``: an algorithm trained from scratch on one route within a wall-time cap.

    Attributes:
        title: The part's heading in the report.
        target_gap_pct: The headline target: mean gap to the exact expert [%].
        route: Training and evaluation route.
        algo: Algorithm (a file of ``agents/hyperparams``).
        seed: Seed of the algorithm and the environments.
        timesteps: Step budget.
        eval_freq: Environment steps between evaluations.
        max_minutes: Wall-time cap of the training run [min].
    """

    title: str = _spec(_text)
    target_gap_pct: float = _spec(_number(positive=True))
    route: str = _spec(_text)
    algo: str = _spec(_algo)
    seed: int = _spec(_count(0))
    timesteps: int = _spec(_count(1))
    eval_freq: int = _spec(_count(1))
    max_minutes: float = _spec(_number(positive=True))


@dataclass(frozen=True)
class FinetuneStage(_Checked):
    """``imitation.finetune``: PPO fine-tuning of the DAgger clone.

    Attributes:
        timesteps: Step budget.
        eval_freq: Environment steps between evaluations.
        max_minutes: Wall-time cap [min].
        hyperparams: PPO overrides (``limetime train --hyperparams``).
    """

    timesteps: int = _spec(_count(1))
    eval_freq: int = _spec(_count(1))
    max_minutes: float = _spec(_number(positive=True))
    hyperparams: dict[str, Any] = _spec(_hyperparams)


@dataclass(frozen=True)
class ImitationPart(_Checked):
    """``imitation``: behaviour cloning, then DAgger, then fine-tuning, on one route.

    Attributes:
        title: The part's heading in the report.
        target_gap_pct: The headline target [%].
        route: Training and evaluation route.
        seed: Seed of the demonstrations and the clone.
        episodes: Expert demonstrations (route start and random starts near the expert).
        epochs: Behaviour-cloning epochs.
        dagger_rounds: DAgger rounds of the DAgger clone (the BC clone has none).
        dagger_episodes: Learner episodes labelled per DAgger round.
        hyperparams: The clones' policy (:class:`agents.pipeline.ImitationArgs`).
        finetune: The fine-tuning stage.
    """

    title: str = _spec(_text)
    target_gap_pct: float = _spec(_number(positive=True))
    route: str = _spec(_text)
    seed: int = _spec(_count(0))
    episodes: int = _spec(_count(1))
    epochs: int = _spec(_count(1))
    dagger_rounds: int = _spec(_count(0))
    dagger_episodes: int = _spec(_count(1))
    hyperparams: dict[str, Any] = _spec(_hyperparams)
    finetune: FinetuneStage = _spec(None)


@dataclass(frozen=True)
class RandomPart(_Checked):
    """``random``: a clone trained on random routes only, evaluated on routes it never saw.

    Attributes:
        title: The part's heading in the report.
        target_gap_pct: The headline target on :attr:`eval_routes` [%].
        seed: Seed of the demonstrations and the clone.
        pretrain_episodes: Routes of the map-less expert the clone is pretrained on.
        pretrain_epochs: Pretraining epochs.
        episodes: Map-expert demonstrations.
        demo_minutes: Wall-time box of the demonstrations [min]; ``None``: none.
        dagger_rounds: DAgger rounds.
        dagger_episodes: Learner episodes labelled per round.
        round_minutes: Wall-time box of a round's labelling [min]; ``None``: none.
        epochs: Behaviour-cloning epochs per round.
        label_margin_s: The labeller plans for the deadline minus this [s].
        hyperparams: The clone's policy and driver settings.
        ensemble_members: Networks fit on all the aggregated labels (their mean drives).
        ensemble_epochs: Epochs of each member.
        eval_routes: The routes of the headline row (never trained on).
        held_out_routes: Random routes of the training mixture from a generator the training
            never uses.
        held_out_seed: That generator's seed.
        validation_routes: Random routes on which driver settings are chosen
            (``--approach-sweep``): neither the thesis routes nor the held-out ones.
        validation_seed: Their generator's seed.
        sweep_shares: The station-approach shares of ``--approach-sweep`` (0 = off).
    """

    title: str = _spec(_text)
    target_gap_pct: float = _spec(_number(positive=True))
    seed: int = _spec(_count(0))
    pretrain_episodes: int = _spec(_count(0))
    pretrain_epochs: int = _spec(_count(1))
    episodes: int = _spec(_count(1))
    demo_minutes: float | None = _spec(_number(positive=True, none=True))
    dagger_rounds: int = _spec(_count(0))
    dagger_episodes: int = _spec(_count(1))
    round_minutes: float | None = _spec(_number(positive=True, none=True))
    epochs: int = _spec(_count(1))
    label_margin_s: float = _spec(_number(positive=False))
    hyperparams: dict[str, Any] = _spec(_hyperparams)
    ensemble_members: int = _spec(_count(2))
    ensemble_epochs: int = _spec(_count(1))
    eval_routes: tuple[str, ...] = _spec(_routes)
    held_out_routes: int = _spec(_count(1))
    held_out_seed: int = _spec(_count(0))
    validation_routes: int = _spec(_count(1))
    validation_seed: int = _spec(_count(0))
    sweep_shares: tuple[float, ...] = _spec(_shares)


@dataclass(frozen=True)
class ExperimentConfig(_Checked):
    """One resolved experiment: a file's values with one of its profiles applied.

    Attributes:
        name: The file's stem (``headline``).
        file: The file it was read from.
        profile: The profile applied, ``None`` for the file's own values.
        vehicle: Vehicle preset of every part.
        efficiency_map: Map preset or path of every part; ``None``: the literature energy.
        rl: The ``rl`` part.
        imitation: The ``imitation`` part.
        random: The ``random`` part.
    """

    name: str
    file: str
    profile: str | None
    vehicle: str = _spec(_text)
    efficiency_map: str | None = _spec(_map_name)
    rl: RLPart = _spec(None)
    imitation: ImitationPart = _spec(None)
    random: RandomPart = _spec(None)

    @property
    def quick(self) -> bool:
        """Whether this is the ``quick`` profile (``--quick``)."""
        return self.profile == QUICK_PROFILE

    @property
    def label(self) -> str:
        """``name`` or ``name:profile``, for messages and the report."""
        return self.name if self.profile is None else f"{self.name}:{self.profile}"

    def record(self) -> dict[str, Any]:
        """The resolved config as plain JSON data (lists for tuples), as the parts record it."""
        return typing.cast(dict[str, Any], _plain(dataclasses.asdict(self)))

    def part_view(self, part: str) -> dict[str, Any]:
        """What a finished part depends on: the vehicle, the map and its own section."""
        return part_view(self.record(), part)


def part_view(record: dict[str, Any], part: str) -> dict[str, Any]:
    """The values of a recorded config (:meth:`ExperimentConfig.record`) that ``part`` used."""
    return {k: record.get(k) for k in ("vehicle", "efficiency_map", part)}


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


# ----------------------------------------------------------------------------------- loading
_SECTIONS: dict[str, type] = {
    "rl": RLPart,
    "imitation": ImitationPart,
    "random": RandomPart,
    "finetune": FinetuneStage,
}


def shipped_experiments() -> list[str]:
    """The names of the experiment files shipped in ``agents/experiments``."""
    return sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.yml"))


def experiment_file(config: str | Path) -> Path:
    """The file of ``config``: a path to a YAML file, or the name of a shipped experiment.

    Raises:
        UsageError: Neither.
    """
    path = Path(config)
    if path.is_file():
        return path
    shipped = EXPERIMENTS_DIR / f"{config}.yml"
    if path.name == str(config) and shipped.is_file():
        return shipped
    names = ", ".join(shipped_experiments()) or "none"
    raise UsageError(
        f"{show(str(config))} is neither an experiment file nor a shipped experiment "
        f"(shipped: {names})"
    )


def load_experiment(
    config: str | Path = DEFAULT_EXPERIMENT, profile: str | None = None
) -> ExperimentConfig:
    """The :class:`ExperimentConfig` of ``config`` (a path or a shipped name) with ``profile``.

    Raises:
        UsageError: ``config`` is no file and no shipped experiment.
        ValueError: The file is not valid YAML, has an unknown or missing key or a bad value,
            or has no profile ``profile``; the message names the file and the key.
    """
    path = experiment_file(config)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ValueError(f"{path}: not valid YAML{where}: {getattr(err, 'problem', err)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: must be a mapping of keys, got {show(data)}")
    data = dict(data)
    profiles = data.pop("profiles", {}) or {}
    if not isinstance(profiles, dict):
        raise ValueError(
            f"{path}: profiles must be a mapping of profile names, got {show(profiles)}"
        )
    context = str(path)
    if profile is not None:
        if profile not in profiles:
            names = ", ".join(map(str, profiles)) or "none"
            raise UsageError(f"{path}: has no profile {show(profile)} (profiles: {names})")
        data = _merge(data, profiles[profile], f"profiles.{profile}.", context)
        context = f"{path} (profile {profile})"
    values = _build(ExperimentConfig, data, "", context, skip=("name", "file", "profile"))
    try:
        return ExperimentConfig(name=path.stem, file=str(path), profile=profile, **values)
    except _FieldError as err:
        raise ValueError(
            f"{context}: {err.name} must be {err.valid}, got {show(err.value)}"
        ) from None


def _merge(base: dict[str, Any], override: Any, where: str, context: str) -> dict[str, Any]:
    """``base`` with ``override``'s values, key by key; a key ``base`` lacks is refused
    (except inside ``hyperparams``, which takes new names)."""
    if not isinstance(override, dict):
        raise ValueError(f"{context}: {where.rstrip('.')} must be a mapping, got {show(override)}")
    out = dict(base)
    for key, value in override.items():
        if key not in base and not where.endswith("hyperparams."):
            raise ValueError(f"{context}: unknown key {where}{key} (not in the file's values)")
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            out[key] = _merge(base[key], value, f"{where}{key}.", context)
        else:
            out[key] = value
    return out


def _build(
    cls: type, data: Any, where: str, context: str, skip: tuple[str, ...] = ()
) -> dict[str, Any]:
    """The constructor arguments of dataclass ``cls`` from the mapping ``data`` (nested
    sections built), every key present and known."""
    if not isinstance(data, dict):
        raise ValueError(f"{context}: {where.rstrip('.')} must be a mapping, got {show(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in skip}
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ValueError(f"{context}: unknown key {where}{unknown[0]} (valid: {', '.join(fields)})")
    missing = [k for k in fields if k not in data]
    if missing:
        raise ValueError(f"{context}: missing key {where}{missing[0]}")
    values = dict(data)
    for name, f in fields.items():
        if f.metadata.get("check", 0) is None:  # a nested section
            section = _SECTIONS[name]
            values[name] = _construct(section, data[name], f"{where}{name}.", context)
    return values


def _construct(cls: type, data: Any, where: str, context: str) -> Any:
    """``cls`` built from ``data``; a field's failed check names the file and the key."""
    values = _build(cls, data, where, context)
    try:
        return cls(**values)
    except _FieldError as err:
        raise ValueError(
            f"{context}: {where}{err.name} must be {err.valid}, got {show(err.value)}"
        ) from None
