"""Telemetry: what each message says about the boat, and when it is sent.

Rates run on the link's (wall) clock so a GCS sees the same message rates whatever
the simulation speed-up; stamps inside the messages (time_boot_ms) are vehicle time.
`SET_MESSAGE_INTERVAL` changes a rate, `REQUEST_MESSAGE` sends one now.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot_bridge.dialect import mavlink
from autopilot_bridge.identity import Identity
from autopilot_bridge.modes import STANDARD_MODE, base_mode_flags
from companion.autopilot import Autopilot
from companion.boards import GpsFix
from companion.clock import unix_time_us
from companion.modes import Mode

M = mavlink

DEFAULT_INTERVALS_S: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.2,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    M.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_CURRENT_MODE: 1.0,
}

SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_GPS
           | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_AHRS
           | M.MAV_SYS_STATUS_SENSOR_BATTERY | M.MAV_SYS_STATUS_PREARM_CHECK)


UINT16_UNKNOWN = 0xFFFF


def gps_raw_int_message(gps: GpsFix | None) -> object:
    """GPS_RAW_INT as the receiver said it: the fix's own epoch, type, satellites, HDOP and
    accuracy; HDOP, speed and course marked unknown while it has no solution."""
    if gps is None:
        return M.MAVLink_gps_raw_int_message(0, M.GPS_FIX_TYPE_NO_GPS, 0, 0, 0, UINT16_UNKNOWN,
                                             UINT16_UNKNOWN, UINT16_UNKNOWN, UINT16_UNKNOWN,
                                             255)
    epoch_s = gps.time_s if gps.fix_time_s is None else gps.fix_time_s
    solved = gps.fix_type >= M.GPS_FIX_TYPE_2D_FIX
    hdop = min(round(gps.hdop * 100), UINT16_UNKNOWN - 1) if solved else UINT16_UNKNOWN
    vel = min(round(gps.speed_m_s * 100), UINT16_UNKNOWN - 1) if solved else UINT16_UNKNOWN
    cog = round(math.degrees(gps.course_rad) * 100) % 36000 if solved else UINT16_UNKNOWN
    h_acc_mm = min(round(gps.eph_m * 1000), 0xFFFFFFFF)
    return M.MAVLink_gps_raw_int_message(
        max(0, round(epoch_s * 1e6)), gps.fix_type, int(gps.lat_deg * 1e7),
        int(gps.lon_deg * 1e7), int(gps.alt_m * 1000), hdop, UINT16_UNKNOWN, vel, cog,
        min(gps.satellites, 254), int(gps.alt_m * 1000), h_acc_mm, 0, 0, 0, 0)


class TelemetryBuilder:
    """Builds each telemetry message from the autopilot's current state."""

    def __init__(self, autopilot: Autopilot, identity: Identity) -> None:
        self.ap = autopilot
        self.identity = identity
        self._builders: dict[int, Callable[[], object | None]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self.servo_output_raw,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_CURRENT_MODE: self.current_mode,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.identity.autopilot_version,
        }

    def knows(self, msg_id: int) -> bool:
        return msg_id in self._builders

    def build(self, msg_id: int) -> object | None:
        return self._builders[msg_id]()

    def _boot_ms(self) -> int:
        return int(self.ap.clock.now_s() * 1000) & 0xFFFFFFFF

    def heartbeat(self) -> object:
        ap = self.ap
        if ap.nav.gps is None:
            status = M.MAV_STATE_BOOT
        elif ap.armed and ap.mode.is_autonomous and not ap.nav.fresh(ap.clock.now_s())["gps"]:
            status = M.MAV_STATE_CRITICAL
        else:
            status = M.MAV_STATE_ACTIVE if ap.armed else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_SURFACE_BOAT, self.identity.autopilot,
            base_mode_flags(ap.mode, ap.armed), int(ap.mode), status, 3)

    def sys_status(self) -> object:
        ap = self.ap
        fresh = ap.nav.fresh(ap.clock.now_s())
        health = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if fresh["imu"]:
            health |= M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        if fresh["compass"]:
            health |= M.MAV_SYS_STATUS_SENSOR_3D_MAG
        if fresh["gps"] and ap.nav.gps is not None and ap.nav.gps.fix_type >= 3:
            health |= M.MAV_SYS_STATUS_SENSOR_GPS
        if fresh["imu"] and fresh["compass"]:
            health |= M.MAV_SYS_STATUS_AHRS
        battery = ap.nav.battery
        if battery is not None and battery.remaining_pct > 15:
            health |= M.MAV_SYS_STATUS_SENSOR_BATTERY
        if not ap.arming_failures():
            health |= M.MAV_SYS_STATUS_PREARM_CHECK
        voltage_mv = int(battery.voltage_v * 1000) if battery else 0xFFFF
        current_ca = int(battery.current_a * 100) if battery else -1
        remaining = int(battery.remaining_pct) if battery else -1
        return M.MAVLink_sys_status_message(
            SENSORS, SENSORS, health, 0, voltage_mv, current_ca, remaining, 0, 0, 0, 0, 0, 0,
            0, 0, 0)

    def global_position_int(self) -> object | None:
        nav = self.ap.nav
        if not nav.has_position():
            return None
        gps = nav.gps
        assert gps is not None
        vn = gps.speed_m_s * math.cos(gps.course_rad)
        ve = gps.speed_m_s * math.sin(gps.course_rad)
        hdg = int(math.degrees(nav.yaw_rad) % 360 * 100)
        return M.MAVLink_global_position_int_message(
            self._boot_ms(), int(gps.lat_deg * 1e7), int(gps.lon_deg * 1e7),
            int(gps.alt_m * 1000), 0, int(vn * 100), int(ve * 100), 0, hdg)

    def attitude(self) -> object:
        nav = self.ap.nav
        yaw = math.atan2(math.sin(nav.yaw_rad), math.cos(nav.yaw_rad))
        gyro = nav.imu.gyro_rad_s if nav.imu else (0.0, 0.0, 0.0)
        return M.MAVLink_attitude_message(self._boot_ms(), nav.roll_rad, nav.pitch_rad, yaw,
                                          gyro[0], gyro[1], gyro[2])

    def gps_raw_int(self) -> object:
        return gps_raw_int_message(self.ap.nav.gps)

    def vfr_hud(self) -> object:
        ap = self.ap
        throttle = int(100 * max(abs(ap.thrust[0]), abs(ap.thrust[1])))
        speed = ap.nav.speed_m_s()
        return M.MAVLink_vfr_hud_message(speed, speed, int(math.degrees(ap.nav.yaw_rad) % 360),
                                         throttle, 0.0, 0.0)

    def battery_status(self) -> object:
        b = self.ap.nav.battery
        volts = [0xFFFF] * 10
        if b is None:
            return M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL,
                                                    M.MAV_BATTERY_TYPE_LIPO, 0x7FFF, volts, -1,
                                                    -1, -1, -1, 0, 0, [0] * 4, 0, 0)
        volts[0] = int(b.voltage_v * 1000)
        return M.MAVLink_battery_status_message(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 0x7FFF, volts,
            int(b.current_a * 100), -1, -1, int(b.remaining_pct), 0,
            M.MAV_BATTERY_CHARGE_STATE_OK, [0] * 4, 0, 0)

    def home_position(self) -> object | None:
        home = self.ap.home
        if home is None:
            return None
        return M.MAVLink_home_position_message(
            int(home[0] * 1e7), int(home[1] * 1e7), 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
            0.0, 0.0, 0.0, unix_time_us())

    def mission_current(self) -> object:
        ap = self.ap
        ex = ap.executor
        total = len(ex.items)
        if not ex.has_items:
            state = M.MISSION_STATE_NO_MISSION
        elif ex.finished:
            state = M.MISSION_STATE_COMPLETE
        elif ap.mode is Mode.AUTO and ap.armed:
            state = M.MISSION_STATE_ACTIVE
        elif ap.mode is Mode.AUTO or ex.current > ex.first_seq:
            state = M.MISSION_STATE_PAUSED
        else:
            state = M.MISSION_STATE_NOT_STARTED
        return M.MAVLink_mission_current_message(
            ex.current, total, state, 1 if ap.mode is Mode.AUTO else 0)

    def servo_output_raw(self) -> object:
        left, right = self.ap.thrust
        pwm = [0] * 16
        pwm[0], pwm[1] = (int(1500 + 500 * t) for t in (left, right))
        return M.MAVLink_servo_output_raw_message(
            int(self.ap.clock.now_s() * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def extended_sys_state(self) -> object:
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED,
                                                    M.MAV_LANDED_STATE_ON_GROUND)

    def system_time(self) -> object:
        return M.MAVLink_system_time_message(unix_time_us(), self._boot_ms())

    def current_mode(self) -> object:
        mode = self.ap.mode
        return M.MAVLink_current_mode_message(STANDARD_MODE[mode], int(mode), int(mode))


class Streams:
    """Which messages go out at what interval; runs on the link clock."""

    def __init__(self, builder: TelemetryBuilder, send: Callable[[object], None]) -> None:
        self.builder = builder
        self._send = send
        self.intervals_s: dict[int, float] = dict(DEFAULT_INTERVALS_S)
        self._next_s: dict[int, float] = {}
        self._earliest_s = -math.inf
        """When the next stream is due; `set_interval_us` clears it (−∞: look again)."""

    def set_interval_us(self, msg_id: int, interval_us: float) -> bool:
        if not self.builder.knows(msg_id):
            return False
        if interval_us == -1:
            self.intervals_s.pop(msg_id, None)
        elif interval_us == 0:
            if msg_id in DEFAULT_INTERVALS_S:
                self.intervals_s[msg_id] = DEFAULT_INTERVALS_S[msg_id]
            else:
                self.intervals_s.pop(msg_id, None)
        else:
            self.intervals_s[msg_id] = interval_us / 1e6
        self._next_s.pop(msg_id, None)
        self._earliest_s = -math.inf
        return True

    def interval_us(self, msg_id: int) -> int:
        interval = self.intervals_s.get(msg_id)
        return -1 if interval is None else int(interval * 1e6)

    def send_now(self, msg_id: int) -> bool:
        if not self.builder.knows(msg_id):
            return False
        msg = self.builder.build(msg_id)
        if msg is None:
            return False
        self._send(msg)
        return True

    def update(self, now_s: float) -> None:
        if now_s < self._earliest_s:
            return  # nothing due: the common case, every tick of a fast simulation
        earliest = math.inf
        for msg_id, interval in self.intervals_s.items():
            due = self._next_s.get(msg_id, now_s)
            if now_s >= due:
                msg = self.builder.build(msg_id)
                if msg is not None:
                    self._send(msg)
                nxt = due + interval
                due = self._next_s[msg_id] = nxt if nxt > now_s else now_s + interval
            earliest = min(earliest, due)
        self._earliest_s = earliest
