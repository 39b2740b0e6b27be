"""Failed trips look failed: a status, ``null`` for numbers that do not exist, failures counted
apart from the means, the on-time tolerance stated; and the results folder's resume rules."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents.baselines import PlanDriver, tune_rule_based
from agents.drivers import PerRouteDriver
from agents.envs import EnvConfig
from agents.evaluate import (
    ON_TIME_TOL_S,
    Evaluation,
    ExpertReferences,
    evaluate_on_routes,
    run_episode,
    trip_status,
)
from agents.report import comparison_table, speed_profile_figure
from limetime_env.cliutil import UsageError
from limetime_env.vehicle import Vehicle

VEHICLE = Vehicle.preset("thesis")
CONFIG = EnvConfig("thesis-1", "thesis", None)  # map-less: the exact expert solves in ~0.3 s
ROUTE = CONFIG.route_obj()
TRIP_KEYS = ("energy_MJ", "comfort_MJ", "objective_MJ", "arrival_s", "lateness_s", "gap_pct")


def braking(name: str = "brakes") -> PlanDriver:
    """Full traction over four intervals, then full braking: stalls about 4 km in."""
    forces = [VEHICLE.u_max] * 4 + [VEHICLE.u_min] * (ROUTE.n - 4)
    return PlanDriver(np.asarray(forces), VEHICLE, name=name)


def late_driver() -> PlanDriver:
    """The rule-based driver's forces for a 650 s deadline, replayed on the 600 s route."""
    slow = tune_rule_based(ROUTE.with_trip_time(650.0), VEHICLE, None, 4, 12)
    return PlanDriver(slow.rollout().forces, VEHICLE, name="late")


@pytest.fixture(scope="module")
def refs() -> ExpertReferences:
    return ExpertReferences(CONFIG)


@pytest.fixture(scope="module")
def stalled(refs) -> Evaluation:
    return evaluate_on_routes(braking(), CONFIG, ["thesis-1"], refs)


@pytest.fixture(scope="module")
def on_time(rule_labeller, refs) -> Evaluation:
    return evaluate_on_routes(rule_labeller, CONFIG, ["thesis-1"], refs)


def cells(line: str) -> list[str]:
    return re.split(r"\s{2,}", line.strip())


def test_a_stalled_trip_has_a_status_and_no_trip_numbers(stalled) -> None:
    summary = stalled.summary()
    episode = summary["episodes_detail"][0]
    where = episode["end_position_m"]
    assert 0.0 < where < ROUTE.length and where == episode["positions_m"][-1]
    assert summary["status"] == episode["status"] == "stalled"
    assert summary["verdict"] == episode["verdict"] == f"failed (stalled at {where:.1f} m)"
    for key in TRIP_KEYS:
        assert summary[key] is None and episode[key] is None, key
    assert episode["energy_used_MJ"] > 0.0  # what it did spend is still measured
    assert summary["expert_objective_MJ"] > 0.0  # the route has a reference all the same
    assert (summary["n_failed"], summary["n_completed"]) == (1, 0)
    assert summary["failure_rate"] == 1.0 and summary["on_time_rate"] == 0.0
    assert summary["status_counts"] == {"stalled": 1}
    assert summary["on_time_tolerance_s"] == ON_TIME_TOL_S == 1.0
    json.dumps(summary, allow_nan=False)


def test_the_table_says_failed_where_it_used_to_say_zero(stalled, on_time) -> None:
    table = comparison_table([on_time.summary(), stalled.summary()])
    header, _, good, bad = table.splitlines()
    assert "on time: arrival ≤ T + 1 s" in header
    titles = cells(header)
    row = dict(zip(titles, cells(bad), strict=True))
    assert re.fullmatch(r"failed \(stalled at \d+\.\d m\)", row[titles[-1]])
    for title in ("energy MJ", "comfort MJ", "objective MJ", "arrival s", "late s", "gap %"):
        assert row[title] == "n/a", title
    assert "0.00" not in bad
    assert dict(zip(titles, cells(good), strict=True))[titles[-1]] == "on time"


def test_a_late_trip_is_completed_late_and_says_by_how_much(refs) -> None:
    summary = evaluate_on_routes(late_driver(), CONFIG, ["thesis-1"], refs).summary()
    late = summary["lateness_s"]
    assert summary["status"] == "late" and late > ON_TIME_TOL_S
    assert summary["verdict"] == f"arrived {late:.1f} s late"
    assert (summary["n_completed"], summary["n_failed"]) == (1, 0)
    assert summary["objective_MJ"] > 0.0 and summary["gap_pct"] is not None
    assert summary["on_time_rate"] == 0.0 and summary["failure_rate"] == 0.0
    json.dumps(summary, allow_nan=False)


def test_means_count_a_failure_apart_instead_of_dragging_them_to_zero(stalled, on_time) -> None:
    good = on_time.summary()
    mixed = Evaluation("two drivers", stalled.episodes + on_time.episodes).summary()
    assert (mixed["episodes"], mixed["n_completed"], mixed["n_failed"]) == (2, 1, 1)
    for key in ("energy_MJ", "objective_MJ", "arrival_s", "gap_pct"):
        assert mixed[key] == pytest.approx(good[key]), key  # the completed trip's, not halved
    assert mixed["failure_rate"] == 0.5 and mixed["on_time_rate"] == 0.5
    assert mixed["status"] == "mixed" and mixed["status_counts"] == {"on time": 1, "stalled": 1}
    assert mixed["verdict"].startswith("1 of 2 on time, 1 failed (stalled at ")
    json.dumps(mixed, allow_nan=False)


def test_one_driver_failing_on_one_of_two_routes(rule_labeller) -> None:
    rule = rule_labeller.build
    driver = PerRouteDriver(lambda r: rule(r) if r.name == "thesis-1" else braking(), "mixed")
    summary = evaluate_on_routes(driver, CONFIG, ["thesis-1", "thesis-5"]).summary()
    assert summary["route"] == "<2 routes>" and summary["n_failed"] == 1
    first = summary["episodes_detail"][0]
    assert summary["objective_MJ"] == pytest.approx(first["objective_MJ"])
    assert "failed (stalled at " in summary["verdict"] and "on thesis-5" in summary["verdict"]
    line = comparison_table([summary]).splitlines()[2]
    assert "failed (stalled at " in line and "1 of 2 on time" in line


def test_overrun_and_truncation_are_failures_with_their_own_words() -> None:
    coast = [VEHICLE.u_max] * 2 + [0.0] * (ROUTE.n - 2)  # too slow to stop, too fast to halt
    overrun, _ = run_episode(PlanDriver(np.asarray(coast), VEHICLE), CONFIG.make())
    assert overrun.status == "overrun" and overrun.failed and overrun.objective_MJ is None
    assert overrun.arrival_s is not None  # it did reach the stopping point
    assert re.fullmatch(r"failed \(overran the stop at \d+\.\d\d m/s\)", overrun.verdict)
    env = gym.wrappers.TimeLimit(CONFIG.make(), max_episode_steps=3)
    cut, _ = run_episode(PlanDriver(np.asarray([VEHICLE.u_max] * ROUTE.n), VEHICLE), env)
    assert cut.status == "not arrived" and cut.failed and not cut.on_time
    assert cut.arrival_s is None and cut.lateness_s is None


def test_status_reads_every_failure_the_environment_reports() -> None:
    start = {"position": 0.0, "t": 0.0}
    end = {"stalled": False, "arrival_time": 600.5, "overrun": 0.0, "overspeed": 0.0}
    assert trip_status([start, end], 600.0) == "on time"  # within the 1 s tolerance
    assert trip_status([start, {**end, "arrival_time": 601.5}], 600.0) == "late"
    assert trip_status([start, {**end, "overspeed": 0.2}, end], 600.0) == "overspeed"
    assert trip_status([start, {**end, "overrun": 3.0}], 600.0) == "overrun"
    assert trip_status([start, {**end, "arrival_time": None}], 600.0) == "not arrived"
    assert trip_status([start, {**end, "stalled": True, "arrival_time": None}], 600.0) == (
        "stalled"
    )


def test_figure_legend_names_the_failure(stalled, on_time, tmp_path: Path, monkeypatch) -> None:
    import matplotlib.pyplot as plt

    closed = []
    monkeypatch.setattr(plt, "close", closed.append)
    speed_profile_figure([on_time, stalled], CONFIG, "thesis-1", None, tmp_path / "f.png")
    legend = [t.get_text() for t in closed[0].axes[0].get_legend().get_texts()]
    assert re.fullmatch(r"brakes \(failed \(stalled at \d+\.\d m\)\)", legend[-1])
    assert re.fullmatch(r"baseline:rule \(\d+\.\d MJ\)", legend[-2])


# ----------------------------------------------------------------------------- results --out
def test_results_args_loads_without_torch() -> None:
    code = (
        "import sys, argparse, agents.results_args as r; p = argparse.ArgumentParser(); "
        "r.add_arguments(p); assert p.parse_args(['--overwrite']).overwrite; "
        "print(sorted(m for m in ('torch', 'stable_baselines3', 'agents.evaluate') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_results_out_is_new_a_results_run_or_needs_overwrite(tmp_path: Path) -> None:
    from agents.results_args import check_out

    assert check_out(tmp_path / "new") is False and not (tmp_path / "new").exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(UsageError, match="holds no results run.*--overwrite"):
        check_out(other)
    assert check_out(other, overwrite=True) is False
    (other / "rl.json").write_text(json.dumps({"part": "rl", "rows": []}))
    assert check_out(other) is True  # a results run: resumed
    with pytest.raises(UsageError, match="is a file"):
        check_out(other / "notes.txt", overwrite=True)
    with pytest.raises(UsageError, match="holds no finished part"):
        check_out(tmp_path / "new", report_only=True)


def fake_part(name: str, row: dict, calls: list[str]):
    def run(out: Path, quick: bool) -> dict:
        calls.append(name)
        return {"part": name, "rows": [row], "wall_s": float("nan")}  # NaN: written as null

    return run


def test_results_run_resumes_keeps_finished_parts_and_reports_failures(
    stalled, on_time, tmp_path: Path, monkeypatch, capsys
) -> None:
    import agents.results as results

    good, bad = on_time.summary(), stalled.summary()
    for s in (good, bad):
        s.pop("episodes_detail")
    calls: list[str] = []
    parts = {"rl": fake_part("rl", good, calls), "imitation": fake_part("imitation", bad, calls)}
    monkeypatch.setattr(results, "_PART_FUNCS", parts)
    monkeypatch.setattr(results, "PARTS", ("rl", "imitation"))
    out = tmp_path / "res"
    text = results.run_results(out, quick=True)
    assert calls == ["rl", "imitation"]
    assert "-> brakes: gap n/a (every trip failed)" in text and "1 of 1 failed" in text
    assert "failed (stalled at " in text and "NOT MET" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "imitation.json",
        "results-run.json",
        "results.md",
        "rl.json",
    ]  # atomic writes leave no temporary files
    assert json.loads((out / "imitation.json").read_text())["wall_s"] is None  # strict JSON
    capsys.readouterr()
    results.run_results(out, quick=True)  # resumed: both parts finished, kept
    assert calls == ["rl", "imitation"] and "kept" in capsys.readouterr().out
    results.run_results(out, quick=True, only=["rl"])  # named: runs again
    assert calls[-1] == "rl"
    with pytest.raises(UsageError, match="part rl was run with --quick"):
        results.run_results(out, quick=False)  # would mix budgets
    results.run_results(out, quick=False, overwrite=True)
    assert calls[-2:] == ["rl", "imitation"]
    assert json.loads((out / "rl.json").read_text())["quick"] is False
