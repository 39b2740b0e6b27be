"""A run's supervision (:class:`limetime_env.supervision.SupervisionConfig`) as part of the run:
recorded in ``config.yml`` by ``train``, ``imitate`` (``save_clone``) and ``ensemble``, read back
by :func:`agents.drivers.load_run_driver`, and chosen by the one option group
(:func:`agents.cli.supervision_options`) on every command that evaluates or records a learned
driver; ``limetime tune --vec-env native`` as ``train`` has it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import torch
import yaml

from agents.cli import supervision_flags, supervision_from_args, supervision_options
from agents.drivers import load_run_driver, run_config
from agents.envs import EnvConfig
from limetime_env.cli import main
from limetime_env.cliutil import OneLineParser, UsageError
from limetime_env.supervision import SupervisionConfig

torch.set_num_threads(1)

TRAIN = [
    "train",
    "--algo",
    "ppo",
    "--timesteps",
    "32",
    "--n-envs",
    "1",
    "--no-progress",
    "--no-expert",
    "--eval-freq",
    "1000000",
    "--map",
    "none",
    "--hyperparams",
    "n_steps=32",
    "--hyperparams",
    "batch_size=32",
    "--hyperparams",
    "n_epochs=1",
    "--hyperparams",
    "policy_kwargs.net_arch=[8]",
]


def _section(run: Path) -> SupervisionConfig:
    return SupervisionConfig.from_dict(
        yaml.safe_load((run / "config.yml").read_text())["supervision"]
    )


def _parse(*argv: str) -> argparse.Namespace:
    parser = OneLineParser(prog="t")
    supervision_options(parser)
    return parser.parse_args(list(argv))


# ---------------------------------------------------------------------------- the option group
def test_options_change_the_base_and_name_contradictions() -> None:
    base = SupervisionConfig(approach_brake=0.25, hold_tolerance=0.005)
    assert supervision_from_args(_parse(), lambda: base) is None  # nothing typed: the run's own
    assert supervision_from_args(_parse(), lambda: base, stored=base) is base
    got = supervision_from_args(_parse("--no-stop-guard", "--hold-tolerance", "0"), lambda: base)
    assert got == SupervisionConfig(0.25, 0.0, stop_guard=False)
    assert (
        supervision_from_args(_parse("--no-supervision"), lambda: base) == SupervisionConfig.off()
    )
    guards = supervision_from_args(_parse("--no-guards"), lambda: base)
    assert (guards.arrival_guard, guards.curve_guard, guards.stop_guard) == (False, False, True)
    # a typed hyperparameter changes a stored supervision; one against its option is refused
    typed = {"approach_brake": 0.5}
    assert supervision_from_args(_parse(), lambda: base, typed, stored=base).approach_brake == 0.5
    with pytest.raises(UsageError, match=r"approach_brake=0.5 contradicts --approach-brake 0.25"):
        supervision_from_args(_parse("--approach-brake", "0.25"), lambda: base, typed)
    with pytest.raises(UsageError, match="contradicts --no-supervision"):
        supervision_from_args(_parse("--no-supervision"), lambda: base, typed)
    with pytest.raises(UsageError, match="drop --approach-brake 0.25"):
        supervision_from_args(_parse("--no-supervision", "--approach-brake", "0.25"), lambda: base)


@pytest.mark.parametrize(
    "config",
    [
        SupervisionConfig(),
        SupervisionConfig.off(),
        SupervisionConfig(0.3, 0.005, arrival_guard=False, curve_guard=False),
        SupervisionConfig(0.0, 0.0, True, True, False),
    ],
)
def test_flags_reproduce_the_config_from_any_base(config: SupervisionConfig) -> None:
    other = SupervisionConfig(0.9, 0.1, True, True, True)
    assert supervision_from_args(_parse(*supervision_flags(config)), lambda: other) == config


# ---------------------------------------------------------------------------- train
def test_train_records_the_supervision_and_loading_reads_it_back(tmp_path: Path, capsys) -> None:
    run = tmp_path / "run"
    argv = [*TRAIN, "--hyperparams", "approach_brake=0.25", "--no-stop-guard", "--out", str(run)]
    assert main(argv) == 0
    chosen = SupervisionConfig(approach_brake=0.25, stop_guard=False)
    assert _section(run) == chosen
    assert load_run_driver(str(run)).supervision == chosen
    assert load_run_driver(f"{run}/best").supervision == chosen
    assert json.loads((run / "args.json").read_text())["supervision"] == chosen.to_dict()
    canonical = (run / "command.txt").read_text().splitlines()[0]
    assert "--no-stop-guard" in canonical and "--approach-brake 0.25" in canonical

    # --from-run keeps it; typed options change it; a typed hyperparameter changes its layer
    assert main(["train", "--from-run", str(run), "--no-curve-guard"]) == 0
    assert _section(tmp_path / "run-rerun") == SupervisionConfig(
        0.25, curve_guard=False, stop_guard=False
    )
    again = ["train", "--from-run", str(run), "--hyperparams", "approach_brake=0.5"]
    assert main([*again, "--out", str(tmp_path / "b")]) == 0
    assert _section(tmp_path / "b") == SupervisionConfig(0.5, stop_guard=False)
    capsys.readouterr()
    assert main([*again, "--approach-brake", "0.1", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "limetime train: error: --hyperparams approach_brake=0.5 contradicts --approach-brake "
        "0.1; give one of them"
    ]
    assert not (tmp_path / "c").exists()


def test_train_without_options_records_what_the_hyperparameters_set(tmp_path: Path) -> None:
    run = tmp_path / "run"
    assert main([*TRAIN, "--hyperparams", "hold_tolerance=0.005", "--out", str(run)]) == 0
    assert _section(run) == SupervisionConfig(hold_tolerance=0.005)
    assert "supervision" not in (run / "command.txt").read_text().splitlines()[0]
    assert json.loads((run / "args.json").read_text())["supervision"] is None


def test_train_evaluates_with_the_chosen_supervision(tmp_path: Path) -> None:
    from agents.train import TrainArgs, make_evaluator

    args = TrainArgs(
        algo="ppo",
        out=str(tmp_path / "r"),
        hyperparams={"policy_kwargs.net_arch": [8], "approach_brake": 0.25},
        supervision=SupervisionConfig.off(),
        expert_reference=False,
        progress=False,
    )
    seen = []

    import agents.train as train_module

    def capture(driver, *rest, **kw):
        seen.append(driver.supervision)
        raise StopIteration

    original = train_module.evaluate_on_routes
    train_module.evaluate_on_routes = capture
    try:
        with pytest.raises(StopIteration):
            make_evaluator(args)(_Model())
    finally:
        train_module.evaluate_on_routes = original
    assert seen == [SupervisionConfig.off()]


class _Model:
    def get_vec_normalize_env(self):
        return None


def test_train_args_refuse_a_bad_supervision(tmp_path: Path) -> None:
    from agents.train import TrainArgs

    with pytest.raises(ValueError, match="unknown supervision keys"):
        TrainArgs(algo="ppo", out=str(tmp_path), supervision={"stop": False})
    with pytest.raises(UsageError, match="supervision must be a SupervisionConfig"):
        TrainArgs(algo="ppo", out=str(tmp_path), supervision="off")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- clones
def _clone(tmp_path: Path, supervision: SupervisionConfig | None = None) -> Path:
    from agents.imitation import new_model, save_clone

    config = EnvConfig("thesis-1", "thesis", None)
    hp = {"policy_kwargs.net_arch": [8], "approach_brake": 0.25}
    model = new_model("ppo", config, hp)
    return save_clone(model, tmp_path / "bc", "ppo", config, "bc", {}, hp, supervision)


def test_save_clone_records_the_supervision(tmp_path: Path) -> None:
    run = _clone(tmp_path)
    assert _section(run) == SupervisionConfig(approach_brake=0.25)  # from the hyperparameters
    chosen = SupervisionConfig(0.25, 0.005, stop_guard=False)
    run = _clone(tmp_path, chosen)
    assert _section(run) == chosen
    assert load_run_driver(str(run)).supervision == chosen


def test_ensemble_inherits_the_clone_supervision_or_takes_the_options(tmp_path: Path) -> None:
    import numpy as np

    from agents.demonstrations import Demonstrations
    from agents.imitation import fit_ensemble

    chosen = SupervisionConfig(0.25, arrival_guard=False)
    source = _clone(tmp_path, chosen)
    dim = load_run_driver(str(source)).model.observation_space.shape[0]
    demos = Demonstrations(
        np.zeros((4, dim), dtype=np.float32),
        np.zeros((4, 1), dtype=np.float32),
        np.zeros(4, dtype=int),
        np.full(4, np.nan),
    )
    demos.save(source / "demonstrations.npz")
    ens = fit_ensemble(source, tmp_path / "ens", members=2, epochs=1, log=lambda _: None)
    assert _section(ens) == chosen and load_run_driver(str(ens)).supervision == chosen
    argv = ["ensemble", "--from", str(source), "--members", "2", "--epochs", "1"]
    assert main([*argv, "--no-supervision", "--out", str(tmp_path / "e2")]) == 0
    assert load_run_driver(str(tmp_path / "e2")).supervision == SupervisionConfig.off()
    assert run_config(tmp_path / "e2")["method"] == "ensemble"


def test_imitate_passes_the_options_to_the_clone(tmp_path: Path, monkeypatch) -> None:
    import agents.pipeline as pipeline
    from agents.pipeline import ImitationArgs, _command

    seen: list[ImitationArgs] = []
    monkeypatch.setattr(pipeline, "imitate", lambda args: seen.append(args) or Path(args.out))
    argv = ["imitate", "--hyperparams", "approach_brake=0.25", "--out", str(tmp_path / "bc")]
    assert main(argv) == 0
    assert seen[-1].supervision is None  # the hyperparameters decide (in the clone's config)
    assert main([*argv, "--no-arrival-guard", "--hold-tolerance", "0.01"]) == 0
    chosen = SupervisionConfig(0.25, 0.01, arrival_guard=False)
    assert seen[-1].supervision == chosen
    assert "--no-arrival-guard" in _command(seen[-1])
    # imitation.json stores the arguments as a dict: they read back as the same arguments
    from dataclasses import asdict

    assert ImitationArgs(**json.loads(json.dumps(asdict(seen[-1])))) == seen[-1]


def test_a_clone_recorded_without_a_supervision_field_is_still_reused(tmp_path: Path) -> None:
    from dataclasses import asdict, replace

    from agents.pipeline import ImitationArgs
    from agents.results import finished_clone

    args = ImitationArgs(out=str(tmp_path), route="random", episodes=3)
    for name in ("model.zip", "demonstrations.npz", "args.json"):
        (tmp_path / name).write_text("x")
    recorded = asdict(args)
    del recorded["supervision"]  # an imitation.json written before the field existed
    (tmp_path / "imitation.json").write_text(json.dumps({"args": recorded}))
    assert finished_clone(tmp_path, args)
    assert not finished_clone(tmp_path, replace(args, supervision=SupervisionConfig.off()))


# ---------------------------------------------------------------------------- batch, results
def test_batch_evaluate_applies_the_options_to_learned_drivers(tmp_path: Path, capsys) -> None:
    from agents.batch import _driver

    run = _clone(tmp_path)
    options = {"vehicle": "thesis", "map": None, "env_kwargs": {}, "episodes": 1, "expert": False}
    off = _driver(str(run), {**options, "supervision": {"stop_guard": False}})
    assert off.supervision == SupervisionConfig(0.25, stop_guard=False)
    assert _driver(str(run), {**options, "supervision": {}}).supervision == SupervisionConfig(0.25)
    assert _driver("baseline:rule", {**options, "supervision": {"stop_guard": False}})

    out = tmp_path / "rows.jsonl"
    common = ["batch", "evaluate", "--routes", "thesis-1", "--map", "none", "--no-progress"]
    argv = [*common, "--no-expert", "--model", str(run), "--no-supervision", "--out", str(out)]
    assert main(argv) == 0
    from limetime_env.executor import read_header, read_rows

    assert read_header(out)["options"]["supervision"]["stop_guard"] is False
    (row,) = read_rows(out)
    detail = row["episodes_detail"][0]["supervision"]
    assert sum(detail.values()) == 0  # no layer acted
    capsys.readouterr()
    bad = [*common, "--model", "expert", "--out", str(tmp_path / "x.jsonl"), "--no-supervision"]
    assert main([*bad, "--approach-brake", "0.5"]) == 2
    assert "--no-supervision switches every layer off" in capsys.readouterr().err
    assert not (tmp_path / "x.jsonl").exists()


def test_results_supervision_options_are_for_the_approach_sweep_only(capsys, tmp_path) -> None:
    argv = ["results", "--only", "report", "--out", str(tmp_path / "r")]
    assert main([*argv, "--no-stop-guard"]) == 2
    assert "apply to --approach-sweep only" in capsys.readouterr().err
    sweep = ["results", "--approach-sweep", str(tmp_path / "missing")]
    assert main([*sweep, "--approach-brake", "0.5"]) == 2
    assert "the sweep sets the station-approach share itself" in capsys.readouterr().err


def test_results_rows_change_only_the_named_layers(tmp_path: Path, monkeypatch) -> None:
    import agents.results as results

    run = _clone(tmp_path, SupervisionConfig(0.25, 0.005))
    seen = []

    class _Evaluation:
        def summary(self):
            return {"episodes_detail": []}

    def capture(driver, *rest, **kw):
        seen.append(driver.supervision)
        return _Evaluation()

    monkeypatch.setattr(results, "evaluate_on_routes", capture)
    env = EnvConfig("thesis-1", "thesis", None)
    for changes in (results.STOP_GUARD_ONLY, results.NO_HOLD, results.NO_APPROACH, None):
        results._evaluate(str(run), env, ["thesis-1"], None, "row", supervision=changes)
    assert seen == [
        SupervisionConfig(0.25, 0.005, arrival_guard=False, curve_guard=False),
        SupervisionConfig(0.25, 0.0),
        SupervisionConfig(0.0, 0.005),
        SupervisionConfig(0.25, 0.005),
    ]


# ---------------------------------------------------------------------------- tune
def _tune_args(*extra: str) -> argparse.Namespace:
    from agents.tune import register

    parser = OneLineParser(prog="limetime")
    sub = parser.add_subparsers()
    register(sub)
    base = ["tune", "--algo", "ppo", "--trials", "1", "--storage", "sqlite:///s.db"]
    return parser.parse_args([*base, *extra])


def test_tune_trials_train_as_train_does(tmp_path: Path) -> None:
    pytest.importorskip("optuna")
    from agents.tune import TrialSetup

    args = _tune_args("--route", "thesis-1", "--vec-env", "native", "--no-curve-guard")
    config = EnvConfig("thesis-1", "thesis", "thesis-table9")
    setup = TrialSetup(args, config, {})
    assert setup.n_envs == 256  # limetime train --vec-env native's default
    trial = setup.train_args(3, {"n_steps": 32})
    assert (trial.vec_env, trial.n_envs) == ("native", 256)
    assert trial.supervision == SupervisionConfig(curve_guard=False)
    identity = setup.identity()
    assert identity["vec_env"] == "native" and identity["supervision"]["curve_guard"] is False
    plain = TrialSetup(_tune_args("--route", "thesis-1"), config, {})
    assert plain.train_args(0, {}).supervision is None
    assert "vec_env" not in plain.identity() and "supervision" not in plain.identity()
    fixed = TrialSetup(
        _tune_args("--route", "thesis-1", "--vec-env", "native"), config, {"n_envs": 8}
    )
    assert fixed.n_envs == 8


def test_tune_refuses_what_the_native_env_does_not_cover(tmp_path: Path, capsys) -> None:
    pytest.importorskip("optuna")
    db = tmp_path / "s.db"
    argv = ["tune", "--algo", "ppo", "--trials", "1", "--storage", f"sqlite:///{db}"]
    argv += ["--runs", str(tmp_path / "runs"), "--vec-env", "native", "--vehicle", "gpops-virm6"]
    assert main(argv) == 2  # a power-limited vehicle has no closed form
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--vec-env native does not cover" in err[0], err
    assert "gpops-virm6" in err[0], err
    assert not db.exists()  # refused before the study opens
