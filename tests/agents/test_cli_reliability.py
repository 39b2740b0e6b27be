"""The agents' command line keeps the error contract and loses no output.

* Every user mistake: exit 2, one line ``limetime <command>: error: …`` on stderr, no
  traceback, no numpy repr, and nothing written (options are checked before any work).
* Nothing is overwritten without ``--overwrite``; the refused files stay byte-identical.
* Ctrl-C keeps a training run (``model.zip`` and ``summary.json`` marked interrupted), and
  ``train --out`` on it says how to continue or overwrite.
* ``limetime --help`` (building the parser) imports neither torch nor Stable-Baselines3.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from limetime_env.cli import main

REPO = Path(__file__).resolve().parents[2]

TINY_PPO = [
    "--hyperparams", "policy_kwargs.net_arch=[8]",
    "--hyperparams", "n_steps=32",
    "--hyperparams", "batch_size=32",
    "--hyperparams", "n_epochs=1",
]  # fmt: skip


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``main(argv)`` → (exit status, stdout, stderr); argparse's exit counts as a status."""
    try:
        code = main(argv)
    except SystemExit as err:
        code = err.code
    out, err = capsys.readouterr()
    return int(code), out, err


def assert_one_line_error(code: int, err: str, command: str, *needles: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"limetime {command}: error: "), err
    assert "Traceback" not in err and "np.float64" not in err and "np.int64" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


# ----------------------------------------------------------------------------- error classes
TRAIN_ERRORS = [
    (["--hyperparams", "foo=1"], ["--hyperparams foo", "unknown key for ppo", "n_steps"]),
    (["--hyperparams", "n_steps=-1"], ["n_steps", "positive integer", "-1"]),
    (["--hyperparams", "learning_rate=abc"], ["learning_rate", "'abc'"]),
    (["--hyperparams", "n_steps=["], ["--hyperparams", "not YAML"]),
    (["--hyperparams", "n_steps"], ["--hyperparams", "KEY=VALUE"]),
    (["--hyperparams", "policy_kwargs.nope=1"], ["policy_kwargs", "'nope'", "net_arch"]),
    (["--hyperparams", "gamma=2"], ["gamma", "[0, 1]"]),
    (["--hyperparams", "policy_kwargs.activation_fn=sigmoid"], ["activation_fn", "tanh"]),
    (["--seed", "-1"], ["--seed", "-1"]),
    (["--n-envs", "0"], ["--n-envs"]),
    (["--timesteps", "0"], ["--timesteps"]),
    (["--timesteps", "abc"], ["--timesteps", "abc"]),
    (["--max-minutes", "-1"], ["--max-minutes"]),
    (["--max-minutes", "nan"], ["--max-minutes"]),
    (["--eval-freq", "0"], ["--eval-freq"]),
    (["--eval-episodes", "0"], ["--eval-episodes"]),
    (["--env-kwarg", "foo=1"], ["--env-kwarg foo", "lookahead", "reward_weights"]),
    (["--env-kwarg", "lookahead=abc"], ["--env-kwarg", "not JSON"]),
    (["--env-kwarg", "lookahead"], ["--env-kwarg", "KEY=JSON"]),
    (["--env-kwarg", "lookahead=-1"], ["--env-kwarg", "lookahead", "-1"]),
    (["--env-kwarg", 'route="thesis-2"'], ["--env-kwarg route", "--route"]),
    (["--route", "no-such-route"], ["no-such-route", "thesis-1"]),
    (["--eval-route", "no-such-route"], ["no-such-route"]),
    (["--vehicle", "no-such-train"], ["no-such-train", "thesis"]),
    (["--map", "no-such-map"], ["no-such-map", "thesis-table9"]),
    (["--init-from", "no-such-run"], ["--init-from", "model.zip"]),
]


@pytest.mark.parametrize(
    ("extra", "needles"), TRAIN_ERRORS, ids=[" ".join(e) for e, _ in TRAIN_ERRORS]
)
def test_train_mistakes_are_one_line_and_write_nothing(
    extra: list[str], needles: list[str], tmp_path: Path, capsys
) -> None:
    out = tmp_path / "run"
    code, _, err = run_cli(["train", "--algo", "ppo", *extra, "--out", str(out)], capsys)
    assert_one_line_error(code, err, "train", *needles)
    assert not out.exists()


OTHER_ERRORS = [
    ("imitate", ["--epochs", "0"], ["--epochs"]),
    ("imitate", ["--episodes", "0"], ["--episodes"]),
    ("imitate", ["--dagger", "-1"], ["--dagger"]),
    ("imitate", ["--dagger-episodes", "0"], ["--dagger-episodes"]),
    ("imitate", ["--label-margin", "-1"], ["--label-margin"]),
    ("imitate", ["--seed", "-1"], ["--seed"]),
    ("imitate", ["--hyperparams", "foo=1"], ["--hyperparams foo"]),
    ("imitate", ["--route", "no-such-route"], ["no-such-route"]),
    ("imitate", ["--env-kwarg", "foo=1"], ["--env-kwarg foo"]),
    ("ensemble", ["--from", "x", "--members", "0"], ["--members"]),
    ("ensemble", ["--from", "x", "--epochs", "0"], ["--epochs"]),
    ("evaluate", ["--model", "expert", "--approach-brake", "2"], ["--approach-brake", "[0, 1]"]),
    ("evaluate", ["--model", "expert", "--episodes", "0"], ["--episodes"]),
    ("evaluate", ["--model", "expert", "--route", "no-such-route"], ["no-such-route"]),
    ("evaluate", ["--model", "expert", "--env-kwarg", "foo=1"], ["--env-kwarg foo"]),
    ("demos", ["--episodes", "0"], ["--episodes"]),
    ("demos", ["--route", "no-such-route"], ["no-such-route"]),
]


@pytest.mark.parametrize(
    ("command", "extra", "needles"),
    OTHER_ERRORS,
    ids=[f"{c} {' '.join(e)}" for c, e, _ in OTHER_ERRORS],
)
def test_other_mistakes_are_one_line(
    command: str, extra: list[str], needles: list[str], tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    argv = [command, *extra]
    if command in ("imitate", "ensemble"):
        argv += ["--out", str(out)]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, command, *needles)
    assert not out.exists()


# ----------------------------------------------------------------------------- no output lost
def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_train_refuses_a_folder_with_other_files(tmp_path: Path, capsys) -> None:
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    before = _snapshot(out)
    code, _, err = run_cli(["train", "--algo", "ppo", "--out", str(out)], capsys)
    assert_one_line_error(code, err, "train", "--out", "not empty", "--overwrite")
    assert _snapshot(out) == before


def test_train_refuses_a_finished_run_and_python_train_too(tmp_path: Path, capsys) -> None:
    from agents.train import TrainArgs, train
    from limetime_env.cliutil import UsageError

    out = tmp_path / "run"
    out.mkdir()
    (out / "args.json").write_text(json.dumps(TrainArgs(algo="ppo", out=str(out)).to_dict()))
    (out / "summary.json").write_text(json.dumps({"timesteps": 64, "interrupted": False}))
    (out / "model.zip").write_bytes(b"not really a model")
    before = _snapshot(out)
    code, _, err = run_cli(["train", "--algo", "ppo", "--out", str(out)], capsys)
    assert_one_line_error(code, err, "train", "already holds a run", "--overwrite")
    with pytest.raises(UsageError, match="already holds a run"):
        train(TrainArgs(algo="ppo", out=str(out)))
    other = tmp_path / "other"
    other.mkdir()
    (other / "x.txt").write_text("x")
    with pytest.raises(UsageError, match="not empty"):
        train(TrainArgs(algo="ppo", out=str(other)))
    assert _snapshot(out) == before and (other / "x.txt").read_text() == "x"


def test_overwrite_replaces_the_old_run_entirely(tmp_path: Path, capsys, tiny) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "vecnormalize.pkl").write_bytes(b"stale statistics of an earlier run")
    (out / "notes.txt").write_text("kept")
    argv = ["train", "--algo", "a2c", "--timesteps", "16", "--no-expert", "--no-progress"]
    argv += ["--eval-freq", "16", "--hyperparams", "policy_kwargs.net_arch=[8]"]
    argv += ["--hyperparams", "normalize=null", "--out", str(out)]
    code, stdout, err = run_cli([*argv, "--overwrite"], capsys)
    assert code == 0, err
    assert not (out / "vecnormalize.pkl").exists()  # this run does not normalise: none stale
    assert (out / "notes.txt").read_text() == "kept" and (out / "model.zip").exists()
    assert stdout.startswith(f"{out}: ")


def test_imitate_ensemble_demos_evaluate_never_overwrite(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    from agents.demonstrations import Demonstrations
    from agents.train import TrainArgs

    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "model.zip").write_bytes(b"earlier work")
    before = _snapshot(busy)
    code, _, err = run_cli(["imitate", "--out", str(busy)], capsys)
    assert_one_line_error(code, err, "imitate", "--out", "--overwrite")

    source = tmp_path / "clone"  # looks like a clone: checked before the output folder
    source.mkdir()
    (source / "args.json").write_text(json.dumps(TrainArgs(algo="ppo", out=str(source)).to_dict()))
    Demonstrations.empty(4).save(source / "demonstrations.npz")
    code, _, err = run_cli(["ensemble", "--from", str(source), "--out", str(busy)], capsys)
    assert_one_line_error(code, err, "ensemble", "--out", "--overwrite")
    assert _snapshot(busy) == before

    npz = tmp_path / "pairs.npz"
    npz.write_bytes(b"earlier pairs")
    code, _, err = run_cli(["demos", "--map", "none", "--episodes", "1", "--out", str(npz)], capsys)
    assert_one_line_error(code, err, "demos", "--out", "file exists", "--overwrite")
    assert npz.read_bytes() == b"earlier pairs"

    png = tmp_path / "fig.png"
    png.write_bytes(b"earlier figure")
    argv = ["evaluate", "--model", "expert", "--model", "baseline:rule", "--no-expert"]
    code, _, err = run_cli([*argv, "--figure", str(png)], capsys)
    assert_one_line_error(code, err, "evaluate", "--figure", "file exists")
    assert png.read_bytes() == b"earlier figure"


def test_evaluate_writes_a_figure_only_when_asked(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    argv = ["evaluate", "--model", "expert", "--model", "plan", "--map", "none"]
    code, out, err = run_cli([*argv, "--no-expert"], capsys)
    assert code == 0, err
    assert list(tmp_path.iterdir()) == [] and "figure" not in out


def test_demos_out_is_written_atomically_and_replaced_only_with_overwrite(
    tmp_path: Path, capsys
) -> None:
    from agents.demonstrations import Demonstrations

    npz = tmp_path / "pairs.npz"
    argv = ["demos", "--map", "none", "--episodes", "1", "--out", str(npz)]
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    first = npz.read_bytes()
    assert len(Demonstrations.load(npz)) > 0
    assert run_cli(argv, capsys)[0] == 2 and npz.read_bytes() == first
    code, _, err = run_cli([*argv, "--overwrite"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pairs.npz"]  # no temporary left


# ----------------------------------------------------------------------------- the summary line
def test_the_train_summary_line_shows_a_failed_trip_as_failed() -> None:
    from agents.cli import summary_line

    steps = {"timesteps": 64, "train_wall_s": 3.2}
    stalled = {
        **steps,
        "status": "stalled",
        "verdict": "failed (stalled at 1757.9 m)",
        "objective_MJ": None,
        "gap_pct": None,
        "on_time_rate": 0.0,
        "n_completed": 0,
    }
    line = summary_line(stalled)
    assert line.startswith("failed (stalled at 1757.9 m)") and "objective" not in line
    assert "0.00" not in line and "64 steps" in line
    late = {**stalled, "status": "late", "verdict": "arrived 12.3 s late", "objective_MJ": 30.5}
    late["n_completed"] = 1
    assert summary_line(late).startswith("arrived 12.3 s late, objective 30.50 MJ over 1 ")
    on_time = {**late, "status": "on time", "verdict": "on time", "on_time_rate": 1.0}
    assert summary_line(on_time).startswith("objective 30.50 MJ, gap n/a, on time 100%")
    old = {**steps, "objective_MJ": None, "gap_pct": None, "on_time_rate": 0.0}  # no status
    assert summary_line(old).startswith("failed (no completed trip)")


# ----------------------------------------------------------------------------- Ctrl-C
def test_an_interrupted_run_keeps_its_policy_and_says_how_to_continue(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    import agents.train

    real = agents.train.make_evaluator

    def evaluator_interrupted_at_the_second_evaluation(args):
        evaluate, calls = real(args), []

        def wrapped(model):
            calls.append(model.num_timesteps)
            if len(calls) == 2:
                raise KeyboardInterrupt
            return evaluate(model)

        return wrapped

    monkeypatch.setattr(
        agents.train, "make_evaluator", evaluator_interrupted_at_the_second_evaluation
    )
    out = tmp_path / "run"
    argv = ["train", "--algo", "ppo", "--timesteps", "256", "--n-envs", "2", "--no-expert"]
    argv += ["--no-progress", "--eval-freq", "64", *TINY_PPO, "--out", str(out)]
    code, _, err = run_cli(argv, capsys)
    assert code == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == "limetime train: interrupted"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["n_timesteps"] == 256
    assert 64 <= summary["timesteps"] < 256
    assert (out / "model.zip").exists() and (out / "args.json").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files

    monkeypatch.setattr(agents.train, "make_evaluator", real)
    code, _, err = run_cli(["train", "--algo", "ppo", "--out", str(out)], capsys)
    left = 256 - summary["timesteps"]
    assert_one_line_error(code, err, "train", "interrupted run", "of 256 steps", "--overwrite")
    hint = err.split("`")[1]  # the command that continues the run, as printed
    assert hint == (
        f"limetime train --from-run {out} --init-from {out} --timesteps {left} --out {out}-resumed"
    )
    code, stdout, err = run_cli(shlex.split(hint)[1:], capsys)
    assert code == 0, err
    resumed = json.loads((Path(f"{out}-resumed") / "summary.json").read_text())
    assert resumed["interrupted"] is False and resumed["timesteps"] >= left


def test_an_interrupted_imitate_keeps_the_finished_parts(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    import agents.imitation

    real, calls = agents.imitation.behaviour_cloning, []

    def interrupted_in_the_second_fit(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:  # DAgger round 1's re-fit: round 0 is finished and kept
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(agents.imitation, "behaviour_cloning", interrupted_in_the_second_fit)
    out = tmp_path / "clone"
    argv = ["imitate", "--map", "none", "--episodes", "1", "--epochs", "2", "--dagger", "2"]
    argv += ["--dagger-episodes", "1", "--hyperparams", "policy_kwargs.net_arch=[8]"]
    code, stdout, err = run_cli([*argv, "--out", str(out)], capsys)
    assert code == 130 and "Traceback" not in err
    assert "keeps demonstrations.npz" in stdout and "DAgger round 0" in stdout
    details = json.loads((out / "imitation.json").read_text())
    assert details["finished"] is False and [r["round"] for r in details["history"]] == [0]
    assert (out / "model.zip").exists() and (out / "args.json").exists()
    from agents.demonstrations import Demonstrations

    assert len(Demonstrations.load(out / "demonstrations.npz")) == details["history"][0]["pairs"]


@pytest.mark.slow
def test_sigint_to_a_training_process(tmp_path: Path) -> None:
    """A real Ctrl-C (SIGINT) to ``limetime train`` in a subprocess: exit 130, no traceback,
    the run kept. (Slow: the subprocess imports torch and Stable-Baselines3.)"""
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "limetime_env.cli", "train", "--algo", "ppo"]
    argv += ["--route", "thesis-1", "--timesteps", "1000000", "--n-envs", "1", "--no-expert"]
    argv += ["--no-progress", "--eval-freq", "500", *TINY_PPO, "--out", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        argv,
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A shell's background job ignores SIGINT and a child inherits that: restore it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 240
        while not (out / "evaluations.json").exists():  # learning has started
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.1)
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "limetime train: interrupted" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and 0 < summary["timesteps"] < 1_000_000
    assert (out / "model.zip").stat().st_size > 1000
    again = subprocess.run(
        [sys.executable, "-m", "limetime_env.cli", "train", "--algo", "ppo", "--out", str(out)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert again.returncode == 2 and "Traceback" not in again.stderr
    assert "interrupted run" in again.stderr and "--init-from" in again.stderr
    assert "--overwrite" in again.stderr


# ----------------------------------------------------------------------------- fast start
def test_building_the_parser_imports_no_torch_nor_sb3() -> None:
    code = (
        "import sys\n"
        "from limetime_env.cli import build_parser\n"
        "build_parser()\n"
        "heavy = ('torch', 'stable_baselines3', 'sb3_contrib', 'tensorboard', 'matplotlib',\n"
        "         'agents.results', 'agents.evaluate', 'agents.train', 'agents.hyperparams')\n"
        "print(','.join(m for m in heavy if m in sys.modules))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == ""
