"""Minari export of expert demonstrations (optional extra; skipped without minari)."""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.demonstrations import MINARI_INFO_KEYS, export_minari, minari_available


def test_export_without_minari_says_how_to_install(monkeypatch, rule_labeller) -> None:
    import agents.demonstrations as demos

    monkeypatch.setattr(demos, "minari_available", lambda: False)
    with pytest.raises(ModuleNotFoundError, match=r"limetime\[datasets\]"):
        demos.export_minari(rule_labeller, "limetime/x/y-v0", 1)


@pytest.mark.skipif(not minari_available(), reason="minari not installed (extra [datasets])")
def test_minari_dataset_round_trip(tmp_path: Path, monkeypatch, rule_labeller) -> None:
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    path = export_minari(rule_labeller, "limetime/thesis-1/rule-v0", 2, efficiency_map=None)
    assert Path(path).is_relative_to(tmp_path)
    dataset = minari.load_dataset("limetime/thesis-1/rule-v0")
    assert dataset.total_episodes == 2
    episode = next(dataset.iterate_episodes())
    assert episode.actions.shape == (20, 1) and episode.observations.shape == (21, 22)
    assert sorted(episode.infos) == sorted(MINARI_INFO_KEYS)
    assert episode.infos["v"][0] == 0.0 and episode.infos["interval"][-1] == 20
    env = dataset.recover_environment()
    assert env.spec.id == "LiMETIME-v0"


def test_plan_once_expert_re_solves_when_its_plan_runs_out() -> None:
    """The expert's fallback (no plan from a state) is one force long: the next interval
    must re-solve instead of indexing past it."""
    import numpy as np

    from agents.drivers import PlanOnceExpert
    from limetime_env import Vehicle

    class Stub:
        calls: list[int] = []

        def tail_forces(self, info):
            self.calls.append(int(info["interval"]))
            return np.array([1000.0 * (len(self.calls))])

    expert = PlanOnceExpert(Vehicle.preset("thesis"), None)
    expert._expert = Stub()
    for k in (3, 4, 5):
        action = expert.act(np.zeros(22), {"interval": k, "v": 10.0})
        assert np.isfinite(action).all()
    assert expert._expert.calls == [3, 4, 5]
