"""The formation planner against hand calculations and geometric truth.

Distances are measured here with pymap3d's geodetic2enu (not the planner's own frame),
and the expected figures are worked out by hand in each test's comments.
"""

from __future__ import annotations

import itertools
import math

import pymap3d
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon

from autopilot_bridge.dialect import mavlink as M
from mission import chain
from mission.items import MissionResult, MissionType, check_item, check_plan
from mission.planner import (
    CLEARANCE_M,
    CLOSE_SLACK_M,
    BoatStart,
    FormationPlan,
    PlanError,
    boom_sag_m,
    largest_circle_radius_m,
    plan_formation,
)
from mission.regions import Region

LAT0, LON0 = 30.6190, -96.3390
CLEAR = CLEARANCE_M  # 2 m


def at(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, LAT0, LON0, 0.0)
    return float(lat), float(lon)


def en(lat: float, lon: float) -> tuple[float, float]:
    e, n, _ = pymap3d.geodetic2enu(lat, lon, 0.0, LAT0, LON0, 0.0)
    return float(e), float(n)


def boats_at(points_ne: list[tuple[float, float]], first_id: int = 1) -> list[BoatStart]:
    return [BoatStart(first_id + i, *at(n, e)) for i, (n, e) in enumerate(points_ne)]


def stations_en(plan: FormationPlan) -> list[tuple[float, float]]:
    return [en(*plan.stations[s]) for s in plan.order]


def chords_en(plan: FormationPlan) -> list[LineString]:
    pts = stations_en(plan)
    return [LineString([pts[k], pts[(k + 1) % len(pts)]]) for k in range(len(pts))]


def square(half_m: float) -> Region:
    return Region.from_polygon([at(-half_m, -half_m), at(-half_m, half_m), at(half_m, half_m),
                                at(half_m, -half_m)], name="square")


# --- hand calculations ------------------------------------------------------------------

def test_circle_stations_divide_the_circumference_and_chords_clear_the_spill() -> None:
    # R = 20 m, N = 6: the chord's distance from the centre is R' cos(π/6), which must be
    # R + 2 m, so R' = 22 / 0.866025 = 25.4034 m; arcs 2πR'/6 = 26.602 m; chords
    # 2R' sin(π/6) = R' = 25.403 m, under 0.8 × 40 m.
    r_prime = 22.0 / math.cos(math.pi / 6)
    assert r_prime == pytest.approx(25.4034, abs=1e-4)
    plan = plan_formation(Region.from_circle(LAT0, LON0, 20.0),
                          boats_at([(-60.0, 5.0 * i) for i in range(6)]), 40.0, 6)
    assert plan.perimeter_m == pytest.approx(2 * math.pi * r_prime, abs=1e-6)
    assert plan.spacing_m == pytest.approx(2 * math.pi * r_prime / 6, abs=1e-6)
    assert plan.margin_m == pytest.approx(r_prime - 20.0, abs=1e-6)
    pts = stations_en(plan)
    for e, n in pts:
        assert math.hypot(e, n) == pytest.approx(r_prime, abs=1e-3)
    for line in chords_en(plan):
        assert line.length == pytest.approx(r_prime, abs=1e-3)
        assert line.distance(Point(0, 0)) == pytest.approx(22.0, abs=1e-3)


def test_square_stations_sit_mid_corner_with_the_gap_on_the_upstream_side() -> None:
    # A 40 m square, 4 boats, current to the north. The gap is centred on the south side;
    # a quarter of the outline (8·20 + 2πm)/4 on from there is the middle of a corner
    # arc, so the stations are the corners pushed out diagonally by m: (±(20 + m/√2), ±...).
    # The chords run parallel to the sides, m/√2 off them: m = 2√2 = 2.828 m, chords 44 m.
    plan = plan_formation(square(20.0), boats_at([(-60.0, 5.0 * i) for i in range(4)]),
                          60.0, 4, current_toward_rad=0.0, allow_for_sag=False)
    assert plan.margin_m == pytest.approx(2 * math.sqrt(2), abs=0.01)
    assert plan.perimeter_m == pytest.approx(160 + 2 * math.pi * 2 * math.sqrt(2), abs=0.05)
    assert plan.chords_m == pytest.approx([44.0] * 4, abs=0.01)
    expected = [(22.0, -22.0), (22.0, 22.0), (-22.0, 22.0), (-22.0, -22.0)]  # (e, n): SE first
    for (e, n), (ex, ny) in zip(stations_en(plan), expected, strict=True):
        assert (e, n) == pytest.approx((ex, ny), abs=0.01)
    gap = chords_en(plan)[-1]  # P_3 (SW) to P_0 (SE): the south side, where the current is from
    assert gap.centroid.y == pytest.approx(-22.0, abs=0.01)


@pytest.mark.parametrize("toward_deg", [0.0, 90.0, 200.0, 315.0])
def test_last_gap_is_centred_on_the_upstream_point_of_a_circle(toward_deg: float) -> None:
    # The current flows toward bearing θ; upstream is θ + 180°. The gap's midpoint lies on
    # that bearing from the centre, R' cos(π/N) out.
    plan = plan_formation(Region.from_circle(LAT0, LON0, 15.0),
                          boats_at([(40.0, 4.0 * i) for i in range(8)]), 30.0, 8,
                          current_toward_rad=math.radians(toward_deg), allow_for_sag=False)
    mid = chords_en(plan)[-1].interpolate(0.5, normalized=True)
    up = math.radians(toward_deg + 180.0)
    r_mid = 17.0  # R + clearance, by construction of R'
    assert (mid.x, mid.y) == pytest.approx((r_mid * math.sin(up), r_mid * math.cos(up)),
                                           abs=1e-3)


def test_a_booms_sag_by_hand() -> None:
    # A shallow parabola of depth d over chord c is c + 8d²/(3c) long: 10 m over 6.5 m
    # gives d² = 3·6.5·3.5/8 = 8.53125, d = 2.9208 m (the river run showed about 2.9 m).
    assert boom_sag_m(6.5, 10.0) == pytest.approx(2.9208, abs=1e-4)
    assert boom_sag_m(10.0, 10.0) == 0.0 and boom_sag_m(12.0, 10.0) == 0.0
    assert boom_sag_m(1.0, 10.0) == 0.5  # folds rather than bows deeper than half the chord
    assert boom_sag_m(math.nan, 10.0) == 0.0 and boom_sag_m(6.5, math.nan) == 0.0
    assert boom_sag_m(6.5, math.inf) == 3.25  # endless slack: capped at half the chord


@pytest.mark.parametrize("toward_deg", [90.0, 200.0])
def test_with_a_current_the_stations_move_upstream_by_the_sag(toward_deg: float) -> None:
    # 4 boats, 10 m booms round a 1.26 m spill (the demo's): the straight ring's chords are
    # 2(R + 2) tan(π/4) = 6.52 m, so every station moves upstream by boom_sag_m(6.52, 10).
    region = Region.from_circle(LAT0, LON0, 1.26)
    boats = boats_at([(-20.0, 3.0 * i) for i in range(4)])
    toward = math.radians(toward_deg)
    straight = plan_formation(region, boats, 10.0, 4, current_toward_rad=toward,
                              allow_for_sag=False)
    sagged = plan_formation(region, boats, 10.0, 4, current_toward_rad=toward)
    chord = 2 * (1.26 + CLEAR) * math.tan(math.pi / 4)
    assert straight.chords_m == pytest.approx([chord] * 4, abs=1e-3)
    d = boom_sag_m(chord, 10.0)
    assert sagged.sag_shift_m == pytest.approx(d, abs=1e-6) and straight.sag_shift_m == 0.0
    up = (-d * math.sin(toward), -d * math.cos(toward))
    # Station k of the one is station k of the other moved (who goes where may change).
    for (e0, n0), (e1, n1) in zip(stations_en(straight), stations_en(sagged), strict=True):
        assert (e1 - e0, n1 - n0) == pytest.approx(up, abs=0.01)
    (e0, n0), (e1, n1) = en(*straight.meeting_point), en(*sagged.meeting_point)
    assert (e1 - e0, n1 - n0) == pytest.approx(up, abs=0.01)
    # Without a current nothing is known to sag one way: the ring stays centred.
    still = plan_formation(region, boats, 10.0, 4)
    assert still.sag_shift_m == 0.0


def test_a_region_too_large_says_how_much_boom_is_missing() -> None:
    # R = 100 m, N = 4: R' = 102/cos(45°) = 144.25 m, chords R'√2 = 204.0 m. A boom at
    # fill 0.8 must be 255.0 m, 225 m more than 30 m, four times: 900 m missing.
    # Enough boats: the chords 2·102 tan(π/N) <= 24 m need N >= 27, and the closing reach
    # (102/cos(π/N))·k(N) <= 30 − 2 m, k² = 1 + cos²(π/N) − 2cos(π/N)cos(3π/N), needs
    # N >= 35 (27.4 m at 35, 28.3 m at 34).
    with pytest.raises(PlanError) as err:
        plan_formation(Region.from_circle(LAT0, LON0, 100.0),
                       boats_at([(-200.0, 5.0 * i) for i in range(4)]), 30.0, 4)
    text = str(err.value)
    assert "900.0 m of boom is missing" in text
    assert "booms of 255.0 m" in text and "35 boats" in text


def test_two_boats_enclose_a_small_spill_in_the_lens_of_their_booms() -> None:
    # Two stations opposite; the two 30 m booms bow out as circular arcs on the chord c:
    # sin φ / φ = c / L, ρ = c / (2 sin φ), half-width h = ρ(1 − cos φ) >= 3 m + 2 m.
    plan = plan_formation(Region.from_circle(LAT0, LON0, 3.0),
                          boats_at([(-30.0, 0.0), (-30.0, 6.0)]), 30.0, 2)
    (x0, y0), (x1, y1) = stations_en(plan)
    c = math.hypot(x1 - x0, y1 - y0)
    assert math.hypot((x0 + x1) / 2, (y0 + y1) / 2) < 1e-3  # opposite ends of a diameter
    lo, hi = 1e-9, math.pi
    for _ in range(80):
        phi = (lo + hi) / 2
        lo, hi = (phi, hi) if math.sin(phi) / phi > c / 30.0 else (lo, phi)
    h = c / (2 * math.sin(phi)) * (1 - math.cos(phi))
    assert h >= 5.0 - 0.01
    assert max(plan.chords_m) <= 24.0
    first, second = plan.order
    steps = [(i.command, i.param1) for i in plan.missions[first]]
    assert steps[steps.index((chain.WAIT_FORMATION_START, 1.0)) + 1:] == [
        (chain.NAV_HOLD_DOCK_TARGET, second), (chain.NAV_HOLD_DOCK_TARGET, second),
        (M.MAV_CMD_NAV_LOITER_UNLIM, 0.0)]


@pytest.mark.parametrize(("n", "boom_m"), [(2, 30.0), (3, 20.0), (4, 10.0), (6, 10.0),
                                           (16, 20.0)])
def test_the_largest_circle_plans_and_a_little_larger_does_not(n: int, boom_m: float) -> None:
    # N = 4, L = 10 m by hand: the chords allow 8 / (2 tan 45°) − 2 = 2 m, the closing
    # reach (10 − 2) cos 45° / √(1 + ½ + 1) − 2 = 1.578 m, which wins.
    r = largest_circle_radius_m(n, boom_m)
    if (n, boom_m) == (4, 10.0):
        assert r == pytest.approx(8 * math.cos(math.pi / 4) / math.sqrt(2.5) - 2)
    boats = boats_at([(-60.0, 5.0 * i) for i in range(n)])
    plan_formation(Region.from_circle(LAT0, LON0, r - 0.02), boats, boom_m, n)
    with pytest.raises(PlanError):
        plan_formation(Region.from_circle(LAT0, LON0, r + 0.1), boats, boom_m, n)


def test_fifty_boats_round_a_large_circle() -> None:
    # R = 90 m: R' = 92/cos(π/50) = 92.18 m, chords 2R' sin(π/50) = 11.58 m <= 16 m, and the
    # closing reach R'·k(50) = 17.3 m <= 20 − 2 m (R = 100 m would need 19.2 m: refused).
    boats = boats_at([(-130.0 - 3.0 * (i // 10), 3.0 * (i % 10)) for i in range(50)])
    plan = plan_formation(Region.from_circle(LAT0, LON0, 90.0), boats, 20.0, 50)
    assert sorted(plan.order) == list(range(1, 51))
    assert max(plan.chords_m) == pytest.approx(2 * 92 / math.cos(math.pi / 50)
                                               * math.sin(math.pi / 50), abs=1e-3)
    assert plan.close_reach_m <= 18.0
    with pytest.raises(PlanError, match="cannot be closed"):
        plan_formation(Region.from_circle(LAT0, LON0, 100.0), boats, 20.0, 50)
    assert all(c <= 16.0 for c in plan.chords_m)


def test_a_tiny_region_grows_its_ring_so_boats_keep_apart() -> None:
    # 20 boats round a 1 m circle, 10 m booms: stations at least max(4 m, 2.5 m) apart.
    plan = plan_formation(Region.from_circle(LAT0, LON0, 1.0),
                          boats_at([(-40.0, 3.0 * i) for i in range(20)]), 10.0, 20)
    assert min(plan.chords_m) >= 4.0 * math.sin(math.pi / 20) / (math.pi / 20) - 1e-6
    assert plan.spacing_m >= 4.0 - 1e-9


# --- the missions -----------------------------------------------------------------------

def test_missions_are_the_contracts_item_sequence() -> None:
    boats = boats_at([(-60.0, 6.0 * i) for i in range(4)], first_id=11)
    plan = plan_formation(Region.from_circle(LAT0, LON0, 8.0), boats, 30.0, 5,
                          formation_id=7, current_toward_rad=0.0, transit_speed_m_s=1.5,
                          approach_speed_m_s=0.25)
    s = plan.order
    deg_e7 = {k: (round(plan.stations[s[k]][0] * 1e7), round(plan.stations[s[k]][1] * 1e7))
              for k in range(4)}
    spd, wp, wait = M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_NAV_WAYPOINT, chain.WAIT_FORMATION_START
    hold, dock, sep = chain.NAV_HOLD_DOCK_TARGET, chain.NAV_DOCK, chain.NAV_SEPARATE
    close, loiter = chain.NAV_CLOSE_RING, M.MAV_CMD_NAV_LOITER_UNLIM

    def rows(sysid: int) -> list[tuple]:
        items = [i for i in plan.missions[sysid]]
        # Detour way-points (if any) sit between the first speed and the station's.
        first_wait = next(k for k, i in enumerate(items) if i.command == wait)
        items = [items[0], items[first_wait - 1], *items[first_wait:]]
        return [(i.command, i.param1, (i.x, i.y) if i.frame == M.MAV_FRAME_GLOBAL_INT else None)
                for i in items]

    f32 = lambda v: pytest.approx(v, rel=1e-7)  # noqa: E731
    meet = (round(plan.meeting_point[0] * 1e7), round(plan.meeting_point[1] * 1e7))
    assert rows(s[0]) == [(spd, 1, None), (wp, 0, deg_e7[0]), (wait, 7, None),
                          (hold, s[1], deg_e7[0]), (hold, s[3], meet), (sep, 30.0, deg_e7[0]),
                          (loiter, 0, deg_e7[0])]
    for k in (1, 2):
        assert rows(s[k]) == [(spd, 1, None), (wp, 0, deg_e7[k]), (wait, 7, None),
                              (spd, 1, None), (dock, s[k - 1], deg_e7[k - 1]),
                              (sep, 30.0, deg_e7[k]), (hold, s[k + 1], deg_e7[k]),
                              (loiter, 0, deg_e7[k])]
    assert rows(s[3]) == [(spd, 1, None), (wp, 0, deg_e7[3]), (wait, 7, None),
                          (spd, 1, None), (dock, s[2], deg_e7[2]), (sep, 30.0, deg_e7[3]),
                          (close, s[0], meet), (sep, 30.0, deg_e7[3]),
                          (loiter, 0, deg_e7[3])]
    for sysid, items in plan.missions.items():
        assert [i.seq for i in items] == list(range(len(items)))
        assert items[0].param2 == f32(1.5)
        speeds = [i.param2 for i in items if i.command == spd]
        assert speeds[1:] == [f32(0.25)] * (len(speeds) - 1)
        for i in items:
            assert check_item(i, MissionType.MISSION) is MissionResult.ACCEPTED, (sysid, i)
        assert check_plan(items, MissionType.MISSION) is MissionResult.ACCEPTED
        docks = [i for i in items if i.command in (dock, close)]
        assert all(i.param3 == chain.APPROACH_SIDE_STERN for i in docks)


def test_the_last_docker_of_a_sixteen_boat_ring_has_time_for_every_dock_before_it() -> None:
    # The docks run one after another and a dock's timeout counts its wait for the target
    # too: the boat at place k waits for the k - 1 docks before it. Its param2 is its own
    # 300 s plus 300 s and a 60 s separation for each: 300, 660, 1020, ... 300 + 14 * 360.
    boats = boats_at([(-60.0, 6.0 * i) for i in range(16)])
    plan = plan_formation(Region.from_circle(LAT0, LON0, 9.0), boats, 10.0, 16)
    for k, sysid in enumerate(plan.order):
        docks = [i.param2 for i in plan.missions[sysid] if i.command == chain.NAV_DOCK]
        closes = [i.param2 for i in plan.missions[sysid] if i.command == chain.NAV_CLOSE_RING]
        assert docks == ([] if k == 0 else [300.0 + (k - 1) * 360.0]), k
        assert closes == ([300.0] if k == 15 else []), k


def test_a_holder_shows_its_stern_to_the_boat_docking_with_it() -> None:
    plan = plan_formation(Region.from_circle(LAT0, LON0, 10.0),
                          boats_at([(-60.0, 6.0 * i) for i in range(5)]), 30.0, 5)
    pts = stations_en(plan)
    for k, sysid in enumerate(plan.order):
        for i in plan.missions[sysid]:
            if i.command != chain.NAV_HOLD_DOCK_TARGET:
                continue
            docker = plan.order.index(int(i.param1))
            (xd, yd), (xk, yk) = pts[docker], pts[k]
            if (i.x, i.y) != (round(plan.stations[sysid][0] * 1e7),
                              round(plan.stations[sysid][1] * 1e7)):  # at the meeting point
                xk, yk = en(i.lat_deg, i.lon_deg)
            bearing = math.degrees(math.atan2(xk - xd, yk - yd)) % 360  # docker -> holder
            assert i.param4 == pytest.approx(bearing, abs=0.2)  # M is rounded to 1e-7°


def test_boats_on_the_wrong_side_route_round_the_spill() -> None:
    # Six boats all start north of a 20 m circle; stations go all round it. Every leg of
    # every route keeps the clearance off the spill, and the far stations' boats detour.
    boats = boats_at([(60.0, -12.0 + 5.0 * i) for i in range(6)])
    plan = plan_formation(Region.from_circle(LAT0, LON0, 20.0), boats, 40.0, 6)
    spill = Point(0, 0).buffer(20.0, quad_segs=64)
    detoured = 0
    for sysid, route in plan.routes.items():
        pts = [en(*p) for p in route]
        for a, b in itertools.pairwise(pts):
            assert LineString([a, b]).distance(spill) >= CLEAR - 0.01, sysid
        detoured += len(route) > 2
        wps = [i for i in plan.missions[sysid] if i.command == M.MAV_CMD_NAV_WAYPOINT]
        assert [(w.x, w.y) for w in wps] == [(round(la * 1e7), round(lo * 1e7))
                                             for la, lo in route[1:]]
    assert detoured >= 2  # the southern stations cannot be reached straight


# --- errors -----------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "match"), [
    ({"n": 1}, "1 boats: a ring takes 2 to 50"),
    ({"n": 51}, "51 boats"),
    ({"boom_count": 3}, "4 boats need 4 booms .* 1 missing"),
    ({"boom_length_m": math.nan}, "boom_length_m"),
    ({"boom_length_m": -5.0}, "boom_length_m"),
    ({"current_toward_rad": math.nan}, "current_toward_rad"),
    ({"fill": 1.5}, "fill"),
    ({"transit_speed_m_s": 9.0}, "transit_speed_m_s"),
    ({"formation_id": 300}, "formation_id"),
    ({"nan_boat": True}, r"boats\[2\] \(system 3\)"),
    ({"twin": True}, "system_id 1 is given twice"),
])
def test_bad_inputs_get_a_clear_plan_error(kwargs: dict, match: str) -> None:
    n = kwargs.pop("n", 4)
    boats = boats_at([(-60.0, 5.0 * i) for i in range(n)])
    if kwargs.pop("nan_boat", False):
        boats[2] = BoatStart(3, math.nan, LON0)
    if kwargs.pop("twin", False):
        boats[1] = BoatStart(1, boats[1].lat_deg, boats[1].lon_deg)
    args = {"boom_length_m": 30.0, "boom_count": n} | kwargs
    with pytest.raises(PlanError, match=match):
        plan_formation(Region.from_circle(LAT0, LON0, 5.0), boats, args.pop("boom_length_m"),
                       args.pop("boom_count"), **args)


@pytest.mark.parametrize(("polygon", "match"), [
    (Polygon(), "the polygon is empty"),
    (Polygon([(LON0, LAT0), (LON0 + 1e-4, LAT0 + 1e-4), (LON0 + 1e-4, LAT0),
              (LON0, LAT0 + 1e-4)]), "Self-intersection"),
    (Polygon([(LON0, LAT0), (LON0 + 1e-4, LAT0), (LON0 + 2e-4, LAT0)]), "on a line"),
])
def test_a_region_built_by_hand_is_still_checked(polygon: Polygon, match: str) -> None:
    boats = boats_at([(-60.0, 5.0 * i) for i in range(3)])
    with pytest.raises(PlanError, match=match):
        plan_formation(Region("by hand", polygon), boats, 30.0, 3)


# --- properties -------------------------------------------------------------------------

@st.composite
def regions(draw: st.DrawFn) -> tuple[Region, Polygon]:
    """A circle, or a star-shaped (often concave) polygon, of 3 to 40 m."""
    size = draw(st.floats(3.0, 40.0))
    if draw(st.booleans()):
        return Region.from_circle(LAT0, LON0, size), Point(0, 0).buffer(size, quad_segs=64)
    k = draw(st.integers(3, 9))
    radii = draw(st.lists(st.floats(0.4, 1.0), min_size=k, max_size=k))
    ne = [(size * r * math.cos(2 * math.pi * i / k), size * r * math.sin(2 * math.pi * i / k))
          for i, r in enumerate(radii)]
    region = Region.from_polygon([at(n, e) for n, e in ne], name="star")
    return region, Polygon([(e, n) for n, e in ne])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(shape=regions(), n=st.integers(3, 16), boom_m=st.floats(10.0, 60.0),
       fill=st.floats(0.5, 1.0),
       current=st.none() | st.floats(-math.pi, math.pi),
       starts=st.lists(st.tuples(st.floats(-120, 120), st.floats(-120, 120)),
                       min_size=16, max_size=16))
def test_properties_of_every_plan(shape: tuple[Region, Polygon], n: int, boom_m: float,
                                  fill: float, current: float | None,
                                  starts: list[tuple[float, float]]) -> None:
    region, spill = shape
    boats = boats_at(starts[:n])
    try:
        plan = plan_formation(region, boats, boom_m, n, current_toward_rad=current, fill=fill)
    except PlanError as exc:
        assert "too large" in str(exc) or "cannot be closed" in str(exc)
        event("too large")
        return
    event("planned")
    # Every boat gets exactly one station, and the stations are distinct.
    assert sorted(plan.order) == sorted(b.system_id for b in boats)
    assert len({plan.stations[s] for s in plan.order}) == n
    # Every chord within fill × L; every chord and station clear of the spill, once carried
    # back downstream by the sag the stations were moved upstream for.
    sag = plan.sag_shift_m
    down = (0.0, 0.0) if current is None else (sag * math.sin(current), sag * math.cos(current))
    held = affinity.translate(spill, -down[0], -down[1])
    for line in chords_en(plan):
        assert line.length <= fill * boom_m + 1e-6
        assert line.distance(held) >= CLEAR - 0.02
    for e, nn in stations_en(plan):
        assert Point(e, nn).distance(held) >= plan.margin_m - 0.02
    # The last gap is the most upstream chord (to within a chord's wobble on a polygon).
    if current is not None:
        u = (math.sin(current), math.cos(current))
        mids = [c.interpolate(0.5, normalized=True) for c in chords_en(plan)]
        reach = [m.x * u[0] + m.y * u[1] for m in mids]
        assert reach[-1] <= min(reach) + max(plan.chords_m) / 2 + 1e-6
    # The boats that close the ring meet within reach of their other neighbours: the
    # meeting point lies on the last gap's chord, each tether L − slack at most.
    pts = stations_en(plan)
    meet = Point(*en(*plan.meeting_point))
    assert LineString([pts[-1], pts[0]]).distance(meet) < 0.01
    for other in (pts[1], pts[-2]):
        assert meet.distance(Point(other)) <= boom_m - CLOSE_SLACK_M + 0.01
    # Every mission is accepted as uploaded.
    for items in plan.missions.values():
        assert all(check_item(i, MissionType.MISSION) is MissionResult.ACCEPTED for i in items)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 12), ring_dist=st.floats(60, 150), spread=st.floats(0, 2 * math.pi),
       seed_angles=st.lists(st.floats(0, 1), min_size=12, max_size=12))
def test_straight_transit_legs_never_cross(n: int, ring_dist: float, spread: float,
                                           seed_angles: list[float]) -> None:
    # Boats scattered outside the ring. Two straight legs that cross could be swapped for
    # two shorter ones (triangle inequality), so a minimum-total assignment has them cross
    # only where a swapped leg would run through the spill's clearance.
    boats = boats_at([(ring_dist * math.cos(spread * a), ring_dist * math.sin(spread * a))
                      for a in seed_angles[:n]])
    plan = plan_formation(Region.from_circle(LAT0, LON0, 10.0), boats, 60.0, n)
    keep_out = Point(0, 0).buffer(10.0 + CLEAR + 0.05, quad_segs=64)  # a hair more: ties
    legs = [(en(*r[0]), en(*r[-1])) for r in plan.routes.values() if len(r) == 2]
    for i, (a0, a1) in enumerate(legs):
        for b0, b1 in legs[i + 1:]:
            if LineString([a0, a1]).crosses(LineString([b0, b1])):
                assert (LineString([a0, b1]).intersects(keep_out)
                        or LineString([b0, a1]).intersects(keep_out))


def test_with_a_current_every_holder_faces_upstream_and_docks_come_over_her_stern() -> None:
    # Current toward 70°: every hold, at the stations and at the meeting point, heads
    # 250°, into it (not 290°, a mirrored convention); every dock asks for the stern,
    # where the docker lines up.
    plan = plan_formation(Region.from_circle(LAT0, LON0, 10.0),
                          boats_at([(-60.0, 6.0 * i) for i in range(5)]), 30.0, 5,
                          current_toward_rad=math.radians(70.0))
    holds = [i for items in plan.missions.values() for i in items
             if i.command == chain.NAV_HOLD_DOCK_TARGET]
    assert len(holds) == 4 + 1  # boats 0..3 for the next, and boat 0 at the meeting point
    assert all(i.param4 == pytest.approx(250.0) for i in holds)
    docks = [i for items in plan.missions.values() for i in items
             if i.command in (chain.NAV_DOCK, chain.NAV_CLOSE_RING)]
    assert len(docks) == 5 and all(i.param3 == chain.APPROACH_SIDE_STERN for i in docks)
