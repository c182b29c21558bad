"""The local frame against the WGS-84 ellipsoid worked by hand and against Vincenty."""

from __future__ import annotations

import math

import pytest
from pymap3d import geodetic2ned
from pymap3d.vincenty import vreckon

from companion.geo import WGS84, LocalFrame, distance_bearing, wrap_pi

COLLEGE_STATION = (30.6190, -96.3390)
# WGS-84 defining constants (NIMA TR8350.2, table 3.1)
A_M = 6_378_137.0
F = 1 / 298.257223563
E2 = F * (2 - F)


def meridional_radius_m(lat_deg: float) -> float:
    """M = a (1 − e²) / (1 − e² sin²φ)^(3/2)."""
    s = math.sin(math.radians(lat_deg))
    return A_M * (1 - E2) / (1 - E2 * s * s) ** 1.5


def prime_vertical_radius_m(lat_deg: float) -> float:
    """N = a / (1 − e² sin²φ)^(1/2)."""
    s = math.sin(math.radians(lat_deg))
    return A_M / math.sqrt(1 - E2 * s * s)


def test_300_m_north_at_college_station_reads_300_m() -> None:
    lat0, lon0 = COLLEGE_STATION
    frame = LocalFrame(lat0, lon0)
    # Along the meridian, Δs = M Δφ; M changes by 1e-7 of itself over 300 m.
    dlat_deg = math.degrees(300.0 / meridional_radius_m(lat0 + 0.5 * 300.0 / 111_000))
    north, east = frame.to_ne_m(lat0 + dlat_deg, lon0)
    assert north == pytest.approx(300.0, abs=1e-3)  # equatorial radius gave 301.24 m
    assert abs(east) < 1e-6
    assert frame.to_lat_lon(300.0, 0.0)[0] == pytest.approx(lat0 + dlat_deg, abs=1e-9)


def test_300_m_east_follows_the_radius_of_the_parallel() -> None:
    lat0, lon0 = COLLEGE_STATION
    frame = LocalFrame(lat0, lon0)
    parallel_m = prime_vertical_radius_m(lat0) * math.cos(math.radians(lat0))
    _, east = frame.to_ne_m(lat0, lon0 + math.degrees(300.0 / parallel_m))
    assert east == pytest.approx(300.0, abs=1e-3)


@pytest.mark.parametrize("distance_m", [1.0, 300.0, 2000.0])
@pytest.mark.parametrize("azimuth_deg", [0.0, 37.0, 90.0, 181.0, 300.0])
def test_distance_and_bearing_match_the_geodesic(distance_m: float,
                                                 azimuth_deg: float) -> None:
    lat0, lon0 = COLLEGE_STATION
    lat, lon = vreckon(lat0, lon0, distance_m, azimuth_deg)  # Vincenty's direct problem
    dist, bearing = distance_bearing(lat0, lon0, float(lat), float(lon))
    assert dist == pytest.approx(distance_m, abs=1e-3)
    assert abs(wrap_pi(bearing - math.radians(azimuth_deg))) < 1e-6


def test_to_lat_lon_inverts_to_ne_m() -> None:
    frame = LocalFrame(-45.0, 170.0)
    for north, east in [(0.0, 0.0), (123.4, -567.8), (-3000.0, 2500.0)]:
        lat, lon = frame.to_lat_lon(north, east)
        n, e = frame.to_ne_m(lat, lon)
        assert n == pytest.approx(north, abs=1e-6) and e == pytest.approx(east, abs=1e-6)


def test_a_frame_at_the_pole_or_at_nan_is_refused() -> None:
    for lat in (90.0, -91.0, math.nan):
        with pytest.raises(ValueError, match="no local frame"):
            LocalFrame(lat, 0.0)


@pytest.mark.parametrize("origin", [COLLEGE_STATION, (-45.0, 170.0), (0.0, 0.0),
                                    (60.0, 179.99), (-70.0, -30.0)])
def test_the_frame_is_pymap3ds_tangent_plane(origin: tuple[float, float]) -> None:
    """The per-fix arithmetic, with the origin's part worked out once, is pymap3d's NED."""
    frame = LocalFrame(*origin)
    for distance_m in (0.5, 150.0, 3000.0, 20_000.0):
        for azimuth_deg in (0.0, 61.0, 135.0, 222.0, 333.0):
            lat, lon = (float(x) for x in vreckon(*origin, distance_m, azimuth_deg))
            n, e, _ = geodetic2ned(lat, lon, 0.0, *origin, 0.0, WGS84)
            north, east = frame.to_ne_m(lat, lon)
            assert north == pytest.approx(float(n), abs=1e-8)
            assert east == pytest.approx(float(e), abs=1e-8)
    assert frame.to_ne_m(*origin) == (0.0, 0.0)
