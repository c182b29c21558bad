"""Conversions between WGS-84 latitude/longitude and a local north-east frame.

The local frame is the tangent plane (NED) at an origin on the WGS-84 ellipsoid, as
pymap3d's `geodetic2ned` defines it; the companion and the simulator share this one module,
so SITL would show any error here only against an independent reference
(tests/unit/test_geo.py checks it against the ellipsoid's radii of curvature, against
Vincenty's geodesic and against pymap3d itself).

The conversion runs every GPS fix on the boat and in the simulator, so it is done here
with the origin's part worked out once: the point's ECEF position (Torge & Müller,
Geodesy, 2012, eq. 6.10, the formula pymap3d uses) less the origin's, turned into the
origin's north and east by the fixed rotation R_n^e(φ₀, λ₀)ᵀ (Fossen 2011, eq. 2.84).
That is pymap3d's arithmetic without its per-call set-up, and it is exact at any distance,
not a linearisation. pymap3d supplies the ellipsoid and the radii of curvature.

Over the few kilometres a boat works in, tangent-plane distance and the geodesic agree
to well under a millimetre (the plane shortens a distance d by about d³/6R²).
"""

from __future__ import annotations

import math

import pymap3d
from pymap3d.rcurve import meridian, parallel

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
_A_M = float(WGS84.semimajor_axis)
_B_M = float(WGS84.semiminor_axis)


def _ecef_m(lat_rad: float, lon_rad: float) -> tuple[float, float, float]:
    """ECEF x, y, z (m) of a point on the ellipsoid's surface (height 0)."""
    c_lat, s_lat = math.cos(lat_rad), math.sin(lat_rad)
    n = _A_M * _A_M / math.hypot(_A_M * c_lat, _B_M * s_lat)  # prime-vertical radius N
    return (n * c_lat * math.cos(lon_rad), n * c_lat * math.sin(lon_rad),
            n * (_B_M / _A_M) ** 2 * s_lat)


class LocalFrame:
    """North and east metres in the tangent plane at an origin on the ellipsoid surface."""

    def __init__(self, origin_lat_deg: float, origin_lon_deg: float) -> None:
        if not (math.isfinite(origin_lat_deg) and -90.0 < origin_lat_deg < 90.0
                and math.isfinite(origin_lon_deg)):
            raise ValueError(f"no local frame at lat {origin_lat_deg}, lon {origin_lon_deg}")
        self.origin_lat_deg = origin_lat_deg
        self.origin_lon_deg = origin_lon_deg
        lat0, lon0 = math.radians(origin_lat_deg), math.radians(origin_lon_deg)
        self._origin_ecef_m = _ecef_m(lat0, lon0)
        self._sin_lat0, self._cos_lat0 = math.sin(lat0), math.cos(lat0)
        self._sin_lon0, self._cos_lon0 = math.sin(lon0), math.cos(lon0)
        # Metres per degree at the origin: M, the meridional radius of curvature, and
        # N cos φ, the radius of the parallel. Used only to start the inverse below.
        self._m_per_deg_lat = math.radians(1.0) * float(meridian(origin_lat_deg, WGS84))
        self._m_per_deg_lon = math.radians(1.0) * float(parallel(origin_lat_deg, WGS84))

    def to_ne_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """North and east (m) of a point on the ellipsoid surface."""
        x, y, z = _ecef_m(math.radians(lat_deg), math.radians(lon_deg))
        x0, y0, z0 = self._origin_ecef_m
        u, v, w = x - x0, y - y0, z - z0
        # The ECEF difference in the origin's axes: [n, e]ᵀ = the first two rows of R_n^eᵀ.
        t = self._cos_lon0 * u + self._sin_lon0 * v
        east = -self._sin_lon0 * u + self._cos_lon0 * v
        north = -self._sin_lat0 * t + self._cos_lat0 * w
        return north, east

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
    n, e = LocalFrame(lat1_deg, lon1_deg).to_ne_m(lat2_deg, lon2_deg)
    return math.hypot(n, e), math.atan2(e, n)


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi
