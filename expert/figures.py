"""The thesis's six-panel figure of a plan (Appendix A, Figures 8–13), with the exact replay.

(a) speed: model ``√(2E)``, PWA speed and exact speed over distance; (b) time: model (PWA) and
exact time over distance, with the deadline; (c) RPM: the model's per-interval RPM (from the PWA
speed) and the exact motor speed at the nodes; (d) torque per segment; (e) cumulative energy
without efficiency (wheel) and with efficiency (model and exact battery), plus the wheel energy
of the literature plan where given; (f) efficiency per segment: the model's cell and the exact
effective efficiency. Where an exact-time plan is given (``exact=``, ``formulation="exact"``) its
exact speed, time and battery energy are overlaid in green in (a), (b) and (e). A plan whose
exact replay stalls is titled ``failed (stalled at … m)``. The PNG is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from expert.validate import Validation  # noqa: E402
from limetime_env.cliutil import atomic_path  # noqa: E402
from limetime_env.constants import MJ  # noqa: E402


def headline(check: Validation) -> str:
    """The verdict in a few words for titles and legends: ``ARRIVES 61.3 s LATE``, ``arrives
    on time``, or ``failed (stalled at 1757.9 m)``."""
    return check.failure or check.verdict().split(" (")[0]


def six_panel(
    check: Validation,
    path: str | Path,
    literature: Validation | None = None,
    exact: Validation | None = None,
) -> Path:
    """Draw the six panels of ``check.plan`` (and its exact replay) into a PNG at ``path``;
    ``literature`` adds its wheel energy to (e), ``exact`` an exact-time plan to (a), (b), (e)."""
    xs = None if exact is None else exact.plan.positions / 1000.0
    x_label = "" if exact is None else f"exact-time plan ({headline(exact)})"
    plan, traj = check.plan, check.trajectory
    s = plan.positions / 1000.0
    seg = np.arange(plan.n)
    fig, ax = plt.subplots(3, 2, figsize=(11, 10), constrained_layout=True)
    fig.suptitle(
        f"{plan.route_name}: {plan.formulation} plan (map {plan.map_name or 'none'}) — "
        f"{headline(check)}"
    )
    a = ax[0, 0]
    a.plot(s, check.exact_speed, "k-o", ms=3, label="exact (simulator)")
    a.plot(s, plan.model_speed, "b--", label="model √(2E)")
    a.plot(s, plan.pwa_speed, "r-s", ms=3, label="PWA (Table 8)")
    if exact is not None:
        a.plot(xs, exact.exact_speed, "g-", lw=1.5, label=x_label)
    a.set(title="(a) speed", xlabel="distance [km]", ylabel="speed [m/s]")
    a.legend(fontsize=8)
    a = ax[0, 1]
    a.plot(s, plan.time, "r-", label="model (PWA time)")
    a.plot(s, check.exact_time, "k-", label="exact")
    if exact is not None:
        a.plot(xs, exact.exact_time, "g-", lw=1.5, label=x_label)
    a.axhline(plan.trip_time, color="gray", ls=":", label=f"T_max = {plan.trip_time:g} s")
    a.set(title="(b) time", xlabel="distance [km]", ylabel="time [s]")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.stairs(plan.rpm, s, color="r", label="model (mean PWA speed)")
    a.plot(s, check.exact_speed * plan.vehicle.rpm_per_speed, "k-o", ms=3, label="exact")
    if plan.efficiency_map is not None:
        for edge in plan.efficiency_map.rpm_edges[1:-1]:
            a.axhline(edge, color="gray", lw=0.5, ls=":")
    a.set(title="(c) motor speed", xlabel="distance [km]", ylabel="RPM")
    a.legend(fontsize=8)
    a = ax[1, 1]
    a.bar(seg + 1, plan.torque / 1000.0, color="tab:blue")
    if plan.efficiency_map is not None:
        for edge in plan.efficiency_map.torque_edges[1:-1]:
            a.axhline(edge / 1000.0, color="gray", lw=0.5, ls=":")
    a.set(title="(d) torque", xlabel="segment", ylabel="torque [kN·m]")
    a = ax[2, 0]
    a.plot(s, np.r_[0, np.cumsum(plan.wheel_energy)] / MJ, "b-", label="without efficiency")
    a.plot(s, np.r_[0, np.cumsum(plan.battery_energy)] / MJ, "r-", label="with efficiency (model)")
    a.plot(s, np.r_[0, np.cumsum(traj.battery_energy)] / MJ, "k--", label="with efficiency (exact)")
    if literature is not None:
        lit = literature.plan
        a.plot(s, np.r_[0, np.cumsum(lit.wheel_energy)] / MJ, "c:", label="literature plan")
    if exact is not None:
        e_x = np.r_[0, np.cumsum(exact.trajectory.battery_energy)] / MJ
        a.plot(xs, e_x, "g-", lw=1.5, label="exact-time plan (exact battery)")
    a.set(title="(e) energy", xlabel="distance [km]", ylabel="energy [MJ]")
    a.legend(fontsize=8)
    a = ax[2, 1]
    a.bar(seg + 1, 100 * plan.efficiency, color="tab:green", label="model cell")
    a.plot(seg + 1, 100 * traj.efficiency, "k_", ms=12, mew=2, label="exact")
    a.set(title="(f) efficiency", xlabel="segment", ylabel="efficiency [%]", ylim=(60, 100))
    a.legend(fontsize=8)
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path
