"""``limetime reproduce`` (one route) and the calibration of the reconstructed routes."""

from __future__ import annotations

import pytest

from expert.calibrate import calibrate_amplitude
from limetime_env import Route
from limetime_env.cli import main


def test_reproduce_route1(tmp_path, capsys) -> None:
    assert main(["reproduce", "--out", str(tmp_path), "--routes", "1", "--skip-literal"]) == 0
    text = (tmp_path / "report.md").read_text()
    for needle in (
        "Table 11",
        "Table 12",
        "Table 13",
        "266.79",
        "RECONSTRUCTED and CALIBRATED",
        "ARRIVES 135.6 s LATE",
        "route-1.png",
    ):
        assert needle in text, needle
    assert (tmp_path / "route-1.png").stat().st_size > 10_000


def test_calibration_reproduces_the_shipped_amplitude() -> None:
    cal = calibrate_amplitude(2)
    assert abs(cal.error_MJ) <= 0.005
    shipped = Route.preset("thesis-2").metadata["amplitude_permil"]
    assert cal.amplitude_permil == pytest.approx(shipped, abs=1e-4)


def test_calibration_refuses_route_1() -> None:
    with pytest.raises(ValueError, match="routes 2..6"):
        calibrate_amplitude(1)
