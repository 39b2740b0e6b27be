"""The ``limetime`` error contract, case by case, in-process.

Runs every mistake of the reliability case table (``benchmarks/reliability_cases.py``: user
errors, refused overwrites, solves that must not claim optimality) through
``limetime_env.cli.main(argv)`` in a fresh working folder and judges it by the same rules as
``benchmarks/reliability.py``: exit 2, exactly one stderr line ``limetime <command>: error: …``
naming what is wrong, no traceback, no numpy repr, every existing file byte-identical. A case
must fail during validation: one that is still running after :data:`CASE_SECONDS` fails.
Successful runs, ``--help`` and huge inputs are only in the subprocess benchmark.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import signal
import sys
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASE_SECONDS = 10.0
"""Wall time allowed per case; validation errors take milliseconds."""

AGENT_COMMANDS = ("train", "evaluate", "imitate", "ensemble", "demos", "results")
_AGENT_MODULES = (
    "agents.train",
    "agents.evaluate",
    "agents.pipeline",
    "agents.imitation",
    "agents.demonstrations",
    "agents.drivers",
    "agents.results",
)


def _load_benchmark() -> Any:
    spec = importlib.util.spec_from_file_location(
        "reliability_benchmark", ROOT / "benchmarks" / "reliability.py"
    )
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[spec.name] = module  # type: ignore[union-attr]  (dataclasses look it up)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


bench = _load_benchmark()
TABLE = bench.rc_mod
IN_PROCESS = [
    case
    for case in TABLE.CASES
    if case.expect in ("error", "refuse-overwrite", "not-optimal", "truthful")
    and not case.slow
    and not case.subprocess_only
]


class _CaseTimeout(BaseException):
    """Raised by the alarm: not an ``Exception``, so no handler of the code under test eats it."""


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise _CaseTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _preimport(command: str) -> None:
    """Import what the parser and an agents command import, outside the case's time limit
    (torch takes seconds, once per process)."""
    from limetime_env.cli import build_parser

    build_parser()
    if command not in AGENT_COMMANDS:
        return
    for name in _AGENT_MODULES:
        with contextlib.suppress(ImportError):
            importlib.import_module(name)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def run_main(argv: list[str]) -> int:
    """``limetime_env.cli.main(argv)`` as the console script would end: its return value,
    ``SystemExit``'s code (argparse), or 1 with the traceback on stderr."""
    from limetime_env.cli import main

    try:
        return int(main(argv) or 0)
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return int(exc.code or 0)
        print(exc.code, file=sys.stderr)
        return 1
    except Exception:
        traceback.print_exc()
        return 1


@pytest.mark.parametrize("case", IN_PROCESS, ids=[case.id for case in IN_PROCESS])
def test_mistake_gets_one_line(case: Any, tmp_path: Path, monkeypatch: Any, capfd: Any) -> None:
    if case.needs_non_root and bench.is_root():
        pytest.skip("file permissions do not apply to root")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / ".minari"))
    _preimport(case.command)
    TABLE.make_fixtures(case, tmp_path)
    before = TABLE.snapshot(tmp_path)
    capfd.readouterr()
    try:
        with _time_limit(CASE_SECONDS):
            rc = run_main(case.expand(tmp_path))
    except _CaseTimeout:
        pytest.fail(
            f"still running after {CASE_SECONDS:g} s: the mistake is not caught before "
            "the work starts"
        )
    out, err = capfd.readouterr()
    outcome, reason = bench.judge(case, rc, out, err, before, TABLE.snapshot(tmp_path))
    assert outcome in bench.PASSING[case.expect], (
        f"{outcome}: {reason} (exit {rc})\nstderr:\n{err[-1500:]}"
    )


def test_table_covers_every_command() -> None:
    """Every sub-command of the table's list is registered and has error cases. (Commands
    registered beyond that list need rows of their own before they are measured.)"""
    from limetime_env.cli import build_parser

    parser = build_parser()
    commands = set(parser._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    assert set(TABLE.COMMANDS) <= commands, sorted(set(TABLE.COMMANDS) - commands)
    for command in TABLE.COMMANDS:
        kinds = {c.expect for c in TABLE.CASES if c.command == command}
        assert {"ok", "error"} <= kinds, command


# ----------------------------------------------------------------------------- the judge
def _case(expect: str, *argv: str, **options: Any) -> Any:
    return TABLE.Case("probe", ("solve", *argv), expect, **options)


@pytest.mark.parametrize(
    ("rc", "stderr", "outcome"),
    [
        (2, "limetime solve: error: --seed -1: must be >= 0\n", "clean error"),
        (2, "usage: limetime solve [-h]\nlimetime solve: error: bad\n", "messy error"),
        (1, "limetime solve: error: bad\n", "messy error"),
        (2, "limetime solve: error: forces[0] is np.float64(nan)\n", "messy error"),
        (2, "limetime solve: error: math domain error\n", "messy error"),
        (1, "Traceback (most recent call last):\nIndexError: x\n", "traceback"),
        (0, "", "silent wrong"),
        (None, "", "hang"),
    ],
)
def test_judge_error_cases(rc: int | None, stderr: str, outcome: str) -> None:
    assert bench.judge(_case("error"), rc, "", stderr, {}, {})[0] == outcome


def test_judge_sees_overwritten_and_unasked_files() -> None:
    case = _case("ok")
    assert bench.judge(case, 0, "", "", {"a": b"x"}, {"a": b"y"})[0] == "silent wrong"
    assert bench.judge(case, 0, "", "", {}, {"speed_profiles.png": b"png"})[0] == "silent wrong"
    assert bench.judge(case, 0, "", "", {"a": b"x"}, {"a": b"x"})[0] == "ok"
    kept = _case("ok", "--overwrite", writes=("a",))
    assert bench.judge(kept, 0, "", "", {"a": b"x"}, {"a": b"y"})[0] == "ok"
    assert bench.judge(kept, 0, "", "", {"a": b"x"}, {"a": b"x"})[0] == "silent wrong"


def test_judge_reads_json_claims() -> None:
    limit = _case("not-optimal", "--json")
    assert bench.judge(limit, 0, '{"optimal": true}', "", {}, {})[0] == "silent wrong"
    assert bench.judge(limit, 0, '{"optimal": false}', "", {}, {})[0] == "ok"
    assert bench.judge(limit, 0, '{"optimal": false, "x": NaN}', "", {}, {})[0] == "silent wrong"
    stall = _case("truthful", "--json")
    claim = '{"optimal": true, "exact_arrival_s": null, "on_time": false, "objective_MJ": 0}'
    assert bench.judge(stall, 0, claim, "", {}, {})[0] == "silent wrong"
    arrives = '{"optimal": true, "exact_arrival_s": 599.9, "on_time": true, "objective_MJ": 9}'
    assert bench.judge(stall, 0, arrives, "", {}, {})[0] == "ok"
