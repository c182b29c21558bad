"""Outer loop B: way-point guidance along the line from the previous way-point to the next.

Integral line-of-sight (ILOS) guidance, Børhaug, Pavlov & Pettersen (2008), as given in
Fossen's Handbook of Marine Craft Hydrodynamics and Motion Control (2nd ed., §12.4):

    y_e  = -(n - n_k) sin π_p + (e - e_k) cos π_p          cross-track error (m)
    ψ_d  = π_p - atan((y_e + κ y_int) / Δ)                 desired heading
    ẏ_int = Δ y_e / (Δ² + (y_e + κ y_int)²)                integral of the cross-track

π_p is the leg's azimuth and Δ the look-ahead distance. The integral is what holds the
boat on the line in a cross-current: it settles where the heading crabs into the
current, so the track stays straight where pure pursuit of the way-point curves
downstream. It runs at the GPS rate (paper §4.2: heading updates every 0.5 s), with
the integral stepped by the measured time between updates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from companion.limits import SPEED_MAX_M_S
from companion.navigation import BodyState
from companion.setpoints import HeadingSpeed
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("WP_RADIUS", ParamType.REAL32, 2.0, 0.5, 50.0, "m",
             "Way-point acceptance radius: a way-point is reached inside this distance."),
    ParamDef("WP_SPEED", ParamType.REAL32, 1.0, 0.1, SPEED_MAX_M_S, "m/s",
             "Cruise speed between way-points in AUTO, GUIDED and RTL."),
    ParamDef("WP_SLOW_DIST", ParamType.REAL32, 6.0, 0.0, 100.0, "m",
             "Distance from a way-point inside which the speed tapers off."),
    ParamDef("LOIT_RADIUS", ParamType.REAL32, 1.0, 0.5, 50.0, "m",
             "Station keeping: thrust back towards the loiter point when further than this."),
    ParamDef("WP_LOS_DIST", ParamType.REAL32, 4.0, 0.5, 50.0, "m",
             "Line-of-sight look-ahead distance along the leg: shorter turns onto the line "
             "harder."),
    ParamDef("WP_LOS_KAPPA", ParamType.REAL32, 1.0, 0.0, 10.0, "",
             "Weight of the cross-track integral that holds the leg in a cross-current "
             "(0: plain line-of-sight)."),
)

MIN_LEG_M = 0.1  # a shorter leg has no direction: head straight for the way-point
MIN_SPEED_M_S = 0.25  # tapering towards a way-point never slows below this


@dataclass(frozen=True)
class LegGeometry:
    along_m: float
    """Distance travelled along the leg from its start."""
    cross_m: float
    """y_e: positive when the boat is to the right of the leg (facing along it)."""
    azimuth_rad: float
    """π_p, clockwise from north."""
    length_m: float


def leg_geometry(start_ne_m: tuple[float, float], end_ne_m: tuple[float, float],
                 north_m: float, east_m: float) -> LegGeometry:
    """Where a point lies relative to the leg from `start` to `end`."""
    dn, de = end_ne_m[0] - start_ne_m[0], end_ne_m[1] - start_ne_m[1]
    pi_p = math.atan2(de, dn)
    pn, pe = north_m - start_ne_m[0], east_m - start_ne_m[1]
    along = pn * math.cos(pi_p) + pe * math.sin(pi_p)
    cross = -pn * math.sin(pi_p) + pe * math.cos(pi_p)
    return LegGeometry(along, cross, pi_p, math.hypot(dn, de))


def tapered_speed(distance_m: float, cruise_m_s: float, slow_dist_m: float,
                  min_speed_m_s: float = MIN_SPEED_M_S) -> float:
    """The cruise speed, tapering linearly inside `slow_dist_m` so she does not overshoot."""
    speed = cruise_m_s
    if slow_dist_m > 0 and distance_m < slow_dist_m:
        speed = max(min_speed_m_s, cruise_m_s * distance_m / slow_dist_m)
    return min(speed, cruise_m_s)


class LineOfSight:
    """ILOS along one leg; the cross-track integral is its only state."""

    def __init__(self, start_ne_m: tuple[float, float], end_ne_m: tuple[float, float],
                 params: ParamStore, cruise_m_s: Callable[[], float]) -> None:
        self.start_ne_m = start_ne_m
        self.end_ne_m = end_ne_m
        self.params = params
        self.cruise_m_s = cruise_m_s
        self.y_int_m = 0.0
        self._last_s: float | None = None

    def update(self, nav: BodyState) -> HeadingSpeed:
        p = self.params
        to_n, to_e = self.end_ne_m[0] - nav.north_m, self.end_ne_m[1] - nav.east_m
        distance = math.hypot(to_n, to_e)
        speed = tapered_speed(distance, min(self.cruise_m_s(), SPEED_MAX_M_S),
                              p.get("WP_SLOW_DIST"))
        leg = leg_geometry(self.start_ne_m, self.end_ne_m, nav.north_m, nav.east_m)
        dt = 0.0 if self._last_s is None else max(0.0, nav.time_s - self._last_s)
        self._last_s = nav.time_s
        if leg.length_m < MIN_LEG_M or leg.along_m >= leg.length_m:
            # No line to follow, or past the end of it: make for the way-point itself.
            return HeadingSpeed(math.atan2(to_e, to_n) % (2 * math.pi), speed)
        delta, kappa = p.get("WP_LOS_DIST"), p.get("WP_LOS_KAPPA")
        y_e = leg.cross_m
        psi_d = leg.azimuth_rad - math.atan((y_e + kappa * self.y_int_m) / delta)
        self.y_int_m += dt * delta * y_e / (delta**2 + (y_e + kappa * self.y_int_m) ** 2)
        return HeadingSpeed(psi_d % (2 * math.pi), speed)
