"""Shared fixtures of the agents' tests: tiny networks, fast routes, a fast labeller."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from agents.baselines import tune_rule_based
from agents.drivers import PerRouteDriver
from agents.envs import EnvConfig
from limetime_env.vehicle import Vehicle

torch.set_num_threads(1)

TINY: dict[str, dict[str, Any]] = {
    "ppo": {"n_envs": 2, "n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "a2c": {"n_envs": 2, "n_steps": 8},
    "sac": {"learning_starts": 16, "batch_size": 16},
    "td3": {"learning_starts": 16, "batch_size": 16},
    "ddpg": {"learning_starts": 16, "batch_size": 16},
    "tqc": {"learning_starts": 16, "batch_size": 16, "policy_kwargs.n_quantiles": 5},
}
"""Per-algorithm overrides that make a 64-step run take well under a second."""


@pytest.fixture(scope="session")
def tiny():
    """``tiny(algo)``: tiny networks and short rollouts for ``algo``."""

    def hyperparams(algo: str) -> dict[str, Any]:
        return {"policy_kwargs.net_arch": [8], **TINY[algo]}

    return hyperparams


@pytest.fixture(scope="session")
def config() -> EnvConfig:
    """Thesis route 1 with the Table 9 map (the results' setting)."""
    return EnvConfig("thesis-1", "thesis", "thesis-table9")


@pytest.fixture(scope="session")
def rule_labeller() -> PerRouteDriver:
    """A fast, deterministic labeller (the rule-based driver, coarsely tuned)."""
    vehicle = Vehicle.preset("thesis")
    return PerRouteDriver(
        lambda route: tune_rule_based(route, vehicle, None, n_speeds=4, bisection_steps=12),
        name="baseline:rule",
    )
