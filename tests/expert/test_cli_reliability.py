"""``limetime solve`` and ``limetime reproduce`` under user mistakes: one-line errors before any
work, outputs never replaced unasked, failed trips shown as failed, JSON always valid, and an
interrupted ``reproduce`` that keeps its finished plans and continues."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import highspy
import numpy as np
import pytest

import expert
import expert.formulations.exact.cuts
import expert.report
from expert import FORMULATIONS, register_formulation, solve, validate
from expert.cli import solve_json
from expert.validate import ARRIVAL_TOL
from limetime_env._validate import json_ready
from limetime_env.cli import main

SOLVE = ["solve", "--route", "thesis-1", "--formulation", "literature"]
"""The fast case (0.02 s solve)."""

TINY = ["--routes", "1", "--skip-literal", "--skip-exact", "--no-figures"]
"""The smallest reproduce run: literature and limetime on route 1 (about a second)."""


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``limetime ARGV`` in-process: exit code (argparse's exits included), stdout, stderr."""
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str, command: str) -> str:
    """The error contract: one line ``limetime <command>: error: …``, no traceback or numpy
    repr. Returns the line."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"limetime {command}: error: "), err
    assert "Traceback" not in err and "np.float64" not in err and "np.int64" not in err
    return lines[0]


def _no_solve(*args, **kwargs):
    raise AssertionError("solved although the command line was invalid")


# ----------------------------------------------------------------------------- arguments
@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--seed", "-1"], "--seed"),
        (["--seed", str(2**31)], "--seed"),
        (["--threads", "0"], "--threads"),
        (["--trip-time", "0"], "--trip-time"),
        (["--trip-time", "-600"], "--trip-time"),
        (["--trip-time", "nan"], "--trip-time"),
        (["--v0", "-1"], "--v0"),
        (["--v-end", "-0.5"], "--v-end"),
        (["--comfort", "-1"], "--comfort"),
        (["--solver-time-limit", "0"], "--solver-time-limit"),
        (["--mip-gap", "-0.1"], "--mip-gap"),
        (["--pwa-regions", "0"], "--pwa-regions"),
        (["--pwa-regions", "2.5"], "--pwa-regions"),
    ],
)
def test_solve_refuses_meaningless_numbers(extra, needle, capsys, monkeypatch) -> None:
    monkeypatch.setattr(expert, "solve", _no_solve)
    code, out, err = run([*SOLVE, *extra], capsys)
    assert code == 2
    assert needle in assert_one_line_error(err, "solve")
    assert out == ""


def _route_file(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (lambda d: ["--route", "thesis-9"], "thesis-9"),
        (lambda d: ["--route", str(d / "missing.json")], "missing.json"),
        (lambda d: ["--route", _route_file(d, "route.txt", "{}")], "route.txt"),
        (lambda d: ["--route", _route_file(d, "bad.json", "{not json")], "bad.json"),
        (lambda d: ["--route", _route_file(d, "empty.json", "{}")], "empty.json"),
        (lambda d: ["--route", str(d)], "route"),
        (lambda d: ["--route", "ttobench:no-such-track"], "no-such-track"),
        (lambda d: ["--route", "thesis-1", "--vehicle", "tram"], "tram"),
        (lambda d: ["--route", "thesis-1", "--map", "nope"], "nope"),
        (lambda d: ["--route", "thesis-1", "--map", str(d / "missing.csv")], "missing.csv"),
        (
            lambda d: ["--route", "thesis-1", "--map", _route_file(d, "m.csv", "a,b\n1,2\n")],
            "m.csv",
        ),
    ],
)
def test_solve_bad_route_vehicle_map_is_one_line(args, needle, tmp_path, capsys) -> None:
    argv = ["solve", "--formulation", "limetime", *args(tmp_path)]
    code, _, err = run(argv, capsys)
    assert code == 2
    assert needle in assert_one_line_error(err, "solve")


# ----------------------------------------------------------------------------- output paths
@pytest.mark.parametrize("option", ["--save", "--log-file", "--write-lp"])
def test_output_paths_are_checked_before_solving(option, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(expert, "solve", _no_solve)
    monkeypatch.setattr(expert, "build", _no_solve)
    name = "out.lp" if option == "--write-lp" else "out.txt"
    bad = [
        (tmp_path / "no-such-folder" / name, "does not exist"),
        (tmp_path, "is a folder"),
        (Path("/proc") / name, "cannot write"),  # os.access says yes to root; writing fails
    ]
    for path, needle in bad:
        code, out, err = run([*SOLVE, option, str(path)], capsys)
        assert code == 2, path
        assert needle in assert_one_line_error(err, "solve")
        assert out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no temporary file left


def test_write_lp_needs_a_known_extension(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(expert, "build", _no_solve)
    code, _, err = run([*SOLVE, "--write-lp", str(tmp_path / "model.txt")], capsys)
    assert code == 2
    assert ".lp or .mps" in assert_one_line_error(err, "solve")
    assert not (tmp_path / "model.txt").exists()


def test_two_outputs_on_one_file_are_refused(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(expert, "solve", _no_solve)
    same = str(tmp_path / "x.json")
    code, _, err = run([*SOLVE, "--save", same, "--log-file", same], capsys)
    assert code == 2
    assert "same file" in assert_one_line_error(err, "solve")


@pytest.mark.parametrize(
    ("option", "name"), [("--save", "plan.json"), ("--log-file", "h.log"), ("--write-lp", "m.lp")]
)
def test_existing_output_is_kept_unless_overwrite(option, name, tmp_path, capsys) -> None:
    path = tmp_path / name
    path.write_bytes(b"earlier work\n")
    code, _, err = run([*SOLVE, option, str(path)], capsys)
    assert code == 2
    assert "--overwrite" in assert_one_line_error(err, "solve")
    assert path.read_bytes() == b"earlier work\n"
    code, _, _ = run([*SOLVE, option, str(path), "--overwrite"], capsys)
    assert code == 0
    text = path.read_text()
    assert text != "earlier work\n" and len(text) > 100
    if option == "--save":
        assert expert.Plan.load(path).objective_MJ == pytest.approx(266.79, abs=0.01)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary file left


@pytest.mark.parametrize("suffix", [".lp", ".mps"])
def test_write_lp_writes_the_model(suffix, tmp_path, capsys) -> None:
    path = tmp_path / f"model{suffix}"
    code, out, _ = run([*SOLVE, "--write-lp", str(path), "--json"], capsys)
    assert code == 0 and json.loads(out)["status"] == "optimal"
    text = path.read_text()
    assert path.stat().st_size > 1000
    assert "energy_dynamics(0)" in text  # the named rows of the literature formulation


def test_write_lp_fails_loudly_when_highs_writes_nothing(tmp_path, capsys, monkeypatch) -> None:
    path = tmp_path / "model.lp"
    monkeypatch.setattr(highspy.Highs, "writeModel", lambda self, name: highspy.HighsStatus.kError)
    code, _, err = run([*SOLVE, "--write-lp", str(path)], capsys)
    assert code == 2
    assert "did not write" in assert_one_line_error(err, "solve")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(highspy.Highs, "writeModel", lambda self, name: highspy.HighsStatus.kOk)
    code, _, err = run([*SOLVE, "--write-lp", str(path)], capsys)
    assert code == 2  # "ok" but an empty file: still a failure
    assert "did not write" in assert_one_line_error(err, "solve")
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def unbuildable():
    def build(problem):
        raise NotImplementedError

    register_formulation("no-lp", build, description="test only", solve=lambda p, s: None)
    yield "no-lp"
    FORMULATIONS.pop("no-lp")


def test_write_lp_of_a_formulation_without_a_model(unbuildable, tmp_path, capsys) -> None:
    path = tmp_path / "model.lp"
    argv = ["solve", "--route", "thesis-1", "--formulation", unbuildable, "--write-lp", str(path)]
    code, _, err = run(argv, capsys)
    assert code == 2
    assert "no-lp' does not build a MILP" in assert_one_line_error(err, "solve")
    assert not path.exists()


# ----------------------------------------------------------------------------- results
def _strict_json(text: str) -> dict:
    def refuse(name: str):
        raise AssertionError(f"{name} in JSON")

    return json.loads(text, parse_constant=refuse)


def test_solve_json_is_strict_json_with_the_tolerance(capsys) -> None:
    code, out, _ = run([*SOLVE, "--json"], capsys)
    assert code == 0
    data = _strict_json(out)
    assert data["status"] == data["solver_status"] == "optimal" and data["optimal"] is True
    assert data["trip_status"] == "late" and data["arrival_tol_s"] == ARRIVAL_TOL
    assert f"tolerance {ARRIVAL_TOL:g} s" in data["verdict"]


def test_one_on_time_tolerance() -> None:
    assert expert.formulations.exact.cuts.ARRIVAL_TOL == ARRIVAL_TOL == 0.05


def _stalled_check():
    """The route-1 literature plan with every force zero: from standstill it never moves."""
    plan = solve("thesis-1")
    stalled = dataclasses.replace(plan, forces=np.zeros(plan.n))
    return validate(stalled)


def test_stalled_trip_is_shown_as_failed() -> None:
    check = _stalled_check()
    assert check.failed and check.trip_status == "stalled" and not check.on_time
    assert check.failure == "failed (stalled at 0.0 m)"
    summary = check.summary()
    assert summary.splitlines()[0].startswith("FAILED (stalled at 0.0 m)")
    assert "battery energy: model 179.120 MJ, exact failed (stalled at 0.0 m)" in summary
    assert "nan" not in summary and "exact 0.000" not in summary
    assert "nan" not in check.table()
    data = check.to_dict()
    assert data["exact_energy_MJ"] is None and data["exact_arrival_s"] is None


def test_stalled_trip_json_is_valid_and_says_stalled() -> None:
    check = _stalled_check()
    data = _strict_json(json.dumps(json_ready(solve_json(check.plan, check)), allow_nan=False))
    assert data["status"] == "stalled" and data["optimal"] is False
    assert data["solver_status"] == "optimal" and data["trip_status"] == "stalled"
    assert data["exact_arrival_s"] is None and data["exact_energy_MJ"] is None
    assert data["exact_speeds_mps"][0] == 0.0 and data["exact_speeds_mps"][-1] is None


def test_solve_of_a_plan_that_never_moves(capsys) -> None:
    """A deadline far beyond any running time: the solver's plan creeps at E = 0. Either the
    solve refuses it (one line) or its JSON says it stalled; never "optimal" with NaN."""
    code, out, err = run([*SOLVE, "--trip-time", "1e9", "--deadline", "max", "--json"], capsys)
    if code == 2:
        assert_one_line_error(err, "solve")
        return
    assert code == 0
    data = _strict_json(out)
    if data["trip_status"] == "stalled":
        assert data["status"] == "stalled" and data["optimal"] is False
        assert data["exact_energy_MJ"] is None
    else:
        assert data["exact_arrival_s"] is not None


@pytest.mark.slow
def test_figure_of_a_stalled_plan_says_failed(tmp_path) -> None:
    """Slow only by matplotlib's import (seconds) in a fresh process."""
    from expert.figures import headline, six_panel

    check = _stalled_check()
    assert headline(check) == "failed (stalled at 0.0 m)"
    path = six_panel(check, tmp_path / "route.png", exact=check)
    assert path.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in tmp_path.iterdir()] == ["route.png"]  # no temporary file left


def test_json_ready_cleans_nested_values() -> None:
    obj = {"a": [np.float64("nan"), (np.inf, 1.5)], 2: np.array([[1.0, np.nan]]), "b": np.int64(3)}
    assert json_ready(obj) == {"a": [None, [None, 1.5]], "2": [[1.0, None]], "b": 3}
    json.dumps(json_ready(obj), allow_nan=False)


# ----------------------------------------------------------------------------- reproduce
@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--routes", "abc"], "thesis routes 1-6"),
        (["--routes", "1,7"], "thesis routes 1-6"),
        (["--routes", ""], "thesis routes 1-6"),
        (["--time-limit", "0"], "--time-limit"),
        (["--time-limit", "inf"], "--time-limit"),
    ],
)
def test_reproduce_refuses_bad_arguments(extra, needle, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(expert.report, "solve_job", _no_solve)
    code, _, err = run(["reproduce", "--out", str(tmp_path / "r"), *extra], capsys)
    assert code == 2
    assert needle in assert_one_line_error(err, "reproduce")
    assert not (tmp_path / "r").exists()


def test_reproduce_out_must_be_a_writable_folder(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(expert.report, "solve_job", _no_solve)
    afile = tmp_path / "report.md"
    afile.write_bytes(b"mine\n")
    for out, needle in [(afile, "is a file"), (Path("/proc/r"), "cannot write")]:
        code, _, err = run(["reproduce", "--out", str(out), *TINY], capsys)
        assert code == 2
        assert needle in assert_one_line_error(err, "reproduce")
    assert afile.read_bytes() == b"mine\n"


def test_reproduce_keeps_a_foreign_folder_unless_overwrite(tmp_path, capsys, monkeypatch) -> None:
    (tmp_path / "notes.txt").write_bytes(b"mine\n")
    monkeypatch.setattr(expert.report, "solve_job", _no_solve)
    code, _, err = run(["reproduce", "--out", str(tmp_path), *TINY], capsys)
    assert code == 2
    assert "--overwrite" in assert_one_line_error(err, "reproduce")
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


_SOLVE_JOB = expert.report.solve_job
"""The real case-study solve (tests replace the module's)."""


def _fast_job(route: int, key: str, **kw) -> expert.report.Run:
    """A stand-in for a case-study solve: the 0.02 s literature plan under every key (the
    report renders it as it would the real one), so the folder logic is tested in well under
    a second; :func:`test_reproduce_end_to_end` runs the real solves."""
    run = _SOLVE_JOB(route, "literature", **kw)
    return dataclasses.replace(run, formulation=key)


def test_reproduce_interrupted_keeps_finished_plans_and_continues(
    tmp_path, capsys, monkeypatch
) -> None:
    """Ctrl-C during the second plan: exit 130, one line, the first plan kept; the rerun
    solves only the second; a third run finds a finished run and needs --overwrite."""
    out = tmp_path / "rep"
    solved: list[tuple[int, str]] = []

    def interrupt_second(route, key, **kw):
        if solved:
            raise KeyboardInterrupt
        solved.append((route, key))
        return _fast_job(route, key, **kw)

    monkeypatch.setattr(expert.report, "solve_job", interrupt_second)
    code, _, err = run(["reproduce", "--out", str(out), *TINY], capsys)
    assert code == 130
    lines = [x for x in err.splitlines() if x.startswith("limetime reproduce:")]
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err
    assert [p.name for p in (out / "plans").iterdir()] == ["route-1-literature.json"]
    assert not (out / "report.md").exists()

    def record(route, key, **kw):
        solved.append((route, key))
        return _fast_job(route, key, **kw)

    monkeypatch.setattr(expert.report, "solve_job", record)
    code, _, err = run(["reproduce", "--out", str(out), *TINY], capsys)
    assert code == 0, err
    assert solved == [(1, "literature"), (1, "limetime")]  # the literature plan was kept
    report = (out / "report.md").read_text()
    assert "| 1 | 266.79 | 266.79 |" in report and "## Table 13" in report
    assert json.loads((out / "reproduce.json").read_text())["complete"] is True

    code, _, err = run(["reproduce", "--out", str(out), *TINY], capsys)
    assert code == 2
    assert "finished reproduce run" in assert_one_line_error(err, "reproduce")
    assert (out / "report.md").read_text() == report
    (out / "notes.txt").write_bytes(b"mine\n")
    code, _, err = run(["reproduce", "--out", str(out), *TINY, "--overwrite"], capsys)
    assert code == 0, err
    assert solved[2:] == [(1, "literature"), (1, "limetime")]  # everything solved again
    assert (out / "notes.txt").read_bytes() == b"mine\n"  # replaced files, deleted none


def test_resume_solves_again_what_another_time_limit_made(tmp_path, capsys, monkeypatch) -> None:
    """A kept map plan solved under another --time-limit is not reused; the no-map one is."""
    out = tmp_path / "rep"
    solved: list[tuple[int, str]] = []

    def interrupt_after_two(route, key, **kw):
        if len(solved) == 2:
            raise KeyboardInterrupt
        solved.append((route, key))
        return _fast_job(route, key, **kw)

    argv = ["reproduce", "--out", str(out), "--routes", "1", "--skip-exact", "--no-figures"]
    monkeypatch.setattr(expert.report, "solve_job", interrupt_after_two)
    assert run(argv, capsys)[0] == 130
    assert len(list((out / "plans").iterdir())) == 2
    solved.clear()

    def record(route, key, **kw):
        solved.append((route, key))
        return _fast_job(route, key, **kw)

    monkeypatch.setattr(expert.report, "solve_job", record)
    code, _, err = run([*argv, "--time-limit", "30"], capsys)
    assert code == 0, err
    assert solved == [(1, "limetime"), (1, "limetime-literal")]


@pytest.mark.slow
def test_reproduce_end_to_end(tmp_path, capsys) -> None:
    """The real tiny run (literature and limetime on route 1, a few seconds)."""
    code, _, err = run(["reproduce", "--out", str(tmp_path), *TINY], capsys)
    assert code == 0, err
    report = (tmp_path / "report.md").read_text()
    assert "| 1 | 266.79 | 266.79 |" in report
    assert sorted(p.name for p in (tmp_path / "plans").iterdir()) == [
        "route-1-limetime.json",
        "route-1-literature.json",
    ]
