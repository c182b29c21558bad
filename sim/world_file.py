"""`corral sim --world FILE`: where a formation's boats start, its spill, and its booms.

A JSON object (schema version 1, `docs/world-file.md`):

    {
      "origin": {"lat_deg": 30.619, "lon_deg": -96.339},          optional
      "boom_length_m": 10.0,
      "boom_section_m": 0.5,                                       optional
      "boats": [{"lat_deg": 30.61905, "lon_deg": -96.33905,
                 "heading_deg": 90.0,                              optional, default 0
                 "boom_length_m": 12.0}, ...],                     optional, per boat
      "spill": {"circle": {"lat_deg": 30.619, "lon_deg": -96.339, "radius_m": 3.0},
                "particles": 200, "release": "start"}              optional
    }

or `"spill": {"polygon": [[lat, lon], [lat, lon], ...], "particles": 200}`.

Every error names the field (`boats[2].lat_deg: ...`) or, for JSON that does not parse,
the line and column; nothing is half-loaded.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from companion.geo import LocalFrame
from sim.world import DEFAULT_ORIGIN

try:  # shapely (a dependency) checks a polygon's edges; without it they go unchecked
    from shapely.geometry import Polygon as _Polygon
except ImportError:  # pragma: no cover
    _Polygon = None

MAX_BOATS = 50
"""The planner's range (2..50); one boat is allowed too, for a boom-less world."""
MAX_PARTICLES = 5000
MAX_RANGE_M = 10_000.0
"""Farther than this from the origin is a typo, not a spill: the tangent plane is the
simulator's world, and a boat 10 km out is beyond anything a formation spans."""
MAX_BOOM_M = 500.0
RELEASES = ("start", "ring_closed")


class WorldFileError(ValueError):
    """A world file that cannot be used, with the file and the field at fault."""


@dataclass(frozen=True)
class BoatStart:
    lat_deg: float
    lon_deg: float
    heading_deg: float
    """Clockwise from north, as MAVLink and the paper give it."""
    boom_length_m: float
    """The boom on this boat's stern reel."""


@dataclass(frozen=True)
class Spill:
    polygon_lat_lon_deg: tuple[tuple[float, float], ...] | None
    centre_lat_lon_deg: tuple[float, float] | None
    radius_m: float | None
    particles: int
    release: str = "start"
    """"start": in the water from the first step; "ring_closed": laid once the ring of
    booms is closed with every boom paid out (`Formation.release_oil_when_closed`)."""

    @classmethod
    def circle(cls, lat_deg: float, lon_deg: float, radius_m: float, particles: int,
               release: str = "start") -> Spill:
        return cls(None, (lat_deg, lon_deg), radius_m, particles, release)

    @classmethod
    def outline(cls, vertices_lat_lon_deg: list[tuple[float, float]], particles: int,
                release: str = "start") -> Spill:
        return cls(tuple(vertices_lat_lon_deg), None, None, particles, release)

    def polygon_en_m(self, frame: LocalFrame) -> list[tuple[float, float]]:
        """The spill's outline in the world's (east, north) metres; a circle as 64 sides."""
        if self.polygon_lat_lon_deg is not None:
            return [_en(frame, lat, lon) for lat, lon in self.polygon_lat_lon_deg]
        assert self.centre_lat_lon_deg is not None and self.radius_m is not None
        cx, cy = _en(frame, *self.centre_lat_lon_deg)
        r = self.radius_m
        return [(cx + r * math.cos(2 * math.pi * i / 64), cy + r * math.sin(2 * math.pi * i / 64))
                for i in range(64)]


@dataclass(frozen=True)
class WorldFile:
    origin_lat_deg: float
    origin_lon_deg: float
    boats: tuple[BoatStart, ...]
    spill: Spill | None
    boom_section_m: float

    def checked(self) -> WorldFile:
        """This world as `corral sim --world` would load it, or `WorldFileError`: for
        worlds built in code (the station, the demo) before they are written."""
        return parse_world(self.to_json(), "<world>")

    def to_json(self) -> str:
        """The file that loads back as this world (what the station or the demo writes)."""
        boats = [{"lat_deg": b.lat_deg, "lon_deg": b.lon_deg, "heading_deg": b.heading_deg,
                  "boom_length_m": b.boom_length_m} for b in self.boats]
        doc: dict[str, object] = {
            "origin": {"lat_deg": self.origin_lat_deg, "lon_deg": self.origin_lon_deg},
            "boom_length_m": self.boats[0].boom_length_m, "boom_section_m": self.boom_section_m,
            "boats": boats}
        if self.spill is not None:
            s = self.spill
            shape: dict[str, object] = (
                {"polygon": [list(p) for p in s.polygon_lat_lon_deg]}
                if s.polygon_lat_lon_deg is not None else
                {"circle": {"lat_deg": s.centre_lat_lon_deg[0],  # type: ignore[index]
                            "lon_deg": s.centre_lat_lon_deg[1],  # type: ignore[index]
                            "radius_m": s.radius_m}})
            doc["spill"] = {**shape, "particles": s.particles, "release": s.release}
        return json.dumps(doc, indent=1) + "\n"


def _en(frame: LocalFrame, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    north, east = frame.to_ne_m(lat_deg, lon_deg)
    return east, north


def load_world(path: Path) -> WorldFile:
    """Read and check a world file; `WorldFileError` names the file and the field."""
    try:
        text = path.read_text()
    except OSError as e:
        raise WorldFileError(f"{path}: {e.strerror}") from e
    except UnicodeDecodeError as e:
        raise WorldFileError(f"{path}: not UTF-8 text ({e.reason})") from e
    return parse_world(text, str(path))


def parse_world(text: str, source: str = "<world>") -> WorldFile:
    if not text.strip():
        raise WorldFileError(f"{source}: empty file (a JSON object with 'boats' is needed)")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise WorldFileError(f"{source}: line {e.lineno} column {e.colno}: {e.msg}") from e
    try:
        return _World(doc).build()
    except _FieldError as e:
        raise WorldFileError(f"{source}: {e.field}: {e.message}") from e


class _FieldError(Exception):
    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


def _object(value: object, field: str, required: set[str], optional: set[str]) -> dict:
    if not isinstance(value, dict):
        raise _FieldError(field, f"expected an object, got {_kind(value)}")
    unknown = sorted(set(value) - required - optional)
    if unknown:
        known = ", ".join(sorted(required | optional))
        raise _FieldError(f"{field}.{unknown[0]}" if field else unknown[0],
                          f"unknown key (known: {known})")
    for key in sorted(required):
        if key not in value:
            raise _FieldError(f"{field}.{key}" if field else key, "missing")
    return value


def _number(value: object, field: str, low: float = -math.inf, high: float = math.inf,
            low_inclusive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _FieldError(field, f"expected a number, got {_kind(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise _FieldError(field, f"must be finite, got {x}")
    if x < low or (x == low and not low_inclusive) or x > high:
        bracket = "[" if low_inclusive else "("
        raise _FieldError(field, f"{x:g} is outside {bracket}{low:g}, {high:g}]")
    return x


def _integer(value: object, field: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _FieldError(field, f"expected an integer, got {_kind(value)}")
    if not low <= value <= high:
        raise _FieldError(field, f"{value} is outside [{low}, {high}]")
    return value


def _kind(value: object) -> str:
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(value), repr(value))


class _World:
    """One pass over the parsed document, each field checked where it is read."""

    def __init__(self, doc: object) -> None:
        self.doc = _object(doc, "", {"boats", "boom_length_m"},
                           {"origin", "boom_section_m", "spill"})

    def build(self) -> WorldFile:
        doc = self.doc
        lat0, lon0 = DEFAULT_ORIGIN
        if "origin" in doc:
            o = _object(doc["origin"], "origin", {"lat_deg", "lon_deg"}, set())
            lat0 = _number(o["lat_deg"], "origin.lat_deg", -89.0, 89.0)
            lon0 = _number(o["lon_deg"], "origin.lon_deg", -180.0, 180.0)
        self.frame = LocalFrame(lat0, lon0)
        boom_m = _number(doc["boom_length_m"], "boom_length_m", 0.0, MAX_BOOM_M,
                         low_inclusive=False)
        section_m = _number(doc.get("boom_section_m", 0.5), "boom_section_m", 0.1, 5.0)
        boats_doc = doc["boats"]
        if not isinstance(boats_doc, list):
            raise _FieldError("boats", f"expected an array, got {_kind(boats_doc)}")
        if not 1 <= len(boats_doc) <= MAX_BOATS:
            raise _FieldError("boats", f"{len(boats_doc)} boats; 1..{MAX_BOATS} allowed")
        boats = tuple(self._boat(b, f"boats[{i}]", boom_m, section_m)
                      for i, b in enumerate(boats_doc))
        spill = self._spill(doc["spill"]) if "spill" in doc else None
        return WorldFile(lat0, lon0, boats, spill, section_m)

    def _position(self, lat: object, lon: object, field: str) -> tuple[float, float]:
        lat_deg = _number(lat, f"{field}lat_deg", -89.0, 89.0)
        lon_deg = _number(lon, f"{field}lon_deg", -180.0, 180.0)
        north, east = self.frame.to_ne_m(lat_deg, lon_deg)
        if math.hypot(north, east) > MAX_RANGE_M:
            raise _FieldError(f"{field}lat_deg", f"{math.hypot(north, east) / 1000:.1f} km from "
                              f"the origin; at most {MAX_RANGE_M / 1000:g} km")
        return lat_deg, lon_deg

    def _boat(self, b: object, field: str, boom_m: float, section_m: float) -> BoatStart:
        b = _object(b, field, {"lat_deg", "lon_deg"}, {"heading_deg", "boom_length_m"})
        lat, lon = self._position(b["lat_deg"], b["lon_deg"], f"{field}.")
        heading = _number(b.get("heading_deg", 0.0), f"{field}.heading_deg", -360.0, 360.0)
        length = boom_m
        if "boom_length_m" in b:
            length = _number(b["boom_length_m"], f"{field}.boom_length_m", 0.0, MAX_BOOM_M,
                             low_inclusive=False)
        if length < section_m:
            raise _FieldError(f"{field}.boom_length_m" if "boom_length_m" in b
                              else "boom_length_m",
                              f"{length:g} m is shorter than one section ({section_m:g} m)")
        return BoatStart(lat, lon, heading % 360.0, length)

    def _spill(self, s: object) -> Spill:
        s = _object(s, "spill", {"particles"}, {"circle", "polygon", "release"})
        particles = _integer(s["particles"], "spill.particles", 0, MAX_PARTICLES)
        release = s.get("release", "start")
        if release not in RELEASES:
            raise _FieldError("spill.release", f"{release!r} is not one of "
                              f"{', '.join(map(repr, RELEASES))}")
        if ("circle" in s) == ("polygon" in s):
            raise _FieldError("spill", "give exactly one of 'circle' and 'polygon'")
        if "circle" in s:
            c = _object(s["circle"], "spill.circle", {"lat_deg", "lon_deg", "radius_m"}, set())
            centre = self._position(c["lat_deg"], c["lon_deg"], "spill.circle.")
            radius = _number(c["radius_m"], "spill.circle.radius_m", 0.0, 1000.0,
                             low_inclusive=False)
            return Spill(None, centre, radius, particles, release)
        poly = s["polygon"]
        if not isinstance(poly, list):
            raise _FieldError("spill.polygon", f"expected an array, got {_kind(poly)}")
        if len(poly) < 3:
            raise _FieldError("spill.polygon", f"{len(poly)} vertices; at least 3 needed")
        vertices = []
        for i, v in enumerate(poly):
            field = f"spill.polygon[{i}]"
            if not isinstance(v, list) or len(v) != 2:
                raise _FieldError(field, f"expected [lat_deg, lon_deg], got {_kind(v)}"
                                  if not isinstance(v, list) else
                                  f"expected [lat_deg, lon_deg], got {len(v)} numbers")
            vertices.append(self._position(v[0], v[1], f"{field}."))
        if vertices[0] == vertices[-1]:
            vertices.pop()  # a closed ring, GeoJSON-style
        en = [_en(self.frame, lat, lon) for lat, lon in vertices]
        area = 0.5 * sum(x0 * y1 - x1 * y0
                         for (x0, y0), (x1, y1) in zip(en, en[1:] + en[:1], strict=True))
        if len(vertices) < 3 or abs(area) < 1e-3:
            raise _FieldError("spill.polygon", "encloses no area")
        if _Polygon is not None and not _Polygon(en).is_valid:
            raise _FieldError("spill.polygon", "its edges cross (give the outline in order)")
        return Spill(tuple(vertices), None, None, particles, release)
