"""The chain-formation planner (paper section 3, issue 11): from a spill region, the boats
and their booms to one station per boat round the region, the docking order, and one
mission per boat in the item sequence the chain contract of issue 11 lists (see
`_missions`). Pure: no I/O, no clock.

How the ring is laid out (decisions the issue leaves open, each with its reason):

* **The outline.** Stations sit on the region's convex hull grown outward by a margin m.
  The hull, because a boom under tension straightens across any concavity anyway and the
  order round a convex curve is unambiguous; the margin, so the straight chord between two
  neighbours — where the separating boat drives and where the boom first lies — stays
  `clearance_m` clear of the spill. For N >= 3 m is the smallest that achieves it: for a
  circle of radius R, m = (R + clearance)/cos(π/N) − R exactly (the chord's distance from
  the centre is R' cos(π/N)); for a polygon it is found by growing m until the nearest
  chord is `clearance_m` off. With N = 2 both chords coincide through the middle, so the
  ring is the lens the two slack booms make (each a circular arc of length L over the
  chord, its widest shape): the margin grows until that lens holds the region with its
  clearance, and the separating legs necessarily cross the region's middle.
* **The sag (`allow_for_sag`, with a known current).** In a current every boom bows
  downstream: the upstream one into the ring, the downstream one out of it, so the water
  the ring holds is the stations' polygon carried downstream by about the sag d of one
  boom over its chord (`boom_sag_m`; the river run of seed 11 showed 2.9 m on 6.5 m
  chords of 10 m booms, and its upstream boom lay across the spill). The stations are
  therefore moved upstream by d of the mean chord: the sagged ring, not the straight
  chords, stands `clearance_m` off the region. The clearance, the spacing and the closing
  reach are worked out before the move, which leaves them unchanged.
* **The spacing.** The N stations divide the outline's length equally (section 3: "dividing
  its circumference"), so every chord is at most L_outline/N; the plan fails when a chord
  would exceed `fill` × L. Stations closer than `MIN_SPACING_M` (or a quarter boom) would
  leave boats in each other's way and heaps of slack boom, so a small region's outline is
  grown until they are that far apart.
* **The order.** Chain index k grows counter-clockwise (seen from above). The last gap,
  between s_{N-1} and s_0, is centred on the outline's most upstream point when the current
  is known (the oil drifts away from the gap), else on the point nearest the fleet's
  start (the boats come from there, so the last dock is nearest the operator).
* **The assignment.** Boats go to stations by the Hungarian method (scipy's
  `linear_sum_assignment`) on the length of each boat's route: minimal total transit, and
  for straight routes a minimum-sum matching never has two legs crossing (swapping two
  crossing legs would shorten both, by the triangle inequality). A boat whose straight
  leg would pass within `clearance_m` of the spill routes round it instead, outside the
  ring by `clearance_m` (clear of boats already on station), and that route's length is
  its cost: a boat on the wrong side gets a station near its side. Those detours are
  NAV_WAYPOINTs between the first DO_CHANGE_SPEED and the station's NAV_WAYPOINT, the one
  departure from the contract's item sequence (none when no leg crosses).
* **Holds face upstream (with a known current).** Every NAV_HOLD_DOCK_TARGET heads into
  the current and every dock comes over the holder's stern (NAV_DOCK p3 STERN: the docker
  first lines up downstream of her transom, `companion.chain_steps`). A differential hull
  holds its point only along its bow: held across the current, with her stern to the
  docker's station, the meeting point's holder was swept 2.9-5.2 m off it at every
  closing latch of 11 river runs, and the closer, latched that far downstream, could
  not drive back against two booms. With no current known each holder shows her stern
  to the docker's station instead, so the docker is already in line (inside the
  line-up's cone) and goes straight in.
* **Closing the ring (N >= 3): the two boats meet in the last gap.** When the last boat
  s_{N-1} comes to close the ring, boat N-2's boom, paid out to its full length L, is on
  its bow; s_0 is held the same way by its own boom to s_1. Had s_0 waited at P_0, the
  closer would have to reach it from P_{N-2}: 2c·cos(π/N) for chords c, more than L at the
  contract's spacing for any N >= 4 (the simulator showed boat 3 held 2 m short). So s_0
  waits for that dock at the meeting point M on the last gap's chord, where the longer of
  the two tethers (M to P_1, M to P_{N-2}) is least, and each tether must leave
  `CLOSE_SLACK_M` of boom in hand; then both separate back to their stations while the
  closer's boom pays out. Boat 0's list is therefore
  ... HOLD P_0 (s_1) · HOLD M (s_{N-1}) · SEPARATE P_0 (L) · LOITER P_0, and the closer's
  NAV_CLOSE_RING is at M: the one departure from the contract's sequence besides detours.
"""

from __future__ import annotations

import itertools
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from scipy.optimize import linear_sum_assignment
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import substring

from autopilot_bridge.dialect import mavlink as M
from companion.geo import LocalFrame
from mission import chain
from mission.items import SPEED_MIN_M_S, MissionItem, MissionResult, MissionType, check_item, item
from mission.plan_file import PlanFile
from mission.regions import Region, RegionError

BOOM_FILL = 0.8
"""Chord over boom length: a fifth of the boom is slack, so it sags instead of pulling the
boats together (the chain contract)."""
CLEARANCE_M = 2.0
"""Closest a planned chord or transit leg comes to the spill: half the 1 m hull, plus
1.5 m for the boat's cross-track error on the chord and its station-keeping error with
GPS noise (WP_RADIUS, 2 m, is how close counts as arrived, not how well a boat holds)."""
CLOSE_SLACK_M = 2.0
"""Boom kept in hand by each of the two boats that meet to close the ring: the closer's
1 m hull between its bow latch and the target's stern, and 1 m of station-keeping error."""
MIN_SPACING_M = 4.0
"""Closest two stations: two WP_RADIUS circles side by side."""
MIN_FILL = 0.25
"""Least chord over boom length; with more slack than that the boom folds on itself."""
BOATS_MIN, BOATS_MAX = 2, 50
DOCK_TIMEOUT_S = 300.0
"""One dock's own time (s): NAV_CLOSE_RING's param2, and NAV_DOCK's for the first docker
(the dialect's default); later dockers get more (`dock_timeout_s`)."""
SEPARATE_ALLOWANCE_S = 60.0
"""Time (s) a boat that has docked may take to pay out its boom before it holds for the
next: NAV_SEPARATE fails after CHAIN_STALL_S (30 s) without progress; twice that."""
SPEED_MAX_M_S = 3.0  # as companion.limits.SPEED_MAX_M_S, which check_item enforces
_QUAD_SEGS = 32  # shapely buffer: 128 segments a full turn, 0.03 % of m off the true arc
_MARGIN_STEPS = 60


class PlanError(ValueError):
    """A formation that cannot be planned; the message says what is wrong and by how much."""


@dataclass(frozen=True)
class BoatStart:
    system_id: int
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, eq=False)
class FormationPlan:
    order: tuple[int, ...]
    """System ids in chain order: order[k] keeps station at P_k."""
    stations: dict[int, tuple[float, float]]
    """System id -> (lat, lon) degrees of its station."""
    missions: dict[int, list[MissionItem]]
    boom_length_m: float
    formation_id: int
    region: Region
    perimeter_m: float
    """Length of the outline the stations divide."""
    margin_m: float
    """How far the outline stands off the region's hull."""
    spacing_m: float
    """Outline length between neighbouring stations (perimeter_m / N)."""
    chords_m: tuple[float, ...]
    """Chord k joins P_k and P_{k+1 mod N}; chord N-1 is the last gap."""
    clearance_m: float
    """Nearest a chord comes to the region (N >= 3)."""
    routes: dict[int, list[tuple[float, float]]]
    """System id -> (lat, lon) of the start, any detour points, and the station."""
    current_toward_rad: float | None = None
    meeting_point: tuple[float, float] | None = None
    """(lat, lon) where s_0 waits for the ring's closing dock (N >= 3; None for N = 2)."""
    close_reach_m: float = 0.0
    """The longer of the two tethers at the meeting point (m); at most L − CLOSE_SLACK_M."""
    sag_shift_m: float = 0.0
    """How far upstream the stations were moved for the booms' sag (0: not moved)."""

    def plan_files(self) -> dict[int, PlanFile]:
        """Each boat's mission as a QGroundControl .plan (`mission.plan_file.write_plan`),
        its planned home at the boat's start. No fence: whether the spill is a keep-out
        zone the vehicle enforces is the station's choice (`plan_file.fence_around`)."""
        return {s: PlanFile(tuple(self.missions[s]),
                            home_lat_lon_alt=(*self.routes[s][0], 0.0)) for s in self.order}

    def to_geojson(self) -> dict[str, Any]:
        """A FeatureCollection: the region, the ring, the stations and each boat's route.
        `Region.from_geojson` reads the region back from it."""
        def pos(lat_lon: tuple[float, float]) -> list[float]:
            return [lat_lon[1], lat_lon[0]]

        ring = [pos(self.stations[s]) for s in self.order]
        features: list[dict[str, Any]] = [self.region.to_geojson(), {
            "type": "Feature",
            "properties": {"role": "ring", "formation_id": self.formation_id,
                           "perimeter_m": self.perimeter_m, "margin_m": self.margin_m,
                           "boom_length_m": self.boom_length_m, "order": list(self.order),
                           "chords_m": list(self.chords_m)},
            "geometry": {"type": "LineString", "coordinates": [*ring, ring[0]]},
        }]
        for k, sysid in enumerate(self.order):
            features.append({"type": "Feature",
                             "properties": {"role": "station", "system_id": sysid,
                                            "chain_index": k},
                             "geometry": {"type": "Point",
                                          "coordinates": pos(self.stations[sysid])}})
            features.append({"type": "Feature",
                             "properties": {"role": "route", "system_id": sysid},
                             "geometry": {"type": "LineString",
                                          "coordinates": [pos(p) for p in self.routes[sysid]]}})
        return {"type": "FeatureCollection", "features": features}


def plan_formation(region: Region, boats: Sequence[BoatStart], boom_length_m: float,
                   boom_count: int, *, formation_id: int = 1,
                   current_toward_rad: float | None = None, transit_speed_m_s: float = 1.0,
                   approach_speed_m_s: float = 0.4, fill: float = BOOM_FILL,
                   clearance_m: float = CLEARANCE_M,
                   allow_for_sag: bool = True) -> FormationPlan:
    """Stations, chain order and missions for `boats` round `region`.

    boom_length_m: L, each boat's boom (m); boom_count: booms on hand (>= N, one a boat);
    current_toward_rad: where the current flows to, clockwise from north (rad), or None;
    speeds in m/s; fill: most chord / L; clearance_m: least chord-to-spill distance (m);
    allow_for_sag: with a current, move the stations upstream by the booms' sag (see the
    module docstring). Raises PlanError.
    """
    _check_inputs(region, boats, boom_length_m, boom_count, formation_id, current_toward_rad,
                  transit_speed_m_s, approach_speed_m_s, fill, clearance_m)
    n = len(boats)
    frame = region.frame()
    local = region.local_polygon(frame)
    starts_en = np.array([_en(frame, b.lat_deg, b.lon_deg) for b in boats])
    ring = _ring(region, local, n, boom_length_m, fill, clearance_m, current_toward_rad,
                 starts_en.mean(axis=0))
    limit_m = fill * boom_length_m
    if max(ring.chords_m) > limit_m + 1e-9:
        raise PlanError(_too_large(region, local, boats, ring, boom_length_m, fill,
                                   clearance_m, current_toward_rad, starts_en))

    meet_en, reach_m = _meeting_point(ring.points)
    if reach_m > boom_length_m - CLOSE_SLACK_M + 1e-9:
        raise PlanError(_too_large(region, local, boats, ring, boom_length_m, fill,
                                   clearance_m, current_toward_rad, starts_en))

    if ring.clearance_m < clearance_m - 0.01:
        what = ("the lens its 2 slack booms make" if n == 2 else "the ring of chords")
        raise PlanError(f"region {region.name!r}: {what} cannot keep {clearance_m:g} m clear "
                        f"of it with {n} booms of {boom_length_m:g} m (it comes "
                        f"{ring.clearance_m:.1f} m off); use more boats or longer booms")

    sag_m = 0.0
    if allow_for_sag and current_toward_rad is not None and n >= 3:
        sag_m = boom_sag_m(float(np.mean(ring.chords_m)), boom_length_m)
        ue, un = math.sin(current_toward_rad), math.cos(current_toward_rad)
        ring.points = [(e - sag_m * ue, nn - sag_m * un) for e, nn in ring.points]
        meet_en = (meet_en[0] - sag_m * ue, meet_en[1] - sag_m * un)

    # Assignment (Hungarian) on route lengths round the spill.
    router = _Router(local, ring.outline, clearance_m)
    cost = np.array([[router.length(a, p) for p in ring.points] for a in starts_en])
    rows, cols = linear_sum_assignment(cost)
    station_of = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    order = [0] * n
    for i, k in station_of.items():
        order[k] = boats[i].system_id

    lat_lon = [frame.to_lat_lon(e_n[1], e_n[0]) for e_n in ring.points]
    routes: dict[int, list[tuple[float, float]]] = {}
    detours: dict[int, list[tuple[float, float]]] = {}
    for i, k in station_of.items():
        b = boats[i]
        via = [frame.to_lat_lon(nn, ee) for ee, nn in router.via(starts_en[i], ring.points[k])]
        detours[b.system_id] = via
        routes[b.system_id] = [(b.lat_deg, b.lon_deg), *via, lat_lon[k]]

    meet = frame.to_lat_lon(meet_en[1], meet_en[0]) if n >= 3 else None
    upstream_deg = (None if current_toward_rad is None
                    else (math.degrees(current_toward_rad) + 180.0) % 360.0)
    missions = _missions(order, lat_lon, ring.points, detours, boom_length_m, formation_id,
                         transit_speed_m_s, approach_speed_m_s, meet, meet_en, upstream_deg)
    for sysid, items in missions.items():
        for it in items:
            result = check_item(it, MissionType.MISSION)
            if result is not MissionResult.ACCEPTED:  # a planner bug, never the user's
                raise AssertionError(f"boat {sysid} item {it.seq}: {result.name}")
    return FormationPlan(
        order=tuple(order), stations={s: lat_lon[k] for k, s in enumerate(order)},
        missions=missions, boom_length_m=float(boom_length_m), formation_id=formation_id,
        region=region, perimeter_m=ring.outline.length_m, margin_m=ring.margin_m,
        spacing_m=ring.outline.length_m / n, chords_m=tuple(ring.chords_m),
        clearance_m=ring.clearance_m, routes=routes, current_toward_rad=current_toward_rad,
        meeting_point=meet, close_reach_m=reach_m, sag_shift_m=sag_m)


def boom_sag_m(chord_m: float, boom_length_m: float) -> float:
    """How far a boom of length L bows over chord c under an even load across it (m): a
    shallow parabola of depth d is c + 8d²/(3c) long, so d = √(3c(L − c)/8); at most c/2
    (more slack folds the boom rather than bowing it further). 0 for a taut boom."""
    if not 0 < chord_m < boom_length_m:  # also NaN: no sag a station could move by
        return 0.0
    return min(chord_m / 2, math.sqrt(3 * chord_m * (boom_length_m - chord_m) / 8))


def largest_circle_radius_m(n: int, boom_length_m: float, fill: float = BOOM_FILL,
                            clearance_m: float = CLEARANCE_M) -> float:
    """The largest circular spill (radius, m) n booms of boom_length_m can ring: for
    N >= 3 the chord 2(r + clearance) tan(π/N) (see `_ring`) may be fill × L, so
    r = fill·L / (2 tan(π/N)) − clearance. For N = 2 the lens of the two booms must hold
    the circle: found numerically. 0 or less: no circle fits. For sizing a scenario.
    For N >= 3 the boats that close the ring must also reach their meeting point with
    `CLOSE_SLACK_M` of boom in hand (see the module docstring); the lesser radius wins."""
    if not BOATS_MIN <= n <= BOATS_MAX:
        raise PlanError(f"{n} boats: a ring takes {BOATS_MIN} to {BOATS_MAX}")
    if n >= 3:
        # Chord limit, then the closing reach: stations at R' = (r + clearance)/cos(π/N)
        # with the gap centred between P_{N-1} and P_0, M on that chord at R' cos(π/N),
        # and P_1 at 3π/N from the gap's centre: |M P_1| = R' k with
        # k² = 1 + cos²(π/N) − 2 cos(π/N) cos(3π/N).
        a = math.pi / n
        by_chord = fill * boom_length_m / (2 * math.tan(a))
        k = math.sqrt(1 + math.cos(a) ** 2 - 2 * math.cos(a) * math.cos(3 * a))
        by_reach = (boom_length_m - CLOSE_SLACK_M) * math.cos(a) / k
        return min(by_chord, by_reach) - clearance_m
    best = -clearance_m
    for k in range(1, 400):  # chord c; r + m = c/2 with m >= clearance; lens half-width h
        c = fill * boom_length_m * k / 400
        pts = [(-c / 2, 0.0), (c / 2, 0.0)]
        h = _lens_clearance(pts, boom_length_m, Point(0, 0).buffer(1e-3)) + 1e-3
        best = max(best, min(h, c / 2) - clearance_m)
    return best


# --- checks -----------------------------------------------------------------------------

def _check_inputs(region: Region, boats: Sequence[BoatStart], boom_length_m: float,
                  boom_count: int, formation_id: int, current_toward_rad: float | None,
                  transit_speed_m_s: float, approach_speed_m_s: float, fill: float,
                  clearance_m: float) -> None:
    if not isinstance(region, Region):
        raise PlanError(f"region must be a mission.regions.Region, not {type(region).__name__}")
    try:  # a Region built by hand, bypassing its constructors' checks
        Region.from_shapely(region.polygon, region.name)
    except RegionError as exc:
        raise PlanError(f"region: {exc}") from None
    n = len(boats)
    if not BOATS_MIN <= n <= BOATS_MAX:
        raise PlanError(f"{n} boats: a ring takes {BOATS_MIN} to {BOATS_MAX}")
    if not _finite(boom_length_m) or boom_length_m <= 0:
        raise PlanError(f"boom_length_m must be a positive number of metres, "
                        f"not {boom_length_m!r}")
    if not isinstance(boom_count, int) or isinstance(boom_count, bool):
        raise PlanError(f"boom_count must be a whole number, not {boom_count!r}")
    if boom_count < n:
        raise PlanError(f"{n} boats need {n} booms (one each, the ring closes on the last), "
                        f"but boom_count is {boom_count}: {n - boom_count} missing")
    if not isinstance(formation_id, int) or isinstance(formation_id, bool) \
            or not 0 <= formation_id <= 255:
        raise PlanError(f"formation_id must be 0..255, not {formation_id!r}")
    if current_toward_rad is not None and not _finite(current_toward_rad):
        raise PlanError(f"current_toward_rad must be finite or None, not {current_toward_rad}")
    for what, v in (("transit_speed_m_s", transit_speed_m_s),
                    ("approach_speed_m_s", approach_speed_m_s)):
        if not _finite(v) or not SPEED_MIN_M_S <= v <= SPEED_MAX_M_S:
            raise PlanError(f"{what} must be {SPEED_MIN_M_S}..{SPEED_MAX_M_S} m/s, not {v!r}")
    if not _finite(fill) or not MIN_FILL < fill <= 1.0:
        raise PlanError(f"fill must be in ({MIN_FILL}, 1], not {fill!r}")
    if not _finite(clearance_m) or clearance_m < 0:
        raise PlanError(f"clearance_m must be a non-negative number, not {clearance_m!r}")
    seen: set[int] = set()
    for k, b in enumerate(boats):
        if not isinstance(b, BoatStart):
            raise PlanError(f"boats[{k}]: a BoatStart, not {type(b).__name__}")
        sid = b.system_id
        if not isinstance(sid, int) or isinstance(sid, bool) or not 1 <= sid <= 255:
            raise PlanError(f"boats[{k}].system_id must be 1..255, not {sid!r}")
        if sid in seen:
            raise PlanError(f"boats[{k}].system_id {sid} is given twice")
        seen.add(sid)
        if not (_finite(b.lat_deg) and _finite(b.lon_deg)
                and -90 < b.lat_deg < 90 and -180 <= b.lon_deg <= 180):
            raise PlanError(f"boats[{k}] (system {sid}): position {b.lat_deg}, {b.lon_deg} "
                            "is not a latitude/longitude")


def _too_large(region: Region, local: Polygon, boats: Sequence[BoatStart], ring: _Ring,
               boom_length_m: float, fill: float, clearance_m: float,
               current_toward_rad: float | None, starts_en: np.ndarray) -> str:
    n = len(boats)
    chord = max(ring.chords_m)
    reach = _meeting_point(ring.points)[1]
    need_l = max(chord / fill, reach + CLOSE_SLACK_M)
    missing = n * (need_l - boom_length_m)

    def fits(m: int) -> bool:
        r = _ring(region, local, m, boom_length_m, fill, clearance_m, current_toward_rad,
                  starts_en.mean(axis=0))
        return (max(r.chords_m) <= fill * boom_length_m
                and _meeting_point(r.points)[1] <= boom_length_m - CLOSE_SLACK_M)

    enough = next((m for m in range(n + 1, BOATS_MAX + 1) if fits(m)), None)
    if chord <= fill * boom_length_m:  # the chords fit: it is the last gap that cannot close
        return (f"region {region.name!r}: the ring of {n} booms of {boom_length_m:g} m cannot "
                f"be closed: the two boats meeting in the last gap are each held "
                f"{reach:.1f} m from their other neighbour, and a boom of {boom_length_m:g} m "
                f"leaves {boom_length_m - CLOSE_SLACK_M:g} m for that (booms of "
                f"{need_l:.1f} m{_boats_hint(enough, boom_length_m)})")
    boats_hint = _boats_hint(enough, boom_length_m)
    return (f"region {region.name!r} is too large for {n} booms of {boom_length_m:g} m: its "
            f"ring is {ring.outline.length_m:.1f} m round, so stations are up to "
            f"{chord:.1f} m apart, but a boom at fill {fill:g} spans {fill * boom_length_m:.1f} m;"
            f" {missing:.1f} m of boom is missing (booms of {need_l:.1f} m{boats_hint})")


def _boats_hint(enough: int | None, boom_length_m: float) -> str:
    return (f", or {enough} boats of {boom_length_m:g} m" if enough
            else f"; even {BOATS_MAX} boats of {boom_length_m:g} m are too few")


def _meeting_point(pts: list[tuple[float, float]]) -> tuple[tuple[float, float], float]:
    """Where s_0 waits for the closing dock: the point of the last gap's chord
    (P_{N-1} to P_0) whose longer tether — to P_1 (s_0's boom) or to P_{N-2} (the closer's
    neighbour's boom) — is shortest, and that length (m). N = 2: P_0 and 0 (both tethers
    are the one boom between the two boats, which the second dock re-latches)."""
    n = len(pts)
    if n < 3:
        return pts[0], 0.0
    a, b = np.array(pts[n - 1]), np.array(pts[0])
    p1, pn2 = np.array(pts[1]), np.array(pts[n - 2])
    t = np.linspace(0.0, 1.0, 201)[:, None]
    along = a + t * (b - a)
    reach = np.maximum(np.linalg.norm(along - p1, axis=1), np.linalg.norm(along - pn2, axis=1))
    i = int(np.argmin(reach))
    return (float(along[i, 0]), float(along[i, 1])), float(reach[i])


def _finite(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


# --- the ring ---------------------------------------------------------------------------

class _Outline:
    """The closed curve the stations divide, in local metres (x east, y north), walked
    counter-clockwise by arc length s."""

    def __init__(self, polygon: Polygon, circle_r_m: float | None = None) -> None:
        self.polygon = orient(polygon, 1.0)
        self.circle_r_m = circle_r_m
        self.line = LineString(self.polygon.exterior.coords)
        self.length_m = (2 * math.pi * circle_r_m if circle_r_m is not None
                         else float(self.line.length))

    def point(self, s_m: float) -> tuple[float, float]:
        s_m %= self.length_m
        if self.circle_r_m is not None:  # the true circle about the frame's origin
            a = s_m / self.circle_r_m
            return self.circle_r_m * math.cos(a), self.circle_r_m * math.sin(a)
        p = self.line.interpolate(s_m)
        return p.x, p.y

    def locate(self, x_m: float, y_m: float) -> float:
        """Arc position of the outline point nearest (x, y)."""
        if self.circle_r_m is not None:
            return (math.atan2(y_m, x_m) % (2 * math.pi)) * self.circle_r_m
        return float(self.line.project(Point(x_m, y_m)))

    def extreme(self, ux: float, uy: float) -> float:
        """Arc position of the outline point furthest in direction (ux, uy)."""
        if self.circle_r_m is not None:
            return self.locate(ux, uy)
        coords = np.asarray(self.line.coords)[:-1]
        reach = coords @ np.array([ux, uy])
        # A flat side facing that way: its middle, not whichever end comes first.
        tied = coords[reach >= reach.max() - 1e-6 * max(1.0, abs(reach.max()))]
        x, y = tied.mean(axis=0)
        return self.locate(float(x), float(y))


@dataclass
class _Ring:
    outline: _Outline
    margin_m: float
    points: list[tuple[float, float]]
    chords_m: list[float]
    clearance_m: float


def _ring(region: Region, local: Polygon, n: int, boom_length_m: float, fill: float,
          clearance_m: float, current_toward_rad: float | None,
          fleet_en: np.ndarray) -> _Ring:
    hull = local.convex_hull
    c_min = max(MIN_SPACING_M, MIN_FILL * boom_length_m)
    # Perimeter of the hull grown by m is P + 2πm (Steiner's formula for convex sets).
    m_spacing = (n * c_min - hull.exterior.length) / (2 * math.pi)

    def build(m: float) -> _Ring:
        if region.circle is not None:
            r = region.circle.radius_m + m
            outline = _Outline(Point(0, 0).buffer(r, quad_segs=_QUAD_SEGS), circle_r_m=r)
        else:
            outline = _Outline(hull.buffer(m, quad_segs=_QUAD_SEGS))
        if current_toward_rad is not None:  # the gap faces upstream, where the current is from
            s_gap = outline.extreme(-math.sin(current_toward_rad), -math.cos(current_toward_rad))
        else:
            s_gap = outline.locate(float(fleet_en[0]), float(fleet_en[1]))
        s0 = s_gap + outline.length_m / (2 * n)
        pts = [outline.point(s0 + k * outline.length_m / n) for k in range(n)]
        chords = [math.dist(pts[k], pts[(k + 1) % n]) for k in range(n)]
        if n >= 3:
            lines = shapely.linestrings([[pts[k], pts[(k + 1) % n]] for k in range(n)])
            clear = float(shapely.distance(lines, local).min())
        else:
            clear = _lens_clearance(pts, boom_length_m, local)
        return _Ring(outline, m, pts, chords, clear)

    m0 = max(clearance_m, m_spacing, 0.0)
    if region.circle is not None and n >= 3:
        # Exact: the chord's distance from the centre is (R + m) cos(π/N) = R + clearance.
        radius = region.circle.radius_m
        return build(max(m0, (radius + clearance_m) / math.cos(math.pi / n) - radius))
    ring = build(m0)
    for _ in range(_MARGIN_STEPS):
        short = clearance_m - ring.clearance_m
        if short <= 1e-3 or not math.isfinite(short) \
                or max(ring.chords_m) > 4 * fill * boom_length_m:
            break  # clear enough, or so large it will be refused anyway
        if n >= 3:
            ring = build(ring.margin_m + short / math.cos(math.pi / n) + 1e-3)
        else:  # the lens widens by about a third of the chord's growth
            ring = build(ring.margin_m + max(short, 0.01 * ring.outline.length_m))
    return ring


def _lens_clearance(pts: list[tuple[float, float]], boom_length_m: float,
                    local: Polygon) -> float:
    """N = 2: how far the region stays inside the lens two booms of length L make between
    the stations (negative if it sticks out). Each boom as a circular arc of length L on
    the chord c: with half-angle φ, c/L = sin φ / φ (solved by bisection), radius
    ρ = c / (2 sin φ); the lens is the overlap of the two discs of radius ρ. With slack
    beyond a semicircle (c/L < 2/π) the semicircles are taken: floppier booms are not
    counted on to hold more."""
    (x0, y0), (x1, y1) = pts
    c = math.hypot(x1 - x0, y1 - y0)
    if c >= boom_length_m:
        return -math.inf  # taut or short: no lens
    if c / boom_length_m <= 2 / math.pi:
        phi = math.pi / 2  # semicircles: more slack than that is not counted on
    else:
        lo, hi = 1e-9, math.pi / 2
        for _ in range(60):
            phi = 0.5 * (lo + hi)
            if math.sin(phi) / phi > c / boom_length_m:
                lo = phi
            else:
                hi = phi
    rho = c / (2 * math.sin(phi))
    d = rho * math.cos(phi)  # chord's midpoint to each disc centre (phi < π/2: beyond)
    mx, my = (x0 + x1) / 2, (y0 + y1) / 2
    nx, ny = -(y1 - y0) / c, (x1 - x0) / c
    lens = (Point(mx + nx * d, my + ny * d).buffer(rho, quad_segs=_QUAD_SEGS)
            .intersection(Point(mx - nx * d, my - ny * d).buffer(rho, quad_segs=_QUAD_SEGS)))
    if lens.contains(local):
        return float(lens.exterior.distance(local))
    outside = [Point(p) for p in local.exterior.coords if not lens.contains(Point(p))]
    return -max((lens.distance(p) for p in outside), default=1e-3)


# --- routes -----------------------------------------------------------------------------

class _Router:
    """Transit legs that keep `clearance_m` off the region's hull: straight when they can,
    else round the outside of the ring (the outline grown by `clearance_m`)."""

    def __init__(self, local: Polygon, outline: _Outline, clearance_m: float) -> None:
        self.keep_out = local.convex_hull.buffer(max(clearance_m, 1e-6) - 1e-6,
                                                 quad_segs=_QUAD_SEGS)
        self.offset_m = max(clearance_m, 1.0)
        self.detour = orient(outline.polygon.buffer(self.offset_m, quad_segs=_QUAD_SEGS), 1.0)
        self._hulls: dict[tuple[float, float], tuple[LineString, tuple[float, float]]] = {}

    def _crosses(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        return bool(LineString([a, b]).intersects(self.keep_out))

    def _hull(self, a: tuple[float, float]) -> tuple[LineString, tuple[float, float]]:
        """The ring a boat at `a` goes round, and where it joins it (a itself, or the
        nearest point of the detour outline when it starts inside it)."""
        key = (float(a[0]), float(a[1]))
        if key not in self._hulls:
            boundary = self.detour.exterior
            if self.detour.contains(Point(key)):
                p = boundary.interpolate(boundary.project(Point(key)))
                entry = (p.x, p.y)
                hull = self.detour
            else:
                entry = key
                corners = np.vstack([np.asarray(boundary.coords), [key]])
                hull = orient(shapely.multipoints(corners).convex_hull, 1.0)
            self._hulls[key] = (LineString(hull.exterior.coords), entry)
        return self._hulls[key]

    def _outside(self, b: tuple[float, float]) -> tuple[float, float]:
        """The detour outline's point nearest station b (offset_m further out)."""
        boundary = self.detour.exterior
        p = boundary.interpolate(boundary.project(Point(b)))
        return p.x, p.y

    def _arc(self, a: tuple[float, float],
             b: tuple[float, float]) -> tuple[float, list[tuple[float, float]]]:
        """The shorter way round from a to b's outside point: its length and its points."""
        ring, entry = self._hull(a)
        b_out = self._outside(b)
        if not self._crosses(entry, b_out):
            return math.dist(a, entry) + math.dist(entry, b_out), [entry, b_out]
        total = float(ring.length)
        sa, sb = float(ring.project(Point(entry))), float(ring.project(Point(b_out)))
        direct = abs(sb - sa)
        if direct <= total - direct:
            path = [substring(ring, sa, sb)]
        elif sa < sb:  # the other way, through s = 0
            path = [substring(ring, sa, 0.0), substring(ring, total, sb)]
        else:
            path = [substring(ring, sa, total), substring(ring, 0.0, sb)]
        pts: list[tuple[float, float]] = [entry]
        for part in path:
            if part.geom_type == "LineString":
                pts.extend((x, y) for x, y in part.coords)
        pts.append(b_out)
        length = math.dist(a, entry) + sum(math.dist(p, q) for p, q in itertools.pairwise(pts))
        return length, pts

    def length(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        a, b = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        if not self._crosses(a, b):
            return math.dist(a, b)
        length, _ = self._arc(a, b)
        return length + self.offset_m

    def via(self, a: tuple[float, float], b: tuple[float, float]) -> list[tuple[float, float]]:
        """Detour points between a and b (none for a straight leg). The arc is thinned
        (Douglas-Peucker, tolerance half the offset) so it keeps half the offset outside
        the ring with a handful of way-points."""
        a, b = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        if not self._crosses(a, b):
            return []
        _, pts = self._arc(a, b)
        thin = LineString(pts).simplify(self.offset_m / 2, preserve_topology=False)
        out = [(x, y) for x, y in thin.coords]
        if math.dist(out[0], a) < 1e-6:
            out = out[1:]
        return out


# --- missions ---------------------------------------------------------------------------

def dock_timeout_s(k: int) -> float:
    """NAV_DOCK param2 (s) for the boat at place k of the chain (1 <= k <= N - 1), docking
    with the boat at k - 1.

    The executor counts a dock's timeout from the item's start, while the boat still waits
    for its target to hold for it (`companion.chain_steps`), and the docks run one after
    another: the boat at k - 1 holds only once it has docked itself and paid out its boom.
    So the boat at k gets its own DOCK_TIMEOUT_S plus, for each of the k - 1 docks before
    it, that dock's whole timeout and a separation. With 300 s for every dock, the seventh
    docker of an 8-boat ring in `river` failed "no contact in 300 s" while its target was
    still docking (each dock and separation took 25-55 s there, so six came to 330 s). A
    boat stuck earlier in the chain still fails first, on its own shorter timeout."""
    if k < 1:
        raise ValueError(f"place {k}: the boat at place 0 holds, it does not dock")
    return DOCK_TIMEOUT_S + (k - 1) * (DOCK_TIMEOUT_S + SEPARATE_ALLOWANCE_S)


def _missions(order: list[int], lat_lon: list[tuple[float, float]],
              pts: list[tuple[float, float]], detours: dict[int, list[tuple[float, float]]],
              boom_length_m: float, formation_id: int, transit_speed_m_s: float,
              approach_speed_m_s: float, meet: tuple[float, float] | None = None,
              meet_en: tuple[float, float] | None = None,
              upstream_deg: float | None = None) -> dict[int, list[MissionItem]]:
    """Each boat's items, as the chain contract lists them (s_k = order[k], P_k its station):
      boat 0:  speed(transit) · WP P_0 · WAIT(F) · HOLD P_0 (s_1) · HOLD M (s_{N-1})
               · SEPARATE P_0 (L) · LOITER P_0
      boat k:  speed(transit) · WP P_k · WAIT(F) · speed(approach) · DOCK(s_{k-1}) at P_{k-1}
               · SEPARATE P_k (L) · HOLD P_k (s_{k+1}) · LOITER P_k
      boat N-1: ... · DOCK(s_{N-2}) at P_{N-2} · SEPARATE P_{N-1} (L) · CLOSE_RING(s_0) at M
               · SEPARATE P_{N-1} (L) · LOITER P_{N-1}
    where M is the meeting point in the last gap (`_meeting_point`); for N = 2 there is
    none and boat 0's two holds and the close are at P_0, as the contract lists them.
    with any detour way-points between the first speed and WP P_k. Docks come in over the
    target's stern (its reel, and the marker the sim paints on the transom; NAV_DOCK p3
    STERN, so the docker lines up astern of her first, `chain_steps`). With a known
    current every hold faces upstream (param4, `upstream_deg`): a differential hull holds
    its point only along its bow, and a target held across the current (her stern turned
    to the docker, as without one) was swept 2.9-5.2 m off the meeting point at every
    closing latch of 11 river runs; facing the current she holds it with her surge, and
    the docker comes in against the current over her transom, as a boat berths. With no
    current known each hold turns its stern to the boat docking with it (the bearing
    docker -> holder), so the docker is already in line and goes straight in.
    NAV_SEPARATE drives at the transit speed (p2): at the approach speed a boat paying out
    boom upstream against the river's 0.3 m/s stalled. Timeouts: none for the waits and
    holds, 300 s for the close, and for each NAV_DOCK its place's `dock_timeout_s`."""
    n = len(order)
    g, f = M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_MISSION

    def at(k: int) -> tuple[int, int]:
        lat, lon = lat_lon[k % n]
        return round(lat * 1e7), round(lon * 1e7)

    def stern_to(k: int, docker: int) -> float:
        """Heading (deg) for the holder at P_k: upstream with a known current, else the
        one that shows its stern (reel and marker) to the boat coming from P_docker (the
        bearing from P_docker to P_k)."""
        if upstream_deg is not None:
            return upstream_deg
        (xd, yd), (xk, yk) = pts[docker % n], pts[k % n]
        return math.degrees(math.atan2(xk - xd, yk - yd)) % 360.0

    if meet is None or meet_en is None:
        meet_at, meet_heading = at(0), stern_to(0, n - 1)
    else:
        meet_at = (round(meet[0] * 1e7), round(meet[1] * 1e7))
        (xd, yd), (xm, ym) = pts[n - 1], meet_en
        meet_heading = (upstream_deg if upstream_deg is not None
                        else math.degrees(math.atan2(xm - xd, ym - yd)) % 360.0)

    speed = [(f, M.MAV_CMD_DO_CHANGE_SPEED, 1, transit_speed_m_s, -1, 0, 0, 0)]
    approach = (f, M.MAV_CMD_DO_CHANGE_SPEED, 1, approach_speed_m_s, -1, 0, 0, 0)
    missions: dict[int, list[MissionItem]] = {}
    for k, sysid in enumerate(order):
        rows: list[tuple] = list(speed)
        for lat, lon in detours[sysid]:
            rows.append((g, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, math.nan,
                         round(lat * 1e7), round(lon * 1e7)))
        rows += [(g, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, math.nan, *at(k)),
                 (f, chain.WAIT_FORMATION_START, formation_id, 0, 0, 0, 0, 0)]
        last = order[n - 1]
        if k == 0:
            rows += [(g, chain.NAV_HOLD_DOCK_TARGET, order[1], 0, 0, stern_to(0, 1), *at(0)),
                     (g, chain.NAV_HOLD_DOCK_TARGET, last, 0, 0, meet_heading, *meet_at)]
            if n >= 3:
                rows.append((g, chain.NAV_SEPARATE, boom_length_m, transit_speed_m_s, 0, 0, *at(0)))
        else:
            rows += [approach,
                     (g, chain.NAV_DOCK, order[k - 1], dock_timeout_s(k),
                      chain.APPROACH_SIDE_STERN, 0, *at(k - 1)),
                     (g, chain.NAV_SEPARATE, boom_length_m, transit_speed_m_s, 0, 0, *at(k))]
            if k < n - 1:
                rows.append((g, chain.NAV_HOLD_DOCK_TARGET, order[k + 1], 0, 0,
                             stern_to(k, k + 1), *at(k)))
            else:
                rows += [(g, chain.NAV_CLOSE_RING, order[0], DOCK_TIMEOUT_S,
                          chain.APPROACH_SIDE_STERN, 0, *meet_at),
                         (g, chain.NAV_SEPARATE, boom_length_m, transit_speed_m_s, 0, 0, *at(k))]
        rows.append((g, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, *at(k)))
        missions[sysid] = [item(seq, frame, cmd, _f32(p1), _f32(p2), _f32(p3), _f32(p4), x, y)
                           for seq, (frame, cmd, p1, p2, p3, p4, x, y) in enumerate(rows)]
    return missions


def _f32(v: float) -> float:
    """The value as MISSION_ITEM_INT's float32 carries it, so a download compares equal."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _en(frame: LocalFrame, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    n, e = frame.to_ne_m(lat_deg, lon_deg)
    return e, n
