"""Spill regions from and to GeoJSON, and the clear errors bad ones get."""

from __future__ import annotations

import json
import math

import pymap3d
import pytest

from mission.planner import BoatStart, plan_formation
from mission.regions import CIRCLE_VERTICES, Region, RegionError

LAT0, LON0 = 30.6190, -96.3390


def at(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, LAT0, LON0, 0.0)
    return float(lat), float(lon)


def ring_lon_lat(points_ne: list[tuple[float, float]]) -> list[list[float]]:
    ring = [[at(n, e)[1], at(n, e)[0]] for n, e in points_ne]
    return [*ring, ring[0]]


def polygon_doc(ring: list[list[float]], name: str = "slick") -> dict:
    return {"type": "Feature", "properties": {"name": name},
            "geometry": {"type": "Polygon", "coordinates": [ring]}}


def test_a_square_polygon_measures_as_drawn_in_metres() -> None:
    region = Region.from_geojson(polygon_doc(ring_lon_lat([(0, 0), (0, 30), (20, 30), (20, 0)])))
    assert region.name == "slick"
    assert region.area_m2 == pytest.approx(600.0, rel=1e-6)
    assert region.perimeter_m == pytest.approx(100.0, rel=1e-6)


def test_a_circle_is_a_point_with_radius_and_its_area_is_nearly_pi_r_squared() -> None:
    doc = {"type": "Feature", "properties": {"name": "drum", "radius_m": 25.0},
           "geometry": {"type": "Point", "coordinates": [LON0, LAT0]}}
    region = Region.from_geojson(json.dumps(doc))
    assert region.circle is not None and region.circle.radius_m == 25.0
    # A regular k-gon inscribed in the circle: area (k/2) R² sin(2π/k).
    k = CIRCLE_VERTICES
    assert region.area_m2 == pytest.approx(k / 2 * 25.0**2 * math.sin(2 * math.pi / k),
                                           rel=1e-6)
    back = region.to_geojson()
    assert back["geometry"] == doc["geometry"]
    assert back["properties"]["radius_m"] == 25.0 and back["properties"]["name"] == "drum"


def test_polygon_round_trips_through_geojson() -> None:
    ring = ring_lon_lat([(0, 0), (5, 40), (30, 35), (25, -10)])
    region = Region.from_geojson({"type": "FeatureCollection",
                                  "features": [polygon_doc(ring)]})
    again = Region.from_geojson(region.to_geojson())
    assert again.name == region.name
    assert again.polygon.equals_exact(region.polygon, 1e-12)
    assert Region.from_geojson({"type": "Polygon", "coordinates": [ring]}).area_m2 == \
        pytest.approx(region.area_m2)


def test_a_plan_geojson_gives_its_region_back() -> None:
    region = Region.from_circle(LAT0, LON0, 6.0, name="patch")
    boats = [BoatStart(i + 1, *at(-40.0, 4.0 * i)) for i in range(4)]
    doc = plan_formation(region, boats, 30.0, 4).to_geojson()
    roles = [f["properties"]["role"] for f in doc["features"]]
    assert roles.count("station") == 4 and roles.count("ring") == 1
    back = Region.from_geojson(json.loads(json.dumps(doc)))
    assert back.circle == region.circle and back.name == "patch"


def test_several_regions_need_a_name_to_choose() -> None:
    a = polygon_doc(ring_lon_lat([(0, 0), (0, 10), (10, 10)]), "a")
    b = polygon_doc(ring_lon_lat([(50, 0), (50, 10), (60, 10)]), "b")
    doc = {"type": "FeatureCollection", "features": [a, b]}
    with pytest.raises(RegionError, match=r"2 regions \(\['a', 'b'\]\)"):
        Region.from_geojson(doc)
    assert Region.from_geojson(doc, name="b").name == "b"
    with pytest.raises(RegionError, match="named 'c'"):
        Region.from_geojson(doc, name="c")


@pytest.mark.parametrize(("doc", "match"), [
    ({"type": "Polygon", "coordinates": [[[LON0, 95.0], [LON0, 30.0], [-96.0, 30.0],
                                          [LON0, 95.0]]]},
     r"coordinates\[0\]\[0\]: latitude 95.0 outside -90..90 \(GeoJSON positions are "
     r"\[longitude, latitude\]\)"),
    ({"type": "Polygon", "coordinates": [[[LON0, LAT0], [LON0 + 1e-4, LAT0 + 1e-4],
                                          [LON0 + 1e-4, LAT0], [LON0, LAT0 + 1e-4],
                                          [LON0, LAT0]]]},
     "not a simple polygon .*Self-intersection"),
    ({"type": "Polygon", "coordinates": [[[LON0, LAT0], [LON0 + 1e-4, LAT0],
                                          [LON0 + 2e-4, LAT0], [LON0, LAT0]]]},
     "nearly lie on a line"),
    ({"type": "Polygon", "coordinates": [[[LON0, LAT0], [LON0 + 1e-4, LAT0], [LON0, LAT0]]]},
     r"coordinates\[0\]: a linear ring needs at least 4"),
    ({"type": "Polygon", "coordinates": [[[LON0, LAT0], [LON0, "30.1"], [LON0 + 1e-4, LAT0],
                                          [LON0, LAT0]]]},
     r"coordinates\[0\]\[1\]: a position is \[longitude, latitude\] numbers"),
    ({"type": "Polygon", "coordinates": [[[LON0, LAT0], [LON0, math.nan],
                                          [LON0 + 1e-4, LAT0], [LON0, LAT0]]]},
     r"coordinates\[0\]\[1\]: latitude/longitude must be finite"),
    ({"type": "Polygon", "coordinates": []}, "needs a list of rings"),
    ({"type": "Point", "coordinates": [LON0, LAT0]}, "properties.radius_m"),
    ({"type": "Feature", "properties": {"radius_m": -3},
      "geometry": {"type": "Point", "coordinates": [LON0, LAT0]}},
     "feature.geometry: .*radius_m must be a positive"),
    ({"type": "Feature", "properties": {"radius_m": "3"},
      "geometry": {"type": "Point", "coordinates": [LON0, LAT0]}},
     r"feature.properties.radius_m: must be a number"),
    ({"type": "MultiPolygon", "coordinates": []}, "MultiPolygon is several spills"),
    ({"type": "LineString", "coordinates": []}, "'LineString' is not a FeatureCollection"),
    ({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {},
                                                 "geometry": {"type": "Point",
                                                              "coordinates": [0, 0]}}]},
     "no Polygon or circle"),
    ({"type": "FeatureCollection", "features": [7]}, r"features\[0\]: not a Feature"),
    ("{not json", "not valid JSON"),
    ([1, 2], "must be an object, not list"),
])
def test_bad_geojson_names_what_is_wrong(doc: object, match: str) -> None:
    with pytest.raises(RegionError, match=match):
        Region.from_geojson(doc)  # type: ignore[arg-type]


def test_constructors_refuse_bad_numbers() -> None:
    with pytest.raises(RegionError, match="radius_m must be a positive"):
        Region.from_circle(LAT0, LON0, math.nan)
    with pytest.raises(RegionError, match="centre: latitude 91"):
        Region.from_circle(91.0, LON0, 5.0)
    with pytest.raises(RegionError, match="at least 3 distinct vertices, got 2"):
        Region.from_polygon([at(0, 0), at(0, 10), at(0, 0)])
    with pytest.raises(RegionError, match="wider than"):
        Region.from_circle(LAT0, LON0, 30_000.0)
