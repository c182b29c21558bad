"""Conversions between WGS-84 latitude/longitude and a local north-east frame.

The local frame is the tangent plane (NED) at an origin on the WGS-84 ellipsoid, from
pymap3d; the companion and the simulator share this one module, so SITL would show any
error here only against an independent reference (tests/unit/test_geo.py checks it
against the ellipsoid's radii of curvature and against Vincenty's geodesic).

Over the few kilometres a boat works in, tangent-plane distance and the geodesic agree
to well under a millimetre (the plane shortens a distance d by about d³/6R²).
"""

from __future__ import annotations

import math

import pymap3d
from pymap3d.rcurve import meridian, parallel

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")


class LocalFrame:
    """North and east metres in the tangent plane at an origin on the ellipsoid surface."""

    def __init__(self, origin_lat_deg: float, origin_lon_deg: float) -> None:
        if not (math.isfinite(origin_lat_deg) and -90.0 < origin_lat_deg < 90.0
                and math.isfinite(origin_lon_deg)):
            raise ValueError(f"no local frame at lat {origin_lat_deg}, lon {origin_lon_deg}")
        self.origin_lat_deg = origin_lat_deg
        self.origin_lon_deg = origin_lon_deg
        # Metres per degree at the origin: M, the meridional radius of curvature, and
        # N cos φ, the radius of the parallel. Used only to start the inverse below.
        self._m_per_deg_lat = math.radians(1.0) * float(meridian(origin_lat_deg, WGS84))
        self._m_per_deg_lon = math.radians(1.0) * float(parallel(origin_lat_deg, WGS84))

    def to_ne_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """North and east (m) of a point on the ellipsoid surface."""
        n, e, _ = pymap3d.geodetic2ned(lat_deg, lon_deg, 0.0, self.origin_lat_deg,
                                       self.origin_lon_deg, 0.0, WGS84)
        return float(n), float(e)

    def to_lat_lon(self, north_m: float, east_m: float) -> tuple[float, float]:
        """The surface point whose tangent-plane north and east are the ones given.

        The inverse of `to_ne_m` by Newton's method, with the radii at the origin as the
        Jacobian: the first guess is within 1e-5 of the distance, and each step gains
        about five more digits, so two steps reach the floating-point floor.
        """
        lat = self.origin_lat_deg + north_m / self._m_per_deg_lat
        lon = self.origin_lon_deg + east_m / self._m_per_deg_lon
        for _ in range(2):
            n, e = self.to_ne_m(lat, lon)
            lat += (north_m - n) / self._m_per_deg_lat
            lon += (east_m - e) / self._m_per_deg_lon
        return lat, lon


def distance_bearing(
    lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float
) -> tuple[float, float]:
    """Distance (m) and initial bearing (rad, clockwise from north) from point 1 to 2.

    Measured in the tangent plane at point 1: within 1 mm of the geodesic to 5 km.
    """
    frame = LocalFrame(lat1_deg, lon1_deg)
    n, e = frame.to_ne_m(lat2_deg, lon2_deg)
    return math.hypot(n, e), math.atan2(e, n)


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi
