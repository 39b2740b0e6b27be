"""Evaluation: stable keys, the expert gap, the on-time rule, the comparison outputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.baselines import PlanDriver
from agents.envs import EnvConfig
from agents.evaluate import (
    SUMMARY_KEYS,
    EpisodeResult,
    Evaluation,
    evaluate_on_routes,
    evaluate_policy,
)
from agents.report import comparison_table, speed_profile_figure
from limetime_env.vehicle import Vehicle


class FixedReference:
    """Stands in for the expert: a fixed objective per route."""

    def __init__(self, objective: float) -> None:
        self.objective = objective

    def get(self, route):
        return EpisodeResult(
            route.name,
            self.objective,
            0.0,
            self.objective,
            600.0,
            600.0,
            0.0,
            0,
            True,
            False,
            -self.objective,
        )


def test_summary_has_the_documented_keys(rule_labeller) -> None:
    config = EnvConfig("thesis-1", "thesis", None)
    ev = evaluate_policy(rule_labeller, config.make(), 2, FixedReference(200.0))
    summary = ev.summary()
    assert list(summary)[: len(SUMMARY_KEYS)] == list(SUMMARY_KEYS)
    for key in ("energy_MJ", "objective_MJ", "arrival_s", "on_time_rate", "gap_pct"):
        assert isinstance(summary[key], float)
    ep = ev.episodes[0]
    assert summary["gap_pct"] == pytest.approx(100 * (ep.objective_MJ - 200.0) / 200.0)
    assert ep.objective_MJ == pytest.approx(ep.energy_MJ + ep.comfort_MJ)
    assert ep.episode_return == pytest.approx(-ep.objective_MJ)  # no penalty: same scale
    json.dumps(summary)


def test_on_time_allows_one_second_and_failures_are_late() -> None:
    vehicle = Vehicle.preset("thesis")
    config = EnvConfig("thesis-1", "thesis", None)
    stall = evaluate_policy(PlanDriver([0.0] * 20, vehicle), config.make()).episodes[0]
    assert stall.failed and not stall.on_time
    ev = Evaluation("x", (stall,))
    assert ev.summary()["on_time_rate"] == 0.0 and ev.summary()["failure_rate"] == 1.0


def test_several_routes_pool_into_one_evaluation(rule_labeller, tmp_path: Path) -> None:
    config = EnvConfig("thesis-1", "thesis", None)
    ev = evaluate_on_routes(rule_labeller, config, ["thesis-1", "thesis-5"], None, 1, "rule")
    summary = ev.summary()
    assert summary["route"] == "<2 routes>" and summary["episodes"] == 2
    assert summary["gap_pct"] is None  # no expert asked for
    table = comparison_table([summary])
    assert "rule" in table and "gap %" in table
    png = speed_profile_figure([ev], config, "thesis-5", None, tmp_path / "f.png")
    assert png.stat().st_size > 1000


def test_failed_trips_have_no_gap() -> None:
    vehicle = Vehicle.preset("thesis")
    config = EnvConfig("thesis-1", "thesis", None)
    ev = evaluate_policy(PlanDriver([0.0] * 20, vehicle), config.make(), 1, FixedReference(200.0))
    assert ev.episodes[0].failed and ev.episodes[0].gap_pct is None
    assert ev.summary()["gap_pct"] is None


class Braking:
    """A stand-in model that asks for full braking after a gentle start."""

    def predict(self, obs, deterministic=True):
        import numpy as np

        return np.array([0.3 if obs[0] == 0.0 else -1.0], dtype=np.float32), None


def test_stop_guard_keeps_a_learned_driver_from_stopping_short() -> None:
    from agents.drivers import SB3Driver
    from agents.evaluate import run_episode

    route = EnvConfig("thesis-1", "thesis", None).with_route("thesis-1").route_obj()
    short = route.replace(segments=route.segments[:2])  # 1 km: start, then the final stop
    config = EnvConfig("thesis-1", "thesis", None)
    env = config.make(route=short.with_trip_time(200.0))
    unguarded, _ = run_episode(SB3Driver(Braking(), stop_guard=False), env)
    guarded, _ = run_episode(SB3Driver(Braking()), env)
    assert unguarded.failed  # full braking halts the train before the stopping point
    assert not guarded.failed and guarded.speeds_mps[-1] == pytest.approx(0.0, abs=1e-3)
