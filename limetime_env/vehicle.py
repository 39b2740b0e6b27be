"""Vehicle parameters: mass, resistance, force and power envelope, drive train.

Resistance follows the Davis form ``R(v) = r0 + r1 v + r2 v²`` [N]. The thesis writes the basic
resistance per unit mass as ``a1 + a2 E`` with ``E = v²/2`` (SPEC §3), which is the Davis case
``r0 = m a1``, ``r1 = 0``, ``r2 = m a2 / 2``; :meth:`Vehicle.from_thesis` converts.

Forces: traction is limited by ``max_traction_force`` and, where given, by the power envelope
``u ≤ P_traction / v``. Braking is electric (regenerative, limited by ``max_regen_force`` and
``P_regen / v``) plus friction (``max_friction_brake_force``, no energy recovered).

Objective convention: a vehicle also carries how its trips are scored (SPEC §5), read by the
environment and the expert alike — the comfort weight ``λ`` of ``energy + λ Σ|Δu|``
(:attr:`Vehicle.comfort_weight`) and the efficiency map used when none is given
(:attr:`Vehicle.default_map`). The thesis vehicle follows the thesis (λ = 500 m, the Table 9
map); every other vehicle defaults to energy only with its constant efficiencies (λ = 0, no
map), as the peers it is compared with do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from limetime_env import _validate as check
from limetime_env.constants import COMFORT_LAMBDA, KMH

THESIS_MAP = "thesis-table9"
"""The efficiency map of the thesis's case study (Table 9): the thesis vehicle's default map."""


@dataclass(frozen=True)
class Vehicle:
    """A train, in SI units.

    Attributes:
        name: Identifier, e.g. ``"thesis"``.
        mass: Static mass m [kg].
        rho: Rotating-mass factor ρ [-] (≥ 1); the inertial mass is ``m ρ``.
        r0: Constant resistance [N].
        r1: Linear resistance coefficient [N/(m/s)].
        r2: Quadratic resistance coefficient [N/(m/s)²].
        max_traction_force: Traction force limit u_max [N].
        max_regen_force: Electric (regenerative) braking force limit [N].
        max_friction_brake_force: Friction (pneumatic) braking force limit [N]; recovers nothing.
        max_speed: Maximum speed of the vehicle [m/s].
        max_traction_power: Traction power limit [W], or ``None`` for no power envelope.
        max_regen_power: Regenerative braking power limit [W], or ``None``.
        wheel_radius: Wheel radius r_w [m] (torque ``u r_w / i_g``).
        gear_ratio: Gear ratio i_g [-] (motor speed ``60 i_g v / (2π r_w)`` rpm).
        traction_efficiency: Constant battery-to-wheel efficiency used when no map is given.
        regen_efficiency: Constant wheel-to-battery efficiency of electric braking without a map.
        max_acceleration: Comfort limit on acceleration [m/s²], where known.
        max_deceleration: Comfort limit on deceleration [m/s²] (positive), where known.
        tunnel_resistance: ``((cross_section_m2, extra_r2), ...)``: extra quadratic resistance
            [N/(m/s)²] inside a tunnel of that cross section (TTOBench); empty if unknown.
        comfort_weight: Comfort weight λ [J/N = m] of the objective ``energy + λ Σ|Δu|`` (SPEC
            §5): the environment's comfort cost and the expert's default ``comfort``. 500 for
            the thesis vehicle (:meth:`from_thesis`), 0 (energy only) by default.
        default_map: Efficiency map (preset name or CSV path) used when none is given: the
            environment's ``efficiency_map="auto"`` and the expert's. ``"thesis-table9"`` for
            the thesis vehicle, ``None`` (constant efficiencies) by default.
        description: Free text: source of the data and assumptions made.
        length: Train length [m], where known (TTOBench ``length``): a speed limit holds
            until the tail has left its section (SPEC §9, :meth:`Route.for_train_length`).
    """

    name: str
    mass: float
    rho: float
    r0: float
    r1: float
    r2: float
    max_traction_force: float
    max_regen_force: float
    max_friction_brake_force: float
    max_speed: float
    max_traction_power: float | None = None
    max_regen_power: float | None = None
    wheel_radius: float = 0.45
    gear_ratio: float = 3.0
    traction_efficiency: float = 1.0
    regen_efficiency: float = 1.0
    max_acceleration: float | None = None
    max_deceleration: float | None = None
    tunnel_resistance: tuple[tuple[float, float], ...] = ()
    comfort_weight: float = 0.0
    default_map: str | None = None
    description: str = field(default="", compare=False)
    length: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        check.text("Vehicle.name", self.name)
        set_(self, "mass", check.positive("Vehicle.mass", self.mass))
        set_(self, "rho", check.in_range("Vehicle.rho", self.rho, 1.0, 3.0))
        for name in ("r0", "r1", "r2"):
            set_(self, name, check.nonnegative(f"Vehicle.{name}", getattr(self, name)))
        set_(
            self,
            "max_traction_force",
            check.positive("Vehicle.max_traction_force", self.max_traction_force),
        )
        for name in ("max_regen_force", "max_friction_brake_force"):
            set_(self, name, check.nonnegative(f"Vehicle.{name}", getattr(self, name)))
        if self.max_regen_force + self.max_friction_brake_force <= 0:
            raise ValueError(
                "Vehicle needs some braking: max_regen_force + max_friction_brake_force must be"
                f" > 0, got {self.max_regen_force!r} + {self.max_friction_brake_force!r}"
            )
        set_(self, "max_speed", check.positive("Vehicle.max_speed", self.max_speed))
        for name in ("max_traction_power", "max_regen_power"):
            set_(self, name, check.optional_positive(f"Vehicle.{name}", getattr(self, name)))
        set_(self, "wheel_radius", check.positive("Vehicle.wheel_radius", self.wheel_radius))
        set_(self, "gear_ratio", check.positive("Vehicle.gear_ratio", self.gear_ratio))
        set_(
            self,
            "traction_efficiency",
            check.efficiency("Vehicle.traction_efficiency", self.traction_efficiency),
        )
        set_(
            self,
            "regen_efficiency",
            check.in_range("Vehicle.regen_efficiency", self.regen_efficiency, 0.0, 1.0),
        )
        for name in ("max_acceleration", "max_deceleration"):
            set_(self, name, check.optional_positive(f"Vehicle.{name}", getattr(self, name)))
        table = []
        if not hasattr(self.tunnel_resistance, "__iter__"):
            raise TypeError(
                "Vehicle.tunnel_resistance must be a sequence of (cross_section_m2, extra_r2), "
                f"got {self.tunnel_resistance!r}"
            )
        for k, pair in enumerate(self.tunnel_resistance):
            if not isinstance(pair, tuple | list) or len(pair) != 2:
                raise ValueError(
                    f"Vehicle.tunnel_resistance[{k}] must be (cross_section_m2, extra_r2),"
                    f" got {pair!r}"
                )
            area = check.positive(f"Vehicle.tunnel_resistance[{k}].cross_section", pair[0])
            coef = check.nonnegative(f"Vehicle.tunnel_resistance[{k}].coefficient", pair[1])
            table.append((area, coef))
        set_(self, "tunnel_resistance", tuple(sorted(table)))
        set_(
            self, "comfort_weight", check.nonnegative("Vehicle.comfort_weight", self.comfort_weight)
        )
        if self.default_map is not None:
            set_(self, "default_map", check.text("Vehicle.default_map", self.default_map))
        set_(self, "length", check.optional_positive("Vehicle.length", self.length))

    # ------------------------------------------------------------------ derived quantities
    @property
    def inertial_mass(self) -> float:
        """``m ρ`` [kg]."""
        return self.mass * self.rho

    @property
    def max_brake_force(self) -> float:
        """Total braking force limit (electric + friction) [N], positive."""
        return self.max_regen_force + self.max_friction_brake_force

    @property
    def u_max(self) -> float:
        """Largest force [N] (traction)."""
        return self.max_traction_force

    @property
    def u_min(self) -> float:
        """Smallest force [N] (full braking), negative."""
        return -self.max_brake_force

    @property
    def has_power_limit(self) -> bool:
        """Whether the force envelope depends on speed."""
        return self.max_traction_power is not None or self.max_regen_power is not None

    @property
    def torque_per_force(self) -> float:
        """Motor torque per wheel force, ``r_w / i_g`` [N·m/N] (SPEC §4)."""
        return self.wheel_radius / self.gear_ratio

    @property
    def rpm_per_speed(self) -> float:
        """Motor speed per vehicle speed, ``60 i_g / (2π r_w)`` [rpm/(m/s)] (thesis eq. 8)."""
        return 60.0 * self.gear_ratio / (2.0 * math.pi * self.wheel_radius)

    @property
    def rpm_max(self) -> float:
        """Motor speed at the vehicle's maximum speed [rpm]."""
        return self.rpm_per_speed * self.max_speed

    def resistance(self, v: float | np.ndarray) -> float | np.ndarray:
        """Davis resistance ``r0 + r1 v + r2 v²`` [N] on level, straight, open track."""
        return self.r0 + self.r1 * v + self.r2 * v * v

    def tunnel_r2(self, cross_section: float | None) -> float:
        """Extra quadratic resistance [N/(m/s)²] in a tunnel of the given cross section.

        With a TTOBench tunnel table the coefficient is interpolated linearly in the cross
        section (held constant outside the table). Without one, the open-air aerodynamic term
        is scaled by the tunnel factor :data:`TUNNEL_FACTOR` (extra = (T_f − 1)·r2).
        """
        if cross_section is None:
            return 0.0
        if self.tunnel_resistance:
            areas = [a for a, _ in self.tunnel_resistance]
            coefs = [c for _, c in self.tunnel_resistance]
            return float(np.interp(cross_section, areas, coefs))
        return (TUNNEL_FACTOR - 1.0) * self.r2

    def traction_force_limit(self, v: float | np.ndarray) -> float | np.ndarray:
        """Available traction force at speed ``v`` [N]: ``min(u_max, P/v)``."""
        if self.max_traction_power is None:
            return np.zeros_like(np.asarray(v, dtype=float)) + self.max_traction_force
        with np.errstate(divide="ignore"):
            return np.minimum(self.max_traction_force, self.max_traction_power / np.asarray(v))

    def regen_force_limit(self, v: float | np.ndarray) -> float | np.ndarray:
        """Available electric braking force at speed ``v`` [N], positive."""
        if self.max_regen_power is None:
            return np.zeros_like(np.asarray(v, dtype=float)) + self.max_regen_force
        with np.errstate(divide="ignore"):
            return np.minimum(self.max_regen_force, self.max_regen_power / np.asarray(v))

    def brake_force_limit(self, v: float | np.ndarray) -> float | np.ndarray:
        """Available total braking force at speed ``v`` [N], positive."""
        return self.regen_force_limit(v) + self.max_friction_brake_force

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_thesis(
        cls,
        *,
        mass: float,
        rho: float,
        a1: float,
        a2: float,
        u_max: float,
        u_min: float,
        v_max: float,
        name: str = "thesis",
        **kwargs: Any,
    ) -> Vehicle:
        """Build from the thesis's notation (Table 6): resistance ``m (a1 + a2 E)``, E = v²/2.

        All braking is electric (regenerative), as in the thesis, and the objective follows
        the thesis unless ``kwargs`` say otherwise: ``comfort_weight`` λ = 500 m
        (:data:`~limetime_env.constants.COMFORT_LAMBDA`), ``default_map`` the Table 9 map.
        """
        mass = check.positive("mass", mass)
        kwargs.setdefault("comfort_weight", COMFORT_LAMBDA)
        kwargs.setdefault("default_map", THESIS_MAP)
        return cls(
            name=name,
            mass=mass,
            rho=rho,
            r0=mass * check.nonnegative("a1", a1),
            r1=0.0,
            r2=mass * check.nonnegative("a2", a2) / 2.0,
            max_traction_force=u_max,
            max_regen_force=-check.finite("u_min", u_min),
            max_friction_brake_force=0.0,
            max_speed=v_max,
            **kwargs,
        )

    @classmethod
    def preset(cls, name: str) -> Vehicle:
        """A shipped vehicle: ``thesis``, ``gpops-virm6``, or ``ttobench:<train id or path>``."""
        if not isinstance(name, str):
            raise TypeError(f"vehicle preset must be a name (str), got {type(name).__name__}")
        if name.startswith("ttobench:"):
            from limetime_env.ttobench import vehicle_from_ttobench

            return vehicle_from_ttobench(name.removeprefix("ttobench:"))
        check.choice("vehicle preset", name, list(_PRESETS) + ["ttobench:<id or path>"])
        return _PRESETS[name]()

    @classmethod
    def from_ttobench(cls, train: Any) -> Vehicle:
        """Import a TTOBench train file (a path, a shipped id such as ``NL_Intercity_VIRM6``,
        or an already parsed dict). See :mod:`limetime_env.ttobench` for the unit rules."""
        from limetime_env.ttobench import vehicle_from_ttobench

        return vehicle_from_ttobench(train)

    def replace(self, **changes: Any) -> Vehicle:
        """A validated copy with some fields changed."""
        return replace(self, **changes)


TUNNEL_FACTOR = 1.5
"""Tunnel factor T_f applied to the aerodynamic term r2 when a train has no tunnel table.

Rochard & Schmid (2000, "A review of methods to measure and calculate train resistances",
Proc. IMechE F 214) give T_f between about 1.1 and 2 for single-track tunnels depending on the
blockage ratio; 1.5 is a middle value. Used only for tracks with tunnels and a train without
TTOBench ``tunnel resistance`` data.
"""


def _thesis() -> Vehicle:
    return Vehicle.from_thesis(
        mass=7e5,
        rho=1.06,
        a1=0.02,
        a2=4.417e-5,
        u_max=4e5,
        u_min=-3e5,
        v_max=50.0,
        wheel_radius=0.45,
        gear_ratio=3.0,
        description=(
            "Thesis Table 6 (after Wang et al. 2013): m = 7e5 kg, rho = 1.06, resistance "
            "m (0.02 + 4.417e-5 E) with E = v^2/2, V_max = 50 m/s, u in [-3e5, 4e5] N, all "
            "braking regenerative. Wheel radius 0.45 m and gear ratio 3.0 are SPEC §4 choices "
            "(the thesis gives neither). Efficiencies 1: the literature energy. Objective: "
            "energy + 500 sum|du| (Table 6), map Table 9 when none is given."
        ),
    )


def _gpops_virm6() -> Vehicle:
    return Vehicle(
        name="gpops-virm6",
        mass=391_000.0,
        rho=1.06,
        r0=5854.0,
        r1=74.16,
        r2=12.96,
        max_traction_force=213_900.0,
        max_regen_force=213_900.0,
        max_friction_brake_force=0.0,
        max_speed=160.0 * KMH,
        max_traction_power=3_129_277.0,
        max_regen_power=3_129_277.0,
        traction_efficiency=0.73,
        regen_efficiency=0.73,
        description=(
            "VIRM6-based train of ms-eetc's GPOPS-II reference run (SPEC §7): m = 391 t, "
            "rho = 1.06, traction and regen force 213.9 kN, power 3129.277 kW both ways, no "
            "pneumatic brake, Davis 5854 N + 74.16 N/(m/s) v + 12.96 N/(m/s)^2 v^2, "
            "v_max = 160 km/h, constant efficiency 0.73 both ways. Wheel radius and gear ratio "
            "are the package defaults (only used with an efficiency map)."
        ),
    )


_PRESETS = {"thesis": _thesis, "gpops-virm6": _gpops_virm6}


def preset_names() -> list[str]:
    """Names accepted by :meth:`Vehicle.preset` (besides ``ttobench:``)."""
    return sorted(_PRESETS)
