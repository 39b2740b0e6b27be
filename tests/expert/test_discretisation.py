"""The discretisation estimate and the mesh options of the exact expert
(:mod:`expert.formulations.exact.discretisation`, ``--max-interval-length``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import expert
from expert.formulations.exact.discretisation import (
    Estimate,
    estimate,
    parts_to_cut,
    resolve_mesh,
    solve_adaptive,
    solve_mesh,
)
from limetime_env import Route, Segment, Vehicle
from limetime_env.cli import main

VIRM = Vehicle.preset("gpops-virm6")


def short_line() -> Route:
    """3 km, a 1 % climb then level, from 1 m/s to 1 m/s: power-limited start, cruise, brake."""
    segs = (
        Segment(length=1500.0, gradient=0.01, speed_limit=30.0),
        Segment(length=1500.0, gradient=0.0, speed_limit=30.0),
    )
    return Route(name="short", segments=segs, trip_time=240.0, v_start=1.0, v_end=1.0)


def test_resolve_mesh_defaults_words_and_lengths() -> None:
    assert resolve_mesh(None, closed_form=True) == "route"
    assert resolve_mesh(None, closed_form=False) == "adaptive"
    assert resolve_mesh("adaptive", closed_form=True) == "adaptive"
    assert resolve_mesh("route", closed_form=False) == "route"
    assert resolve_mesh(np.float64(250.0), closed_form=True) == 250.0
    for bad in (0.0, -5.0, math.nan, math.inf, "fine", True):
        with pytest.raises(ValueError, match="max_interval_length"):
            resolve_mesh(bad, closed_form=False)
    with pytest.raises(ValueError, match=r"got 0\b"):
        resolve_mesh(np.float64(0.0), closed_form=False)


def test_parts_to_cut_refines_where_the_error_is() -> None:
    route = Route(
        name="r",
        segments=tuple(Segment(length=400.0, gradient=0.0, speed_limit=30.0) for _ in range(5)),
        trip_time=100.0,
    )
    errors = np.array([0.0, 1e6, 0.0, 4e4, 0.0])
    est = Estimate(0.75 * errors, errors, np.zeros(5), 0.0, reference=1e8)
    parts = parts_to_cut(est, route, tol_pct=0.2)
    assert parts[0] == parts[2] == parts[4] == 1
    assert parts[1] > parts[3] >= 1
    assert est.remainder(parts) <= 0.5 * 0.2 / 100 * 1e8
    # nothing to gain: nothing is cut
    assert np.all(parts_to_cut(Estimate(*(np.zeros(5),) * 3, 0.0, 1e8), route, 0.2) == 1)


def test_estimate_predicts_the_gain_of_halving() -> None:
    coarse = solve_mesh(short_line(), VIRM, None, 500.0, comfort=0.0)
    fine = solve_mesh(short_line(), VIRM, None, 250.0, comfort=0.0)
    est = estimate(coarse, VIRM)
    assert est is not None
    assert np.all(est.gains >= 0.0) and np.all(est.first_order >= 0.0)
    # halving removes 3/4 of the second-order and 1/2 of the first-order error
    predicted = float(np.sum(0.75 * est.errors + 0.5 * est.first_order))
    actual = coarse.energy - fine.energy
    assert actual > 0.0
    assert 0.5 * actual <= predicted <= 2.0 * actual
    assert coarse.notes["n_intervals"] == 6 and fine.notes["n_intervals"] == 12
    assert fine.notes["discretisation_error_pct"] < coarse.notes["discretisation_error_pct"]


@pytest.mark.slow
def test_adaptive_default_stops_at_the_tolerance() -> None:
    res = solve_adaptive(short_line(), VIRM, comfort=0.0, coarse_length=1500.0, tol_pct=0.2)
    mesh = res.notes["discretisation"]
    assert mesh["mesh"] == "adaptive"
    assert len(mesh["levels"]) >= 2  # two intervals are far from converged
    assert res.notes["discretisation_error_pct"] <= 0.2
    assert res.notes["n_intervals"] == res.route.n == len(res.solution.u)
    uniform = solve_mesh(short_line(), VIRM, None, 25.0, comfort=0.0)
    assert res.energy <= uniform.energy * (1.0 + 0.003)
    assert res.route.n < uniform.route.n
    with pytest.raises(ValueError, match="adaptive"):
        solve_adaptive(short_line(), Vehicle.preset("thesis"), "thesis-table9")


def test_thesis_routes_keep_their_intervals_by_default_and_report_the_estimate() -> None:
    plan = expert.solve("thesis-1", formulation="exact")
    same = expert.solve("thesis-1", formulation="exact", max_interval_length="route")
    assert len(plan.forces) == Route.preset("thesis-1").n
    assert plan.objective_J == same.objective_J
    assert plan.extra["n_intervals"] == len(plan.forces)
    assert plan.extra["discretisation_error_pct"] > 0.0
    assert plan.extra["discretisation"]["mesh"] == "route"


def test_cli_max_interval_length(capsys: pytest.CaptureFixture[str]) -> None:
    base = ["solve", "--route", "thesis-1", "--formulation"]
    assert main([*base, "literature", "--max-interval-length", "250", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_intervals"] == Route.preset("thesis-1").split(250.0).n == 40
    assert out["discretisation_error_pct"] is None
    assert main([*base, "exact", "--max-interval-length", "1000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_intervals"] == Route.preset("thesis-1").split(1000.0).n
    assert out["discretisation_error_pct"] > 0.0
    for value, needle in (("0", "positive length"), ("fine", "adaptive or route")):
        with pytest.raises(SystemExit) as exit_:
            main([*base, "exact", "--max-interval-length", value])
        err = capsys.readouterr().err.strip()
        assert exit_.value.code == 2 and "\n" not in err and needle in err
    assert main([*base, "literature", "--max-interval-length", "adaptive"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--formulation exact" in err


def test_discretisation_tol_reaches_the_adaptive_mesh_only(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import expert.formulations.exact.discretisation as disc

    seen: dict[str, float] = {}

    def fake_adaptive(route, vehicle, efficiency_map, *, tol_pct, **options):
        seen["tol_pct"] = tol_pct
        raise RuntimeError("stop here")

    monkeypatch.setattr(disc, "solve_adaptive", fake_adaptive)
    route = Route.preset("thesis-1")
    with pytest.raises(RuntimeError, match="stop here"):
        disc.solve_mesh(route, Vehicle.preset("thesis"), None, "adaptive", tol_pct=0.05)
    assert seen["tol_pct"] == 0.05
    with pytest.raises(RuntimeError, match="stop here"):
        disc.solve_mesh(route, Vehicle.preset("thesis"), None, "adaptive")
    assert seen["tol_pct"] == disc.DEFAULT_TOL_PCT
    with pytest.raises(ValueError, match="only the adaptive mesh refines to a tolerance"):
        disc.solve_mesh(route, Vehicle.preset("thesis"), None, 250.0, tol_pct=0.05)
    argv = ["solve", "--route", "thesis-1", "--formulation", "exact"]
    assert main([*argv, "--discretisation-tol", "0.05"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "discretisation_tol 0.05" in err[0], err
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--discretisation-tol", "-1"])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and "\n" not in err and "--discretisation-tol" in err
