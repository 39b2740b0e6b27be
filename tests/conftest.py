"""Fixtures for the whole test suite."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _sb3_log_folder(tmp_path_factory: pytest.TempPathFactory):
    """SB3 configures a logger folder for every ``learn`` without a TensorBoard folder (a new
    ``SB3-<date>`` folder in the system's temporary directory each time); the tests' models,
    and the ``limetime`` processes the tests start, log into one session folder instead."""
    folder = tmp_path_factory.mktemp("sb3-logs")
    old = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(folder)
    yield
    if old is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = old
