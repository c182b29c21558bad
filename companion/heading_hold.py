"""Outer loop: keep station on a point with a steady heading (a docking target).

A boat holding as a docking target shows its docker the same side all the time, so the
docker's camera keeps the artwork it learnt (NAV_HOLD_DOCK_TARGET's heading). A
differential hull cannot push sideways, so the point is held along the bow only:

* on station (within LOIT_RADIUS of the point): heading ψ_h, the one to hold; surge
  u_d = k_x · x_b, ahead or astern, with x_b how far the point lies ahead of the bow;
* off station (carried beyond LOIT_RADIUS, or not there yet): face the point and drive
  back as `station_keeping` does, until within `BACK_ON_FRACTION` of the radius, then
  turn to ψ_h again.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from companion.navigation import BodyState
from companion.setpoints import HeadingSpeed
from companion.station_keeping import APPROACH_GAIN_1_S, LOITER_SPEED_M_S
from params import ParamStore

BACK_ON_FRACTION = 0.5  # off station, drive back until this share of LOIT_RADIUS
ASTERN_SHARE = 0.5  # of the station-keeping speed, the most she backs onto the point


class SteadyHeadingKeeping:
    def __init__(self, point_ne_m: tuple[float, float], heading_rad: float,
                 params: ParamStore, cruise_m_s: Callable[[], float]) -> None:
        self.point_ne_m = point_ne_m
        self.heading_rad = heading_rad % (2 * math.pi)
        self.params = params
        self.cruise_m_s = cruise_m_s
        self.on_station = False

    def update(self, nav: BodyState) -> HeadingSpeed:
        to_n, to_e = self.point_ne_m[0] - nav.north_m, self.point_ne_m[1] - nav.east_m
        distance = math.hypot(to_n, to_e)
        bearing = math.atan2(to_e, to_n)
        radius = self.params.get("LOIT_RADIUS")
        if distance > radius:
            self.on_station = False
        elif distance <= BACK_ON_FRACTION * radius:
            self.on_station = True
        ahead_m = distance * math.cos(bearing - nav.heading_rad)  # x_b
        top = min(LOITER_SPEED_M_S, self.cruise_m_s())
        if not self.on_station:
            return HeadingSpeed(bearing % (2 * math.pi),
                                min(top, max(0.0, APPROACH_GAIN_1_S * ahead_m)))
        surge = max(-ASTERN_SHARE * top, min(top, APPROACH_GAIN_1_S * ahead_m))
        return HeadingSpeed(self.heading_rad, surge)
