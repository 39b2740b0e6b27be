"""Commands without progress bars of their own print a "still working" line while they run."""

from __future__ import annotations

import time

import pytest

from limetime_env.cliutil import heartbeat


def test_heartbeat_prints_while_the_block_runs(capsys: pytest.CaptureFixture[str]) -> None:
    with heartbeat("limetime solve", every=0.05):
        time.sleep(0.3)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) >= 2
    assert all(line.startswith("limetime solve: still working (") for line in lines)
    time.sleep(0.15)  # the thread has stopped: nothing more is printed
    assert capsys.readouterr().err == ""


def test_short_blocks_print_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    with heartbeat("limetime solve", every=5.0):
        pass
    assert capsys.readouterr().err == ""


def test_long_running_commands_opt_in() -> None:
    from limetime_env.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if hasattr(a, "choices") and a.choices)
    for name in ("solve", "evaluate", "imitate", "ensemble", "demos", "results"):
        assert commands.choices[name].get_default("heartbeat") is True, name
    for name in ("simulate", "train", "reproduce"):  # progress bars of their own
        assert not commands.choices[name].get_default("heartbeat"), name
