"""A formation mission uploaded to `corral sim` over UDP by a pymavlink GCS, downloaded back
identical, and read by name with the Corral dialect."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from mission import chain
from mission.dialect import corral
from mission.gcs_client import Gcs
from mission.items import MissionItem, item
from tests.sitl.missions import FRAME

G = M.MAV_FRAME_GLOBAL_INT


def _at(north_m: float, east_m: float) -> tuple[int, int]:
    lat, lon = FRAME.to_lat_lon(north_m, east_m)
    return round(lat * 1e7), round(lon * 1e7)


def formation() -> list[MissionItem]:
    """Boat 2 of a ring: to its way-point, wait, dock with 3, separate, hold for 1.
    Params exact in float32, so the download compares bit for bit."""
    return [
        item(0, G, M.MAV_CMD_NAV_WAYPOINT, 0, 2, 0, math.nan, *_at(20, 0)),
        item(1, M.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 1, 0),
        item(2, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.5, -1),
        item(3, G, chain.NAV_DOCK, 3, 300, chain.APPROACH_SIDE_STERN, 0, *_at(20, 10)),
        item(4, G, chain.NAV_SEPARATE, 30, 0.25, 2, 0, *_at(20, -20)),
        item(5, G, chain.NAV_HOLD_DOCK_TARGET, 1, 0, 0, math.nan, *_at(20, -20)),
    ]


def test_a_formation_uploads_and_downloads_identical_and_reads_by_name(gcs: Gcs) -> None:
    items = formation()
    assert gcs.upload(items) == M.MAV_MISSION_ACCEPTED
    back = gcs.download()
    assert [i.comparable() for i in back] == [i.comparable() for i in items]
    names = [corral.enums["MAV_CMD"][i.command].name for i in back]
    assert names == ["MAV_CMD_NAV_WAYPOINT", "MAV_CMD_CORRAL_WAIT_FORMATION_START",
                     "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_CORRAL_NAV_DOCK",
                     "MAV_CMD_CORRAL_NAV_SEPARATE", "MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET"]


def test_a_dock_with_no_target_is_refused_and_keeps_the_previous_mission(gcs: Gcs) -> None:
    good = formation()
    assert gcs.upload(good) == M.MAV_MISSION_ACCEPTED
    bad = formation()
    bad[3] = item(3, G, chain.NAV_DOCK, math.nan, 300, 0, 0, *_at(20, 10))
    assert gcs.upload(bad) == M.MAV_MISSION_INVALID_PARAM1
    assert [i.comparable() for i in gcs.download()] == [i.comparable() for i in good]
