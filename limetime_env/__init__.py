"""LiMETIME physics and environment: vehicles, routes, efficiency maps, the exact segment
simulator and the Gymnasium environment ``LiMETIME-v0``."""

from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.route import Route, Segment, TimingPoint, resolve_route
from limetime_env.vehicle import Vehicle

__all__ = ["EfficiencyMap", "Route", "Segment", "TimingPoint", "Vehicle", "resolve_route"]
__version__ = "0.1.0"
