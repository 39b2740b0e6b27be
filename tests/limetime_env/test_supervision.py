"""Supervision as wrappers (:mod:`limetime_env.supervision`): each layer alone on a hand-made
situation, the stack and its ``info``, the config."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import yaml

import limetime_env.envs  # noqa: F401  (registers LiMETIME-v0)
from limetime_env.supervision import (
    SUPERVISION_LAYERS,
    ApproachController,
    ArrivalGuard,
    BrakingCurveGuard,
    HoldDeadband,
    StopGuard,
    SupervisionConfig,
    Supervisor,
    layers_of,
    stop_action,
    supervise,
)


def _env() -> gym.Env:
    return gym.make("LiMETIME-v0", route="thesis-1", efficiency_map=None)


def _drive(env: gym.Env, policy, **reset) -> list[dict]:
    """Every ``info`` of one episode driven by ``policy(info) -> action``."""
    _, info = env.reset(**reset)
    infos = [info]
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([policy(info)], np.float32))
        infos.append(info)
        done = terminated or truncated
    return infos


def _last(n_from_end: int, speed: float, used: float) -> dict:
    return {"options": {"interval": 20 - n_from_end, "speed": speed, "time_used": used}}


def test_flat_out_overruns_alone_and_stops_at_the_platform_under_the_braking_curve() -> None:
    bare = _drive(_env(), lambda info: 1.0)[-1]
    assert bare["arrived"] and bare["overrun"] > 1.0  # one interval ahead is too late to brake
    infos = _drive(BrakingCurveGuard(_env()), lambda info: 1.0)
    last = infos[-1]
    assert last["arrived"] and last["overrun"] == 0.0 and last["v"] == pytest.approx(0.0, abs=1e-3)
    assert all(i["overspeed"] == 0.0 for i in infos[1:])
    changed = [i["supervision"] for i in infos[1:]]
    assert set(changed) == {None, "curve_guard"}  # it brakes only where the curve asks
    assert last["supervision_counts"]["curve_guard"] == changed.count("curve_guard") > 0
    assert changed[-1] is None  # the last interval is the stop guard's, not the curve's


def test_full_braking_stalls_alone_and_stops_exactly_under_the_stop_guard() -> None:
    start = _last(1, 15.0, 500.0)
    bare = _drive(_env(), lambda info: -1.0, **start)[-1]
    assert bare["stalled"] and bare["position"] < 9_800.0  # halted short of the platform
    last = _drive(StopGuard(_env()), lambda info: -1.0, **start)[-1]
    assert last["arrived"] and not last["stalled"] and last["v"] == pytest.approx(0.0, abs=1e-3)
    assert last["supervision"] == "stop_guard" and last["intervention_kind"] == ""
    # Less braking than the exact stop is the environment's to correct, not the guard's.
    light = _drive(StopGuard(_env()), lambda info: -0.05, **start)[-1]
    assert light["supervision"] is None and light["intervention_kind"] == "stop"


def test_a_late_brake_is_raised_just_enough_by_the_arrival_guard() -> None:
    start = _last(2, 15.0, 520.0)  # 1 km and 80 s left at 54 km/h
    deadline = 600.0
    env = _env()

    def late_then_stop(info: dict) -> float:
        if info["interval"] == 18:
            return -0.2
        return stop_action(layers_of(guarded)[0].slot.context, info)

    guarded = ArrivalGuard(env)
    infos = _drive(guarded, late_then_stop, **start)
    assert infos[1]["supervision"] == "arrival_guard" and infos[2]["supervision"] is None
    assert infos[-1]["arrived"] and infos[-1]["t"] <= deadline
    bare = _drive(_env(), lambda info: -0.2 if info["interval"] == 18 else 0.0, **start)
    assert bare[-1]["t"] > deadline or not bare[-1]["arrived"]


def test_the_deadband_holds_the_previous_force_exactly() -> None:
    def nearly_hold(info: dict) -> float:
        return 0.4 if info["interval"] == 0 else 0.403

    held = _drive(HoldDeadband(_env(), 0.005), nearly_hold)
    assert held[2]["supervision"] == "hold" and held[2]["u"] == pytest.approx(held[1]["u"])
    assert held[2]["costs"]["comfort"] == pytest.approx(0.0, abs=1e-9)
    moved = _drive(_env(), nearly_hold)
    assert moved[2]["costs"]["comfort"] > 0.0


def test_the_approach_controller_brakes_constantly_to_the_platform_once_engaged() -> None:
    start = _last(5, 20.0, 330.0)
    script = iter([0.0, -0.1, 0.5, -0.9, 0.2])
    infos = _drive(ApproachController(_env(), 0.25), lambda info: next(script), **start)
    forces = [i["u"] for i in infos[1:]]
    assert forces[0] == 0.0 and infos[1]["supervision"] is None  # coasting is the driver's
    assert forces[1] < 0.0 and forces[1:] == pytest.approx([forces[1]] * 4, rel=1e-5)
    assert infos[-1]["arrived"] and infos[-1]["t"] <= 600.0


def test_a_stack_reports_each_step_and_counts_per_episode() -> None:
    env = supervise(_env(), SupervisionConfig(approach_brake=0.25, hold_tolerance=0.005))
    assert [layer.name for layer in layers_of(env)] == list(SUPERVISION_LAYERS)
    infos = _drive(env, lambda info: 1.0)
    assert infos[0]["supervision"] is None
    assert infos[0]["supervision_counts"] == dict.fromkeys(SUPERVISION_LAYERS, 0)
    counts = dict.fromkeys(SUPERVISION_LAYERS, 0)
    for info in infos[1:]:
        for layer in info["supervision_layers"]:
            counts[layer] += 1
        if info["supervision_layers"]:
            assert info["supervision"] == info["supervision_layers"][-1]
    assert infos[-1]["supervision_counts"] == counts and counts["curve_guard"] > 0
    again = _drive(env, lambda info: 1.0)  # a reset starts the counts afresh
    assert again[-1]["supervision_counts"] == counts


def test_no_layer_changes_nothing_and_says_so() -> None:
    env = supervise(_env(), SupervisionConfig.off())
    infos = _drive(env, lambda info: 1.0)
    bare = _drive(_env(), lambda info: 1.0)
    assert [i["u"] for i in infos] == [i["u"] for i in bare]
    assert infos[-1]["supervision_counts"] == dict.fromkeys(SUPERVISION_LAYERS, 0)
    assert all(i["supervision"] is None for i in infos)


def test_the_supervisor_applies_the_stack_to_a_bare_loop() -> None:
    config = SupervisionConfig(approach_brake=0.25, hold_tolerance=0.005)
    wrapped = [i["u"] for i in _drive(supervise(_env(), config), lambda info: 1.0)]
    env = _env()
    _, info = env.reset()
    supervisor = Supervisor(env, config)
    forces, done = [info["u"]], False
    while not done:
        action = supervisor.apply(np.array([1.0], np.float32), info)
        _, _, done, _, info = env.step(action)
        forces.append(info["u"])
    assert forces == wrapped and supervisor.counts["curve_guard"] > 0


def test_config_round_trips_and_refuses_bad_values() -> None:
    config = SupervisionConfig(approach_brake=0.25, hold_tolerance=0.005, stop_guard=False)
    assert SupervisionConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict()))) == config
    assert config.layers() == ("approach", "hold", "arrival_guard", "curve_guard")
    assert SupervisionConfig().layers() == ("arrival_guard", "curve_guard", "stop_guard")
    assert SupervisionConfig.off().layers() == ()
    assert SupervisionConfig.from_hyperparams({"approach_brake": 0.25, "hold_tolerance": None}) == (
        SupervisionConfig(approach_brake=0.25)
    )
    with pytest.raises(ValueError, match=r"unknown supervision keys \['stop'\]"):
        SupervisionConfig.from_dict({"stop": False})
    with pytest.raises(ValueError, match=r"approach_brake must be in \[0, 1\].*1.5"):
        SupervisionConfig(approach_brake=1.5)
    with pytest.raises(ValueError, match="hold_tolerance must be a number >= 0.*-0.1"):
        SupervisionConfig(hold_tolerance=-0.1)
    with pytest.raises(TypeError, match="stop_guard must be true or false"):
        SupervisionConfig(stop_guard="no")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="hyperparameter approach_brake.*1.5"):
        SupervisionConfig.from_hyperparams({"approach_brake": 1.5})


def test_module_example_runs() -> None:
    import doctest

    import limetime_env.supervision as module

    assert doctest.testmod(module).failed == 0
