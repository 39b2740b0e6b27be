"""LiMETIME physics and environment: vehicles, routes, efficiency maps, the exact segment
simulator and the Gymnasium environment ``LiMETIME-v0``.

Importing the package registers ``LiMETIME-v0`` with Gymnasium (gymnasium 1.x ignores
entry-point plugins), so both ``import limetime_env; gym.make("LiMETIME-v0")`` and
``gym.make("limetime_env:LiMETIME-v0")`` work.
"""

from limetime_env.efficiency_map import EfficiencyMap
from limetime_env.envs.registration import ENV_ID, register_envs
from limetime_env.journey import TimingPoint
from limetime_env.route import Route, Segment, resolve_route
from limetime_env.simulator import Trajectory, simulate
from limetime_env.vehicle import Vehicle

register_envs()

__all__ = [
    "ENV_ID",
    "EfficiencyMap",
    "Route",
    "Segment",
    "TimingPoint",
    "Trajectory",
    "Vehicle",
    "resolve_route",
    "simulate",
]
__version__ = "0.1.0"
