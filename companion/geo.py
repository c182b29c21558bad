"""Conversions between WGS-84 latitude/longitude and a local north-east frame.

An equirectangular projection about an origin: under a centimetre of error over the
few hundred metres a boom chain spans.
"""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6_378_137.0


class LocalFrame:
    def __init__(self, origin_lat_deg: float, origin_lon_deg: float) -> None:
        self.origin_lat_deg = origin_lat_deg
        self.origin_lon_deg = origin_lon_deg
        self._m_per_deg_lat = math.radians(1.0) * EARTH_RADIUS_M
        self._m_per_deg_lon = self._m_per_deg_lat * math.cos(math.radians(origin_lat_deg))

    def to_ne_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        return (
            (lat_deg - self.origin_lat_deg) * self._m_per_deg_lat,
            (lon_deg - self.origin_lon_deg) * self._m_per_deg_lon,
        )

    def to_lat_lon(self, north_m: float, east_m: float) -> tuple[float, float]:
        return (
            self.origin_lat_deg + north_m / self._m_per_deg_lat,
            self.origin_lon_deg + east_m / self._m_per_deg_lon,
        )


def distance_bearing(
    lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float
) -> tuple[float, float]:
    """Distance (m) and initial bearing (rad, clockwise from north) from point 1 to 2."""
    frame = LocalFrame(lat1_deg, lon1_deg)
    n, e = frame.to_ne_m(lat2_deg, lon2_deg)
    return math.hypot(n, e), math.atan2(e, n)


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi
