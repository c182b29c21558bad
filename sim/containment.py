"""Ground truth of containment: the ring the booms make, and how much oil is inside it.

A boom runs from its giver's stern reel to its receiver's bow; the receiver's own boom
(if it gave one) starts at its stern, so a closed chain of booms and the hulls between
them is one closed line: boom k's points, then boom k+1's, round to the first. The ring
is that polygon (east, north metres in the world frame, the hull from bow to stern
included: oil does not pass through a hull either). While no chain of booms closes on
itself there is no ring.

Works on `BoomLine`s (what the recorder writes, so a report can be worked out from a
recording) or on the live booms of a `sim.formation.Formation`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from companion.geo import LocalFrame
from sim.fleet import Boom, inside

try:  # shapely when installed (the planner's dependency); the even-odd rule otherwise
    import shapely
    from shapely.geometry import LineString
except ImportError:  # pragma: no cover - shapely is a dependency
    shapely = None


@dataclass(frozen=True)
class BoomLine:
    giver: int
    """Boat index (system id − 1) whose stern reel the boom comes from."""
    receiver: int
    """Boat index whose bow the boom's end is latched to."""
    points_en_m: tuple[tuple[float, float], ...]
    """From the giver's stern to the receiver's bow (east, north m)."""
    deployed_m: float
    length_m: float


def boom_lines(booms: Iterable[Boom]) -> list[BoomLine]:
    """The booms as they lie now."""
    return [BoomLine(b.a.index, b.b.index, tuple(b.points_en_m()), b.deployed_m,
                     b.max_sections * b.section_m) for b in booms]


def lines_from_record(record: dict) -> list[BoomLine]:
    """The booms of one `formation.jsonl` line (`sim.recorder`: system ids there, boat
    indices here), to work the ring out again from a recording."""
    return [BoomLine(b["giver"] - 1, b["receiver"] - 1,
                     tuple((float(x), float(y)) for x, y in b["points_en_m"]),
                     float(b["deployed_m"]), float(b["length_m"]))
            for b in record.get("booms", [])]


def to_lat_lon(points_en_m: Sequence[tuple[float, float]],
               frame: LocalFrame) -> list[tuple[float, float]]:
    """(east, north) metres in the world's frame as (lat, lon) degrees, for the map."""
    return [frame.to_lat_lon(north, east) for east, north in points_en_m]


def ring_order(booms: Sequence[BoomLine]) -> list[BoomLine] | None:
    """The booms of the largest closed chain, in order round it; None while none closes.

    Every reel gives one boom and every bow takes one, so following each boom from its
    receiver to the boom that receiver gave walks a path or a cycle."""
    given = {b.giver: b for b in booms}
    best: list[BoomLine] | None = None
    seen: set[int] = set()
    for start in booms:
        if start.giver in seen:
            continue
        chain, boom = [start], given.get(start.receiver)
        seen.add(start.giver)
        while boom is not None and boom is not start and boom.giver not in seen:
            chain.append(boom)
            seen.add(boom.giver)
            boom = given.get(boom.receiver)
        if boom is start and (best is None or len(chain) > len(best)):
            best = chain
    return best


def ring_polygon(booms: Sequence[BoomLine]) -> list[tuple[float, float]] | None:
    """The closed ring's outline (east, north m), or None while the chain is open."""
    order = ring_order(booms)
    if order is None:
        return None
    return [p for boom in order for p in boom.points_en_m]


def fraction_inside(polygon: Sequence[tuple[float, float]] | None,
                    points_en_m: np.ndarray) -> float:
    """Share of the points (an n × 2 array, east, north) the ring's line encloses; 0 without
    one.

    Oil is held when it cannot reach open water without crossing a boom or a hull, so a
    point counts when it lies in any bounded face of the outline. A boom that loops
    round its own reel, or sags across its neighbour, wraps some water twice: the
    even-odd rule calls that water outside, though the oil in it is trapped (the river
    run showed 95 % of a held slick in such a pocket by a boat's stern)."""
    pts = np.asarray(points_en_m, float).reshape(-1, 2)
    if polygon is None or len(polygon) < 3 or len(pts) == 0:
        return 0.0
    area = enclosed_area(polygon)
    if area is None:
        return float(inside(pts, list(polygon)).mean())
    return float(shapely.contains_xy(area, pts[:, 0], pts[:, 1]).mean())


def enclosed_area(polygon: Sequence[tuple[float, float]]):  # type: ignore[no-untyped-def]
    """The water the closed outline walls in: the union of the bounded faces its line
    makes once noded at every crossing (shapely), or None without shapely."""
    if shapely is None:  # pragma: no cover - shapely is a dependency
        return None
    outline = LineString([*polygon, polygon[0]])
    faces = shapely.get_parts(shapely.polygonize([shapely.unary_union(outline)]))
    return shapely.unary_union(faces)


@dataclass(frozen=True)
class Containment:
    """One moment's answer: the ring (or None) and the share of the oil inside it."""

    time_s: float
    ring_en_m: list[tuple[float, float]] | None
    fraction_inside: float
    booms: list[BoomLine]

    @property
    def closed(self) -> bool:
        return self.ring_en_m is not None


def measure(time_s: float, booms: Iterable[Boom], oil_en_m: np.ndarray) -> Containment:
    """The ring from the live booms, and the oil inside it."""
    lines = boom_lines(booms)
    ring = ring_polygon(lines)
    return Containment(time_s, ring, fraction_inside(ring, oil_en_m), lines)
