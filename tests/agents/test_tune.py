"""``limetime tune``: search spaces that pass the project's hyperparameter checks, the trip
score, the best block, option errors, and a two-trial SQLite study through the CLI."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

optuna = pytest.importorskip("optuna")

from agents.hyperparams import (  # noqa: E402
    ENV_ID,
    check_hyperparams,
    check_overrides,
    load_hyperparams,
    parse_policy_kwargs,
)
from agents.tune import (  # noqa: E402
    FAILED_TRIP_PCT,
    LATE_PCT_PER_S,
    LATE_TRIP_PCT,
    SEARCH_SPACES,
    best_block,
    block_yaml,
    check_storage,
    rlzoo_block,
    sample_hyperparams,
    trip_score,
)
from limetime_env.cli import main  # noqa: E402
from limetime_env.cliutil import UsageError  # noqa: E402

optuna.logging.set_verbosity(optuna.logging.WARNING)


def _draws(algo: str, n: int, n_envs: int = 2, fixed: dict | None = None):
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    for _ in range(n):
        trial = study.ask()
        yield trial, sample_hyperparams(algo, trial, n_envs, fixed)


@pytest.mark.parametrize("algo", sorted(SEARCH_SPACES))
def test_every_draw_passes_the_project_checks(algo: str) -> None:
    for _, overrides in _draws(algo, 25):
        check_overrides(algo, overrides)
        check_hyperparams(algo, load_hyperparams(algo, ENV_ID, overrides))
        if algo == "ppo":
            assert 2 <= overrides["batch_size"] <= overrides["n_steps"] * 2
        if "normalize.gamma" in overrides:
            assert overrides["normalize.gamma"] == overrides["gamma"]


def test_fixed_keys_are_not_searched_and_a_trial_replays() -> None:
    fixed = {"n_epochs": 3, "policy_kwargs.net_arch": [8], "learning_rate": 1.0e-4}
    for trial, overrides in _draws("ppo", 5, fixed=fixed):
        assert {k: overrides[k] for k in fixed} == fixed
        assert not {"n_epochs", "policy_kwargs.net_arch", "learning_rate", "lr_schedule"} & set(
            trial.params
        )
        replay = optuna.trial.FixedTrial(trial.params)
        assert sample_hyperparams("ppo", replay, 2, fixed) == overrides


def test_unknown_algorithm_has_no_search_space() -> None:
    with pytest.raises(UsageError, match="valid: a2c, ppo"):
        sample_hyperparams("dqn", None, 1)


@pytest.mark.parametrize("algo", sorted(SEARCH_SPACES))
def test_best_block_resolves_like_the_overrides(algo: str) -> None:
    _, overrides = next(_draws(algo, 1))
    block = best_block(algo, overrides, n_envs=2)
    data = yaml.safe_load(block_yaml(block, ["a comment"]))
    assert list(data) == [ENV_ID] and data[ENV_ID] == block
    default = load_hyperparams(algo, "no-such-env")
    resolved = {**default, **block}
    if isinstance(block["policy_kwargs"], str):  # an activation: RL Zoo's spelling
        assert "activation_fn=nn." in block["policy_kwargs"]
        resolved["policy_kwargs"] = parse_policy_kwargs(block["policy_kwargs"])
    else:
        assert "activation_fn" not in block["policy_kwargs"]
    wanted = load_hyperparams(algo, ENV_ID, overrides)
    wanted.update(n_envs=2)
    assert resolved == wanted
    assert block["policy"] == "MlpPolicy" and type(block["n_timesteps"]) is int


def test_blocks_spell_policy_kwargs_as_rl_zoo_evaluates_them() -> None:
    block = best_block("ppo", {"policy_kwargs.activation_fn": "relu"}, n_envs=1)
    spelled = "dict(net_arch=[64, 64], activation_fn=nn.ReLU, log_std_init=-1.0)"
    assert block["policy_kwargs"] == spelled
    assert rlzoo_block(block) == block  # nothing only limetime reads: the same block
    sac = best_block("sac", {}, n_envs=1)
    assert sac["policy_kwargs"] == {"net_arch": [64, 64]}  # no activation: a mapping
    assert rlzoo_block(sac)["policy_kwargs"] == "dict(net_arch=[64, 64])"
    with pytest.raises(UsageError, match="time_pressure"):
        rlzoo_block({**block, "time_pressure": True})
    assert "route_preview" not in rlzoo_block({**block, "route_preview": False})


def _trip(**fields):
    base = dict(route="r", failed=False, on_time=True, gap_pct=4.0, lateness_s=0.0)
    return SimpleNamespace(**{**base, **fields})


def test_trip_score() -> None:
    assert trip_score(_trip()) == 4.0
    assert trip_score(_trip(gap_pct=-1.0)) == -1.0  # on time and better than the expert's replay
    late = trip_score(_trip(on_time=False, gap_pct=-3.0, lateness_s=2.0))
    assert late == pytest.approx(LATE_TRIP_PCT + 2.0 * LATE_PCT_PER_S)  # no credit for energy
    assert trip_score(_trip(on_time=False, lateness_s=1e6)) == FAILED_TRIP_PCT
    assert trip_score(_trip(failed=True, gap_pct=None, on_time=False)) == FAILED_TRIP_PCT
    with pytest.raises(ValueError, match="no expert gap"):
        trip_score(_trip(gap_pct=None))


def test_storage_urls(tmp_path: Path) -> None:
    assert check_storage(f"sqlite:///{tmp_path}/s.db") == f"sqlite:///{tmp_path}/s.db"
    for url, message in (
        ("study.db", "not a database URL"),
        ("nosuchdb://h/x", "unknown database"),
        ("sqlite://", "in-memory"),
        (f"sqlite:///{tmp_path}/missing/s.db", "does not exist"),
    ):
        with pytest.raises(UsageError, match=message):
            check_storage(url)


def _one_line_error(capsys, argv: list[str], *parts: str) -> None:
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own errors (OneLineParser)
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("limetime tune: error:"), err
    for part in parts:
        assert part in err[0]


def test_option_errors_are_one_line(tmp_path: Path, capsys) -> None:
    db = f"sqlite:///{tmp_path}/s.db"
    _one_line_error(capsys, ["tune", "--algo", "dqn", "--trials", "1", "--storage", db], "dqn")
    _one_line_error(capsys, ["tune", "--algo", "ppo", "--trials", "0", "--storage", db], "0")
    _one_line_error(capsys, ["tune", "--algo", "ppo", "--trials", "1", "--storage", "x"], "'x'")
    out = tmp_path / "best.yml"
    out.write_text("kept\n")
    _one_line_error(
        capsys,
        ["tune", "--algo", "ppo", "--trials", "1", "--storage", db, "--out", str(out)],
        "--out",
        "--overwrite",
    )
    assert out.read_text() == "kept\n"
    assert not (tmp_path / "s.db").exists()  # refused before any work


TINY = [
    "--route",
    "thesis-1",
    "--map",
    "none",  # the map-less expert reference: a fraction of a second
    "--timesteps",
    "64",
    "--eval-freq",
    "32",
    "--n-envs",
    "1",
    "--hyperparams",
    "n_steps=32",
    "--hyperparams",
    "batch_size=32",
    "--hyperparams",
    "n_epochs=1",
    "--hyperparams",
    "policy_kwargs.net_arch=[8]",
    "--sampler",
    "random",
    "--sampler-seed",
    "0",
]


def test_two_trial_sqlite_study_resumes(tmp_path: Path, capsys) -> None:
    db = tmp_path / "study.db"
    out = tmp_path / "best.yml"
    runs = tmp_path / "runs"
    argv = ["tune", "--algo", "ppo", *TINY, "--storage", f"sqlite:///{db}", "--runs", str(runs)]
    assert main([*argv, "--trials", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    study = optuna.load_study(study_name="ppo-thesis-1", storage=f"sqlite:///{db}")
    assert len(study.trials) == 2
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    assert printed.count("\ntrial ") + printed.startswith("trial ") == 2

    block = yaml.safe_load(out.read_text())[ENV_ID]
    kwargs = parse_policy_kwargs(block["policy_kwargs"])  # RL Zoo's spelling, read back
    check_hyperparams(
        "ppo", {**load_hyperparams("ppo", "no-such-env"), **block, "policy_kwargs": kwargs}
    )
    best = study.best_trial
    assert block["n_steps"] == 32 and block["n_envs"] == 1
    assert block["gamma"] == best.user_attrs["hyperparams"]["gamma"]
    assert f"best: trial {best.number}" in out.read_text()
    for t in study.trials:  # each trial is a run folder scored on its evaluation route
        run = Path(t.user_attrs["run"])
        assert (run / "model.zip").exists() and (run / "summary.json").exists()

    assert main([*argv, "--trials", "1"]) == 0  # the same study, one more trial
    study = optuna.load_study(study_name="ppo-thesis-1", storage=f"sqlite:///{db}")
    assert [t.number for t in study.trials] == [0, 1, 2]
    capsys.readouterr()
    _one_line_error(capsys, [*argv, "--trials", "1", "--out", str(out)], "file exists")
    _one_line_error(  # other settings are another study
        capsys,
        [*argv[:-4], "--timesteps", "96", *argv[-4:], "--trials", "1"],
        "other settings",
        "timesteps 64 there, 96 here",
    )


class _Trial:
    """The part of ``optuna.Trial`` a trial run uses; prunes at the first report."""

    number = 0

    def __init__(self) -> None:
        self.reports: list[tuple[int, float]] = []
        self.attrs: dict = {}

    def report(self, value: float, step: int) -> None:
        self.reports.append((step, value))

    def should_prune(self) -> bool:
        return True

    def set_user_attr(self, key: str, value) -> None:
        self.attrs[key] = value


def test_a_pruned_trial_stops_and_keeps_its_run(tmp_path: Path, tiny) -> None:
    import json

    from agents.evaluate import ExpertReferences
    from agents.train import TrainArgs
    from agents.tune import run_trial

    args = TrainArgs(
        algo="a2c",
        out=str(tmp_path / "trial"),
        route="thesis-1",
        efficiency_map=None,
        timesteps=2000,
        n_envs=1,
        hyperparams=tiny("a2c"),
        eval_freq=16,
        progress=False,
    )
    trial = _Trial()
    with pytest.raises(optuna.TrialPruned, match="evaluation 1"):
        run_trial(args, ExpertReferences(args.env_config), trial)
    assert [step for step, _ in trial.reports] == [1]  # the untrained policy is not reported
    summary = json.loads((tmp_path / "trial" / "summary.json").read_text())
    assert summary["pruned"] is True and summary["timesteps"] < 100
    assert summary["score"] == trial.reports[0][1]
    assert (tmp_path / "trial" / "model.zip").exists()
    for name in ("args.json", "config.yml", "command.txt", "evaluations.csv"):  # a run folder
        assert (tmp_path / "trial" / name).exists()
