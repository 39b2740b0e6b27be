"""The exact train state as the environment reports it in ``info`` (the one place that reads
the environment's info keys for driving decisions)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class DriveState:
    """Where the train is, at a node between control intervals.

    Attributes:
        interval: Index of the control interval about to be driven (0 … N−1; N at the end).
        E: Kinetic energy per unit mass [J/kg].
        v: Speed [m/s].
        t: Time since departure [s].
        u_prev: Force applied over the previous interval [N].
    """

    interval: int
    E: float
    v: float
    t: float
    u_prev: float


def drive_state(info: dict[str, Any]) -> DriveState:
    """The :class:`DriveState` in an environment ``info`` dict (after reset or a step)."""
    return DriveState(
        interval=int(info["interval"]),
        E=float(info["E"]),
        v=float(info["v"]),
        t=float(info["t"]),
        u_prev=float(info["u"]),
    )
