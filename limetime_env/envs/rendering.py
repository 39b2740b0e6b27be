"""Rendering of ``LiMETIME-v0``: a text line (``"ansi"``) and the speed profile (``"rgb_array"``).

Both read a :class:`RenderState` snapshot, so they need nothing from the environment class.
The image is drawn with matplotlib's Agg backend (no display); its figure is created on first
use and reused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

FIGURE_SIZE = (6.4, 3.6)
"""Figure size [inch]; at :data:`DPI` the image is 640 × 360 pixels."""

DPI = 100
"""Dots per inch of the image."""


@dataclass(frozen=True)
class RenderState:
    """What a frame shows.

    Attributes:
        route_name: Name of the route.
        positions: Node positions of the route [m], length N + 1.
        limits: Speed limit per interval [m/s] (``min(segment, v_max)``), length N.
        v_end: Speed at the final stop [m/s].
        trip_time: Deadline [s].
        history_s: Positions reached so far [m] (start, nodes, stall point).
        history_v: Speeds there [m/s].
        interval: Next interval to drive (N at the end).
        t: Time since departure [s].
        u: Force of the last interval [N].
        battery: Battery energy so far [J].
        status: ``"running"``, ``"arrived"``, ``"stalled"`` or ``"overrun"``.
    """

    route_name: str
    positions: tuple[float, ...]
    limits: tuple[float, ...]
    v_end: float
    trip_time: float
    history_s: tuple[float, ...]
    history_v: tuple[float, ...]
    interval: int
    t: float
    u: float
    battery: float
    status: str


def ansi(state: RenderState) -> str:
    """A two-line text summary of the current state."""
    n = len(state.limits)
    s = state.history_s[-1]
    v = state.history_v[-1]
    i = min(state.interval, n - 1)
    return (
        f"LiMETIME-v0 {state.route_name}: interval {state.interval}/{n} [{state.status}]  "
        f"s = {s:8.1f} / {state.positions[-1]:.1f} m\n"
        f"  v = {v:6.2f} m/s (limit {state.limits[i]:.2f})  t = {state.t:8.2f} / "
        f"{state.trip_time:.1f} s  u = {state.u / 1e3:8.1f} kN  battery = "
        f"{state.battery / 1e6:8.3f} MJ\n"
    )


class Renderer:
    """Draws :class:`RenderState` frames into an RGB array (matplotlib Agg)."""

    def __init__(self) -> None:
        self._fig: Any = None
        self._ax: Any = None

    def rgb_array(self, state: RenderState) -> np.ndarray:
        """The speed profile so far against the limits, ``(360, 640, 3)`` uint8."""
        if self._fig is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=FIGURE_SIZE, dpi=DPI)
            FigureCanvasAgg(self._fig)
            self._ax = self._fig.add_subplot(1, 1, 1)
        ax = self._ax
        ax.clear()
        pos_km = np.asarray(state.positions) / 1000.0
        limits = np.asarray(state.limits) * 3.6
        ax.step(
            pos_km,
            np.r_[limits, limits[-1]],
            where="post",
            color="tab:red",
            lw=1.2,
            label="speed limit",
        )
        ax.plot(
            np.asarray(state.history_s) / 1000.0,
            np.asarray(state.history_v) * 3.6,
            color="tab:blue",
            marker=".",
            lw=1.5,
            label="speed",
        )
        ax.plot([pos_km[-1]], [state.v_end * 3.6], marker="s", color="k", label="stop")
        ax.set_xlim(0.0, pos_km[-1])
        ax.set_ylim(0.0, max(float(limits.max()), max(state.history_v) * 3.6) * 1.1)
        ax.set_xlabel("position [km]")
        ax.set_ylabel("speed [km/h]")
        ax.set_title(
            f"{state.route_name}  t = {state.t:.1f} / {state.trip_time:.0f} s  "
            f"battery {state.battery / 1e6:.1f} MJ  [{state.status}]",
            fontsize=9,
        )
        ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
        self._fig.tight_layout()
        self._fig.canvas.draw()
        return np.asarray(self._fig.canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        """Drop the figure."""
        self._fig = None
        self._ax = None
