"""The formulation registry and the ``limetime solve`` command line."""

from __future__ import annotations

import json

import pytest

from expert import FORMULATIONS, register_formulation, solve
from expert.formulations.literature import build_literature
from limetime_env.cli import build_parser, main

JSON_KEYS = {
    "status",
    "objective_MJ",
    "energy_MJ",
    "comfort_MJ",
    "solve_s",
    "predicted_arrival_s",
    "exact_arrival_s",
    "exact_energy_MJ",
    "mip_gap",
    "n_variables",
    "n_binaries",
    "n_constraints",
    "forces_N",
    "speeds_mps",
    "exact_speeds_mps",
}


@pytest.fixture
def extra_formulation():
    register_formulation("toy-copy", build_literature, description="test only")
    yield "toy-copy"
    FORMULATIONS.pop("toy-copy")


def test_registered_formulation_is_solvable_and_listed(extra_formulation, capsys) -> None:
    assert solve("thesis-1", formulation=extra_formulation).objective_MJ == pytest.approx(
        266.79, abs=0.01
    )
    sub = build_parser()._subparsers._group_actions[0].choices["solve"]
    choices = next(a.choices for a in sub._actions if a.dest == "formulation")
    assert extra_formulation in choices and "literature" in choices


def test_register_refuses_duplicates() -> None:
    with pytest.raises(ValueError, match="already registered"):
        register_formulation("literature", build_literature)


def test_cli_solve_json(capsys) -> None:
    assert main(["solve", "--route", "thesis-1", "--formulation", "literature", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert JSON_KEYS <= set(data)
    assert data["status"] == "optimal" and data["optimal"] is True
    assert data["objective_MJ"] == pytest.approx(266.79, abs=0.01)
    assert data["exact_arrival_s"] > data["predicted_arrival_s"] + 100
    assert len(data["forces_N"]) == 20 and len(data["speeds_mps"]) == 21


def test_cli_solve_table_and_error(capsys) -> None:
    assert main(["solve", "--route", "thesis-1", "--v-end", "0", "--deadline", "max"]) == 0
    out = capsys.readouterr().out
    assert "ARRIVES" in out and "LATE" in out and "optimal (proven)" in out
    assert main(["solve", "--route", "thesis-1", "--trip-time", "300"]) == 2
    assert "minimum running time 313.84 s" in capsys.readouterr().err
