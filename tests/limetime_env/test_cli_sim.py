"""``limetime simulate`` and ``limetime routes``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from limetime_env import Route, Vehicle
from limetime_env.cli import main
from limetime_env.profiles import accelerate_cruise_brake, on_time_profile
from limetime_env.simulator import simulate


def test_default_simulate_prints_table_and_meets_deadline(capsys):
    assert main(["simulate"]) == 0
    out = capsys.readouterr().out
    assert "route thesis-1" in out and "arrival" in out
    assert "early" in out  # the default profile is tuned to be on time


def test_simulate_json_with_explicit_forces(capsys):
    route = Route.preset("thesis-1")
    forces = [4e5] * 2 + [2e4] * 16 + [-2.8e5] * 2  # arrives (full braking would stall)
    assert main(["simulate", "--forces", ",".join(map(str, forces)), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    ref = simulate(forces, route, Vehicle.preset("thesis"))
    # the CLI uses the Table 9 map by default; wheel energy does not depend on it
    assert data["wheel_energy_MJ"] == pytest.approx(ref.total_wheel_energy / 1e6)
    assert len(data["speeds_mps"]) == route.n + 1


def test_simulate_bad_forces_is_a_clean_error(capsys):
    assert main(["simulate", "--forces", "1,2,3"]) == 2
    assert "one value per control interval" in capsys.readouterr().err


def test_profiles_stop_exactly_at_the_end():
    route, vehicle = Route.preset("thesis-3"), Vehicle.preset("thesis")
    for forces in (accelerate_cruise_brake(route, vehicle, 25.0), on_time_profile(route, vehicle)):
        traj = simulate(forces, route, vehicle)
        assert not traj.stalled
        assert traj.v[-1] == pytest.approx(0.0, abs=1e-4)
        assert np.all(forces <= vehicle.u_max) and np.all(forces >= vehicle.u_min)
    assert simulate(on_time_profile(route, vehicle), route, vehicle).arrival_time <= 500.0


def test_routes_lists_presets(capsys):
    assert main(["routes"]) == 0
    out = capsys.readouterr().out
    for name in ("thesis-1", "thesis-6", "gpops-virm6", "thesis-table9"):
        assert name in out
