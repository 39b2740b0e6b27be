"""CLI round trips in a temporary folder: train 64 steps → evaluate → rerun from the folder;
imitate → ensemble → evaluate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from limetime_env.cli import main


def test_train_then_evaluate_round_trip(tmp_path: Path, capsys) -> None:
    run = tmp_path / "run"
    argv = (
        "train --algo ppo --route thesis-1 --timesteps 64 --seed 3 --n-envs 2 --no-expert "
        "--no-progress --eval-freq 64 --hyperparams policy_kwargs.net_arch=[8] "
        "--hyperparams n_steps=32 --hyperparams batch_size=32 --out"
    ).split()
    assert main([*argv, str(run)]) == 0
    assert "timesteps" in json.loads((run / "summary.json").read_text())
    capsys.readouterr()
    figure = tmp_path / "profiles.png"
    argv = "evaluate --model baseline:rule --route thesis-1 --episodes 2 --no-expert --json"
    assert main(["evaluate", "--model", str(run), *argv.split()[1:], "--figure", str(figure)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["model"] for s in out] == [str(run), "baseline:rule"]
    assert out[0]["episodes"] == 2 and out[1]["on_time_rate"] == 1.0
    for key in ("energy_MJ", "objective_MJ", "arrival_s", "on_time_rate", "gap_pct"):
        assert key in out[0]
    assert figure.stat().st_size > 1000
    assert main(["evaluate", "--model", str(run), "--no-expert", "--no-guards", "--json"]) == 0
    raw = json.loads(capsys.readouterr().out)
    assert raw["model"] == str(run) and raw["episodes"] == 1
    assert main(["evaluate", "--model", str(run), "--no-expert", "--approach-brake", "0.5"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_info:  # the argument type refuses it: one line, exit 2
        main(["evaluate", "--model", str(run), "--no-expert", "--approach-brake", "2"])
    assert exit_info.value.code == 2
    assert "--approach-brake: must be a number in [0, 1]" in capsys.readouterr().err
    assert main(["train", "--from-run", str(run), "--out", str(tmp_path / "again")]) == 0
    a = json.loads((run / "evaluations.json").read_text())
    b = json.loads((tmp_path / "again" / "evaluations.json").read_text())
    assert [r["mean_return"] for r in a] == [r["mean_return"] for r in b]
    typed = (tmp_path / "again" / "command.txt").read_text().splitlines()[1]
    assert typed.startswith(f"# as typed: limetime train --from-run {run}")  # not pytest's argv


def test_from_run_takes_typed_overrides_and_never_overwrites(tmp_path: Path, capsys) -> None:
    from agents.cli import train_args
    from agents.train import TrainArgs
    from limetime_env.cli import build_parser

    def parsed(*argv: str):
        args = build_parser().parse_args(argv)
        args.argv = list(argv)
        return train_args(args)

    run = tmp_path / "run"
    run.mkdir()
    stored = TrainArgs(
        algo="sac", out=str(run), seed=3, timesteps=500, hyperparams={"n_steps": 32, "gamma": 1}
    )
    (run / "args.json").write_text(json.dumps(stored.to_dict()))
    again = parsed("train", "--from-run", str(run))
    assert again == TrainArgs(**{**stored.to_dict(), "out": f"{run}-rerun"})
    changed = parsed(
        "train", "--from-run", str(run), "--seed", "0", "--time", "64", "--hyperparams", "gamma=0.9"
    )
    assert (changed.seed, changed.timesteps, changed.algo) == (0, 64, "sac")  # 0 is typed
    assert changed.hyperparams == {"n_steps": 32, "gamma": 0.9}
    assert changed.route == stored.route and changed.vec_env == stored.vec_env
    with pytest.raises(ValueError, match="already holds a run"):
        parsed("train", "--from-run", str(run), "--out", str(run))
    assert main(["train", "--algo", "ppo", "--out", str(run)]) == 2
    assert "already holds a run" in capsys.readouterr().err


def test_errors_are_reported_not_raised(tmp_path: Path, capsys) -> None:
    assert main(["evaluate", "--model", str(tmp_path), "--no-expert"]) == 2
    assert "is not 'expert'" in capsys.readouterr().err
    assert main(["train", "--from-run", str(tmp_path)]) == 2


def test_imitate_then_ensemble_then_evaluate(tmp_path: Path, capsys) -> None:
    clone, ens = tmp_path / "bc", tmp_path / "ens"
    argv = "imitate --route thesis-1 --map none --episodes 1 --epochs 3"
    net = ["--hyperparams", "policy_kwargs.net_arch=[8]"]
    assert main([*argv.split(), *net, "--out", str(clone)]) == 0
    assert (clone / "demonstrations.npz").exists()
    argv = f"ensemble --from {clone} --members 2 --epochs 2 --out {ens}"
    assert main(argv.split()) == 0
    assert (ens / "members" / "1.zip").exists()
    capsys.readouterr()
    assert main(["evaluate", "--model", str(ens), "--map", "none", "--no-expert", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 1
    assert main(["ensemble", "--from", str(tmp_path), "--out", str(ens)]) == 2
    assert "not a clone run folder" in capsys.readouterr().err


def test_evaluate_a_plan_file(tmp_path: Path, capsys) -> None:
    from agents.baselines import tune_rule_based
    from limetime_env.route import Route
    from limetime_env.vehicle import Vehicle

    route = Route.preset("thesis-1")
    forces = tune_rule_based(route, Vehicle.preset("thesis"), None, 3, 12).rollout().forces
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"forces_N": forces.tolist()}))
    assert (
        main(["evaluate", "--model", f"plan:{plan}", "--map", "none", "--no-expert", "--json"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["on_time_rate"] == 1.0 and out["interventions"] == 0.0


@pytest.mark.slow
def test_results_command_runs_end_to_end_in_quick_mode(tmp_path: Path) -> None:
    from agents.results import run_results

    text = run_results(tmp_path, quick=True)
    for part in ("rl", "imitation", "random"):
        assert (tmp_path / f"{part}.json").exists() and f"== {part}" in text
    random = json.loads((tmp_path / "random.json").read_text())
    models = [r["model"] for r in random["rows"]]
    assert models[0] == "ensemble-random (routes 2-6)" and not random["dagger_reused"]
    assert "dagger-random, no approach controller" in models
    assert (tmp_path / "ensemble-random" / "members" / "1.zip").exists()
    # A second run reuses the finished DAgger stage (same arguments) and refits the ensemble.
    run_results(tmp_path, quick=True, only=["random"])
    assert json.loads((tmp_path / "random.json").read_text())["dagger_reused"]
    from agents.results import approach_sweep

    table = approach_sweep(str(tmp_path / "dagger-random"), [0.0, 0.25], n_routes=1)
    assert "approach_brake 0" in table and "approach_brake 0.25" in table
