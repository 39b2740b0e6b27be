"""The incremental action parametrisation, in training (wrapper) and evaluation (driver)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.drivers import SB3Driver
from agents.envs import EnvConfig
from agents.wrappers import ActionMap, IncrementalAction

CONFIG = EnvConfig("thesis-1", "thesis", None)


def test_action_map_holds_small_outputs_and_inverts() -> None:
    m = ActionMap(scale=0.5, deadzone=0.1)
    assert m.absolute(None, 0.7) == pytest.approx(0.7)  # absolute at a trip start
    assert m.absolute(0.3, 0.05) == 0.3  # inside the dead zone: exact hold
    assert m.absolute(0.3, 1.0) == pytest.approx(0.8)
    assert m.absolute(0.9, 1.0) == 1.0  # clipped
    for base, action in [(0.3, 0.55), (0.3, 0.3), (-0.2, -0.6), (None, 0.4)]:
        assert m.absolute(base, m.delta(base, action)) == pytest.approx(action)
    assert ActionMap.of(0.25) == ActionMap(0.25, 0.1)
    assert ActionMap.of({"scale": 0.3, "deadzone": 0.0}) == ActionMap(0.3, 0.0)
    assert ActionMap.of(None) is None


class Constant:
    """A stand-in model whose output is always ``value``."""

    def __init__(self, value: float) -> None:
        self.value = value

    def predict(self, obs, deterministic=True):
        return np.array([self.value], dtype=np.float32), None


def test_wrapper_and_driver_apply_the_same_rule() -> None:
    env = IncrementalAction(CONFIG.make(), scale=0.25, deadzone=0.0)
    env.reset(seed=0)
    applied = []
    for _ in range(3):
        _, _, _, _, info = env.step(np.array([0.4]))
        applied.append(info["u"] / 4e5)  # thesis vehicle: u_max = 400 kN at any speed
    assert applied == pytest.approx([0.4, 0.5, 0.6])
    driver = SB3Driver(Constant(0.4), incremental=ActionMap(0.25, 0.0))
    raw = CONFIG.make()
    obs, info = raw.reset(seed=0)
    driver.reset(raw)
    got = []
    for _ in range(3):
        a = driver.act(obs, info)
        got.append(float(a[0]))
        obs, _, _, _, info = raw.step(a)
    assert got == pytest.approx([0.4, 0.5, 0.6])


def test_small_outputs_hold_the_force_exactly() -> None:
    env = IncrementalAction(CONFIG.make(), scale=0.5, deadzone=0.1)
    env.reset(seed=0)
    _, _, _, _, first = env.step(np.array([0.3]))
    _, _, _, _, second = env.step(np.array([0.05]))
    assert second["u"] == pytest.approx(first["u"], rel=1e-6)
    assert second["costs"]["comfort"] == pytest.approx(0.0, abs=1e-6)


def test_bad_map() -> None:
    with pytest.raises(ValueError, match="scale"):
        ActionMap(scale=0.0)
    with pytest.raises(ValueError, match="deadzone"):
        ActionMap(deadzone=1.0)


def test_time_pressure_feature() -> None:
    from agents.features import PRESSURE_CLIP, FeatureWrapper, ObservationFeatures, time_pressure

    env = FeatureWrapper(CONFIG.make(), ObservationFeatures(("time_pressure",)))
    obs, info = env.reset(seed=0)
    assert obs.shape == (23,) and env.observation_space.contains(obs)
    p0 = float(obs[-1])
    assert 0.0 < p0 < 1.0  # thesis-1: the minimum running time is about half the deadline
    assert p0 == pytest.approx(info["minimum_running_time"] / info["trip_time"], rel=1e-6)
    late = {**info, "t": info["trip_time"] + 1.0}
    assert time_pressure(env, late) == PRESSURE_CLIP
    obs, *_ = env.step(np.array([0.5], np.float32))
    assert env.observation_space.contains(obs)


def test_hold_deadband_keeps_the_force_exactly() -> None:
    env = CONFIG.make()
    obs, info = env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([0.4], np.float32))
    held = SB3Driver(Constant(0.403), hold_tolerance=0.005)
    moved = SB3Driver(Constant(0.403))
    for driver in (held, moved):
        driver.reset(env)
    assert float(held.act(obs, info)[0]) == pytest.approx(info["u"] / 4e5, abs=1e-7)
    assert float(moved.act(obs, info)[0]) == pytest.approx(0.403)


class Script:
    """A stand-in model that outputs ``values`` in turn (the last one from then on)."""

    def __init__(self, values: list[float]) -> None:
        self.values, self.k = list(values), 0

    def predict(self, obs, deterministic=True):
        value = self.values[min(self.k, len(self.values) - 1)]
        self.k += 1
        return np.array([value], dtype=np.float32), None


def test_approach_controller_brakes_constantly_to_the_platform_once_engaged() -> None:
    env = CONFIG.make()
    n = env.unwrapped.route.n
    obs, info = env.reset(options={"interval": n - 5, "speed": 20.0, "time_used": 330.0})
    # The network coasts, then brakes lightly, then asks for traction again: once engaged the
    # controller brakes constantly to the end whatever the network says.
    script = [0.0, -0.1, 0.5, -0.9, 0.2]
    driver = SB3Driver(Script(script), approach_brake=0.25)
    plain = SB3Driver(Script(script))
    forces = {}
    for name, d in (("controlled", driver), ("plain", plain)):
        obs, info = env.reset(options={"interval": n - 5, "speed": 20.0, "time_used": 330.0})
        d.reset(env)
        done, us = False, []
        while not done:
            obs, _, term, trunc, info = env.step(d.act(obs, info))
            us.append(info["u"])
            done = term or trunc
        forces[name] = us
        assert info["arrived"] and info["t"] <= env.unwrapped.route.trip_time
    controlled = forces["controlled"]
    assert controlled[0] == 0.0  # coasting is the network's
    assert controlled[1] < 0.0 and controlled[1:] == pytest.approx([controlled[1]] * 4, rel=1e-5)
    assert forces["plain"][2] > 0.0  # without it the network's traction request stands
    comfort = [sum(abs(np.diff([0.0, *f]))) for f in (controlled, forces["plain"])]
    assert comfort[0] < comfort[1]


def test_approach_share_out_of_range_is_refused() -> None:
    from agents.drivers import driver_options

    with pytest.raises(ValueError, match="approach_brake.*1.5"):
        driver_options({"approach_brake": 1.5})
    assert driver_options({"approach_brake": 0.25})["approach_brake"] == 0.25


DAGGER = Path(__file__).resolve().parents[2] / "docs" / "results" / "dagger-random"


def _clone(tmp_path: Path) -> Path:
    run = tmp_path / "clone"
    shutil.copytree(DAGGER, run)
    return run


@pytest.mark.skipif(not (DAGGER / "model.zip").exists(), reason="shipped clone missing")
def test_config_yml_round_trips_the_supervision(tmp_path: Path) -> None:
    from agents.drivers import config_supervision, load_run_driver, run_config, with_supervision
    from limetime_env.supervision import SupervisionConfig

    run = _clone(tmp_path)
    # A run folder without the section: its hyperparameters' layers, the guards on.
    assert config_supervision(run_config(run)) == SupervisionConfig(0.25, 0.005)
    chosen = SupervisionConfig(approach_brake=0.5, hold_tolerance=0.0, curve_guard=False)
    (run / "config.yml").write_text(yaml.safe_dump(with_supervision(run_config(run), chosen)))
    assert config_supervision(run_config(run)) == chosen
    driver = load_run_driver(str(run))
    assert driver.supervision == chosen
    assert driver.supervision_layers() == ("approach", "arrival_guard", "stop_guard")
    data = run_config(run)
    data["supervision"]["stop"] = False
    (run / "config.yml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="unknown supervision keys"):
        config_supervision(run_config(run))


@pytest.mark.skipif(not (DAGGER / "model.zip").exists(), reason="shipped clone missing")
def test_no_supervision_is_the_network_alone(tmp_path: Path, capsys) -> None:
    from limetime_env.cli import main

    argv = ["evaluate", "--model", str(DAGGER), "--route", "thesis-4", "--no-expert", "--json"]
    assert main(argv) == 0
    supervised = json.loads(capsys.readouterr().out)["episodes_detail"][0]
    assert sum(supervised["supervision"].values()) > 0  # the layers act on this trip
    assert main([*argv, "--no-supervision"]) == 0
    alone = json.loads(capsys.readouterr().out)["episodes_detail"][0]
    assert alone["supervision"] == dict.fromkeys(
        ("approach", "hold", "arrival_guard", "curve_guard", "stop_guard"), 0
    )
    assert alone["forces_N"] != supervised["forces_N"]
    assert main([*argv, "--no-stop-guard", "--hold-tolerance", "0"]) == 0
    one_off = json.loads(capsys.readouterr().out)["episodes_detail"][0]["supervision"]
    assert one_off["stop_guard"] == one_off["hold"] == 0
    assert main([*argv, "--no-supervision", "--approach-brake", "0.25"]) == 2
    err = capsys.readouterr().err
    assert "--no-supervision" in err and "--approach-brake 0.25" in err
