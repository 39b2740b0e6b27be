"""Comparison table and speed-profile figure of several evaluated drivers.

A failed trip never shows numbers it does not have: its cells read ``n/a`` and its verdict
says what happened (``failed (stalled at 1757.9 m)``); the verdict column names the on-time
tolerance it applies (:data:`agents.evaluate.ON_TIME_TOL_S`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.envs import EnvConfig
from agents.evaluate import ON_TIME_TOL_S, episode_verdict
from limetime_env.cliutil import atomic_path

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

_TRIP_KEYS = ("energy_MJ", "comfort_MJ", "objective_MJ", "arrival_s", "lateness_s", "gap_pct")
"""Columns that exist only for completed trips."""


def comparison_table(summaries: list[dict[str, Any]]) -> str:
    """A fixed-width text table, one row per summary (see :mod:`agents.evaluate` keys), with
    a last column holding each row's verdict and, in its title, the on-time tolerance.

    Summaries written before they carried ``verdict``/``n_completed`` (older results JSON)
    are shown as well: a row whose every trip failed then reads ``n/a`` for its trip numbers.
    """
    tolerances = {s.get("on_time_tolerance_s", ON_TIME_TOL_S) for s in summaries} or {ON_TIME_TOL_S}
    mixed = len(tolerances) > 1
    tol = "see each row" if mixed else f"T + {min(tolerances):g} s"
    titles = [title for _, title, _ in _COLUMNS] + [f"verdict (on time: arrival ≤ {tol})"]
    rows = [titles]
    for s in summaries:
        all_failed = _completed(s) == 0
        row = []
        for key, _, fmt in _COLUMNS:
            value = s.get(key)
            missing = value is None or (isinstance(value, float) and math.isnan(value))
            if missing or (all_failed and key in _TRIP_KEYS):
                row.append("n/a")
            else:
                row.append(fmt.format(value))
        row.append(_verdict(s, mixed))
        rows.append(row)
    widths = [max(len(r[c]) for r in rows) for c in range(len(titles))]
    lines = []
    last = len(titles) - 1
    for k, row in enumerate(rows):
        cells = []
        for c, (cell, w) in enumerate(zip(row, widths, strict=True)):
            if c == last:
                cells.append(cell)  # no trailing blanks
            else:
                cells.append(cell.rjust(w) if c > 1 else cell.ljust(w))
        lines.append("  ".join(cells))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _completed(summary: dict[str, Any]) -> int | None:
    """Completed trips of a summary (``None`` if unknown)."""
    if "n_completed" in summary:
        return int(summary["n_completed"])
    rate, episodes = summary.get("failure_rate"), summary.get("episodes")
    if rate is None or episodes is None:
        return None
    return round((1.0 - float(rate)) * int(episodes))


def _verdict(summary: dict[str, Any], with_tolerance: bool) -> str:
    """The row's verdict (for an older summary: what its rates and lateness say)."""
    text = summary.get("verdict")
    if text is None:
        n, done = summary.get("episodes") or 0, _completed(summary)
        rate, late = summary.get("on_time_rate") or 0.0, summary.get("lateness_s")
        tol = summary.get("on_time_tolerance_s", ON_TIME_TOL_S)
        if n == 1 and done == 0:
            text = "failed"
        elif n == 1 and rate < 1.0 and late is not None and late > tol:
            text = f"arrived {late:.1f} s late"
        elif n == 1:
            text = "on time" if rate >= 1.0 else "not on time"
        else:
            text = f"{round(rate * n)} of {n} on time"
            if done is not None and done < n:
                text += f", {n - done} failed"
    if with_tolerance:
        text += f" (on time: ≤ T + {summary.get('on_time_tolerance_s', ON_TIME_TOL_S):g} s)"
    return text


def trip_label(e: Any) -> str:
    """A figure legend's description of one trip: ``368.5 MJ``, ``368.5 MJ, arrived 2.1 s
    late`` or ``failed (stalled at 1757.9 m)``."""
    if e.objective_MJ is None:
        return episode_verdict(e)
    text = f"{e.objective_MJ:.1f} MJ"
    return text if e.on_time else f"{text}, {episode_verdict(e)}"


def speed_profile_figure(
    evaluations: list[Any],
    config: EnvConfig,
    route_name: str,
    references: Any,
    path: str | Path,
) -> Path:
    """PNG of speed against position on ``route_name``: each driver's first episode there,
    the exact expert's replayed plan and the speed limits; a legend entry gives the trip's
    objective, or its verdict when it failed (:func:`trip_label`). Written atomically; the
    caller decides whether ``path`` may be replaced."""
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
            label=f"exact expert ({trip_label(ref)})",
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
            label=f"{ev.model} ({trip_label(e)})",
        )
    ax.set_xlabel("position [km]")
    ax.set_ylabel("speed [km/h]")
    ax.set_title(f"Speed profiles on {route.name} (T = {route.trip_time:g} s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    out = Path(path)
    with atomic_path(out) as tmp:  # a reader never sees half a PNG
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return out
