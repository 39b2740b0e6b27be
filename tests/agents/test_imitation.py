"""Behaviour cloning and DAgger, with the rule-based driver as a fast stand-in labeller."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.demonstrations import Demonstrations, collect_demonstrations, random_start
from agents.drivers import load_driver
from agents.envs import EnvConfig
from agents.evaluate import STATUSES, evaluate_policy
from agents.imitation import (
    BCConfig,
    DaggerConfig,
    action_error,
    behaviour_cloning,
    dagger,
    fit_ensemble,
    new_model,
    save_clone,
)

CONFIG = EnvConfig("thesis-1", "thesis", None)


def _starts(rng, route):
    return random_start(rng, route, None)


@pytest.fixture(scope="module")
def demos(rule_labeller) -> Demonstrations:
    plain = collect_demonstrations(rule_labeller, CONFIG, 2, seed=0)
    varied = collect_demonstrations(rule_labeller, CONFIG, 4, seed=1, start_options=_starts)
    return plain + varied


def test_demonstrations_cover_route_start_and_random_starts(demos: Demonstrations) -> None:
    assert demos.n_episodes >= 4
    assert demos.observations.shape == (len(demos), 22) and demos.actions.shape == (len(demos), 1)
    assert np.all(np.abs(demos.actions) <= 1.0)
    starts = demos.observations[np.r_[0, np.flatnonzero(np.diff(demos.episode)) + 1]]
    assert np.any(starts[:, 4] > 0.0)  # some episodes start mid-route (distance done > 0)


@pytest.mark.parametrize(("algo", "loss"), [("ppo", "mse"), ("ppo", "nll"), ("sac", "mse")])
def test_behaviour_cloning_lowers_the_action_error(demos, tiny, algo: str, loss: str) -> None:
    model = new_model(algo, CONFIG, {"policy_kwargs.net_arch": [32, 32]}, seed=0)
    before = action_error(model, demos)
    losses = behaviour_cloning(model, demos, BCConfig(epochs=150, batch_size=32, loss=loss))
    after = action_error(model, demos)
    assert losses[-1] < losses[0]
    assert after < 0.5 * before


def test_dagger_aggregates_labels_at_the_learners_states(demos, rule_labeller) -> None:
    model = new_model("ppo", CONFIG, {"policy_kwargs.net_arch": [16]}, seed=0)
    cfg = DaggerConfig(iterations=2, episodes_per_iteration=2, bc=BCConfig(epochs=5))
    grown, history = dagger(model, rule_labeller, CONFIG, demos, cfg, _starts, log=lambda _: None)
    assert len(grown) > len(demos) and [h["round"] for h in history] == [0, 1, 2]
    assert history[-1]["pairs"] == len(grown)


def test_clone_is_a_run_folder(demos, tmp_path: Path) -> None:
    model = new_model("ppo", CONFIG, {"policy_kwargs.net_arch": [16]}, seed=0)
    behaviour_cloning(model, demos, BCConfig(epochs=5))
    run = save_clone(model, tmp_path / "bc", "ppo", CONFIG, "bc", {"pairs": len(demos)})
    driver = load_driver(str(run), CONFIG)
    result = evaluate_policy(driver, CONFIG.make(), 1).episodes[0]
    assert result.status in STATUSES and np.isfinite(result.energy_used_MJ)  # driven, measured
    demos.save(tmp_path / "d.npz")
    again = Demonstrations.load(tmp_path / "d.npz")
    assert np.array_equal(again.actions, demos.actions)


def test_cloning_nothing_is_an_error() -> None:
    model = new_model("ppo", CONFIG, {"policy_kwargs.net_arch": [4]}, seed=0)
    with pytest.raises(ValueError, match="at least one demonstration"):
        behaviour_cloning(model, Demonstrations.empty(22))


def test_applied_mse_charges_only_outputs_short_of_a_bound() -> None:
    import torch

    from agents.imitation import applied_mse

    target = torch.tensor([1.0, 1.0, -1.0, -1.0, 0.5, 0.5])
    pred = torch.tensor([1.3, 0.9, -1.4, -0.8, 0.7, 1.5])
    expected = (0.0 + 0.01 + 0.0 + 0.04 + 0.04 + 1.0) / 6  # beyond a bound target: free
    assert float(applied_mse(pred, target)) == pytest.approx(expected)
    pred.requires_grad_(True)
    applied_mse(pred, target).backward()
    assert pred.grad is not None
    assert pred.grad[0] == 0.0 and pred.grad[2] == 0.0  # met bounds pull nothing
    assert pred.grad[1] < 0.0 and pred.grad[3] > 0.0 and pred.grad[5] > 0.0


def test_ensemble_averages_fresh_members_fit_on_a_clones_demonstrations(
    demos, tmp_path: Path
) -> None:
    from agents.drivers import EnsembleModel

    hp = {"policy_kwargs.net_arch": [16]}
    model = new_model("ppo", CONFIG, hp, seed=0)
    source = save_clone(model, tmp_path / "bc", "ppo", CONFIG, "bc", {}, hyperparams=hp)
    demos.save(source / "demonstrations.npz")
    run = fit_ensemble(source, tmp_path / "ens", members=3, epochs=20, log=lambda _: None)
    assert sorted(p.name for p in (run / "members").iterdir()) == ["1.zip", "2.zip"]
    driver = load_driver(str(run), CONFIG)
    assert isinstance(driver.model, EnsembleModel) and len(driver.model.members) == 3
    # Its action is the members' mean, and the members differ (fresh seeds).
    obs = demos.observations[:5]
    each = [m.predict(obs, deterministic=True)[0] for m in driver.model.members]
    assert not np.allclose(each[0], each[1])
    assert np.allclose(driver.model.predict(obs)[0], np.mean(each, axis=0), atol=1e-6)
    # Fitting learnt: every member is closer to the labels than an untrained network.
    info = json.loads((run / "imitation.json").read_text())
    assert info["members"] == 3 and max(info["action_rmse"]) < action_error(model, demos)
    result = evaluate_policy(driver, CONFIG.make(), 1).episodes[0]
    assert result.status in STATUSES and np.isfinite(result.energy_used_MJ)  # driven, measured


def test_ensemble_refuses_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least 2 members, got members=1"):
        fit_ensemble(tmp_path, tmp_path / "e", members=1)
    with pytest.raises(ValueError, match="not a clone run folder"):
        fit_ensemble(tmp_path, tmp_path / "e")


def test_finished_clone_needs_the_same_arguments(tmp_path: Path) -> None:
    from dataclasses import asdict, replace

    from agents.pipeline import ImitationArgs
    from agents.results import finished_clone

    args = ImitationArgs(out=str(tmp_path), route="random", episodes=3)
    assert not finished_clone(tmp_path, args)  # empty folder
    for name in ("model.zip", "demonstrations.npz", "args.json"):
        (tmp_path / name).write_text("x")
    (tmp_path / "imitation.json").write_text(json.dumps({"args": asdict(args)}))
    assert finished_clone(tmp_path, args)
    assert not finished_clone(tmp_path, replace(args, episodes=4))
    assert not finished_clone(tmp_path, replace(args, hyperparams={"approach_brake": 0.5}))
