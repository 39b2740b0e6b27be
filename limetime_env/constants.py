"""Physical constants shared by every package (one source of truth)."""

GRAVITY = 9.81
"""Gravitational acceleration [m/s²], the value the thesis uses (γ_i = −(a1 + 9.81 sin α)/ρ)."""

KMH = 1.0 / 3.6
"""One km/h in m/s."""

KWH = 3.6e6
"""One kWh in J."""

MJ = 1e6
"""One MJ in J."""

COMFORT_LAMBDA = 500.0
"""Comfort weight λ of SPEC §5 / thesis Table 6 [m]: comfort cost ``λ |u_i − u_{i−1}|`` [J]."""
