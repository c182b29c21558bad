"""Way-point patterns, as lists of mission items in a local frame about an origin."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from companion.geo import LocalFrame
from mission.items import MissionItem, item


def waypoint(seq: int, frame: LocalFrame, north_m: float, east_m: float) -> MissionItem:
    lat, lon = frame.to_lat_lon(north_m, east_m)
    return item(seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0,
                0.0, math.nan, round(lat * 1e7), round(lon * 1e7), 0.0)


def change_speed(seq: int, speed_m_s: float) -> MissionItem:
    return item(seq, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1, 0, 0, 0,
                0.0)


def lawnmower(frame: LocalFrame, count: int, east0_m: float = 0.0, leg_m: float = 6.0,
              spacing_m: float = 4.0, speed_m_s: float | None = 1.0) -> list[MissionItem]:
    """A back-and-forth survey of `count` items (a DO_CHANGE_SPEED first if a speed is given)."""
    items: list[MissionItem] = [change_speed(0, speed_m_s)] if speed_m_s else []
    row = 0
    while len(items) < count:
        north = 4.0 + row * spacing_m
        for east in ((0.0, leg_m) if row % 2 == 0 else (leg_m, 0.0)):
            if len(items) < count:
                items.append(waypoint(len(items), frame, north, east0_m + east))
        row += 1
    return items


def perimeter(frame: LocalFrame, centre_ne_m: tuple[float, float], radius_m: float,
              count: int) -> list[MissionItem]:
    """`count` way-points evenly round a circle, clockwise from north: a spill's edge."""
    n0, e0 = centre_ne_m
    return [waypoint(i, frame, n0 + radius_m * math.cos(2 * math.pi * i / count),
                     e0 + radius_m * math.sin(2 * math.pi * i / count)) for i in range(count)]
