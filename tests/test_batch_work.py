"""Batch work: the executor's rows, resume, failures and refusals, and ``limetime batch``.

The executor tests run in-process on small functions; the CLI tests solve with the exact
formulation without a map (a few hundredths of a second per thesis route); the Ray path and
the real killed-CLI run are ``slow``.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from limetime_env import executor
from limetime_env.cliutil import UsageError
from limetime_env.executor import Item, item_id, read_header, read_rows, run_items

HEADER = {"work": "double", "options": {"factor": 2}}
TIMING = {"solve_s", "build_s"}
BATCH_ONLY = {"item", "item_s", "route_json"}
COMMANDS = ("expert.cli", "agents.batch")
"""The sub-command modules these tests need (the others may be mid-edit elsewhere)."""


def _items(*values: int) -> list[Item]:
    return [Item(item_id("double", v), v, {"value": v}) for v in values]


def _double(x: int) -> dict[str, int]:
    if x < 0:
        raise ValueError(f"negative input {x}\nsecond line")
    return {"double": 2 * x}


def _run(items: list[Item], out: Path, fn=_double, **kw):
    return run_items(items, fn, out, header=HEADER, progress=False, **kw)


def _limetime(monkeypatch, capsys, *argv: str) -> tuple[int, str, str]:
    from limetime_env import cli

    monkeypatch.setattr(cli, "_COMMAND_MODULES", COMMANDS)
    rc = cli.main(list(argv))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


# ----------------------------------------------------------------------------- executor
def test_one_row_per_item_after_a_header(tmp_path):
    out = tmp_path / "r.jsonl"
    summary = _run(_items(1, 2, 3, 2), out)  # a repeated item runs once
    assert (summary.total, summary.ok, summary.failed, summary.skipped) == (3, 3, 0, 0)
    lines = out.read_text().splitlines()
    assert json.loads(lines[0])["batch"] == HEADER
    rows = read_rows(out)
    assert [r["double"] for r in rows] == [2, 4, 6]
    assert [r["item"] for r in rows] == [it.id for it in _items(1, 2, 3)]
    assert all(r["status"] == "ok" and r["item_s"] >= 0 for r in rows)
    assert [r["value"] for r in rows] == [1, 2, 3]  # meta comes along
    assert read_header(out) == HEADER


def test_item_id_is_stable_and_depends_on_every_input():
    a = item_id("solve", {"name": "r", "x": [1.0, 2.0]}, {"gap": 1e-4, "map": None})
    b = item_id("solve", {"x": [1.0, 2.0], "name": "r"}, {"map": None, "gap": 1e-4})
    assert a == b and len(a) == 16
    assert a != item_id("solve", {"name": "r", "x": [1.0, 2.0]}, {"gap": 1e-3, "map": None})
    assert a != item_id("demos", {"name": "r", "x": [1.0, 2.0]}, {"gap": 1e-4, "map": None})


def test_resume_runs_only_missing_items(tmp_path):
    out = tmp_path / "r.jsonl"
    _run(_items(1, 2), out)
    calls: list[int] = []

    def counting(x: int) -> dict[str, int]:
        calls.append(x)
        return _double(x)

    summary = _run(_items(1, 2, 3), out, counting)
    assert calls == [3]
    assert (summary.skipped, summary.ok) == (2, 1)
    assert sorted(r["double"] for r in read_rows(out)) == [2, 4, 6]


def test_torn_last_line_is_dropped_and_its_item_redone(tmp_path):
    out = tmp_path / "r.jsonl"
    _run(_items(1, 2), out)
    data = out.read_bytes()
    out.write_bytes(data[: len(data) - 25])  # the writer died inside the last row
    assert len(read_rows(out)) == 1
    calls: list[int] = []

    def counting(x: int) -> dict[str, int]:
        calls.append(x)
        return _double(x)

    _run(_items(1, 2, 3), out, counting)
    assert calls == [2, 3]
    rows = read_rows(out)
    assert sorted(r["value"] for r in rows) == [1, 2, 3]
    assert all(line.startswith("{") for line in out.read_text().splitlines())


def test_failing_item_is_a_row_and_the_batch_completes(tmp_path):
    out = tmp_path / "r.jsonl"
    summary = _run(_items(1, -2, 3), out)
    assert (summary.ok, summary.failed) == (2, 1)
    rows = {r["value"]: r for r in read_rows(out)}
    assert rows[-2]["status"] == "error"
    assert rows[-2]["error"] == "ValueError: negative input -2 second line"
    assert rows[-2]["error_at"].startswith("test_batch_work.py:")
    assert rows[3]["double"] == 6
    # a plain rerun keeps the error row; --retry-failed runs the item again, still one row
    assert _run(_items(1, -2, 3), out).failed_before == 1

    def fixed(x: int) -> dict[str, int]:
        return {"double": 2 * abs(x)}

    summary = _run(_items(1, -2, 3), out, fixed, retry_failed=True)
    assert (summary.ok, summary.skipped) == (1, 2)
    rows = read_rows(out)
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)


def test_non_mapping_result_and_unserialisable_values_are_error_rows(tmp_path):
    out = tmp_path / "r.jsonl"
    summary = run_items(
        _items(1, 2),
        lambda x: [x] if x == 1 else {"bad": object()},
        out,
        header=HEADER,
        progress=False,
    )
    assert summary.failed == 2
    errors = [r["error"] for r in read_rows(out)]
    assert errors[0].startswith("TypeError: the work function must return a mapping")
    assert errors[1].startswith("TypeError:")


def test_file_of_another_batch_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "r.jsonl"
    _run(_items(1), out)
    other = {"work": "double", "options": {"factor": 3}}
    with pytest.raises(UsageError, match=r"different batch \(options.factor 3 here, 2 in the file"):
        run_items(_items(1), _double, out, header=other, progress=False)
    run_items(_items(5), _double, out, header=other, progress=False, overwrite=True)
    assert read_header(out) == other
    assert [r["value"] for r in read_rows(out)] == [5]


def test_foreign_file_is_refused(tmp_path):
    out = tmp_path / "r.jsonl"
    out.write_text('{"a": 1}\n{"b": 2}\n')
    with pytest.raises(UsageError, match="not a batch row"):
        _run(_items(1), out)
    out.write_text("")  # an empty file holds nothing to lose
    assert _run(_items(1), out).ok == 1


def test_second_writer_is_refused(tmp_path):
    out = tmp_path / "r.jsonl"
    _run(_items(1), out)
    with executor.batch_lock(out), pytest.raises(UsageError, match="another limetime batch"):
        _run(_items(2), out)
    assert _run(_items(2), out).ok == 1  # the lock is gone with its holder


def test_interrupt_keeps_the_rows_written(tmp_path):
    out = tmp_path / "r.jsonl"

    def stop_at_3(x: int) -> dict[str, int]:
        if x == 3:
            raise KeyboardInterrupt
        return _double(x)

    with pytest.raises(KeyboardInterrupt):
        _run(_items(1, 2, 3, 4), out, stop_at_3)
    assert [r["value"] for r in read_rows(out)] == [1, 2]
    assert _run(_items(1, 2, 3, 4), out).ok == 2


def test_without_ray_more_workers_run_in_process(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(executor, "ray_available", lambda: False)
    summary = _run(_items(1, 2), tmp_path / "r.jsonl", workers=4)
    assert summary.backend == "in-process" and summary.ok == 2
    assert "Ray is not installed" in capsys.readouterr().err
    with pytest.raises(UsageError, match="--address ray://h:10001: Ray is not installed"):
        executor.check_backend(None, "ray://h:10001")
    with pytest.raises(UsageError, match="--workers must be a positive integer, got 0"):
        executor.check_backend(0, None)


def test_map_items_returns_rows_in_item_order():
    rows = executor.map_items(_items(3, -1, 2), _double)
    assert [r["value"] for r in rows] == [3, -1, 2]
    assert [r.get("double") for r in rows] == [6, None, 4]
    assert rows[1]["status"] == "error" and rows[1]["error"].startswith("ValueError")


def test_unreachable_address_is_refused_before_work(tmp_path):
    pytest.importorskip("ray")
    with pytest.raises(UsageError, match=r"--address 127.0.0.1:1: nothing answers"):
        executor.check_backend(None, "127.0.0.1:1")
    with pytest.raises(UsageError, match="nothing answers"):
        _run(_items(1), tmp_path / "r.jsonl", address="ray://127.0.0.1:1")
    assert not (tmp_path / "r.jsonl").exists()


_KILLABLE = textwrap.dedent(
    """
    import sys, time
    from limetime_env.executor import Item, item_id, run_items

    def slow(x):
        time.sleep(0.05)
        return {"double": 2 * x}

    items = [Item(item_id("slow", v), v, {"value": v}) for v in range(int(sys.argv[2]))]
    run_items(items, slow, sys.argv[1], header={"work": "slow"}, progress=False)
    """
)


def _stop_after_rows(
    cmd: list[str], out: Path, rows: int, timeout: float, sig: int = signal.SIGKILL
) -> tuple[int, str]:
    """Run ``cmd``, send it ``sig`` once ``out`` holds ``rows`` rows; its exit code and
    stderr."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(read_rows(out)) >= rows:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the batch finished before it could be stopped"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


def test_killed_run_loses_nothing(tmp_path):
    script = tmp_path / "killable.py"
    script.write_text(_KILLABLE)
    out = tmp_path / "r.jsonl"
    cmd = [sys.executable, str(script), str(out), "20"]
    assert _stop_after_rows(cmd, out, rows=5, timeout=30.0)[0] == -signal.SIGKILL
    before = read_rows(out)
    assert 5 <= len(before) < 20
    subprocess.run(cmd, check=True, timeout=60)
    rows = read_rows(out)
    assert sorted(r["value"] for r in rows) == list(range(20))  # every item exactly once
    assert rows[: len(before)] == before  # nothing written before the kill was changed


# ----------------------------------------------------------------------------- limetime batch
def test_bad_routes_and_workers_are_one_line_errors(monkeypatch, capsys, tmp_path):
    out = str(tmp_path / "r.jsonl")
    cases = [
        (["--routes", "random:0"], "--routes 'random:0': give random:N"),
        (["--routes", "no-such-route"], "--routes 'no-such-route': unknown route"),
        (["--routes", str(tmp_path / "*.json")], "no route JSON file (*.json) matches"),
        (["--routes", ","], "--routes ',': no route named"),
    ]
    for extra, message in cases:
        rc, _, err = _limetime(monkeypatch, capsys, "batch", "solve", "--out", out, *extra)
        assert rc == 2 and message in err and err.count("\n") == 1, err
    for bad in ("0", "-1", "two"):
        with pytest.raises(SystemExit) as exc:
            _limetime(monkeypatch, capsys, "batch", "solve", "--routes", "thesis-1", "--out",
                      out, "--workers", bad)  # fmt: skip
        err = capsys.readouterr().err
        assert exc.value.code == 2 and "--workers: must be a positive integer" in err
        assert err.count("\n") == 1
    assert not Path(out).exists()  # nothing was started


def _strip(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING | BATCH_ONLY}


@pytest.mark.parametrize("routes", ["thesis-1", "random:1"])
def test_batch_solve_row_is_the_solve_json_object(monkeypatch, capsys, tmp_path, routes):
    out = tmp_path / "r.jsonl"
    rc, stdout, _ = _limetime(
        monkeypatch, capsys, "batch", "solve", "--routes", routes, "--seed", "3",
        "--formulation", "exact", "--out", str(out), "--no-progress",
    )  # fmt: skip
    assert rc == 0 and "1 items: 1 ok, 0 failed" in stdout
    (row,) = read_rows(out)
    route_file = tmp_path / "route.json"
    route_file.write_text(json.dumps(row["route_json"]))  # the row's own route document
    rc, stdout, _ = _limetime(
        monkeypatch, capsys, "solve", "--route", str(route_file), "--formulation", "exact",
        "--json",
    )  # fmt: skip
    assert rc == 0
    single = json.loads(stdout)
    assert set(row) == set(single) | BATCH_ONLY
    assert _strip(row) == _strip(single)
    assert row["route"] == ("thesis-1" if routes == "thesis-1" else "random-s3-0")


def test_batch_solve_folder_records_a_failing_route_and_resumes(monkeypatch, capsys, tmp_path):
    from limetime_env.route import Route

    folder = tmp_path / "routes"
    folder.mkdir()
    Route.preset("thesis-1").save(folder / "a.json")
    Route.preset("thesis-2").replace(name="too-fast", trip_time=30.0).save(folder / "b.json")
    out = tmp_path / "r.jsonl"
    argv = ["batch", "solve", "--formulation", "exact", "--out", str(out), "--no-progress"]
    rc, stdout, err = _limetime(monkeypatch, capsys, *argv, "--routes", str(folder))
    assert rc == 1 and "2 items: 1 ok, 1 failed" in stdout and "--retry-failed" in err
    rows = {r["route"]: r for r in read_rows(out)}
    assert rows["thesis-1"]["status"] == "optimal"
    assert rows["too-fast"]["status"] == "error"
    assert "below the minimum running time" in rows["too-fast"]["error"]
    # the same routes by glob are the same items: nothing runs again
    rc, stdout, _ = _limetime(monkeypatch, capsys, *argv, "--routes", str(folder / "*.json"))
    assert rc == 1 and "0 ok, 0 failed, 2 already done, 1 of them failed" in stdout
    assert len(read_rows(out)) == 2
    # other options are another batch
    rc, _, err = _limetime(monkeypatch, capsys, *argv, "--routes", str(folder), "--deadline", "max")
    assert rc == 2 and "different batch (options.solve.deadline 'max' here" in err
    assert err.count("\n") == 1


@pytest.mark.slow
def test_interrupted_and_killed_cli_batch_loses_nothing(tmp_path):
    out = tmp_path / "r.jsonl"
    cmd = [
        sys.executable, "-c",
        "import sys, limetime_env.cli as c; c._COMMAND_MODULES = ('expert.cli', 'agents.batch');"
        " sys.exit(c.main(sys.argv[1:]))",
        "batch", "solve", "--routes", "random:12", "--formulation", "literature",
        "--out", str(out), "--no-progress",
    ]  # fmt: skip
    rc, err = _stop_after_rows(cmd, out, rows=2, timeout=120.0, sig=signal.SIGINT)
    kept = len(read_rows(out))
    assert rc == 130 and f"interrupted; {kept} rows kept in {out}" in err
    rc, _ = _stop_after_rows(cmd, out, rows=kept + 2, timeout=120.0)
    assert rc == -signal.SIGKILL
    assert len(read_rows(out)) < 12
    subprocess.run(cmd, check=True, timeout=300, capture_output=True)
    rows = read_rows(out)
    assert len(rows) == 12 and len({r["item"] for r in rows}) == 12
    assert sorted(r["route"] for r in rows) == sorted(f"random-s0-{k}" for k in range(12))


@pytest.mark.slow
def test_ray_two_workers_give_the_in_process_rows(monkeypatch, capsys, tmp_path):
    pytest.importorskip("ray")
    from agents.batch import solve_item

    argv = ["batch", "solve", "--formulation", "exact", "--routes", "thesis-1,thesis-2"]
    rc, stdout, _ = _limetime(monkeypatch, capsys, *argv, "--out", str(tmp_path / "a.jsonl"))
    assert rc == 0 and "(in-process)" in stdout
    local = {r["item"]: r for r in read_rows(tmp_path / "a.jsonl")}
    good = [Item(i, {"route": r["route_json"], "options": _options()}) for i, r in local.items()]
    bad = Item("bad", {"route": good[0].payload["route"], "options": _options("nope")})
    summary = run_items(
        [*good, bad],
        solve_item,
        tmp_path / "b.jsonl",
        header={"work": "solve"},
        workers=2,
        progress=False,
    )
    assert summary.backend.startswith("ray (local, 2 CPUs")
    assert (summary.ok, summary.failed) == (2, 1)
    remote = {r["item"]: r for r in read_rows(tmp_path / "b.jsonl")}
    assert remote["bad"]["status"] == "error" and "nope" in remote["bad"]["error"]
    for key, row in local.items():
        assert _strip(remote[key]) == _strip(row)


def _options(formulation: str = "exact") -> dict:
    solve = {"deadline": "equal", "trip_time": None, "v0": None, "v_end": None}
    return {
        "formulation": formulation,
        "vehicle": "thesis",
        "map": None,
        "solve": solve | {"pwa_regions": None},
    }


@pytest.mark.slow
def test_batch_demos_and_evaluate_write_their_rows(monkeypatch, capsys, tmp_path):
    import numpy as np

    common = ["--routes", "thesis-1", "--map", "none", "--no-progress"]
    out = tmp_path / "demos.jsonl"
    rc, _, _ = _limetime(
        monkeypatch, capsys, "batch", "demos", *common, "--episodes", "1", "--out", str(out)
    )
    assert rc == 0
    (row,) = read_rows(out)
    assert row["status"] == "ok" and row["pairs"] > 0 and row["episodes"] == 1
    with np.load(tmp_path / row["file"]) as data:
        assert data["actions"].shape[0] == row["pairs"]
    out = tmp_path / "eval.jsonl"
    rc, _, _ = _limetime(
        monkeypatch, capsys, "batch", "evaluate", *common, "--model", "plan", "--out", str(out)
    )
    assert rc == 0
    (row,) = read_rows(out)
    assert row["model"] == "plan" and row["route"] == "thesis-1"
    assert row["status"] == "on time" and abs(row["gap_pct"]) < 1.0


def test_batch_solve_options_are_limetime_solves(tmp_path):
    """``batch solve`` declares and maps the solve options with ``limetime solve``'s own code:
    the same flags give the same map and :func:`expert.solve` arguments (the HiGHS seed is
    ``--solver-seed`` there, ``--seed`` being the routes')."""
    import argparse

    from agents.batch import register, solve_work_options
    from expert.cli import register as register_solve
    from expert.cli import solve_options

    flags = ["--formulation", "limetime", "--trip-time", "80", "--comfort", "0", "--threads", "1"]
    flags += ["--mip-gap", "0.01", "--deadline", "max", "--v-end", "0"]
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    register_solve(sub)
    register(sub)
    solve = parser.parse_args(["solve", "--route", "thesis-1", *flags, "--seed", "5"])
    out = str(tmp_path / "rows.jsonl")
    batch = parser.parse_args(
        ["batch", "solve", "--routes", "thesis-1", "--out", out, *flags, "--solver-seed", "5"]
    )
    emap, options = solve_options(solve)
    assert emap == "thesis-table9"  # the default of a map formulation
    assert options["random_seed"] == 5 and options["comfort"] == 0.0 and "time_limit" not in options
    assert solve_work_options(batch) == {
        "formulation": "limetime",
        "vehicle": "thesis",
        "map": emap,
        "solve": options,
    }
    assert batch.seed == 0  # the routes' seed, not HiGHS's
