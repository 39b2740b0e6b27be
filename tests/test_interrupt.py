"""Ctrl-C on a real ``limetime`` process: exit 130, one line, no traceback.

The slow training case (``model.zip`` and ``summary.json`` kept) is in
``tests/agents/test_cli_reliability.py``; this one runs in the default test run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def _start(argv: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.Popen(
        [sys.executable, "-m", "limetime_env.cli", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a shell that starts jobs in the background may pass SIGINT on as ignored
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def test_sigint_exits_130_with_one_line() -> None:
    """While simulating 166 667 intervals (several seconds of work)."""
    proc = _start(["simulate", "--max-interval", "0.06"])
    time.sleep(2.5)
    assert proc.poll() is None, "finished before the signal: make the work longer"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip()]
    assert lines[-1] == "limetime simulate: interrupted"
