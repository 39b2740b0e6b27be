"""The experiment of ``limetime results`` as data: the shipped config, its quick profile, the
errors of a bad config, and the runs it defines (the same as before the config existed)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from agents.experiments import EXPERIMENTS_DIR, RLPart, load_experiment

ROOT = Path(__file__).resolve().parents[2]
HEADLINE = EXPERIMENTS_DIR / "headline.yml"

# The pre-refactor budgets: the literal values of ``agents/results.py`` (``_budget`` and the
# module constants) before the experiment moved to ``agents/experiments/headline.yml``, as
# (full, quick) per old key, with where each now lives in the config.
PRE_REFACTOR_BUDGETS = {
    "rl_minutes": ((14.0, 0.2), "rl.max_minutes"),
    "rl_steps": ((2_000_000, 2_000), "rl.timesteps"),
    "rl_eval": ((10_000, 1_000), "rl.eval_freq"),
    "demo_episodes": ((20, 2), "imitation.episodes"),
    "dagger_rounds": ((3, 1), "imitation.dagger_rounds"),
    "dagger_episodes": ((10, 2), "imitation.dagger_episodes"),
    "epochs": ((1000, 20), "imitation.epochs"),
    "finetune_minutes": ((2.0, 0.1), "imitation.finetune.max_minutes"),
    "finetune_timesteps": ((300_000, 1_000), "imitation.finetune.timesteps"),
    "finetune_eval_freq": ((10_000, 500), "imitation.finetune.eval_freq"),
    "random_episodes": ((110, 2), "random.episodes"),
    "random_demo_minutes": ((None, 0.5), "random.demo_minutes"),
    "random_round_minutes": ((None, 0.3), "random.round_minutes"),
    "random_rounds": ((9, 1), "random.dagger_rounds"),
    "random_dagger_episodes": ((60, 2), "random.dagger_episodes"),
    "random_epochs": ((60, 5), "random.epochs"),
    "ensemble_members": ((3, 2), "random.ensemble_members"),
    "ensemble_epochs": ((100, 2), "random.ensemble_epochs"),
    "pretrain_episodes": ((400, 10), "random.pretrain_episodes"),
    "pretrain_epochs": ((100, 5), "random.pretrain_epochs"),
    "held_out_routes": ((10, 2), "random.held_out_routes"),
}
PRE_REFACTOR_CLONE = {
    "policy_kwargs.net_arch": [256, 256],
    "policy_kwargs.activation_fn": "relu",
    "policy_kwargs.log_std_init": -3.0,
    "hold_tolerance": 0.005,
}
PRE_REFACTOR_RANDOM = {
    **PRE_REFACTOR_CLONE,
    "time_pressure": True,
    "route_preview": True,
    "approach_brake": 0.25,
}
PRE_REFACTOR_FINETUNE = {**PRE_REFACTOR_CLONE, "learning_rate": 1.0e-4}


def _get(config: object, path: str) -> object:
    for name in path.split("."):
        config = getattr(config, name)
    return config


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "exp.yml"
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------ the config
@pytest.mark.parametrize("quick", [False, True])
def test_shipped_config_has_the_pre_refactor_budgets(quick: bool) -> None:
    config = load_experiment(profile="quick" if quick else None)
    assert config.name == "headline" and config.quick is quick
    for old, (values, path) in PRE_REFACTOR_BUDGETS.items():
        assert _get(config, path) == values[quick], (old, path)
        assert type(_get(config, path)) is type(values[quick]), (old, path)
    assert config.imitation.hyperparams == PRE_REFACTOR_CLONE
    assert config.random.hyperparams == PRE_REFACTOR_RANDOM
    assert config.imitation.finetune.hyperparams == PRE_REFACTOR_FINETUNE
    assert (config.vehicle, config.efficiency_map) == ("thesis", "thesis-table9")
    assert (config.rl.algo, config.rl.route, config.imitation.route) == ("ppo",) + ("thesis-1",) * 2
    assert config.random.label_margin_s == 0.5
    assert config.random.eval_routes == tuple(f"thesis-{i}" for i in range(2, 7))
    assert (config.random.held_out_seed, config.random.validation_seed) == (20_261_212, 777)
    assert config.random.validation_routes == 24
    assert config.random.sweep_shares == (0.0, 0.25, 0.5, 1.0)
    targets = (config.rl.target_gap_pct, config.imitation.target_gap_pct)
    assert targets + (config.random.target_gap_pct,) == (3.0, 1.0, 5.0)


def test_config_is_frozen_and_recorded_as_json() -> None:
    config = load_experiment()
    with pytest.raises(AttributeError):
        config.rl = config.rl  # type: ignore[misc]
    record = json.loads(json.dumps(config.record()))
    assert record["rl"]["timesteps"] == 2_000_000 and record["profile"] is None
    assert record["random"]["eval_routes"][0] == "thesis-2"
    assert config.part_view("rl") == {
        "vehicle": "thesis",
        "efficiency_map": "thesis-table9",
        "rl": record["rl"],
    }


def test_a_path_names_the_same_config_as_its_name() -> None:
    assert (
        load_experiment(HEADLINE, "quick").record() == load_experiment("headline", "quick").record()
    )


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "  seed: 0\n  timesteps: 2000000",
            "  seed: 0\n  foo: 1\n  timesteps: 2000000",
            r"unknown key rl\.foo \(valid: title, ",
        ),
        (
            "  timesteps: 2000000",
            "  timesteps: -5",
            r"rl\.timesteps must be a positive integer, got -5",
        ),
        (
            "  max_minutes: 14.0",
            "  max_minutes: .nan",
            r"rl\.max_minutes must be a positive finite number, got nan",
        ),
        ("  algo: ppo", "  algo: dqn", r"rl\.algo must be one of a2c, .*ppo.*, got 'dqn'"),
        (
            "  label_margin_s: 0.5",
            "  label_margin_s: half",
            r"random\.label_margin_s must be a finite number >= 0, got 'half'",
        ),
        (
            "  sweep_shares: [0.0, 0.25, 0.5, 1.0]",
            "  sweep_shares: [0.0, 2]",
            r"random\.sweep_shares must be a non-empty list of numbers in \[0, 1\]",
        ),
        (
            "  ensemble_members: 3",
            "  ensemble_members: 1",
            r"random\.ensemble_members must be a positive integer, got 1",
        ),
        ("    timesteps: 300000\n", "", r"missing key imitation\.finetune\.timesteps"),
        ("vehicle: thesis", "vehicle: thesis\nvehicles: thesis", r"unknown key vehicles"),
        (
            "      max_minutes: 0.2",
            "      max_minutes: 0.2\n      max_minute: 1",
            r"unknown key profiles\.quick\.rl\.max_minute",
        ),
    ],
)
def test_bad_config_names_the_file_and_the_key(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    text = HEADLINE.read_text()
    assert old in text
    path = _write(tmp_path, text.replace(old, new, 1))
    with pytest.raises(ValueError, match=message) as err:
        load_experiment(path, "quick" if "profiles" in message else None)
    assert str(err.value).startswith(str(path))


def test_bad_profile_values_name_the_profile(tmp_path: Path) -> None:
    path = _write(
        tmp_path, HEADLINE.read_text().replace("      timesteps: 2000\n", "      timesteps: 0\n")
    )
    load_experiment(path)  # the file's own values are fine
    with pytest.raises(ValueError, match=r"\(profile quick\): rl\.timesteps must be a positive"):
        load_experiment(path, "quick")
    with pytest.raises(ValueError, match=r"has no profile 'slow' \(profiles: quick\)"):
        load_experiment(path, "slow")


def test_not_yaml_and_not_a_mapping_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"exp\.yml: not valid YAML \(line 2\): mapping values"):
        load_experiment(_write(tmp_path, "rl:\n  a: b: c\n"))
    with pytest.raises(ValueError, match=r"exp\.yml: must be a mapping of keys, got \[1, 2\]"):
        load_experiment(_write(tmp_path, "[1, 2]\n"))
    with pytest.raises(ValueError, match="neither an experiment file nor a shipped"):
        load_experiment("nope")


def test_direct_construction_is_checked() -> None:
    rl = load_experiment().rl
    with pytest.raises(ValueError, match=r"RLPart\.timesteps must be a positive integer, got 0"):
        replace(rl, timesteps=0)
    assert RLPart(**{**asdict(rl), "max_minutes": 3}).max_minutes == 3.0  # stored as float


# --------------------------------------------------------------------------------- the CLI
def test_results_config_nope_is_a_one_line_exit_2(capsys) -> None:
    from limetime_env.cli import main

    assert main(["results", "--config", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(
        "limetime results: error: --config 'nope' is neither an experiment file nor a shipped "
        "experiment (shipped: headline)"
    )


def test_results_args_resolve_the_config_without_torch() -> None:
    code = (
        "import sys, argparse, agents.results_args as r; p = argparse.ArgumentParser(); "
        "r.add_arguments(p); c = r.experiment_from_args(p.parse_args(['--quick'])); "
        "assert c.label == 'headline:quick' and c.rl.timesteps == 2000, c; "
        "c = r.experiment_from_args(p.parse_args([])); assert c.profile is None, c; "
        "print(sorted(m for m in ('torch', 'stable_baselines3', 'agents.evaluate') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_quick_and_another_profile_contradict() -> None:
    import argparse

    from agents.results_args import add_arguments, experiment_from_args
    from limetime_env.cliutil import UsageError

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    with pytest.raises(UsageError, match="--quick is --profile quick, which contradicts"):
        experiment_from_args(parser.parse_args(["--quick", "--profile", "other"]))
    assert experiment_from_args(parser.parse_args(["--profile", "quick"])).quick


# ---------------------------------------------------------------------- the runs it defines
@pytest.mark.parametrize("quick", [False, True])
def test_runs_are_the_pre_refactor_runs(tmp_path: Path, quick: bool) -> None:
    from agents.pipeline import ImitationArgs
    from agents.results import clone_args, finetune_args, random_clone_args, rl_args
    from agents.train import TrainArgs

    config = load_experiment(profile="quick" if quick else None)
    budget = {old: values[quick] for old, (values, _) in PRE_REFACTOR_BUDGETS.items()}
    assert rl_args(config, tmp_path) == TrainArgs(
        algo="ppo",
        out=str(tmp_path / "ppo-thesis-1"),
        route="thesis-1",
        efficiency_map="thesis-table9",
        timesteps=budget["rl_steps"],
        seed=0,
        eval_freq=budget["rl_eval"],
        max_minutes=budget["rl_minutes"],
        progress=False,
        overwrite=True,
    )
    common = dict(
        route="thesis-1",
        efficiency_map="thesis-table9",
        episodes=budget["demo_episodes"],
        random_starts=True,
        epochs=budget["epochs"],
        seed=0,
        hyperparams=PRE_REFACTOR_CLONE,
        overwrite=True,
    )
    assert clone_args(config, tmp_path, dagger=True) == ImitationArgs(
        out=str(tmp_path / "dagger-thesis-1"),
        dagger_rounds=budget["dagger_rounds"],
        dagger_episodes=budget["dagger_episodes"],
        **common,
    )
    assert clone_args(config, tmp_path, dagger=False) == ImitationArgs(
        out=str(tmp_path / "bc-thesis-1"), **common
    )
    dg = tmp_path / "dagger-thesis-1"
    assert finetune_args(config, tmp_path, dg) == TrainArgs(
        algo="ppo",
        out=str(tmp_path / "ppo-finetune-thesis-1"),
        efficiency_map="thesis-table9",
        init_from=str(dg),
        hyperparams=PRE_REFACTOR_FINETUNE,
        timesteps=budget["finetune_timesteps"],
        eval_freq=budget["finetune_eval_freq"],
        max_minutes=budget["finetune_minutes"],
        progress=False,
        overwrite=True,
    )
    assert random_clone_args(config, tmp_path) == ImitationArgs(
        out=str(tmp_path / "dagger-random"),
        route="random",
        efficiency_map="thesis-table9",
        episodes=budget["random_episodes"],
        random_starts=False,
        dagger_rounds=budget["random_rounds"],
        dagger_episodes=budget["random_dagger_episodes"],
        label_margin_s=0.5,
        epochs=budget["random_epochs"],
        seed=0,
        hyperparams=PRE_REFACTOR_RANDOM,
        demo_minutes=budget["random_demo_minutes"],
        round_minutes=budget["random_round_minutes"],
        pretrain_episodes=budget["pretrain_episodes"],
        pretrain_epochs=budget["pretrain_epochs"],
        overwrite=True,
    )


def test_shipped_dagger_stage_is_reused_with_the_shipped_config(tmp_path: Path) -> None:
    from agents.results import finished_clone, random_clone_args

    shipped = json.loads((ROOT / "docs/results/dagger-random/imitation.json").read_text())
    run_dir = tmp_path / "dagger-random"
    run_dir.mkdir()
    for name in ("model.zip", "demonstrations.npz", "args.json"):
        (run_dir / name).write_text("x")
    recorded = {**shipped["args"], "out": str(run_dir)}  # the folder it now lies in
    (run_dir / "imitation.json").write_text(json.dumps({"args": recorded}))
    assert finished_clone(run_dir, random_clone_args(load_experiment(), tmp_path))
    assert not finished_clone(
        run_dir, random_clone_args(load_experiment(profile="quick"), tmp_path)
    )


def test_parts_record_the_resolved_config_and_resume_only_with_it(
    tmp_path: Path, monkeypatch
) -> None:
    import agents.results as results
    from limetime_env.cliutil import UsageError

    seen = []

    def part(out: Path, config) -> dict:
        seen.append(config)
        row = {"model": "m", "gap_pct": 2.0, "on_time_rate": 1.0, "episodes": 1}
        return {"part": "rl", "rows": [row]}

    monkeypatch.setattr(results, "_PART_FUNCS", {"rl": part})
    monkeypatch.setattr(results, "PARTS", ("rl",))
    monkeypatch.setattr(results, "check_config", lambda config: None)
    monkeypatch.setattr("agents.results_args.PARTS", ("rl",))
    config = load_experiment()
    text = results.run_results(tmp_path, config=config)
    assert seen == [config]
    data = json.loads((tmp_path / "rl.json").read_text())
    assert data["config"] == config.record() and data["quick"] is False
    assert "-> m: gap +2.00 % (target <= 3 %), on time (<= T + 1 s) 100%: MET" in text
    marker = json.loads((tmp_path / "results-run.json").read_text())
    assert marker["config"] == "headline" and marker["config_file"] == str(HEADLINE)
    results.run_results(tmp_path, config=config)  # same config: kept
    assert len(seen) == 1
    other = replace(config, rl=replace(config.rl, timesteps=5, target_gap_pct=1.0))
    with pytest.raises(UsageError, match=r"part rl was run with another config headline \(rl\.t"):
        results.run_results(tmp_path, config=other)
    results.run_results(tmp_path, config=other, overwrite=True)
    assert "(target <= 1 %)" in results.report(tmp_path)  # the recorded config's target


def test_a_config_with_an_unknown_route_fails_before_any_work(tmp_path: Path) -> None:
    from agents.results import run_results

    text = HEADLINE.read_text().replace("eval_routes: [thesis-2,", "eval_routes: [thesis-9,")
    config = load_experiment(_write(tmp_path, text))
    with pytest.raises(ValueError, match=r"exp\.yml: random\.eval_routes\[0\] 'thesis-9' does not"):
        run_results(tmp_path / "out", config=config)
    assert not (tmp_path / "out").exists()
