"""Telemetry: what each message says about the boat, and when it is sent.

Rates run on the link's (wall) clock so a GCS sees the same message rates whatever
the simulation speed-up; stamps inside the messages (time_boot_ms, TIMESYNC's tc1)
are vehicle time. `SET_MESSAGE_INTERVAL` changes a rate on the link it came from,
within that link's budget; `REQUEST_MESSAGE` sends one now.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from autopilot_bridge.chain_status import chain_status_message
from autopilot_bridge.dialect import mavlink
from autopilot_bridge.identity import Identity
from autopilot_bridge.landing_target import landing_target_message
from autopilot_bridge.modes import STANDARD_MODE, base_mode_flags
from autopilot_bridge.router import LinkStats
from companion.autopilot import Autopilot
from companion.boards import BatteryReading, GpsFix
from companion.clock import unix_time_us
from companion.disturbance import HEALTH_CODE, Health
from companion.modes import Mode
from companion.navigation import GPS_STALE_S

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
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 0.2,  # the disturbance values, one name in turn
    M.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4: 1.0,  # only from boards with ESCs (CAN)
    M.MAVLINK_MSG_ID_CORRAL_CHAIN_STATUS: 0.5,  # and at once on a change (`chain_status`)
}

SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_GPS
           | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_AHRS
           | M.MAV_SYS_STATUS_SENSOR_BATTERY | M.MAV_SYS_STATUS_PREARM_CHECK)


UINT16_UNKNOWN = 0xFFFF


def _saturate(value: float, top: int) -> int:
    """A reading as an unsigned field of maximum `top`: clamped, never wrapped."""
    return 0 if not value > 0 else min(top, round(value))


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
    # NaN: the receiver gave no covariance (common on DroneCAN); 0 is the field's "not
    # given", the value an extension field takes when a sender leaves it out
    h_acc_mm = min(round(gps.eph_m * 1000), 0xFFFFFFFF) if math.isfinite(gps.eph_m) else 0
    # Without a solution the receiver's held position is no position: none is claimed.
    lat, lon, alt = (int(gps.lat_deg * 1e7), int(gps.lon_deg * 1e7), int(gps.alt_m * 1000)) \
        if solved else (0, 0, 0)
    return M.MAVLink_gps_raw_int_message(
        max(0, round(epoch_s * 1e6)), gps.fix_type, lat, lon, alt, hdop, UINT16_UNKNOWN, vel,
        cog, min(gps.satellites, 254), alt, h_acc_mm, 0, 0, 0, 0)


def battery_fields(b: BatteryReading | None) -> tuple[int, int, int]:
    """(mV, cA, %) as SYS_STATUS and BATTERY_STATUS carry them (uint16, int16, int8), or
    their "unknown" values. Saturated at the fields' ends: a reading past them (a 70 V
    pack, a garbage 500 A) made pack() raise on every telemetry tick."""
    if b is None:
        return 0xFFFF, -1, -1
    voltage_mv = max(0, min(0xFFFE, round(b.voltage_v * 1000)))
    current_ca = max(-32768, min(32767, round(b.current_a * 100)))
    remaining = (max(0, min(100, round(b.remaining_pct))) if math.isfinite(b.remaining_pct)
                 else -1)
    return voltage_mv, current_ca, remaining


class TelemetryBuilder:
    """Builds each telemetry message from the autopilot's current state."""

    def __init__(self, autopilot: Autopilot, identity: Identity,
                 link_counters: Callable[[], LinkStats]) -> None:
        """`link_counters` gives the router's totals, which SYS_STATUS reports."""
        self.ap = autopilot
        self.identity = identity
        self.link_counters = link_counters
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
            M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: self.named_value_float,
            M.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4: self.esc_telemetry,
            M.MAVLINK_MSG_ID_CORRAL_CHAIN_STATUS: lambda: chain_status_message(self.ap),
            # Not streamed by default: a GCS asks for it with SET_MESSAGE_INTERVAL.
            M.MAVLINK_MSG_ID_LANDING_TARGET: lambda: landing_target_message(self.ap.vision),
        }
        self._named_next = 0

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
        elif ap.armed and (ap.failsafes.triggered or (
                ap.mode.is_autonomous and not ap.nav.fresh(ap.clock.now_s())["gps"])):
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
        if ap.supervised is not None and not ap.supervised.outputs_ok:
            health = 0  # the CAN bus or the thruster board is gone
        if fresh["imu"]:
            health |= M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        if fresh["compass"]:
            health |= M.MAV_SYS_STATUS_SENSOR_3D_MAG
        if fresh["gps"] and ap.nav.gps is not None and ap.nav.gps.fix_type >= 3:
            health |= M.MAV_SYS_STATUS_SENSOR_GPS
        if fresh["imu"] and fresh["compass"]:
            health |= M.MAV_SYS_STATUS_AHRS
        battery = ap.nav.battery
        if battery is not None:  # its charge is the battery failsafes' to judge
            health |= M.MAV_SYS_STATUS_SENSOR_BATTERY
        if not ap.arming_failures():
            health |= M.MAV_SYS_STATUS_PREARM_CHECK
        disturbance = ap.disturbance.health(ap.clock.now_s())
        if disturbance is Health.SATURATED:
            health &= ~M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        elif disturbance is Health.DIVERGING:
            health &= ~M.MAV_SYS_STATUS_AHRS
        # Each failsafe's bit: present once watched, unhealthy while its cause is.
        watched, failing = ap.failsafes.sys_status_bits()
        present = SENSORS | watched
        health = (health | (watched & ~SENSORS)) & ~failing
        voltage_mv, current_ca, remaining = battery_fields(battery)
        drop_rate_cpct, errors_comm, handler_errors = comm_errors(self.link_counters())
        return M.MAVLink_sys_status_message(
            present, present, health, 0, voltage_mv, current_ca, remaining, drop_rate_cpct,
            errors_comm, handler_errors, 0, 0, 0, 0, 0, 0)

    NAMED_VALUES = ("DIST_X", "DIST_Y", "DIST_HLTH")
    """The disturbance estimate along the bow and to starboard (m/s²) and the IMU
    filter's health (`companion.disturbance.HEALTH_CODE`), one name per message in turn."""

    def named_value_float(self) -> object:
        ap = self.ap
        name = self.NAMED_VALUES[self._named_next]
        self._named_next = (self._named_next + 1) % len(self.NAMED_VALUES)
        d_x, d_y = ap.disturbance.disturbance_m_s2
        value = {"DIST_X": d_x, "DIST_Y": d_y,
                 "DIST_HLTH": float(HEALTH_CODE[ap.disturbance.health(ap.clock.now_s())])}[name]
        return M.MAVLink_named_value_float_message(self._boot_ms(), name.encode(), value)

    def esc_telemetry(self) -> object | None:
        """ESC_TELEMETRY_1_TO_4 (ArduPilot's, which QGC and MAVProxy show; pymavlink 2.4.50
        has no ESC_STATUS) for ESCs 0-3 as last reported; None while no ESC has been heard
        (the simulator's in-process boards have none). Fields saturate to their uint16/uint8
        ranges; rpm is a magnitude there (a reversing thruster shows its speed); an ESC never
        heard, or a field it does not measure (total charge), reads 0."""
        escs = self.ap.supervised.escs() if self.ap.supervised is not None else {}
        shown = {i: e for i, e in escs.items() if 0 <= i < 4}
        if not shown:
            return None
        temp, volts, amps, rpm, count = ([0] * 4 for _ in range(5))
        for i, e in shown.items():
            c = e.temperature_k - 273.15
            temp[i] = _saturate(c, 0xFF) if math.isfinite(c) else 0
            volts[i] = _saturate(e.voltage_v * 100, 0xFFFF)
            amps[i] = _saturate(abs(e.current_a) * 100, 0xFFFF)
            rpm[i] = _saturate(abs(e.rpm), 0xFFFF)
            count[i] = e.reports & 0xFFFF
        return M.MAVLink_esc_telemetry_1_to_4_message(temp, volts, amps, [0] * 4, rpm, count)

    def global_position_int(self) -> object | None:
        nav = self.ap.nav
        if not nav.has_position(self.ap.clock.now_s()):
            return None
        gps = nav.gps
        assert gps is not None
        vn = gps.speed_m_s * math.cos(gps.course_rad)
        ve = gps.speed_m_s * math.sin(gps.course_rad)
        hdg = int(math.degrees(nav.yaw_rad) % 360 * 100) % 36000  # % 360 can give 360.0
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
        """A receiver silent for GPS_STALE_S is reported as no GPS, not as its last fix."""
        gps = self.ap.nav.gps
        if gps is not None and self.ap.clock.now_s() - gps.time_s > GPS_STALE_S:
            gps = None
        return gps_raw_int_message(gps)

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
        volts[0], current_ca, remaining = battery_fields(b)
        return M.MAVLink_battery_status_message(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 0x7FFF, volts,
            current_ca, -1, -1, remaining, 0,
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
        elif ex.failed is not None:  # a chain step failed: stopped on it, keeping station
            state = M.MISSION_STATE_PAUSED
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
                                                    landed_state(self.identity, self.ap.armed))

    def system_time(self) -> object:
        return M.MAVLink_system_time_message(unix_time_us(), self._boot_ms())

    def current_mode(self) -> object:
        mode = self.ap.mode
        return M.MAVLink_current_mode_message(STANDARD_MODE[mode], int(mode), int(mode))

    def timesync_reply(self, request: object) -> object | None:
        """The answer to a TIMESYNC request (tc1 = 0), or None for a response or another's.

        tc1 is ours in ns on the time-line of time_boot_ms (the vehicle's clock, simulated
        in SITL), as ArduPilot answers with its boot time; ts1 is mirrored unchanged.
        """
        if request.tc1 != 0:  # type: ignore[attr-defined]
            return None  # a response to someone's request: not ours to answer
        now_ns = int(self.ap.clock.now_s() * 1e9)
        return M.MAVLink_timesync_message(now_ns, request.ts1)  # type: ignore[attr-defined]


UINT16_MAX = 0xFFFF


def landed_state(identity: Identity, armed: bool) -> int:
    """EXTENDED_SYS_STATE.landed_state for a boat, which is never landed nor flying.

    A generic GCS decides "flying" from this (QGC shows Pause, RTL and Go to location
    only then): armed is under way, as PX4 rovers report it. Under the ArduPilot
    identity QGC takes "flying" from the heartbeat instead, and ArduPilot Rover sends
    UNDEFINED, so we do too rather than contradict the heartbeat.
    """
    if identity.is_ardupilot:
        return M.MAV_LANDED_STATE_UNDEFINED
    return M.MAV_LANDED_STATE_IN_AIR if armed else M.MAV_LANDED_STATE_ON_GROUND


def comm_errors(stats: LinkStats) -> tuple[int, int, int]:
    """SYS_STATUS's drop_rate_comm (c%), errors_comm and errors_count1, from the counters.

    The spec's errors_comm counts "dropped packets on all links (packets that were
    corrupted on reception)": our parser drops. drop_rate_comm is the same as a share of
    everything parsed, in centi-percent. errors_count1..4 are autopilot-specific: count1
    holds messages that raised in a handler. Counts saturate at the field's 65535.
    """
    parsed = stats.received + stats.dropped
    rate_cpct = round(10000 * stats.dropped / parsed) if parsed else 0
    return rate_cpct, min(stats.dropped, UINT16_MAX), min(stats.handler_errors, UINT16_MAX)


TELEMETRY_SHARE = 0.5  # of a link's capacity for streams; replies and transfers get the rest
MIN_INTERVAL_S = 0.02  # 50 Hz: the fastest any message streams on any link
HEARTBEAT_MAX_INTERVAL_S = 1.0  # the spec's heartbeat is 1 Hz; a GCS may not slow or stop it
FRAME_OVERHEAD_BYTES = 12  # MAVLink 2: 10 header bytes and a 2-byte checksum, unsigned


def frame_bytes(msg_id: int) -> int:
    """The most bytes one frame of `msg_id` takes on the wire (payload untrimmed)."""
    return FRAME_OVERHEAD_BYTES + M.mavlink_map[msg_id].unpacker.size


@dataclass(frozen=True)
class RateChange:
    """What a SET_MESSAGE_INTERVAL got: the interval granted, or why it was refused."""

    msg_id: int
    requested_us: float
    granted_us: int  # -1: not streamed
    refused: str = ""

    @property
    def capped(self) -> bool:
        return not self.refused and self.requested_us > 0 and \
            self.granted_us > round(self.requested_us)


class LinkStreams:
    """One link's stream table and byte budget (None: no budget, only the rate cap)."""

    def __init__(self, budget_bytes_s: float | None) -> None:
        self.budget_bytes_s = budget_bytes_s
        self.intervals_s: dict[int, float] = dict(DEFAULT_INTERVALS_S)
        self.next_s: dict[int, float] = {}
        if budget_bytes_s is not None:
            self._fit_defaults(budget_bytes_s)

    def load_bytes_s(self, without: int | None = None) -> float:
        return sum(frame_bytes(m) / t for m, t in self.intervals_s.items() if m != without)

    def _fit_defaults(self, budget: float) -> None:
        """A slow radio gets every default stream slowed by one factor (the heartbeat not)."""
        hb = M.MAVLINK_MSG_ID_HEARTBEAT
        fixed = frame_bytes(hb) / self.intervals_s[hb]
        rest = self.load_bytes_s(without=hb)
        if fixed + rest > budget:
            factor = rest / max(budget - fixed, 1e-9)
            for m in self.intervals_s:
                if m != hb:
                    self.intervals_s[m] *= factor

    def shortest_interval_s(self, msg_id: int) -> float:
        """The fastest `msg_id` may stream here, given the other streams on this link."""
        if self.budget_bytes_s is None:
            return MIN_INTERVAL_S
        room = self.budget_bytes_s - self.load_bytes_s(without=msg_id)
        if room <= 0:
            return math.inf
        return max(MIN_INTERVAL_S, frame_bytes(msg_id) / room)


class Streams:
    """Which messages go out at what interval on each link; runs on the link clock."""

    def __init__(self, builder: TelemetryBuilder, send: Callable[[object], None],
                 send_on: Callable[[int, object], None],
                 link_capacities_bytes_s: Sequence[float | None]) -> None:
        """`send` reaches every link, `send_on(link, msg)` one; capacities in bytes/s."""
        self.builder = builder
        self._send = send
        self._send_on = send_on
        self.links = [LinkStreams(None if cap is None else TELEMETRY_SHARE * cap)
                      for cap in link_capacities_bytes_s]
        self._earliest_s = -math.inf
        """When the next stream is due on any link; a rate change clears it (−∞: look again)."""

    def set_interval_us(self, link: int, msg_id: int, interval_us: float) -> RateChange | None:
        """Apply a SET_MESSAGE_INTERVAL heard on `link`; None when we do not know the message.

        -1 stops the stream, 0 restores the default, anything else asks for that interval,
        which is granted up to the link's rate cap and byte budget (`RateChange.capped`).
        HEARTBEAT cannot be stopped or slowed below 1 Hz: the GCS's link-loss detection and
        every other component rely on it.
        """
        if not self.builder.knows(msg_id):
            return None
        self._earliest_s = -math.inf
        table = self.links[link]
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT and (
                interval_us == -1 or interval_us > HEARTBEAT_MAX_INTERVAL_S * 1e6):
            return RateChange(msg_id, interval_us, self.interval_us(link, msg_id),
                              "HEARTBEAT must stay at 1 Hz or faster")
        if interval_us == -1:
            table.intervals_s.pop(msg_id, None)
            table.next_s.pop(msg_id, None)
            return RateChange(msg_id, interval_us, -1)
        wanted_s = interval_us / 1e6
        if interval_us == 0:
            wanted_s = DEFAULT_INTERVALS_S.get(msg_id, math.nan)
            if math.isnan(wanted_s):
                table.intervals_s.pop(msg_id, None)
                return RateChange(msg_id, interval_us, -1)
        floor_s = table.shortest_interval_s(msg_id)
        if math.isinf(floor_s):
            return RateChange(msg_id, interval_us, self.interval_us(link, msg_id),
                              "link budget is used up")
        table.intervals_s[msg_id] = max(wanted_s, floor_s)
        table.next_s.pop(msg_id, None)
        return RateChange(msg_id, interval_us, self.interval_us(link, msg_id))

    def interval_us(self, link: int, msg_id: int) -> int:
        interval = self.links[link].intervals_s.get(msg_id)
        return -1 if interval is None else round(interval * 1e6)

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
        built: dict[int, object | None] = {}  # one build per message per turn, for all links
        for link, table in enumerate(self.links):
            for msg_id, interval in table.intervals_s.items():
                due = table.next_s.get(msg_id, now_s)
                if now_s < due:
                    earliest = min(earliest, due)
                    continue
                if msg_id not in built:
                    built[msg_id] = self.builder.build(msg_id)
                msg = built[msg_id]
                if msg is not None:
                    self._send_on(link, msg)
                nxt = due + interval
                due = table.next_s[msg_id] = nxt if nxt > now_s else now_s + interval
                earliest = min(earliest, due)
        self._earliest_s = earliest
