"""Import TTOBench trains, tracks and journeys (Kouzoupis, Pendharkar & Corman 2023, BSD-2).

TTOBench (``limetime_env/data/ttobench``, SPEC §8) describes trains, tracks and journeys in JSON
files whose quantities are ``{"unit": ..., "value": ...}`` objects and whose tables are
``{"units": {column: unit}, "values": [[...], ...]}``. This module reads them, checks every field
against the rules of the TTOBench READMEs (``tracks/README.md``, ``trains/README.md``,
``journeys/README.md``) and converts them **once** to SI (SPEC §2):

============================  =======================  ===========================================
quantity                      file units (accepted)    SI value
============================  =======================  ===========================================
mass                          kg, t                    kg
rho                           % or -                   factor ``1 + %/100`` (or the plain factor)
power                         W, kW, MW                W
force, Davis r0               N, kN, MN                N
Davis r1                      kN/(km/h), N/(m/s), …    N/(m/s)   (kN/(km/h) × 1000 × 3.6)
Davis r2, tunnel coefficient  kN/(km/h)^2, …           N/(m/s)²  (kN/(km/h)^2 × 1000 × 3.6²)
speed, speed limit            km/h, m/s                m/s
acceleration                  m/s^2                    m/s²
efficiency                    % or -                   fraction (a "%" value ≤ 1: see below)
position, length, radius      m, km                    m
gradient                      permil, ‰, %, -          rise over run [-]
cross section                 m^2                      m²
time                          s, min, h                s
============================  =======================  ===========================================

Unit spellings are compared after removing spaces and writing ``²`` as ``^2`` (so
``kN/(km/h)²`` and ``kN / (km/h)^2`` are the same unit); an unknown unit is a ``ValueError`` that
names the file, the field, the unit and the accepted units.

Merging (tracks README: "the positions of speed limits, gradients, and curvatures will in general
not coincide and a preprocessing step to derive track sections with constant properties is
necessary"): the change points of the speed limits, gradients, curvatures and the start and end
of every tunnel between the origin and destination stops are merged; each piece between two
consecutive points becomes one :class:`~limetime_env.route.Segment` with the properties in force
there; pieces shorter than 1e-9 m (floating noise) are dropped and neighbours with identical
properties are joined. Positions in the :class:`~limetime_env.route.Route` are relative to the
origin stop. ``max_interval`` then cuts the sections into control intervals with
:meth:`Route.split`.

Assumptions (each is also written into the result's ``description`` or ``metadata``):

* **Curvature.** A curvature triple ``(position, radius at start, radius at end)`` opens a
  section that ends at the next triple (or the track end). Curvature ``κ = 1/R`` (signed; the
  string ``"infinity"`` is a straight track, ``κ = 0``) varies linearly along the section from
  ``1/R_start`` to ``1/R_end`` (tracks README: clothoid). A segment keeps the *mean absolute
  curvature* over its own extent, ``Segment.curve_radius = 1 / mean|κ|`` (``inf`` for straight
  track); for a constant-curvature section this is ``|R|``. Curve resistance formulas are not
  linear in ``1/R``, so on clothoids this is an approximation that becomes exact as the control
  intervals shrink; after ``max_interval`` every interval gets the mean over itself.
* **Tunnels** occupy ``[position, position + length)`` and give the segments there their cross
  section; zero-length tunnels are ignored.
* **Efficiencies** absent from a train file are 1.0 (the train README says their documentation
  is pending). Some files give ``0.9`` under the unit ``"%"`` (SPEC §8): a ``"%"`` value ≤ 1 is
  read as a fraction, and the vehicle's description says so.
* **Davis r2** is kept as the file gives it, although some TTOBench r2 values are known to be
  doubled (SPEC §8); a file cannot reveal this.
* **ETCS braking data** (trains and tracks) and the informative fields (``altitude``,
  ``num seats``, ``num coaches``) are ignored; so are unknown top-level keys, for
  compatibility with later library versions. A train's ``length`` becomes
  ``Vehicle.length`` (speed limits hold until the tail has passed, SPEC §9).
* **Journeys** are honoured: stops and passing windows (SPEC §9,
  :func:`~limetime_env.route.split_journey_points`). A track without a journey runs from its
  first to its last stop without stopping.
* **Trip time**: the ``trip_time`` argument; else the journey (latest arrival at the destination
  minus the earliest departure from the origin, lower bounds where no upper bound is given);
  else the placeholder ``length / (0.75 × length-weighted mean speed limit)``, recorded as
  ``metadata["trip_time_source"]``; override it with :meth:`Route.with_trip_time`.

Example::

    from limetime_env.ttobench import route_from_ttobench, vehicle_from_ttobench

    train = vehicle_from_ttobench("NL_Intercity_VIRM6")
    route = route_from_ttobench("CH_StGallen_Wil", "CH_StGallen_Wil_Journey_01", max_interval=100)
"""

from limetime_env.ttobench.journeys import Journey, load_journey
from limetime_env.ttobench.routes import DEFAULT_TRIP_TIME_FACTOR, route_from_ttobench
from limetime_env.ttobench.sources import KINDS, list_shipped
from limetime_env.ttobench.tracks import EPS_POSITION, Track, load_track
from limetime_env.ttobench.trains import vehicle_from_ttobench

__all__ = [
    "DEFAULT_TRIP_TIME_FACTOR",
    "EPS_POSITION",
    "KINDS",
    "Journey",
    "Track",
    "list_shipped",
    "load_journey",
    "load_track",
    "route_from_ttobench",
    "vehicle_from_ttobench",
]
