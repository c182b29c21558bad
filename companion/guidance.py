"""Outer loop B: GPS way-point guidance.

Heading straight to the next way-point, with the speed tapering as the boat nears
it so it does not overshoot the acceptance radius. Runs at the GPS rate (paper
section 4.2: heading updates every 0.5 s).
"""

from __future__ import annotations

from dataclasses import dataclass

from params import ParamDef, ParamType

PARAMS = (
    ParamDef("WP_RADIUS", ParamType.REAL32, 2.0, 0.5, 50.0, "m",
             "Way-point acceptance radius: a way-point is reached inside this distance."),
    ParamDef("WP_SPEED", ParamType.REAL32, 1.0, 0.1, 3.0, "m/s",
             "Cruise speed between way-points in AUTO, GUIDED and RTL."),
    ParamDef("WP_SLOW_DIST", ParamType.REAL32, 6.0, 0.0, 100.0, "m",
             "Distance from a way-point inside which the speed tapers off."),
    ParamDef("LOIT_RADIUS", ParamType.REAL32, 1.0, 0.5, 50.0, "m",
             "Station keeping: thrust back towards the loiter point when further than this."),
)


@dataclass(frozen=True)
class GuidanceSetpoint:
    heading_rad: float
    speed_m_s: float


def waypoint_setpoint(
    distance_m: float, bearing_rad: float, cruise_m_s: float, slow_dist_m: float,
    min_speed_m_s: float = 0.25,
) -> GuidanceSetpoint:
    """Heading to the way-point and a speed that tapers linearly inside `slow_dist_m`."""
    speed = cruise_m_s
    if slow_dist_m > 0 and distance_m < slow_dist_m:
        speed = max(min_speed_m_s, cruise_m_s * distance_m / slow_dist_m)
    return GuidanceSetpoint(bearing_rad, min(speed, cruise_m_s))
