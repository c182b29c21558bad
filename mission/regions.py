"""A spill region the operator selects (paper section 3): a named polygon or circle in
latitude/longitude, read from and written to GeoJSON (RFC 7946).

The polygon is a shapely geometry in GeoJSON's axis order, x = longitude and y = latitude,
so it is never measured: every length and area goes through `local_polygon`, which puts
it in metres in the tangent plane of `companion.geo.LocalFrame` (east = x, north = y).
A straight edge between two vertices is taken as straight in that plane; over the few
kilometres a boom ring spans the difference from a rhumb line or geodesic is centimetres.

A circle keeps its centre and radius as well as its polygon (`CIRCLE_VERTICES` vertices),
so the planner can place stations on the true circle and GeoJSON gets back a Point with a
`radius_m` property, the convention GeoJSON itself lacks and most tools use.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from companion.geo import LocalFrame

CIRCLE_VERTICES = 128
"""Vertices of a circle's polygon: its area is 0.04 % short of πR², its edge 0.03 % of R
inside the circle at most."""
MIN_AREA_M2 = 1.0
"""A region smaller than this is a slip of the mouse (or a line drawn twice), not a spill."""
MAX_EXTENT_M = 50_000.0
"""Widest region planned in one tangent plane (the plane's distance error there is
d³/6R² ≈ 0.5 m at 50 km, already half a boat length)."""
DEFAULT_NAME = "spill"


class RegionError(ValueError):
    """A region that cannot be used; the message names the field or feature that is wrong."""


@dataclass(frozen=True)
class Circle:
    centre_lat_deg: float
    centre_lon_deg: float
    radius_m: float


@dataclass(frozen=True, eq=False)
class Region:
    """A named spill outline. Build it with `from_polygon`, `from_circle` or `from_geojson`;
    those check it (finite, on the globe, simple, with an area)."""

    name: str
    polygon: Polygon
    """Longitude/latitude (GeoJSON order), exterior counter-clockwise."""
    circle: Circle | None = None

    # --- construction ------------------------------------------------------------------

    @classmethod
    def from_polygon(cls, vertices_lat_lon_deg: Sequence[tuple[float, float]],
                     name: str = DEFAULT_NAME) -> Region:
        """From (latitude, longitude) vertices in degrees; the ring closes itself."""
        return cls._checked(name, [(lon, lat) for lat, lon in
                                   _pairs(vertices_lat_lon_deg, "vertices")], [], "polygon")

    @classmethod
    def from_shapely(cls, polygon_lon_lat: Polygon, name: str = DEFAULT_NAME) -> Region:
        """From a shapely Polygon in GeoJSON's (longitude, latitude) order."""
        if not isinstance(polygon_lon_lat, Polygon):
            raise RegionError(f"{name}: a {type(polygon_lon_lat).__name__} is not a Polygon")
        if polygon_lon_lat.is_empty:
            raise RegionError(f"{name}: the polygon is empty")
        return cls._checked(name, list(polygon_lon_lat.exterior.coords),
                            [list(r.coords) for r in polygon_lon_lat.interiors], "polygon")

    @classmethod
    def from_circle(cls, centre_lat_deg: float, centre_lon_deg: float, radius_m: float,
                    name: str = DEFAULT_NAME) -> Region:
        """A circle of `radius_m` metres about a centre in degrees."""
        _check_lat_lon(centre_lat_deg, centre_lon_deg, f"{name}: centre")
        if not _is_number(radius_m) or not math.isfinite(radius_m) or radius_m <= 0:
            raise RegionError(f"{name}: radius_m must be a positive number of metres, "
                              f"not {radius_m!r}")
        if 2 * radius_m > MAX_EXTENT_M:
            raise RegionError(f"{name}: radius_m {radius_m:g} is wider than the "
                              f"{MAX_EXTENT_M:g} m one plan covers")
        frame = LocalFrame(centre_lat_deg, centre_lon_deg)
        ring = []
        for i in range(CIRCLE_VERTICES):
            a = 2 * math.pi * i / CIRCLE_VERTICES  # counter-clockwise from east
            lat, lon = frame.to_lat_lon(radius_m * math.sin(a), radius_m * math.cos(a))
            ring.append((lon, lat))
        region = cls._checked(name, ring, [], "circle")
        return cls(region.name, region.polygon,
                   Circle(float(centre_lat_deg), float(centre_lon_deg), float(radius_m)))

    @classmethod
    def from_geojson(cls, doc: Mapping[str, Any] | str, name: str | None = None) -> Region:
        """From a GeoJSON FeatureCollection, Feature or Polygon (a dict or its JSON text).

        A Feature whose geometry is a Point with a `radius_m` property is a circle. In a
        FeatureCollection the one polygon or circle feature is taken (points without a
        radius, such as a plan's stations, are skipped); with several, `name` picks the
        one whose `properties.name` matches.
        """
        if isinstance(doc, str | bytes):
            try:
                doc = json.loads(doc)
            except (ValueError, UnicodeDecodeError) as exc:
                raise RegionError(f"GeoJSON is not valid JSON: {exc}") from None
        if not isinstance(doc, Mapping):
            raise RegionError(f"GeoJSON must be an object, not {type(doc).__name__}")
        kind = doc.get("type")
        if kind == "FeatureCollection":
            features = doc.get("features")
            if not isinstance(features, list):
                raise RegionError("features: a FeatureCollection needs a list of features")
            candidates = []
            for i, f in enumerate(features):
                if not isinstance(f, Mapping) or f.get("type") != "Feature":
                    raise RegionError(f"features[{i}]: not a Feature")
                if _is_region_feature(f):
                    candidates.append((i, f))
            if name is not None:
                candidates = [(i, f) for i, f in candidates if _props(f).get("name") == name]
            if not candidates:
                wanted = f" named {name!r}" if name is not None else ""
                raise RegionError(f"features: no Polygon or circle (Point with "
                                  f"properties.radius_m) feature{wanted}")
            if len(candidates) > 1:
                names = [_props(f).get("name") for _, f in candidates]
                raise RegionError(f"features: {len(candidates)} regions ({names}); say which "
                                  "one by name")
            i, f = candidates[0]
            return _from_feature(f, f"features[{i}]", name)
        if kind == "Feature":
            return _from_feature(doc, "feature", name)
        if kind in ("Polygon", "Point", "MultiPolygon"):
            return _from_geometry(doc, {}, "geometry", name or DEFAULT_NAME)
        raise RegionError(f"type: {kind!r} is not a FeatureCollection, Feature or Polygon")

    @classmethod
    def _checked(cls, name: str, exterior_lon_lat: list, holes: list, what: str) -> Region:
        if not isinstance(name, str) or not name:
            raise RegionError(f"name: a region needs a non-empty name, not {name!r}")
        for where, ring in [("exterior", exterior_lon_lat)] + [
                (f"hole {k}", h) for k, h in enumerate(holes)]:
            for k, pt in enumerate(ring):
                if len(pt) < 2:
                    raise RegionError(f"{name}: {where} vertex {k} has no latitude/longitude")
                _check_lat_lon(pt[1], pt[0], f"{name}: {where} vertex {k}")
        distinct = {tuple(p[:2]) for p in exterior_lon_lat}
        if len(distinct) < 3:
            raise RegionError(f"{name}: a {what} needs at least 3 distinct vertices, "
                              f"got {len(distinct)}")
        polygon = Polygon([tuple(p[:2]) for p in exterior_lon_lat],
                          [[tuple(p[:2]) for p in h] for h in holes])
        local = cls(name, polygon).local_polygon()
        if shapely.multipoints(local.exterior.coords).convex_hull.area < MIN_AREA_M2:
            raise RegionError(f"{name}: the {what} has an area under {MIN_AREA_M2:g} m²: "
                              "its vertices nearly lie on a line")
        if not polygon.is_valid:
            raise RegionError(f"{name}: the {what} is not a simple polygon "
                              f"({explain_validity(polygon)}; x is longitude, y latitude)")
        polygon = shapely.geometry.polygon.orient(polygon, 1.0)
        region = cls(name, polygon)
        local = region.local_polygon()
        if local.area < MIN_AREA_M2:
            raise RegionError(f"{name}: the {what} encloses {local.area:.3g} m², under "
                              f"{MIN_AREA_M2:g} m²")
        x0, y0, x1, y1 = local.bounds
        if max(x1 - x0, y1 - y0) > MAX_EXTENT_M:
            raise RegionError(f"{name}: {max(x1 - x0, y1 - y0):.0f} m across, wider than "
                              f"the {MAX_EXTENT_M:g} m one plan covers")
        return region

    # --- geometry ------------------------------------------------------------------------

    def frame(self) -> LocalFrame:
        """The tangent plane the planner works in: at the circle's centre, else at the
        polygon's centroid (in degrees, which is inside any convex region)."""
        if self.circle is not None:
            return LocalFrame(self.circle.centre_lat_deg, self.circle.centre_lon_deg)
        c = self.polygon.centroid
        return LocalFrame(c.y, c.x)

    def local_polygon(self, frame: LocalFrame | None = None) -> Polygon:
        """The region in metres, x = east, y = north, in `frame` (default `self.frame()`)."""
        frame = frame or self.frame()

        def to_en(coords: Any) -> list[tuple[float, float]]:
            out = []
            for lon, lat, *_ in coords:
                n, e = frame.to_ne_m(lat, lon)
                out.append((e, n))
            return out

        return Polygon(to_en(self.polygon.exterior.coords),
                       [to_en(r.coords) for r in self.polygon.interiors])

    @property
    def area_m2(self) -> float:
        return float(self.local_polygon().area)

    @property
    def perimeter_m(self) -> float:
        """The outline's length (the exterior ring's; a circle's as its polygon)."""
        return float(self.local_polygon().exterior.length)

    # --- output --------------------------------------------------------------------------

    def to_geojson(self) -> dict[str, Any]:
        """A GeoJSON Feature: a Point with `radius_m` for a circle, else a Polygon."""
        props: dict[str, Any] = {"name": self.name, "role": "region"}
        if self.circle is not None:
            props["radius_m"] = self.circle.radius_m
            geometry = {"type": "Point",
                        "coordinates": [self.circle.centre_lon_deg, self.circle.centre_lat_deg]}
        else:
            rings = [self.polygon.exterior, *self.polygon.interiors]
            geometry = {"type": "Polygon",
                        "coordinates": [[[x, y] for x, y, *_ in r.coords] for r in rings]}
        return {"type": "Feature", "properties": props, "geometry": geometry}


def _props(feature: Mapping[str, Any]) -> Mapping[str, Any]:
    p = feature.get("properties")
    return p if isinstance(p, Mapping) else {}


def _is_region_feature(feature: Mapping[str, Any]) -> bool:
    g = feature.get("geometry")
    if not isinstance(g, Mapping):
        return False
    if g.get("type") in ("Polygon", "MultiPolygon"):
        return True
    return g.get("type") == "Point" and "radius_m" in _props(feature)


def _from_feature(feature: Mapping[str, Any], where: str, name: str | None) -> Region:
    props = feature.get("properties")
    if props is not None and not isinstance(props, Mapping):
        raise RegionError(f"{where}.properties: must be an object or null")
    props = props or {}
    geometry = feature.get("geometry")
    if not isinstance(geometry, Mapping):
        raise RegionError(f"{where}.geometry: a region Feature needs a geometry")
    feature_name = props.get("name", name or DEFAULT_NAME)
    if not isinstance(feature_name, str) or not feature_name:
        raise RegionError(f"{where}.properties.name: must be a non-empty string, "
                          f"not {feature_name!r}")
    return _from_geometry(geometry, props, f"{where}.geometry", feature_name)


def _from_geometry(geometry: Mapping[str, Any], props: Mapping[str, Any], where: str,
                   name: str) -> Region:
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    if kind == "Point":
        if "radius_m" not in props:
            raise RegionError(f"{where}: a Point is a region only as a Feature with "
                              "properties.radius_m (a circle)")
        pos = _position(coords, f"{where}.coordinates")
        radius = props["radius_m"]
        if not _is_number(radius):
            raise RegionError(f"{where[: -len('.geometry')]}.properties.radius_m: "
                              f"must be a number of metres, not {radius!r}")
        try:
            return Region.from_circle(pos[1], pos[0], radius, name)
        except RegionError as exc:
            raise RegionError(f"{where}: {exc}") from None
    if kind == "MultiPolygon":
        raise RegionError(f"{where}: a MultiPolygon is several spills; one ring encloses "
                          "one region (send each, or their outline, as a Polygon)")
    if kind != "Polygon":
        raise RegionError(f"{where}.type: {kind!r} is not a Polygon or a Point")
    if not isinstance(coords, list) or not coords:
        raise RegionError(f"{where}.coordinates: a Polygon needs a list of rings")
    rings = []
    for r, ring in enumerate(coords):
        if not isinstance(ring, list) or len(ring) < 4:
            raise RegionError(f"{where}.coordinates[{r}]: a linear ring needs at least 4 "
                              "positions (the first repeated last)")
        rings.append([_position(p, f"{where}.coordinates[{r}][{k}]")
                      for k, p in enumerate(ring)])
    try:
        return Region._checked(name, rings[0], rings[1:], "polygon")
    except RegionError as exc:
        raise RegionError(f"{where}: {exc}") from None


def _position(p: object, where: str) -> tuple[float, float]:
    """A GeoJSON position: [longitude, latitude, (altitude)]."""
    if not isinstance(p, list) or not 2 <= len(p) <= 3 or not all(_is_number(v) for v in p):
        raise RegionError(f"{where}: a position is [longitude, latitude] numbers, not {p!r}")
    lon, lat = float(p[0]), float(p[1])
    _check_lat_lon(lat, lon, where, geojson=True)
    return lon, lat


def _pairs(values: Sequence[tuple[float, float]], what: str) -> list[tuple[float, float]]:
    out = []
    for k, v in enumerate(values):
        if len(v) != 2:
            raise RegionError(f"{what}[{k}]: a vertex is (latitude, longitude), not {v!r}")
        out.append((v[0], v[1]))
    return out


def _check_lat_lon(lat: object, lon: object, where: str, geojson: bool = False) -> None:
    order = " (GeoJSON positions are [longitude, latitude])" if geojson else ""
    if not (_is_number(lat) and _is_number(lon)):
        raise RegionError(f"{where}: latitude/longitude must be numbers, not {lat!r}, {lon!r}")
    if not (math.isfinite(lat) and math.isfinite(lon)):  # type: ignore[arg-type]
        raise RegionError(f"{where}: latitude/longitude must be finite, not {lat}, {lon}")
    if not -90.0 < lat < 90.0:  # type: ignore[operator]
        raise RegionError(f"{where}: latitude {lat} outside -90..90{order}")
    if not -180.0 <= lon <= 180.0:  # type: ignore[operator]
        raise RegionError(f"{where}: longitude {lon} outside -180..180{order}")


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
