"""The boards seam over DroneCAN: GNSS, compass, IMU and battery in; two thrusters out.

One `CanNode` (the companion's, `CAN_NODE_ID`) on a python-can bus, polled from the
control loop's sensor read: no thread, so no Notifier whose `on_error` can spin when the
adapter vanishes. A lost bus (an exception from the adapter) is closed and reopened at
most every `RECONNECT_S`..`RECONNECT_MAX_S` of the loop's clock, and said once each way.

Messages (DroneCAN standard set):
* in: `gnss.Fix2`, `ahrs.MagneticFieldStrength2`, `ahrs.RawIMU`, `power.BatteryInfo`,
  `esc.Status`, `protocol.NodeStatus` (3 s silent = offline);
* out: `esc.RawCommand` (index 0 left, 1 right) on every command and at least at
  `CAN_ESC_RATE`, so the ESC boards' own timeout holds the thrusters only while we live;
  our `NodeStatus`; `GetNodeInfo` to every node that appears, and answers to it.

Decisions where the message set is silent: HDOP is taken from Fix2's `pdop` (a boat's
vertical dilution does not matter, so this errs on the safe side); the heading is
atan2(−B_y, B_x) of the body-frame field (x forward, y starboard) with no tilt
compensation and the declination assumed corrected by the board; a fix's instant
(`fix_time_s`) is read from Fix2's `timestamp` only when the boards share our time base
(`shared_timebase`, SITL), since a real receiver's network time is not our clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import dronecan
from dronecan import transport

from companion.boards import (
    BatteryReading,
    BoardsNotice,
    CompassReading,
    EscReading,
    GpsFix,
    ImuSample,
    SensorFrame,
    clamp_demand,
)
from companion.can.node import HEALTH_OK, HEALTH_WARNING, CanNode
from companion.can.node_monitor import NodeEntry, NodeMonitor
from companion.can.transfers import PRIORITY_HIGH
from companion.clock import Clock

uavcan = dronecan.uavcan

STALE_AFTER_PERIODS = 3.0
BATTERY_RATE_HZ = 1.0  # BatteryInfo's customary rate
RECONNECT_S = 0.5  # first retry after a lost bus; doubling to
RECONNECT_MAX_S = 5.0
RAW_COMMAND_MAX = 8191  # esc.RawCommand's int14 full scale
CAN_ERR_BUSOFF = 0x40  # linux/can/error.h: the error class bit of a bus-off error frame
CAN_ERR_CRTL = 0x04  # controller problems (warning, passive)


@dataclass(frozen=True)
class CanBoardsConfig:
    node_id: int = 10
    gps_node: int = 0
    mag_node: int = 0
    imu_node: int = 0
    esc_node: int = 0
    esc_rate_hz: float = 50.0
    gps_rate_hz: float = 2.0
    mag_rate_hz: float = 4.0
    imu_rate_hz: float = 100.0
    shared_timebase: bool = False
    """The boards stamp Fix2 with our clock's time (SITL); see the module docstring."""

    @classmethod
    def from_params(cls, params: Any, shared_timebase: bool = False) -> CanBoardsConfig:
        g = params.get
        return cls(int(g("CAN_NODE_ID")), int(g("CAN_GPS_NODE")), int(g("CAN_MAG_NODE")),
                   int(g("CAN_IMU_NODE")), int(g("CAN_ESC_NODE")), g("CAN_ESC_RATE"),
                   g("CAN_GPS_RATE"), g("CAN_MAG_RATE"), g("CAN_IMU_RATE"), shared_timebase)


@dataclass
class BusHealth:
    up: bool = False
    bus_off: bool = False
    losses: int = 0
    """Times the bus was lost (an adapter exception)."""
    open_attempts: int = 0
    last_error: str = ""
    non_finite: int = 0
    """Transfers dropped for a NaN or infinite reading (float16 carries both): a board
    sending only those is as good as silent, so they do not keep its sensor fresh."""
    off_globe: int = 0
    """Fix2 transfers with a latitude beyond ±90° or a longitude beyond ±180° (int37
    fields hold ±687°): dropped like the NaN ones; the first fix's would raise where the
    navigation's local frame is made."""
    esc: dict[int, EscReading] = field(default_factory=dict)


class CanBoards:
    """`Boards` (and `SupervisedBoards`) over a python-can bus that `open_bus` opens."""

    def __init__(self, open_bus: Callable[[], can.BusABC], clock: Clock,
                 config: CanBoardsConfig = CanBoardsConfig(),
                 log: can.Listener | None = None) -> None:
        self.open_bus = open_bus
        self.clock = clock
        self.log = log
        self.health = BusHealth()
        self._pending = SensorFrame()
        self._notices: list[BoardsNotice] = []
        self._demand = (0.0, 0.0)
        self._last_command_s = -math.inf
        self._retry_s = RECONNECT_S
        self._retry_at_s = -math.inf
        self._last_s: dict[str, float] = {}
        self._collisions_said = 0
        self._build(config, None)
        self._connect()

    def configure(self, config: CanBoardsConfig) -> None:
        """Our node rebuilt for `config` on the same bus, once the parameters are loaded
        (the CAN parameters take effect at boot: they are reboot-required)."""
        self._build(config, self.node.bus)

    def _build(self, config: CanBoardsConfig, bus: can.BusABC | None) -> None:
        self.config = config
        self.node = CanNode(bus, config.node_id, self.clock, "org.corral.companion", self.log,
                            on_error_frame=self._on_error_frame)
        self.monitor = NodeMonitor(self.node, self._on_node_change)
        n = self.node
        n.subscribe(uavcan.equipment.gnss.Fix2, self._on_fix)
        n.subscribe(uavcan.equipment.ahrs.MagneticFieldStrength2, self._on_mag)
        n.subscribe(uavcan.equipment.ahrs.RawIMU, self._on_imu)
        n.subscribe(uavcan.equipment.power.BatteryInfo, self._on_battery)
        n.subscribe(uavcan.equipment.esc.Status, self._on_esc_status)
        self._periods_s = {"gps": 1.0 / config.gps_rate_hz, "compass": 1.0 / config.mag_rate_hz,
                           "imu": 1.0 / config.imu_rate_hz, "battery": 1.0 / BATTERY_RATE_HZ}

    # ---------------------------------------------------------------- Boards
    def read(self) -> SensorFrame:
        self._service()
        frame, self._pending = self._pending, SensorFrame()
        return frame

    def command_thrusters(self, left: float, right: float) -> None:
        self._demand = (clamp_demand(left), clamp_demand(right))
        self._send_command()

    # ------------------------------------------------------- SupervisedBoards
    def notices(self) -> list[BoardsNotice]:
        out, self._notices = self._notices, []
        return out

    def escs(self) -> dict[int, EscReading]:
        return dict(self.health.esc)

    @property
    def outputs_ok(self) -> bool:
        h = self.health
        esc = self.config.esc_node
        return h.up and not h.bus_off and (esc == 0 or self.monitor.online(esc))

    def stale_sensors(self) -> dict[str, bool]:
        now = self.clock.now_s()
        return {name: now - self._last_s.get(name, -math.inf) > STALE_AFTER_PERIODS * period
                for name, period in self._periods_s.items()}

    @property
    def garbage_frames(self) -> int:
        return self.node.reassembler.garbage_frames

    # -------------------------------------------------------------- the bus
    def _service(self) -> None:
        now = self.clock.now_s()
        if self.node.bus is None:
            if now >= self._retry_at_s:
                self._connect()
            if self.node.bus is None:
                return
        try:
            self.node.poll()
            # what the bus's own tools (dronecan_gui_tool) see of us: a board gone quiet
            self.node.health = HEALTH_WARNING if any(self.stale_sensors().values()) \
                else HEALTH_OK
            self.node.tick()
            if now - self._last_command_s >= 1.0 / self.config.esc_rate_hz - 1e-9:
                self._send_command()
        except (can.CanError, OSError) as e:
            self._lost(e)
        collisions = self.node.counters.id_collisions
        if collisions and not self._collisions_said:
            self._say("CRITICAL", f"CAN node id {self.node.node_id} used by another node")
        self._collisions_said = collisions
        self.monitor.check()

    def _send_command(self) -> None:
        if self.node.bus is None:
            return
        left, right = self._demand
        cmd = uavcan.equipment.esc.RawCommand(
            cmd=[round(left * RAW_COMMAND_MAX), round(right * RAW_COMMAND_MAX)])
        try:
            self.node.broadcast(cmd, PRIORITY_HIGH)
        except (can.CanError, OSError) as e:
            self._lost(e)
            return
        self._last_command_s = self.clock.now_s()

    def _connect(self) -> None:
        self.health.open_attempts += 1
        try:
            bus = self.open_bus()
        except Exception as e:  # BusError, and whatever an adapter's constructor raises
            self.health.last_error = str(e)
            self._retry_at_s = self.clock.now_s() + self._retry_s
            self._retry_s = min(RECONNECT_MAX_S, 2 * self._retry_s)
            return
        self.node.bus = bus
        self.health.up = True
        self._retry_s = RECONNECT_S
        if self.health.losses:
            self._say("WARNING", f"CAN bus back after {self.health.open_attempts} attempts")

    def _lost(self, error: Exception) -> None:
        bus, self.node.bus = self.node.bus, None
        self.health.up = False
        self.health.losses += 1
        self.health.open_attempts = 0
        self.health.last_error = str(error)
        self._say("CRITICAL", f"CAN bus lost: {error}")
        try:
            if bus is not None:
                bus.shutdown()
        except Exception:
            pass  # it is gone already; what matters is that we stop using it
        self._retry_at_s = self.clock.now_s() + self._retry_s

    def _on_error_frame(self, msg: can.Message) -> None:
        if msg.arbitration_id & CAN_ERR_BUSOFF and not self.health.bus_off:
            self.health.bus_off = True
            self._say("CRITICAL", "CAN bus-off: thrusters unreachable")

    def _say(self, severity: str, text: str) -> None:
        self._notices.append(BoardsNotice(severity, text))

    def _on_node_change(self, entry: NodeEntry, what: str) -> None:
        if what == "offline":
            self._say("WARNING", f"CAN node {entry.node_id} offline")
        elif what == "named":
            self._say("INFO", f"CAN node {entry.node_id}: {entry.name}")

    # ------------------------------------------------------------- messages
    def _accept(self, t: transport.Transfer, wanted: int, sensor: str,
                *readings: float) -> bool:
        if wanted and t.source_node_id != wanted:
            return False
        if not self._finite(*readings):
            return False
        if self.health.bus_off:  # frames flow again: the controller recovered
            self.health.bus_off = False
            self._say("INFO", "CAN bus-off cleared")
        self._last_s[sensor] = self.clock.now_s()
        return True

    def _finite(self, *readings: float) -> bool:
        if all(math.isfinite(r) for r in readings):
            return True
        self.health.non_finite += 1
        return False

    def _on_fix(self, t: transport.Transfer) -> None:
        m = t.payload
        vn, ve = float(m.ned_velocity[0]), float(m.ned_velocity[1])
        lat_deg, lon_deg = m.latitude_deg_1e8 / 1e8, m.longitude_deg_1e8 / 1e8
        if not (abs(lat_deg) < 90.0 and abs(lon_deg) <= 180.0):
            self.health.off_globe += 1
            return
        if not self._accept(t, self.config.gps_node, "gps", vn, ve, float(m.pdop)):
            return
        cov = [float(c) for c in m.covariance]
        var_m2 = cov[0] + cov[1] if len(cov) >= 2 else math.nan
        eph = math.sqrt(var_m2) if var_m2 >= 0 else math.nan  # drms, 1 σ; < 0: garbage
        fix_type = {3: 3, 2: 2}.get(int(m.status), 1)  # GPS_FIX_TYPE: 1 = no fix
        stamp_us = int(m.timestamp.usec)
        fix_time = stamp_us / 1e6 if self.config.shared_timebase and stamp_us else None
        self._pending.gps.append(GpsFix(
            self.clock.now_s(), lat_deg, lon_deg,
            m.height_msl_mm / 1000.0, fix_type, int(m.sats_used), float(m.pdop),
            math.hypot(vn, ve), math.atan2(ve, vn) % (2 * math.pi), eph, fix_time))

    def _on_mag(self, t: transport.Transfer) -> None:
        bx, by = float(t.payload.magnetic_field_ga[0]), float(t.payload.magnetic_field_ga[1])
        if not self._accept(t, self.config.mag_node, "compass", bx, by):
            return
        self._pending.compass.append(
            CompassReading(self.clock.now_s(), math.atan2(-by, bx) % (2 * math.pi)))

    def _on_imu(self, t: transport.Transfer) -> None:
        m = t.payload
        accel = tuple(float(a) for a in m.accelerometer_latest)
        gyro = tuple(float(w) for w in m.rate_gyro_latest)
        if not self._accept(t, self.config.imu_node, "imu", *accel, *gyro):
            return
        self._pending.imu.append(ImuSample(self.clock.now_s(), accel, gyro))  # type: ignore[arg-type]

    def _on_battery(self, t: transport.Transfer) -> None:
        m = t.payload
        if not self._finite(float(m.voltage), float(m.current), float(m.state_of_charge_pct)):
            return
        self._last_s["battery"] = self.clock.now_s()
        soc = int(m.state_of_charge_pct)
        self._pending.battery.append(BatteryReading(  # 127 (or any past 100): unknown
            self.clock.now_s(), float(m.voltage), float(m.current),
            math.nan if soc > 100 else float(soc)))

    def _on_esc_status(self, t: transport.Transfer) -> None:
        m = t.payload
        if not self._finite(float(m.voltage), float(m.current)):
            return
        index = int(m.esc_index)
        before = self.health.esc.get(index)
        temperature_k = float(m.temperature)
        self.health.esc[index] = EscReading(
            self.clock.now_s(), int(m.rpm), float(m.voltage), float(m.current),
            int(m.error_count), temperature_k if math.isfinite(temperature_k) else math.nan,
            before.reports + 1 if before else 1)
