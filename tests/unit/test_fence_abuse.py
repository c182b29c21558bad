"""Fence uploads a careless planner could send: NaN or infinite vertex counts, polygons
with no area, coordinates at the ends of the globe. Each is refused with a reason or
judged; none raises out of the failsafe loop."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.fence import Fence, FenceError
from mission.items import (
    FENCE_CIRCLE_EXCLUSION,
    FENCE_POLYGON_VERTEX_EXCLUSION,
    FENCE_POLYGON_VERTEX_INCLUSION,
    MissionItem,
    MissionResult,
    MissionType,
    check_item,
)
from tests.unit.test_failsafe import Scene, upload_fence
from tests.unit.test_fence import at, fence_item, square


def line(command: int, n: int = 3) -> list[MissionItem]:
    """n vertices along one line due north, 20 m apart: no area."""
    return [fence_item(k, command, n, 20.0 * k, 0.0) for k in range(n)]


@pytest.mark.parametrize(("items", "message"), [
    ([fence_item(k, FENCE_POLYGON_VERTEX_INCLUSION, math.nan, 10 * k, k * k)
      for k in range(3)], "at least 3"),
    ([fence_item(k, FENCE_POLYGON_VERTEX_INCLUSION, math.inf, 10 * k, k * k)
      for k in range(3)], "at least 3"),
    (line(FENCE_POLYGON_VERTEX_INCLUSION), "no water"),
    (line(FENCE_POLYGON_VERTEX_EXCLUSION, 4), "no water"),
    ([MissionItem(0, mavlink.MAV_FRAME_GLOBAL_INT, FENCE_CIRCLE_EXCLUSION, 0, 1, 10.0, 0.0,
                  0.0, 0.0, 900_000_000, 0, 0.0, MissionType.FENCE)], "no local frame"),
    ([fence_item(k, FENCE_POLYGON_VERTEX_INCLUSION, 3, 5.0, 5.0) for k in range(3)],
     "no water"),
])
def test_a_polygon_of_no_count_or_no_area_is_refused_with_a_reason(items, message) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(FenceError, match=message):
        Fence.from_items(items)


def test_a_nan_vertex_count_uploaded_is_reported_and_the_loop_runs_on() -> None:
    """check_item lets NaN through (the spec's "unset"); before, int(NaN) raised in the
    failsafe loop."""
    items = [fence_item(k, FENCE_POLYGON_VERTEX_INCLUSION, math.nan, 10 * k, k * k)
             for k in range(3)]
    assert all(check_item(it, MissionType.FENCE) is MissionResult.ACCEPTED for it in items)
    scene = Scene()
    try:
        upload_fence(scene.ap, items)
        scene.run(2.0)
        assert any(t.startswith("Fence not enforced") for t in scene.texts())
    finally:
        scene.close()


def test_a_fence_of_points_in_a_line_is_not_a_breach_wherever_she_is() -> None:
    """Before, a zero-area inclusion polygon was a breach everywhere: RTL on upload."""
    scene = Scene()
    try:
        upload_fence(scene.ap, line(FENCE_POLYGON_VERTEX_INCLUSION))
        scene.run(3.0)
        assert any(t.startswith("Fence not enforced") for t in scene.texts())
        assert scene.ap.failsafes.reason("Fence") is None
    finally:
        scene.close()


def test_a_self_intersecting_bow_tie_holds_its_two_lobes_by_the_even_odd_rule() -> None:
    # (0,0) (20,20) (20,0) (0,20): two triangles meeting at (10,10)
    pts = [(0.0, 0.0), (20.0, 20.0), (20.0, 0.0), (0.0, 20.0)]
    fence = Fence.from_items([fence_item(k, FENCE_POLYGON_VERTEX_INCLUSION, 4, n, e)
                              for k, (n, e) in enumerate(pts)])
    assert fence is not None
    assert fence.breach(*at(15.0, 10.0), margin_m=0.0) is None  # in the north lobe
    assert fence.breach(*at(5.0, 10.0), margin_m=0.0) is None  # in the south lobe
    assert fence.breach(*at(10.0, 3.0), margin_m=0.0) is not None  # between the lobes


LAT_E7 = st.integers(-900_000_000, 900_000_000)
LON_E7 = st.integers(-1_800_000_000, 1_800_000_000)
PARAM = st.floats(allow_nan=True, allow_infinity=False, width=32)


@st.composite
def fence_items(draw: st.DrawFn) -> list[MissionItem]:
    n = draw(st.integers(1, 8))
    command = draw(st.sampled_from([FENCE_POLYGON_VERTEX_INCLUSION, FENCE_CIRCLE_EXCLUSION]))
    p1 = draw(st.one_of(st.just(float(n)), PARAM))
    return [MissionItem(k, mavlink.MAV_FRAME_GLOBAL_INT, command, 0, 1, p1, 0.0, 0.0, 0.0,
                        draw(LAT_E7), draw(LON_E7), 0.0, MissionType.FENCE)
            for k in range(n)]


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(fence_items(), LAT_E7, LON_E7, st.floats(0.0, 100.0))
def test_any_accepted_fence_items_make_zones_or_a_fence_error(items, lat, lon, margin) -> None:  # type: ignore[no-untyped-def]
    if any(check_item(it, MissionType.FENCE) is not MissionResult.ACCEPTED for it in items):
        return
    try:
        fence = Fence.from_items(items)
    except FenceError:
        return
    assert fence is not None
    breach = fence.breach(lat * 1e-7, lon * 1e-7, margin)
    assert breach is None or breach.depth_m > 0


def test_square_still_loads() -> None:
    assert Fence.from_items(square(0, FENCE_POLYGON_VERTEX_INCLUSION, 0.6)) is not None
