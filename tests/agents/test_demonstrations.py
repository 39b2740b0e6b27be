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
