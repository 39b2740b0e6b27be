"""Evaluation suites: shipped files load, validate and expand deterministically; suites are
disjoint where they must be; ``limetime evaluate --suite`` writes the suite JSON; the learned
driver's supervision layers are counted."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from agents.drivers import SUPERVISION_LAYERS, SB3Driver, route_key
from agents.envs import EnvConfig
from agents.evaluate import run_episode
from agents.suites import (
    SUITE_RESULT_KEYS,
    Suite,
    SuiteRunner,
    load_suite,
    parse_suite,
    shipped_suites,
)
from limetime_env.cli import main
from limetime_env.route import Route, Segment

EXPECTED_ITEMS = {"thesis-2-6": 5, "sampler-default": 20, "ttobench-shipped": 20, "validation": 40}
"""Trips per shipped suite."""

ENSEMBLE = Path(__file__).resolve().parents[2] / "docs" / "results" / "ensemble-random"


@cache
def suite(name: str) -> Suite:
    """A shipped suite, loaded and expanded once per test session."""
    loaded = load_suite(name)
    loaded.items  # noqa: B018  (expand now)
    return loaded


def data(route: Route) -> tuple:
    """A route's data without its name (ids are renamed per suite)."""
    return route_key(route)[1:]


def test_the_four_suites_are_shipped() -> None:
    assert shipped_suites() == sorted(EXPECTED_ITEMS)


@pytest.mark.parametrize("name", sorted(EXPECTED_ITEMS))
def test_shipped_suite_validates_and_expands_the_same_twice(name: str) -> None:
    first = suite(name)
    assert first.name == name and isinstance(first.version, int) and first.version >= 1
    assert first.use in ("test", "validation") and first.description
    assert len(first.items) == EXPECTED_ITEMS[name]
    assert len({item.id for item in first.items}) == len(first.items)
    again = load_suite(name)  # a fresh expansion: same routes, same hash
    assert [i.id for i in again.items] == [i.id for i in first.items]
    assert [data(i.route) for i in again.items] == [data(i.route) for i in first.items]
    assert again.content_hash == first.content_hash and len(first.content_hash) == 64
    header = first.header()
    assert (header["name"], header["version"], header["items"]) == (
        name,
        first.version,
        EXPECTED_ITEMS[name],
    )
    for item in first.items:
        assert item.route.name == item.id and item.route.trip_time > 0


def test_thesis_suite_is_routes_2_to_6_in_the_readme_setting() -> None:
    items = suite("thesis-2-6").items
    assert [i.id for i in items] == [f"thesis-{k}" for k in range(2, 7)]
    for k, item in enumerate(items, start=2):
        assert data(item.route) == data(Route.preset(f"thesis-{k}"))
        assert (item.vehicle, item.efficiency_map) == ("thesis", "thesis-table9")


def test_ttobench_suite_is_every_shipped_track_and_train_at_the_project_deadline() -> None:
    from limetime_env.min_time import minimum_running_time
    from limetime_env.ttobench import sources
    from limetime_env.vehicle import Vehicle

    shipped = sources.list_shipped()
    items = suite("ttobench-shipped").items
    pairs = {(i.route.metadata["track_id"], i.vehicle.removeprefix("ttobench:")) for i in items}
    assert pairs == {(t, v) for t in shipped["tracks"] for v in shipped["trains"]}
    for item in items:
        assert item.efficiency_map is None  # TTOBench trains: constant efficiencies
        assert max(item.route.lengths) <= 500.0 + 1e-9
    item = items[-1]  # recomputed independently: 1.15 × minimum running time, to 0.1 s
    vehicle = Vehicle.preset(item.vehicle)
    whole = Route.from_ttobench(item.route.metadata["track_id"])
    assert item.route.trip_time == round(1.15 * minimum_running_time(whole, vehicle), 1)
    assert vehicle.traction_efficiency is not None and vehicle.regen_efficiency is not None


def test_validation_is_disjoint_from_the_test_suites() -> None:
    validation = suite("validation")
    assert validation.use == "validation"
    assert "ONLY SUITE ALLOWED FOR MODEL SELECTION" in validation.description
    for name in ("thesis-2-6", "sampler-default", "ttobench-shipped"):
        assert suite(name).use == "test"

    def seeds(s: Suite) -> set[int]:
        return {seed for g in s.groups if g.kind == "generator" for seed in g.spec["seeds"]}

    assert seeds(validation) and seeds(suite("sampler-default"))
    assert not seeds(validation) & seeds(suite("sampler-default"))
    held = {data(i.route) for n in ("sampler-default", "ttobench-shipped") for i in suite(n).items}
    thesis = {data(Route.preset(f"thesis-{k}")) for k in range(1, 7)}
    for item in validation.items:
        assert data(item.route) not in held | thesis
        assert not item.id.startswith(("thesis", "ttobench"))


def test_a_bad_suite_file_names_the_field() -> None:
    good = {
        "name": "x",
        "version": 1,
        "use": "test",
        "description": "d",
        "groups": [{"routes": ["thesis-1"], "vehicles": ["thesis"], "map": "none"}],
    }
    assert parse_suite(good, "x.yml")["groups"][0].efficiency_map is None
    bad = [
        ({"version": 0}, "'version' must be an integer >= 1, got 0"),
        ({"use": "train"}, "'use' must be one of ['test', 'validation'], got 'train'"),
        ({"groups": []}, "'groups' must be a non-empty list"),
        ({"extra": 1}, "unknown field(s) ['extra']"),
        (
            {"groups": [{"generator": {"kind": "sampler"}, "vehicles": ["thesis"], "map": "none"}]},
            "a group has generator, vehicles, map and seeds",
        ),
        (
            {
                "groups": [
                    {
                        "generator": {"kind": "sampler"},
                        "seeds": {"first": -1, "count": 2},
                        "vehicles": ["thesis"],
                        "map": "none",
                    }
                ]
            },
            "'seeds' must be {first: >= 0, count: >= 1}",
        ),
    ]
    for change, message in bad:
        with pytest.raises(ValueError) as err:
            parse_suite({**good, **change}, "x.yml")
        assert message in str(err.value)


def test_unknown_suite_is_one_line_exit_2(capsys) -> None:
    assert main(["evaluate", "--suite", "nope", "--model", "baseline:rule"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("limetime evaluate: error: --suite nope: unknown suite; shipped: ")
    assert "sampler-default, thesis-2-6, ttobench-shipped, validation" in err


def test_suite_refuses_route_and_existing_out(tmp_path: Path, capsys) -> None:
    argv = ["evaluate", "--suite", "thesis-2-6", "--model", "baseline:rule"]
    assert main([*argv, "--route", "thesis-1", "--map", "none"]) == 2
    err = capsys.readouterr().err
    assert "--suite cannot be combined with --route, --map" in err and err.count("\n") == 1
    out = tmp_path / "suite.json"
    out.write_text("{}")
    assert main([*argv, "--out", str(out)]) == 2
    assert "file exists; pass --overwrite" in capsys.readouterr().err
    assert out.read_text() == "{}"


def short_suite(tmp_path: Path) -> Path:
    """A one-item suite on a 2 km level route (4 intervals), so the CLI test is fast."""
    from limetime_env.min_time import minimum_running_time
    from limetime_env.vehicle import Vehicle

    route = Route(name="short", segments=(Segment(500.0, 0.0, 30.0),) * 4, trip_time=1.0)
    t_min = minimum_running_time(route, Vehicle.preset("thesis"))
    route = route.with_trip_time(math.ceil(1.3 * t_min))
    (tmp_path / "short.json").write_text(json.dumps(route.to_dict()))
    spec = {
        "name": "short",
        "version": 1,
        "use": "test",
        "description": "One short level route.",
        "groups": [
            {"routes": [str(tmp_path / "short.json")], "vehicles": ["thesis"], "map": "none"}
        ],
    }
    path = tmp_path / "short.yml"
    path.write_text(json.dumps(spec))
    return path


def test_evaluate_suite_writes_the_suite_json(tmp_path: Path, capsys) -> None:
    out = tmp_path / "suite.json"
    argv = ["evaluate", "--suite", str(short_suite(tmp_path)), "--model", "baseline:rule"]
    assert main([*argv, "--json", "--no-progress", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    assert list(printed) == list(SUITE_RESULT_KEYS)
    assert printed["suite"]["name"] == "short" and printed["suite"]["version"] == 1
    assert (
        printed["suite"]["content_sha256"] == load_suite(str(tmp_path / "short.yml")).content_hash
    )
    assert printed["items"] == 1 and printed["n_failed"] == 0 and printed["on_time_rate"] == 1.0
    assert printed["supervision"] is None  # the rule-based driver has no supervision layers
    row = printed["rows"][0]
    assert (row["id"], row["vehicle"], row["status"]) == ("short", "thesis", "on time")
    assert row["reference"]["objective_MJ"] > 0 and row["reference_error"] is None
    gap = (
        100
        * (row["objective_MJ"] - row["reference"]["objective_MJ"])
        / row["reference"]["objective_MJ"]
    )
    assert row["gap_pct"] == pytest.approx(gap) and printed["mean_gap_pct"] == row["gap_pct"]
    assert main([*argv, "--no-expert", "--no-progress"]) == 0  # the table: one line per suite
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:3] == ["model", "suite", "trips"] and len(table) == 3
    assert table[2].split()[:5] == ["baseline:rule", "short", "v1", "1", "1/1"]


def test_a_missing_reference_is_recorded_not_raised(tmp_path: Path) -> None:
    path = short_suite(tmp_path)

    class NoPlan:
        """References that never have a plan (as when the expert finds none)."""

        def get(self, route):
            return None

        def error(self, route):
            return "ValueError: no plan"

    runner = SuiteRunner(progress=False)
    s = load_suite(str(path))
    runner._refs[(s.items[0].vehicle, s.items[0].efficiency_map)] = NoPlan()
    result = runner.run("baseline:rule", s)
    assert result["rows"][0]["reference"] is None and result["rows"][0]["gap_pct"] is None
    assert result["no_reference"] == [{"id": "short", "error": "ValueError: no plan"}]
    assert result["n_no_reference"] == 1 and result["mean_gap_pct"] is None


class Constant:
    """A stand-in model whose output is always ``value``."""

    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, obs, deterministic=True):
        return np.array([self.value], dtype=np.float32), None


def test_supervision_counts_the_layers_that_changed_the_action() -> None:
    env = EnvConfig("thesis-1", "thesis", None).make()
    driver = SB3Driver(Constant(1.0))  # flat out: the braking-curve guard must brake it
    result, _ = run_episode(driver, env)
    counts = result.supervision
    assert list(counts) == list(SUPERVISION_LAYERS)
    assert all(isinstance(n, int) and n >= 0 for n in counts.values())
    assert counts["curve_guard"] >= 1 and counts["approach"] == counts["hold"] == 0
    assert driver.supervision_layers() == ("arrival_guard", "curve_guard", "stop_guard")
    off = SB3Driver(Constant(0.3), stop_guard=False, arrival_guard=False, curve_guard=False)
    result, _ = run_episode(off, env)  # nothing on, nothing counted; reset cleared the counts
    assert result.supervision == dict.fromkeys(SUPERVISION_LAYERS, 0)
    assert off.supervision_layers() == ()


@pytest.mark.skipif(not (ENSEMBLE / "model.zip").exists(), reason="shipped clone missing")
def test_shipped_clone_reports_its_supervision_on_a_suite(tmp_path: Path) -> None:
    spec = {
        "name": "one",
        "version": 1,
        "use": "test",
        "description": "Thesis route 2.",
        "groups": [{"routes": ["thesis-2"], "vehicles": ["thesis"], "map": "thesis-table9"}],
    }
    (tmp_path / "one.yml").write_text(json.dumps(spec))
    result = SuiteRunner(expert=False, progress=False).run(
        str(ENSEMBLE), load_suite(str(tmp_path / "one.yml"))
    )
    supervision = result["supervision"]
    assert set(supervision["layers_on"]) == set(SUPERVISION_LAYERS)  # the run sets all five
    counts = result["rows"][0]["supervision"]
    assert all(isinstance(n, int) and n >= 0 for n in counts.values())
    assert sum(counts.values()) >= 1 and supervision["actions"] == counts
    assert result["rows"][0]["status"] == "on time"


@pytest.mark.slow
def test_thesis_suite_with_the_rule_based_driver(capsys) -> None:
    argv = "evaluate --suite thesis-2-6 --model baseline:rule --no-expert --json --no-progress"
    assert main(argv.split()) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result) == list(SUITE_RESULT_KEYS)
    assert [r["id"] for r in result["rows"]] == [f"thesis-{k}" for k in range(2, 7)]
    assert result["n_on_time"] == 5 and result["n_no_reference"] is None
    assert result["suite"]["content_sha256"] == load_suite("thesis-2-6").content_hash
