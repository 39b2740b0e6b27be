"""Physical constants shared by every package (one source of truth)."""

GRAVITY = 9.81
"""Gravitational acceleration [m/s²], the value the thesis uses (γ_i = −(a1 + 9.81 sin α)/ρ)."""

KMH = 1.0 / 3.6
"""One km/h in m/s."""

KWH = 3.6e6
"""One kWh in J."""

MJ = 1e6
"""One MJ in J."""

PLAN_ARRIVAL_TOL_S = 0.05
"""An expert plan is on time when its exact (simulator) arrival is at most this many seconds
after the deadline: the exact formulation's cut loop stops there, and ``limetime solve``'s
verdict uses it for every formulation."""

COMFORT_LAMBDA = 500.0
"""Comfort weight λ of SPEC §5 / thesis Table 6 [m]: comfort cost ``λ |u_i − u_{i−1}|`` [J]."""
