"""The geofence: the uploaded fence items as zones in metres, and where the boat stands.

MAVLink's fence microservice (MAV_MISSION_TYPE_FENCE) sends four kinds of item:

* `MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION` / `_EXCLUSION`: one vertex each; param1
  is the number of vertices of the polygon it belongs to, and a polygon's vertices are
  consecutive items (a polygon needs at least 3);
* `MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION` / `_EXCLUSION`: one circle each, param1 its radius
  in metres.

The boat must stay inside every inclusion zone and outside every exclusion zone (as
ArduPilot's polygon fence judges several inclusion zones: outside any one is a breach).
A margin shrinks each inclusion zone and grows each exclusion zone by that many metres,
so a breach is declared while there is still that much water between the boat and the
real line, room for her to stop.

Geometry is planar in a local north-east frame about the fence's first point
(`geo.LocalFrame`): a fence is hundreds of metres across, where the flat-earth error is
millimetres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

from companion.geo import LocalFrame
from mission.items import (
    FENCE_CIRCLE_EXCLUSION,
    FENCE_CIRCLE_INCLUSION,
    FENCE_POLYGON_VERTEX_EXCLUSION,
    FENCE_POLYGON_VERTEX_INCLUSION,
    MissionItem,
)

POLYGON_COMMANDS = (FENCE_POLYGON_VERTEX_INCLUSION, FENCE_POLYGON_VERTEX_EXCLUSION)
INCLUSION_COMMANDS = (FENCE_POLYGON_VERTEX_INCLUSION, FENCE_CIRCLE_INCLUSION)
MIN_POLYGON_AREA_M2 = 1.0
"""Less is points in a line (or on top of each other): no boat fits, so an inclusion zone
would be a breach wherever she is, and an exclusion zone would guard nothing."""


class FenceError(ValueError):
    """A fence list whose items do not make zones (a short polygon, a bad radius)."""


@dataclass(frozen=True)
class Polygon:
    vertices_ne_m: tuple[tuple[float, float], ...]
    inclusion: bool

    def contains(self, north_m: float, east_m: float) -> bool:
        """Even-odd ray crossing: count the edges a ray due east from the point crosses."""
        inside = False
        v = self.vertices_ne_m
        for (n1, e1), (n2, e2) in zip(v, v[1:] + v[:1], strict=True):
            if (n1 > north_m) != (n2 > north_m):
                e_cross = e1 + (north_m - n1) * (e2 - e1) / (n2 - n1)
                if east_m < e_cross:
                    inside = not inside
        return inside

    def spread_m2(self) -> float:
        """Σ |(v_i − v_0) × (v_{i+1} − v_0)| / 2 over the fan from the first vertex: the
        area for a simple polygon, more for a self-intersecting one (whose lobes' signed
        areas may cancel in the shoelace formula), zero only for points in a line."""
        v = self.vertices_ne_m
        n0, e0 = v[0]
        return sum(abs((n1 - n0) * (e2 - e0) - (n2 - n0) * (e1 - e0))
                   for (n1, e1), (n2, e2) in pairwise(v[1:])) / 2.0

    def distance_to_edge_m(self, north_m: float, east_m: float) -> float:
        """Shortest distance from the point to the polygon's boundary."""
        v = self.vertices_ne_m
        return min(_segment_distance_m(north_m, east_m, a, b)
                   for a, b in zip(v, v[1:] + v[:1], strict=True))

    def signed_distance_m(self, north_m: float, east_m: float) -> float:
        """Distance to the boundary, positive inside the polygon, negative outside."""
        d = self.distance_to_edge_m(north_m, east_m)
        return d if self.contains(north_m, east_m) else -d


@dataclass(frozen=True)
class Circle:
    center_ne_m: tuple[float, float]
    radius_m: float
    inclusion: bool

    def signed_distance_m(self, north_m: float, east_m: float) -> float:
        """Distance to the circle, positive inside, negative outside."""
        return self.radius_m - math.hypot(north_m - self.center_ne_m[0],
                                          east_m - self.center_ne_m[1])


Zone = Polygon | Circle


def _segment_distance_m(n: float, e: float, a: tuple[float, float],
                        b: tuple[float, float]) -> float:
    """Distance from (n, e) to the segment a-b: to the foot of the perpendicular, clamped
    to the segment's ends."""
    dn, de = b[0] - a[0], b[1] - a[1]
    length2 = dn * dn + de * de
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((n - a[0]) * dn + (e - a[1]) * de) / length2))
    return math.hypot(n - (a[0] + t * dn), e - (a[1] + t * de))


@dataclass(frozen=True)
class Breach:
    zone_index: int
    """Which zone, counted from 1 in upload order."""
    zone: Zone
    depth_m: float
    """How far past the margin line the boat is (≥ 0)."""

    def describe(self) -> str:
        kind = "polygon" if isinstance(self.zone, Polygon) else "circle"
        where = "outside inclusion" if self.zone.inclusion else "inside exclusion"
        return f"{where} {kind} {self.zone_index}"


class Fence:
    """The zones of one uploaded fence, in a frame about its first point."""

    def __init__(self, frame: LocalFrame, zones: tuple[Zone, ...]) -> None:
        self.frame = frame
        self.zones = zones

    @classmethod
    def from_items(cls, items: list[MissionItem]) -> Fence | None:
        """The zones the fence items describe; None for an empty list.

        Raises `FenceError` for items that do not form zones.
        """
        if not items:
            return None
        try:
            frame = LocalFrame(items[0].lat_deg, items[0].lon_deg)
        except ValueError as e:  # a pole: no north and east there
            raise FenceError(f"fence item {items[0].seq}: {e}") from None
        zones: list[Zone] = []
        i = 0
        while i < len(items):
            first = items[i]
            inclusion = first.command in INCLUSION_COMMANDS
            if first.command in POLYGON_COMMANDS:
                count = first.param1
                if not (math.isfinite(count) and count == int(count) and count >= 3):
                    raise FenceError(f"fence item {first.seq}: a polygon needs at least 3 "
                                     f"vertices, param1 says {count:g}")
                group = items[i:i + int(count)]
                if len(group) < count or any(it.command != first.command or it.param1 != count
                                             for it in group):
                    raise FenceError(f"fence item {first.seq}: polygon of {int(count)} "
                                     f"vertices is not {int(count)} consecutive vertices")
                polygon = Polygon(tuple(frame.to_ne_m(it.lat_deg, it.lon_deg)
                                        for it in group), inclusion)
                if polygon.spread_m2() < MIN_POLYGON_AREA_M2:
                    raise FenceError(f"fence item {first.seq}: polygon of {int(count)} "
                                     f"vertices encloses no water "
                                     f"({polygon.spread_m2():.2g} m², points in a line?)")
                zones.append(polygon)
                i += int(count)
            elif first.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
                if not (math.isfinite(first.param1) and first.param1 > 0):
                    raise FenceError(f"fence item {first.seq}: circle radius {first.param1:g} m")
                zones.append(Circle(frame.to_ne_m(first.lat_deg, first.lon_deg),
                                    first.param1, inclusion))
                i += 1
            else:
                raise FenceError(f"fence item {first.seq}: command {first.command} is no fence")
        return cls(frame, tuple(zones))

    def breach(self, lat_deg: float, lon_deg: float, margin_m: float) -> Breach | None:
        """The deepest zone the point breaches once each zone is moved in by `margin_m`
        (inclusion zones shrunk, exclusion zones grown); None when it breaches none."""
        n, e = self.frame.to_ne_m(lat_deg, lon_deg)
        worst: Breach | None = None
        for k, zone in enumerate(self.zones, start=1):
            inside_m = zone.signed_distance_m(n, e)
            # inclusion: breached when less than the margin inside; exclusion: when less
            # than the margin outside (inside_m > -margin)
            depth = margin_m - inside_m if zone.inclusion else inside_m + margin_m
            if depth > 0 and (worst is None or depth > worst.depth_m):
                worst = Breach(k, zone, depth)
        return worst
