"""Outer loop: keep station on a point with a steady heading (a docking target).

A boat holding as a docking target shows its docker the same side all the time, so the
docker's camera keeps the artwork it learnt (NAV_HOLD_DOCK_TARGET's heading). A
differential hull cannot push sideways, so the point is held along the bow only:

* on station: heading ψ_h, the one to hold; surge u_d = k_x · x_b, ahead or astern,
  with x_b how far the point lies ahead of the bow;
* off station (carried beyond `OFF_STATION` radii, or not there yet): face the point and
  drive back as `station_keeping` does, until within the radius, then turn to ψ_h again.
  Two radii, not one: a boom on her stern in a current pulls her sideways, which the held
  heading cannot resist, and turning back after one radius (tried) swung the ring's first
  boat at the meeting point between 210° and 295° every 9 s, so the closer lost her
  transom marker (4 of 7 river seeds failed the closing dock that way).

The radius is the hold's (WP_RADIUS by default), not LOIT_RADIUS: a docker's camera is
served better by a steady side a few metres off than by a target that turns to chase
its own GPS error (σ ≈ 1.5 m a receiver), which station keeping's 1 m would make it do.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from companion.navigation import BodyState
from companion.setpoints import HeadingSpeed
from companion.station_keeping import APPROACH_GAIN_1_S, LOITER_SPEED_M_S

OFF_STATION = 2.0  # radii from the point beyond which she turns to drive back
ASTERN_SHARE = 0.5  # of the station-keeping speed, the most she backs onto the point


class SteadyHeadingKeeping:
    def __init__(self, point_ne_m: tuple[float, float], heading_rad: float, radius_m: float,
                 cruise_m_s: Callable[[], float]) -> None:
        self.point_ne_m = point_ne_m
        self.radius_m = radius_m
        self.heading_rad = heading_rad % (2 * math.pi)
        self.cruise_m_s = cruise_m_s
        self.on_station = False

    def update(self, nav: BodyState) -> HeadingSpeed:
        to_n, to_e = self.point_ne_m[0] - nav.north_m, self.point_ne_m[1] - nav.east_m
        distance = math.hypot(to_n, to_e)
        bearing = math.atan2(to_e, to_n)
        if distance > OFF_STATION * self.radius_m:
            self.on_station = False
        elif distance <= self.radius_m:
            self.on_station = True
        ahead_m = distance * math.cos(bearing - nav.heading_rad)  # x_b
        top = min(LOITER_SPEED_M_S, self.cruise_m_s())
        if not self.on_station:
            return HeadingSpeed(bearing % (2 * math.pi),
                                min(top, max(0.0, APPROACH_GAIN_1_S * ahead_m)))
        surge = max(-ASTERN_SHARE * top, min(top, APPROACH_GAIN_1_S * ahead_m))
        return HeadingSpeed(self.heading_rad, surge)
