"""Battery energy of a control interval (SPEC §4).

Torque and motor speed: ``TRQ = u · r_w / i_g`` and ``RPM = 60 i_g v / (2π r_w)``. In traction
(``u > 0``) the battery supplies ``∫ u / η(TRQ, RPM(s)) ds``; braking (``u < 0``) returns
``∫ u_e · η_regen(TRQ_e, RPM(s)) ds`` where ``u_e`` is the electric (regenerative) part of the
braking force — the rest is friction and recovers nothing. Without a map the vehicle's constant
``traction_efficiency`` and ``regen_efficiency`` apply (1 and 1 for the thesis vehicle: the
literature energy ``Σ u Δs``).

A map is piecewise constant, so the integral is exact when the interval is split where the RPM
crosses a column edge (and, for a varying force, where the torque crosses a row edge).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from limetime_env.dynamics import map_cells_linear
from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.vehicle import Vehicle


@dataclass(frozen=True)
class EnergyModel:
    """Precomputed constants to count battery energy for one vehicle and (optional) map."""

    vehicle: Vehicle
    efficiency_map: EfficiencyMap | None = None
    if TYPE_CHECKING:
        # Set by __post_init__ (the map constants only with a map); not dataclass fields at run
        # time, so equality, hashing, repr and asdict see only vehicle and efficiency_map.
        torque_per_force: float = field(init=False)
        rpm_per_speed: float = field(init=False)
        rpm_inner: tuple[float, ...] = field(init=False)
        torque_inner: tuple[float, ...] = field(init=False)
        speed_edges_E: tuple[float, ...] = field(init=False)
        table: tuple[tuple[float, ...], ...] = field(init=False)
        has_regen_rows: bool = field(init=False)
        map_regen_efficiency: float = field(init=False)

    def __post_init__(self) -> None:
        v = self.vehicle
        m = self.efficiency_map
        set_ = object.__setattr__
        set_(self, "torque_per_force", v.torque_per_force)
        set_(self, "rpm_per_speed", v.rpm_per_speed)
        if m is not None:
            inner_rpm = m.rpm_edges[1:-1]
            set_(self, "rpm_inner", tuple(inner_rpm))
            set_(self, "torque_inner", tuple(m.torque_edges[1:-1]))
            set_(
                self,
                "speed_edges_E",
                tuple(0.5 * (r / v.rpm_per_speed) ** 2 for r in inner_rpm),
            )
            set_(self, "table", m.efficiency)
            set_(self, "has_regen_rows", m.has_regen_rows)
            set_(self, "map_regen_efficiency", m.regen_efficiency)

    # ------------------------------------------------------------------ cell lookup
    def row(self, torque: float) -> int:
        """Torque row (clamped), cells half-open ``[lo, hi)``."""
        return bisect.bisect_right(self.torque_inner, torque)

    def column(self, rpm: float) -> int:
        """RPM column (clamped), cells half-open ``[lo, hi)``."""
        return bisect.bisect_right(self.rpm_inner, rpm)

    def start_column(self, E0: float, E1: float) -> int:
        """Column the trajectory occupies just after its start (the lower one when
        decelerating from exactly an edge).

        Decided in kinetic-energy space, where :func:`map_cells_linear` finds the crossings, so
        that a start a rounding error away from an edge is never counted on both sides.
        """
        edges = self.speed_edges_E
        if E1 < E0:
            return bisect.bisect_left(edges, E0)
        return bisect.bisect_right(edges, E0)

    def cell_efficiency(self, row: int, col: int, braking: bool) -> float:
        """Efficiency of a cell; braking on a map without regeneration rows uses the map's
        scalar ``regen_efficiency``."""
        if braking and not self.has_regen_rows:
            return self.map_regen_efficiency
        return self.table[row][col]

    # ------------------------------------------------------------------ constant force
    def constant_force(
        self,
        u: float,
        E0: float,
        E1: float,
        b: float,
        eta: float,
        distance: float,
    ) -> tuple[float, float, tuple[tuple[int, int, float], ...]]:
        """Wheel energy, battery energy and cells for a constant force on the linear ODE.

        Braking beyond the electric force limit is friction (no power limit on this path).
        """
        wheel = u * distance
        if u == 0.0 or distance == 0.0:
            return wheel, 0.0, ()
        v = self.vehicle
        braking = u < 0.0
        electric = max(u, -v.max_regen_force) if braking else u
        if self.efficiency_map is None:
            if braking:
                return wheel, electric * distance * v.regen_efficiency, ()
            return wheel, wheel / v.traction_efficiency, ()
        row = self.row(electric * self.torque_per_force)
        col0 = self.start_column(E0, E1)
        pieces = map_cells_linear(E0, E1, b, eta, distance, self.speed_edges_E, col0)
        battery = 0.0
        cells = []
        for col, metres in pieces:
            eff = self.cell_efficiency(row, col, braking)
            battery += electric * metres * eff if braking else electric * metres / eff
            cells.append((row, col, metres))
        return wheel, battery, tuple(cells)
