"""Missions the SITL tests fly, laid out around the simulator's origin."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from companion.geo import LocalFrame
from sim.world import DEFAULT_ORIGIN
from tests.sitl.gcs import Item

FRAME = LocalFrame(*DEFAULT_ORIGIN)


def lawnmower(count: int, east0_m: float = 0.0, leg_m: float = 6.0, spacing_m: float = 4.0,
              with_speed: bool = True) -> list[Item]:
    """A back-and-forth survey of `count` items (a DO_CHANGE_SPEED first when asked)."""
    items: list[Item] = []
    if with_speed:
        items.append(Item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1, 0,
                          0, 0, 0.0))
    row = 0
    while len(items) < count:
        north = 4.0 + row * spacing_m
        for east in ((0.0, leg_m) if row % 2 == 0 else (leg_m, 0.0)):
            if len(items) >= count:
                break
            lat, lon = FRAME.to_lat_lon(north, east0_m + east)
            items.append(Item(len(items), M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                              M.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0, math.nan,
                              round(lat * 1e7), round(lon * 1e7), 0.0))
        row += 1
    return items
