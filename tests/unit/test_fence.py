"""Fence geometry against hand calculations: zones from MAVLink fence items, and margins."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.fence import Circle, Fence, FenceError, Polygon
from companion.geo import LocalFrame
from mission.items import (
    FENCE_CIRCLE_EXCLUSION,
    FENCE_CIRCLE_INCLUSION,
    FENCE_POLYGON_VERTEX_EXCLUSION,
    FENCE_POLYGON_VERTEX_INCLUSION,
    MissionItem,
    MissionType,
)

ORIGIN = LocalFrame(30.6190, -96.3390)


def fence_item(seq: int, command: int, param1: float, north_m: float,
               east_m: float) -> MissionItem:
    lat, lon = ORIGIN.to_lat_lon(north_m, east_m)
    return MissionItem(seq, mavlink.MAV_FRAME_GLOBAL_INT, command, 0, 1, param1, 0.0, 0.0, 0.0,
                       round(lat * 1e7), round(lon * 1e7), 0.0, MissionType.FENCE)


def square(seq0: int, command: int, half_m: float, center=(0.0, 0.0)) -> list[MissionItem]:
    n0, e0 = center
    corners = [(-half_m, -half_m), (-half_m, half_m), (half_m, half_m), (half_m, -half_m)]
    return [fence_item(seq0 + k, command, 4, n0 + n, e0 + e) for k, (n, e) in enumerate(corners)]


def at(north_m: float, east_m: float) -> tuple[float, float]:
    return ORIGIN.to_lat_lon(north_m, east_m)


def test_a_square_inclusion_fence_is_breached_within_the_margin_of_its_edge() -> None:
    fence = Fence.from_items(square(0, FENCE_POLYGON_VERTEX_INCLUSION, 30.0))
    assert fence is not None and len(fence.zones) == 1
    assert fence.breach(*at(0.0, 0.0), margin_m=5.0) is None
    assert fence.breach(*at(24.0, 0.0), margin_m=5.0) is None  # 6 m from the edge
    breach = fence.breach(*at(27.0, 0.0), margin_m=5.0)  # 3 m from the edge: 2 m past margin
    assert breach is not None and breach.depth_m == pytest.approx(2.0, abs=0.01)
    assert breach.describe() == "outside inclusion polygon 1"
    outside = fence.breach(*at(40.0, 40.0), margin_m=0.0)  # 10√2 m past the corner
    assert outside is not None and outside.depth_m == pytest.approx(10 * math.sqrt(2), abs=0.01)


def test_an_exclusion_circle_is_breached_within_its_radius_plus_the_margin() -> None:
    fence = Fence.from_items([fence_item(0, FENCE_CIRCLE_EXCLUSION, 10.0, 40.0, 0.0)])
    assert fence is not None
    assert fence.breach(*at(24.0, 0.0), margin_m=5.0) is None  # 16 m from the centre
    breach = fence.breach(*at(27.0, 0.0), margin_m=5.0)  # 13 m: 2 m inside radius + margin
    assert breach is not None and breach.depth_m == pytest.approx(2.0, abs=0.01)
    assert breach.describe() == "inside exclusion circle 1"


def test_every_inclusion_zone_must_hold_the_boat_and_every_exclusion_zone_must_not() -> None:
    items = [*square(0, FENCE_POLYGON_VERTEX_INCLUSION, 50.0),
             fence_item(4, FENCE_CIRCLE_INCLUSION, 30.0, 20.0, 0.0),
             *square(5, FENCE_POLYGON_VERTEX_EXCLUSION, 5.0, center=(20.0, 0.0))]
    fence = Fence.from_items(items)
    assert fence is not None
    assert [type(z) for z in fence.zones] == [Polygon, Circle, Polygon]
    assert fence.breach(*at(0.0, 10.0), margin_m=0.0) is None
    # inside the square but 32 m from the circle's centre
    assert fence.breach(*at(-12.0, 0.0), margin_m=0.0).describe() == "outside inclusion circle 2"
    assert fence.breach(*at(20.0, 1.0), margin_m=0.0).describe() == "inside exclusion polygon 3"


def test_a_concave_polygon_excludes_its_notch() -> None:
    # A U shape: the notch (north 10..30, east -10..10) is outside.
    shape = [(0, -30), (0, 30), (30, 30), (30, 10), (10, 10), (10, -10), (30, -10), (30, -30)]
    items = [fence_item(k, FENCE_POLYGON_VERTEX_INCLUSION, len(shape), n, e)
             for k, (n, e) in enumerate(shape)]
    fence = Fence.from_items(items)
    assert fence is not None
    assert fence.breach(*at(20.0, 20.0), margin_m=0.0) is None
    assert fence.breach(*at(20.0, 0.0), margin_m=0.0) is not None  # in the notch


@pytest.mark.parametrize(("items", "message"), [
    ([fence_item(0, FENCE_POLYGON_VERTEX_INCLUSION, 2, 0, 0),
      fence_item(1, FENCE_POLYGON_VERTEX_INCLUSION, 2, 0, 10)], "at least 3"),
    (square(0, FENCE_POLYGON_VERTEX_INCLUSION, 10.0)[:3], "consecutive"),
    ([fence_item(0, FENCE_CIRCLE_INCLUSION, 0.0, 0, 0)], "radius"),
])
def test_items_that_do_not_make_zones_are_refused_with_a_reason(items, message) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(FenceError, match=message):
        Fence.from_items(items)


def test_no_items_is_no_fence() -> None:
    assert Fence.from_items([]) is None
