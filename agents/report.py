"""Comparison table and speed-profile figure of several evaluated drivers."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.envs import EnvConfig

_COLUMNS = (
    ("model", "model", "{}"),
    ("route", "route", "{}"),
    ("energy_MJ", "energy MJ", "{:.2f}"),
    ("comfort_MJ", "comfort MJ", "{:.2f}"),
    ("objective_MJ", "objective MJ", "{:.2f}"),
    ("arrival_s", "arrival s", "{:.2f}"),
    ("deadline_s", "T s", "{:.1f}"),
    ("lateness_s", "late s", "{:.2f}"),
    ("interventions", "interv.", "{:.1f}"),
    ("on_time_rate", "on time", "{:.0%}"),
    ("gap_pct", "gap %", "{:+.2f}"),
)


def comparison_table(summaries: list[dict[str, Any]]) -> str:
    """A fixed-width text table, one row per summary (see :mod:`agents.evaluate` keys)."""
    rows = [[title for _, title, _ in _COLUMNS]]
    for s in summaries:
        row = []
        for key, _, fmt in _COLUMNS:
            value = s.get(key)
            if value is None or (isinstance(value, float) and math.isnan(value)):
                row.append("n/a")
            else:
                row.append(fmt.format(value))
        rows.append(row)
    widths = [max(len(r[c]) for r in rows) for c in range(len(_COLUMNS))]
    lines = []
    for k, row in enumerate(rows):
        lines.append(
            "  ".join(
                cell.rjust(w) if c > 1 else cell.ljust(w)
                for c, (cell, w) in enumerate(zip(row, widths, strict=True))
            )
        )
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def speed_profile_figure(
    evaluations: list[Any],
    config: EnvConfig,
    route_name: str,
    references: Any,
    path: str | Path,
) -> Path:
    """PNG of speed against position on ``route_name``: each driver's first episode there,
    the exact expert's replayed plan and the speed limits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    route = config.with_route(route_name).route_obj()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    limit_x = np.repeat(route.positions, 2)[1:-1] / 1000.0
    limit_v = np.repeat(np.minimum(route.speed_limits, config.vehicle_obj().max_speed), 2)
    ax.plot(limit_x, limit_v * 3.6, color="0.3", lw=1.5, ls="--", label="speed limit")
    ref = None if references is None else references.get(route)
    if ref is not None:
        ax.plot(
            np.asarray(ref.positions_m) / 1000.0,
            np.asarray(ref.speeds_mps) * 3.6,
            color="k",
            lw=2.5,
            alpha=0.6,
            label=f"exact expert ({ref.objective_MJ:.1f} MJ)",
        )
    for ev in evaluations:
        eps = [e for e in ev.episodes if e.route == route.name]
        if not eps:
            continue
        e = eps[0]
        ax.plot(
            np.asarray(e.positions_m) / 1000.0,
            np.asarray(e.speeds_mps) * 3.6,
            marker=".",
            lw=1.2,
            label=f"{ev.model} ({e.objective_MJ:.1f} MJ)",
        )
    ax.set_xlabel("position [km]")
    ax.set_ylabel("speed [km/h]")
    ax.set_title(f"Speed profiles on {route.name} (T = {route.trip_time:g} s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
