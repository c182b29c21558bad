"""Failsafes end to end: a pymavlink ground station flies `corral sim` over UDP. It goes
silent (the link clock there is the wall clock, as on a boat), or uploads a fence."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from companion.geo import distance_bearing
from companion.modes import Mode
from mission.gcs_client import Gcs
from mission.items import item

TIMEOUT_S = 2.0


def beating(gcs: Gcs, seconds: float, clock: WallClock) -> None:
    """Be a live GCS for `seconds`: a heartbeat every half second, listening between."""
    end = clock.now_s() + seconds
    while clock.now_s() < end:
        gcs.send_heartbeat()
        gcs.recv("NO_SUCH_MESSAGE", 0.5)


def test_a_silent_gcs_sends_her_home_and_is_told_when_it_returns(gcs: Gcs) -> None:
    clock = WallClock()
    assert gcs.set_param("FS_GCS_TIMEOUT", TIMEOUT_S).param_value == TIMEOUT_S
    beating(gcs, 1.0, clock)
    pos = gcs.recv("GLOBAL_POSITION_INT")
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    result = gcs.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, -1,
                             M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                             pos.lat + 90_000, pos.lon, 0.0)  # 1 km north
    assert result == M.MAV_RESULT_ACCEPTED
    beating(gcs, 1.0, clock)
    assert gcs.heartbeat().custom_mode == Mode.GUIDED
    mark = gcs.mark()
    gcs.send_heartbeat()  # the last one
    silent_from_s = clock.now_s()
    said = gcs.recv("STATUSTEXT", TIMEOUT_S + 5.0,
                    lambda m: m.text.startswith("GCS failsafe: no heartbeat"), since=mark)
    assert said is not None
    told_after_s = clock.now_s() - silent_from_s
    print(f"\nSITL: GCS silent -> told after {told_after_s:.2f} s of wall time "
          f"(FS_GCS_TIMEOUT {TIMEOUT_S:g} s)")
    assert TIMEOUT_S - 0.6 <= told_after_s <= TIMEOUT_S + 2.0
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.RTL, since=mark)
    status = gcs.recv("SYS_STATUS", 3.0)  # the next one, sent after the failsafe
    bit = M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    assert status.onboard_control_sensors_present & bit
    assert not status.onboard_control_sensors_health & bit
    mark = gcs.mark()
    beating(gcs, 3.0, clock)  # the radio is back
    assert gcs.recv("STATUSTEXT", 1.0, lambda m: m.text == "GCS failsafe cleared", since=mark)
    assert gcs.heartbeat().custom_mode == Mode.RTL  # no automatic return to GUIDED


def test_a_fence_uploaded_over_the_mission_protocol_is_enforced(gcs: Gcs) -> None:
    """An exclusion circle 30 m ahead (radius 10 m): she stops short of it and says so."""
    pos = gcs.recv("GLOBAL_POSITION_INT")
    circle = [item(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 10.0, 0, 0, 0,
                   pos.lat + 2700, pos.lon, 0.0, mission_type=M.MAV_MISSION_TYPE_FENCE)]
    assert gcs.upload(circle, mission_type=M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_ACCEPTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    mark = gcs.mark()
    assert gcs.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, -1,
                           M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                           pos.lat + 9000, pos.lon, 0.0) == M.MAV_RESULT_ACCEPTED  # 100 m on
    said = gcs.recv("STATUSTEXT", 60.0,
                    lambda m: m.text == "Fence failsafe: inside exclusion circle 1", since=mark)
    assert said is not None
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.LOITER, since=mark)
    # Keeping station short of the circle: never within its radius, by what she reports.
    closest_m = math.inf
    for _ in range(10):
        p = gcs.recv("GLOBAL_POSITION_INT", 2.0)
        closest_m = min(closest_m, distance_bearing(p.lat / 1e7, p.lon / 1e7,
                                                    (pos.lat + 2700) / 1e7, pos.lon / 1e7)[0])
    assert closest_m > 10.0
