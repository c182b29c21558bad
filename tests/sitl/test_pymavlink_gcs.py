"""A pymavlink ground station flies `corral sim`, as MAVProxy would."""

from __future__ import annotations

import itertools
import math
import struct
import subprocess
import sys
from pathlib import Path

from pymavlink import mavutil

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.modes import MODE_NAMES
from companion.clock import unix_time_us
from companion.geo import distance_bearing
from companion.modes import Mode
from mission.gcs_client import Gcs
from mission.items import item
from tests.sitl.missions import lawnmower
from tests.sitl.sim_process import SimProcess


def time_now_s() -> float:
    return unix_time_us() / 1e6


ENCODING_BITS = (M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)


def test_heartbeat_says_surface_boat_with_generic_identity(gcs: Gcs) -> None:
    hb = gcs.heartbeat()
    assert hb.type == M.MAV_TYPE_SURFACE_BOAT
    assert hb.autopilot == M.MAV_AUTOPILOT_GENERIC
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == Mode.HOLD


def test_autopilot_version_has_exactly_one_param_encoding_bit(gcs: Gcs) -> None:
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
        M.MAV_RESULT_ACCEPTED
    version = gcs.recv("AUTOPILOT_VERSION")
    assert version is not None
    bits = version.capabilities & ENCODING_BITS
    assert bits == M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert gcs.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("AUTOPILOT_VERSION") is not None


def test_default_telemetry_streams_arrive(gcs: Gcs) -> None:
    wanted = {"SYS_STATUS", "GLOBAL_POSITION_INT", "ATTITUDE", "GPS_RAW_INT", "VFR_HUD",
              "BATTERY_STATUS", "HOME_POSITION", "MISSION_CURRENT", "SERVO_OUTPUT_RAW",
              "EXTENDED_SYS_STATE", "SYSTEM_TIME", "CURRENT_MODE"}
    seen: set[str] = set()
    end = gcs.clock.now_s() + 8.0
    while seen < wanted and gcs.clock.now_s() < end:
        msg = gcs.recv(sorted(wanted), 1.0)
        if msg is not None:
            seen.add(msg.get_type())
    assert seen == wanted
    status = gcs.recv("SYS_STATUS")
    for bit in (M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_SENSOR_3D_GYRO,
                M.MAV_SYS_STATUS_SENSOR_3D_MAG):
        assert status.onboard_control_sensors_present & bit
        assert status.onboard_control_sensors_health & bit


def test_message_interval_changes_a_stream_rate(gcs: Gcs) -> None:
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME, 50_000) == \
        M.MAV_RESULT_ACCEPTED
    first = gcs.recv("SYSTEM_TIME")
    count = 0
    end = gcs.clock.now_s() + 1.0
    while gcs.clock.now_s() < end:
        if gcs.recv("SYSTEM_TIME", 0.3):
            count += 1
    assert first is not None and count >= 10  # 20 Hz asked; 1 Hz by default
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 99999, 50_000) == M.MAV_RESULT_UNSUPPORTED


def test_timesync_is_answered(gcs: Gcs) -> None:
    gcs.mav.timesync_send(0, 123456789)
    reply = gcs.recv("TIMESYNC", 3.0, lambda m: m.ts1 == 123456789)
    assert reply is not None and reply.tc1 > 0


def test_downloads_every_parameter_with_right_index_and_count(gcs: Gcs) -> None:
    params = gcs.params()
    count = next(iter(params.values())).param_count
    assert sorted(params) == list(range(count))
    names = {p.param_id for p in params.values()}
    assert {"SYSID_THISMAV", "WP_RADIUS", "MAV_AUTOPILOT"} <= names
    sysid = next(p for p in params.values() if p.param_id == "SYSID_THISMAV")
    assert sysid.param_type == M.MAV_PARAM_TYPE_INT32
    # Byte-wise encoding: the float field carries the integer's bits.
    assert struct.unpack("<i", struct.pack("<f", sysid.param_value))[0] == 1
    by_index = gcs.mav.param_request_read_send(1, 1, b"", sysid.param_index)
    del by_index
    again = gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_index == sysid.param_index)
    assert again.param_id == "SYSID_THISMAV"


def test_refused_parameter_keeps_old_value_and_says_why(gcs: Gcs) -> None:
    mark = gcs.mark()
    echo = gcs.set_param("WP_RADIUS", 1000.0)
    assert echo.param_value == 2.0
    text = gcs.recv("STATUSTEXT", 3.0, lambda m: "WP_RADIUS" in m.text, since=mark)
    mark = gcs.mark()
    bits = struct.unpack("<f", struct.pack("<i", 9))[0]
    assert gcs.set_param("SYSID_THISMAV", bits, M.MAV_PARAM_TYPE_INT32) is not None
    assert gcs.recv("STATUSTEXT", 3.0, lambda m: "after reboot" in m.text, since=mark)
    assert text is not None and "outside" in text.text
    assert gcs.set_param("WP_RADIUS", math.nan).param_value == 2.0
    assert gcs.read_param("WP_RADIUS").param_value == 2.0


def test_parameter_survives_restart(state_dir: Path, port: int) -> None:
    with SimProcess(state_dir, port) as proc:
        g = Gcs(port)
        assert g.heartbeat(15.0), proc.log()
        assert g.set_param("WP_RADIUS", 3.5).param_value == 3.5
        g.close()
    with SimProcess(state_dir, port) as proc:
        g = Gcs(port)
        assert g.heartbeat(15.0), proc.log()
        assert g.read_param("WP_RADIUS").param_value == 3.5
        g.close()


def test_mission_upload_download_round_trip_and_survives_restart(state_dir: Path,
                                                                  port: int) -> None:
    items = lawnmower(24)
    with SimProcess(state_dir, port) as proc:
        g = Gcs(port)
        assert g.heartbeat(15.0), proc.log()
        assert g.upload(items) == M.MAV_MISSION_ACCEPTED
        down = g.download()
        assert [i.comparable() for i in down] == [i.comparable() for i in items]
        g.close()
    with SimProcess(state_dir, port) as proc:
        g = Gcs(port)
        assert g.heartbeat(15.0), proc.log()
        down = g.download()
        assert [i.comparable() for i in down] == [i.comparable() for i in items]
        g.close()


def test_legacy_mission_item_upload(gcs: Gcs) -> None:
    items = lawnmower(5, with_speed=False)
    assert gcs.upload(items, legacy=True) == M.MAV_MISSION_ACCEPTED
    down = gcs.download()
    assert [(i.seq, i.command) for i in down] == [(i.seq, i.command) for i in items]
    legacy_down = gcs.download(legacy=True)
    for a, b in zip(legacy_down, down, strict=True):
        assert a.seq == b.seq and abs(a.x - b.x) <= 80 and abs(a.y - b.y) <= 80
    for a, b in zip(down, items, strict=True):
        # float32 degrees on the wire: 96.3° is resolved to 7.6e-6° (76 in degE7, < 1 m)
        assert abs(a.x - b.x) <= 80 and abs(a.y - b.y) <= 80


def test_out_of_order_item_is_dropped_and_re_requested(gcs: Gcs) -> None:
    items = lawnmower(4, with_speed=False)
    gcs.mav.mission_count_send(1, 1, len(items), 0)
    req = gcs.recv("MISSION_REQUEST_INT")
    assert req.seq == 0
    gcs.send_item(items[2])  # not the one asked for
    again = gcs.recv("MISSION_REQUEST_INT")
    assert again.seq == 0
    for it in items:
        gcs.send_item(it)
        msg = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"])
    assert msg.get_type() == "MISSION_ACK" and msg.type == M.MAV_MISSION_ACCEPTED


def test_failed_upload_keeps_previous_mission(gcs: Gcs) -> None:
    good = lawnmower(6)
    assert gcs.upload(good) == M.MAV_MISSION_ACCEPTED
    bad = lawnmower(6)
    bad[3] = item(3, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0,
                  bad[3].x, bad[3].y, 10.0)
    assert gcs.upload(bad) == M.MAV_MISSION_UNSUPPORTED
    bad_frame = lawnmower(6)
    bad_frame[2] = item(2, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 1, 1, 0.0)
    assert gcs.upload(bad_frame) == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert [i.comparable() for i in gcs.download()] == [i.comparable() for i in good]


def test_cancelled_upload_keeps_previous_mission(gcs: Gcs) -> None:
    good = lawnmower(5)
    assert gcs.upload(good) == M.MAV_MISSION_ACCEPTED
    gcs.mav.mission_count_send(1, 1, 8, 0)
    assert gcs.recv("MISSION_REQUEST_INT").seq == 0
    gcs.send_item(good[0])
    assert gcs.recv("MISSION_REQUEST_INT").seq == 1
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)
    assert [i.comparable() for i in gcs.download()] == [i.comparable() for i in good]


def test_stalled_upload_is_retried_then_cancelled(gcs: Gcs) -> None:
    gcs.mav.mission_count_send(1, 1, 3, 0)
    requests = []
    end = gcs.clock.now_s() + 12.0
    ack = None
    while gcs.clock.now_s() < end and ack is None:
        msg = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 3.0)
        if msg is None:
            break
        if msg.get_type() == "MISSION_ACK":
            ack = msg
        else:
            requests.append(gcs.clock.now_s())
    # Item 0 asked again every 0.5 s (MAVSDK's own timer), the GCS let go after the
    # spec's 5 x 1.5 s without an item.
    assert 14 <= len(requests) <= 17
    assert all(0.35 < b - a < 0.9 for a, b in itertools.pairwise(requests))
    assert ack is not None and ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    assert 7.0 < gcs.clock.now_s() - requests[0] < 9.5


def test_fence_and_rally_lists_are_separate(gcs: Gcs) -> None:
    mission = lawnmower(4)
    assert gcs.upload(mission) == M.MAV_MISSION_ACCEPTED
    x, y = mission[1].x, mission[1].y
    fence = [item(i, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4, 0, 0, 0,
                  x + dx, y + dy, 0.0) for i, (dx, dy) in
             enumerate([(-2000, -2000), (2000, -2000), (2000, 2000), (-2000, 2000)])]
    rally = [item(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_RALLY_POINT, 0, 0, 0, 0, x, y,
                  0.0)]
    assert gcs.upload(fence, mission_type=M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_ACCEPTED
    assert gcs.upload(rally, mission_type=M.MAV_MISSION_TYPE_RALLY) == M.MAV_MISSION_ACCEPTED
    assert len(gcs.download(M.MAV_MISSION_TYPE_FENCE)) == 4
    assert len(gcs.download(M.MAV_MISSION_TYPE_RALLY)) == 1
    assert len(gcs.download()) == 4
    gcs.mav.mission_clear_all_send(1, 1, M.MAV_MISSION_TYPE_FENCE)
    assert gcs.recv("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert gcs.download(M.MAV_MISSION_TYPE_FENCE) == []
    assert len(gcs.download()) == 4


def test_flies_mission_and_reports_every_item_reached(gcs: Gcs) -> None:
    items = lawnmower(22)
    assert gcs.upload(items) == M.MAV_MISSION_ACCEPTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    mark = gcs.mark()
    assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    last_seq = len(items) - 1
    assert gcs.recv("MISSION_ITEM_REACHED", 60.0, lambda m: m.seq == last_seq, since=mark)
    reached = [m.seq for m in gcs.history[mark:] if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == list(range(len(items)))
    hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.AUTO)
    assert hb is not None and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    current = gcs.recv("MISSION_CURRENT", 3.0)
    assert current.mission_state == M.MISSION_STATE_COMPLETE
    # Keeps station at the end rather than drifting off: still inside the radius later on.
    last = items[-1]
    for _ in range(3):
        pos = gcs.recv("GLOBAL_POSITION_INT", 3.0)
        dist, _ = distance_bearing(pos.lat / 1e7, pos.lon / 1e7, last.x / 1e7, last.y / 1e7)
        assert dist <= 2.0 + 1.0  # WP_RADIUS plus the loiter's return hysteresis
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    hb = gcs.recv("HEARTBEAT", 3.0, lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None


def test_modes_change_by_command_and_by_legacy_set_mode(gcs: Gcs) -> None:
    custom = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, custom, Mode.LOITER) == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.LOITER)
    gcs.mav.set_mode_send(1, custom, Mode.MANUAL)
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.MANUAL)
    assert gcs.command(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_SAFE_RECOVERY) == \
        M.MAV_RESULT_ACCEPTED
    assert gcs.recv("CURRENT_MODE", 3.0, lambda m: m.custom_mode == Mode.RTL)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, custom, 77) == M.MAV_RESULT_DENIED
    # AUTO without a mission is valid but cannot be done.
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, custom, Mode.AUTO) == M.MAV_RESULT_FAILED
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AVAILABLE_MODES, 0) == \
        M.MAV_RESULT_ACCEPTED
    names = set()
    for _ in range(len(Mode)):
        msg = gcs.recv("AVAILABLE_MODES", 3.0)
        names.add(msg.mode_name)
    assert names == set(MODE_NAMES.values())


def test_unknown_command_is_unsupported_and_nan_is_refused(gcs: Gcs) -> None:
    assert gcs.command(31999, 1, 2, 3) == M.MAV_RESULT_UNSUPPORTED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, math.nan) == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, math.inf) == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 50.0) == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, math.nan) == M.MAV_RESULT_DENIED
    hb = gcs.heartbeat()
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_go_to_by_command_int_then_keeps_station(gcs: Gcs) -> None:
    pos = gcs.recv("GLOBAL_POSITION_INT")
    target_lat, target_lon = pos.lat + 900, pos.lon  # ~10 m north
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    mark = gcs.mark()
    result = gcs.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, -1,
                             M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                             target_lat, target_lon, 0.0)
    assert result == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.GUIDED, since=mark)

    def near(m) -> bool:  # type: ignore[no-untyped-def]
        d, _ = distance_bearing(m.lat / 1e7, m.lon / 1e7, target_lat / 1e7, target_lon / 1e7)
        return d < 2.0

    assert gcs.recv("STATUSTEXT", 30.0, lambda m: "keeping station" in m.text, since=mark)
    assert gcs.recv("GLOBAL_POSITION_INT", 5.0, near) is not None
    bad = gcs.command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, -1, 1, 0, 0,
                          1_000_000_000, target_lon, 0.0)
    assert bad == M.MAV_RESULT_DENIED


def test_arming_refused_with_reason_when_checks_fail(gcs: Gcs) -> None:
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    # Demand more satellites than the GPS sees: arming now fails and says why.
    bits = struct.unpack("<f", struct.pack("<i", 20))[0]
    gcs.set_param("ARMING_GPS_SATS", bits, M.MAV_PARAM_TYPE_INT32)
    mark = gcs.mark()
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert gcs.recv("STATUSTEXT", 3.0, lambda m: "satellites" in m.text, since=mark)
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196) == M.MAV_RESULT_ACCEPTED


def test_motor_test_only_while_disarmed(state_dir: Path, port: int) -> None:
    with SimProcess(state_dir, port, speedup=1.0) as proc:  # real time: a 2 s test is visible
        gcs = Gcs(port)
        assert gcs.heartbeat(15.0) and gcs.wait_ready(), proc.log()
        _motor_test_only_while_disarmed(gcs)
        gcs.close()


def _motor_test_only_while_disarmed(gcs: Gcs) -> None:
    assert gcs.command(M.MAV_CMD_DO_MOTOR_TEST, 1, M.MOTOR_TEST_THROTTLE_PERCENT, 30, 2) == \
        M.MAV_RESULT_ACCEPTED
    servo = gcs.recv("SERVO_OUTPUT_RAW", 3.0, lambda m: m.servo1_raw > 1550)
    assert servo is not None and servo.servo2_raw == 1500
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_MOTOR_TEST, 1, M.MOTOR_TEST_THROTTLE_PERCENT, 30, 2) == \
        M.MAV_RESULT_DENIED


def test_malformed_frames_are_dropped_and_the_link_lives_on(gcs: Gcs, sim: SimProcess) -> None:
    garbage = bytes([0xFD, 9, 0, 0, 1, 255, 190, 0, 0, 0]) + b"\x00" * 9 + b"\x12\x34"
    gcs.conn.write(garbage + b"noise that is not mavlink" * 4)
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == \
        M.MAV_RESULT_ACCEPTED


def test_tlog_is_readable_by_mavlogdump(sim: SimProcess, gcs: Gcs, state_dir: Path) -> None:
    assert gcs.command(31999) == M.MAV_RESULT_UNSUPPORTED
    sim.stop()
    tlog = state_dir.parent / "sim.tlog"
    mavlogdump = Path(sys.executable).with_name("mavlogdump.py")
    out = subprocess.run([sys.executable, str(mavlogdump), "--dialect", "all", str(tlog)],
                         capture_output=True, text=True, timeout=120).stdout
    assert "HEARTBEAT {type : 11" in out
    assert "COMMAND_LONG {target_system : 1, target_component : 1, command : 31999" in out
    assert "COMMAND_ACK {command : 31999, result : 3" in out
    log = mavutil.mavlink_connection(str(tlog), dialect="all")
    first = log.recv_match()
    assert first is not None and abs(first._timestamp - time_now_s()) < 600  # real UTC stamps


def test_set_current_by_message_and_by_command(gcs: Gcs) -> None:
    assert gcs.upload(lawnmower(10)) == M.MAV_MISSION_ACCEPTED
    gcs.mav.mission_set_current_send(1, 1, 4)
    assert gcs.recv("MISSION_CURRENT", 3.0, lambda m: m.seq == 4)
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 6) == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("MISSION_CURRENT", 3.0, lambda m: m.seq == 6)
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 60) == M.MAV_RESULT_DENIED


def test_set_home_then_return_to_launch_goes_there(gcs: Gcs) -> None:
    pos = gcs.recv("GLOBAL_POSITION_INT")
    home_lat, home_lon = pos.lat / 1e7 + 0.0001, pos.lon / 1e7  # ~11 m north
    assert gcs.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, home_lat, home_lon, 0) == \
        M.MAV_RESULT_ACCEPTED
    # Sent at once on the change, not at the next 5 s stream slot.
    home = gcs.recv("HOME_POSITION", 2.0, lambda m: abs(m.latitude / 1e7 - home_lat) < 1e-6)
    assert home is not None
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5) == M.MAV_RESULT_ACCEPTED
    mark = gcs.mark()
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("STATUSTEXT", 30.0, lambda m: "RTL: arrived" in m.text, since=mark)
    pos = gcs.recv("GLOBAL_POSITION_INT")
    dist, _ = distance_bearing(pos.lat / 1e7, pos.lon / 1e7, home_lat, home_lon)
    assert dist < 3.0
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == Mode.RTL)
