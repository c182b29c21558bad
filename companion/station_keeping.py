"""Outer loop: keep station on a point with a differential-thrust hull.

A twin-hull boat cannot push sideways, so she holds the point along her bow and
re-aims when sideways drift has carried her off:

* heading: face the point once she is further than `AIM_AT_FRACTION` of LOIT_RADIUS
  from it; nearer than that the bearing is mostly GPS noise, so keep the heading
  last aimed (her bow then stays into whatever pushed her off);
* surge: u_d = k_x · x_b, where x_b is how far the point lies ahead of the bow
  (never negative: she does not back onto the point). With u_d = 0 the inner loop's
  speed PI brakes any way she carries and its integral holds her against a current
  on the bow, so the along-bow error settles at zero.

The one piece of state is the heading last aimed at.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from companion.navigation import BodyState
from companion.setpoints import HeadingSpeed
from params import ParamStore

AIM_AT_FRACTION = 0.3  # beyond this share of LOIT_RADIUS, face the point
APPROACH_GAIN_1_S = 0.3  # k_x: surge setpoint per metre the point lies ahead
LOITER_SPEED_M_S = 0.5  # the most she may hurry back to the point


class StationKeeping:
    def __init__(self, point_ne_m: tuple[float, float], params: ParamStore,
                 cruise_m_s: Callable[[], float]) -> None:
        self.point_ne_m = point_ne_m
        self.params = params
        self.cruise_m_s = cruise_m_s
        self._heading_rad: float | None = None

    def update(self, nav: BodyState) -> HeadingSpeed:
        to_n, to_e = self.point_ne_m[0] - nav.north_m, self.point_ne_m[1] - nav.east_m
        distance = math.hypot(to_n, to_e)
        bearing = math.atan2(to_e, to_n)
        if self._heading_rad is None:
            self._heading_rad = nav.heading_rad
        if distance > AIM_AT_FRACTION * self.params.get("LOIT_RADIUS"):
            self._heading_rad = bearing % (2 * math.pi)
        ahead_m = distance * math.cos(bearing - nav.heading_rad)  # x_b
        top = min(LOITER_SPEED_M_S, self.cruise_m_s())
        surge = min(top, max(0.0, APPROACH_GAIN_1_S * ahead_m))
        return HeadingSpeed(self._heading_rad, surge)
