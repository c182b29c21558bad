"""The simulator's boards as DroneCAN nodes: GNSS, compass, IMU and thrusters on a CAN bus.

Each simulated board is a `CanNode` with its own node id, its NodeStatus and its
GetNodeInfo name, publishing what the world's sensor models read out (`SimBoat.pending`)
at the sensors' own rates, in the DroneCAN standard messages a real board sends. The
thruster board takes `esc.RawCommand` (index 0 left, 1 right), answers with `esc.Status`,
reports the battery in `power.BatteryInfo`, and stops the thrusters by itself when
commands stop for `ESC_TIMEOUT_S`, as an ESC board must.

Faults, per node: `SILENT` (alive, NodeStatus goes on, no data), `GARBAGE` (random frames
in place of its data), `OFF_BUS` (nothing in or out).

`SimCanPlant` is the runner's plant for the CAN path: commands in, physics, readings out.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import can
import dronecan
import numpy as np
from dronecan import transport

from companion.boards import GpsFix, SensorFrame
from companion.can.boards import CanBoards, CanBoardsConfig
from companion.can.bus import BusSpec, open_bus, open_bus_log
from companion.can.node import CanNode
from companion.clock import Clock
from sim.world import SimBoat, World

if TYPE_CHECKING:
    from companion.runtime import Boat

uavcan = dronecan.uavcan

ESC_TIMEOUT_S = 0.5
"""Thrust falls to zero this long after the last RawCommand (ArduPilot's periph ESCs use
a few hundred milliseconds)."""
ESC_STATUS_RATE_HZ = 5.0
RAW_COMMAND_MAX = 8191
HORIZONTAL_FIELD_GA = 0.25  # a mid-latitude field's horizontal and vertical parts (gauss)
VERTICAL_FIELD_GA = 0.45
GARBAGE_FRAMES_PER_MESSAGE = 3


class Fault(Enum):
    NONE = "none"
    SILENT = "silent"
    GARBAGE = "garbage"
    OFF_BUS = "off_bus"


@dataclass(frozen=True)
class SimNodeIds:
    gnss: int = 20
    compass: int = 21
    imu: int = 22
    esc: int = 30


class SimCanBoards:
    """One boat's four boards, sharing one bus connection (they need not hear each other)."""

    def __init__(self, boat: SimBoat, bus: can.BusABC, clock: Clock,
                 rng: np.random.Generator, ids: SimNodeIds = SimNodeIds()) -> None:
        self.boat = boat
        self.bus = bus
        self.clock = clock
        self.rng = rng
        self.ids = ids
        self.gnss = CanNode(bus, ids.gnss, clock, "org.corral.sim.gnss")
        self.compass = CanNode(bus, ids.compass, clock, "org.corral.sim.compass")
        self.imu = CanNode(bus, ids.imu, clock, "org.corral.sim.imu")
        self.esc = CanNode(bus, ids.esc, clock, "org.corral.sim.esc")
        self.nodes = (self.gnss, self.compass, self.imu, self.esc)
        self.faults: dict[int, Fault] = {n.node_id: Fault.NONE for n in self.nodes}
        self.esc.subscribe(uavcan.equipment.esc.RawCommand, self._on_raw_command)
        self.last_command_s = -math.inf
        self.commands_received = 0
        self.garbage_sent = 0
        self._next_esc_status_s = 0.0

    def set_fault(self, node: CanNode, fault: Fault) -> None:
        self.faults[node.node_id] = fault

    # ------------------------------------------------------------ the tick
    def receive(self) -> None:
        """Frames from the companion to every node still on the bus; the ESC timeout."""
        live = [n for n in self.nodes if self.faults[n.node_id] is not Fault.OFF_BUS]
        ours = {n.node_id for n in self.nodes}
        now = self.clock.now_s()
        while (msg := self.bus.recv(0.0)) is not None:
            if msg.is_error_frame or msg.arbitration_id & 0x7F in ours:
                continue  # echoes of our own frames
            for node in live:
                node.feed(msg, now)
        if now - self.last_command_s > ESC_TIMEOUT_S:
            self.boat.hull.command = (0.0, 0.0)

    def publish(self) -> None:
        """What the sensors read out this tick, and each node's NodeStatus when due."""
        frame, self.boat.pending = self.boat.pending, SensorFrame()
        for fix in frame.gps:
            self._send(self.gnss, _fix2(fix))
        for reading in frame.compass:
            self._send(self.compass, _mag(reading.heading_rad))
        for sample in frame.imu:
            self._send(self.imu, uavcan.equipment.ahrs.RawIMU(
                accelerometer_latest=list(sample.accel_m_s2),
                rate_gyro_latest=list(sample.gyro_rad_s)))
        for battery in frame.battery:
            self._send(self.esc, uavcan.equipment.power.BatteryInfo(
                voltage=battery.voltage_v, current=battery.current_a,
                state_of_charge_pct=max(0, min(100, round(battery.remaining_pct))),
                state_of_health_pct=127, status_flags=1))
        now = self.clock.now_s()
        if now + 1e-9 >= self._next_esc_status_s:
            self._next_esc_status_s = now + 1.0 / ESC_STATUS_RATE_HZ
            for index, demand in enumerate(self.boat.hull.command):
                self._send(self.esc, uavcan.equipment.esc.Status(
                    esc_index=index, rpm=round(demand * 3000), voltage=frame_voltage(frame),
                    current=abs(demand) * 4.0, temperature=300.0, power_rating_pct=0,
                    error_count=0))
        for node in self.nodes:
            if self.faults[node.node_id] is not Fault.OFF_BUS:
                node.tick()

    def _send(self, node: CanNode, payload: object) -> None:
        fault = self.faults[node.node_id]
        if fault is Fault.NONE:
            node.broadcast(payload)
        elif fault is Fault.GARBAGE:
            node.send_frames([self._garbage_frame(node.node_id)
                              for _ in range(GARBAGE_FRAMES_PER_MESSAGE)])
            self.garbage_sent += GARBAGE_FRAMES_PER_MESSAGE

    def _garbage_frame(self, node_id: int) -> can.Message:
        """Random bytes under a random message id from this node: what a board with a
        corrupted firmware or a bad transceiver puts on the wire."""
        r = self.rng
        dtid = int(r.integers(0, 1 << 16))
        length = int(r.integers(1, 9))
        return can.Message(arbitration_id=(int(r.integers(0, 32)) << 24) | (dtid << 8)
                           | node_id, data=bytes(r.integers(0, 256, length, dtype=np.uint8)),
                           is_extended_id=True)

    def _on_raw_command(self, t: transport.Transfer) -> None:
        cmd = [int(c) for c in t.payload.cmd]
        if len(cmd) < 2:
            return
        self.commands_received += 1
        self.last_command_s = self.clock.now_s()
        self.boat.hull.command = (max(-1.0, min(1.0, cmd[0] / RAW_COMMAND_MAX)),
                                  max(-1.0, min(1.0, cmd[1] / RAW_COMMAND_MAX)))


def frame_voltage(frame: SensorFrame) -> float:
    return frame.battery[-1].voltage_v if frame.battery else 16.0


def _fix2(fix: GpsFix) -> object:
    var_h = (fix.eph_m ** 2) / 2.0 if math.isfinite(fix.eph_m) else 0.0  # per axis, σ² (m²)
    status = {3: 3, 2: 2}.get(fix.fix_type, 0)
    m = uavcan.equipment.gnss.Fix2(
        latitude_deg_1e8=round(fix.lat_deg * 1e8), longitude_deg_1e8=round(fix.lon_deg * 1e8),
        height_msl_mm=round(fix.alt_m * 1000), height_ellipsoid_mm=round(fix.alt_m * 1000),
        ned_velocity=[fix.speed_m_s * math.cos(fix.course_rad),
                      fix.speed_m_s * math.sin(fix.course_rad), 0.0],
        sats_used=min(63, fix.satellites), status=status, pdop=fix.hdop,
        covariance=[var_h, var_h, 4.0 * var_h])
    if fix.fix_time_s is not None:
        m.timestamp.usec = max(0, round(fix.fix_time_s * 1e6))
    return m


def _mag(heading_rad: float) -> object:
    """The body-frame field (x forward, y starboard, z down) a level board at this
    heading measures: the horizontal part points north, so B_x = H cos ψ, B_y = −H sin ψ."""
    return uavcan.equipment.ahrs.MagneticFieldStrength2(
        sensor_id=0, magnetic_field_ga=[HORIZONTAL_FIELD_GA * math.cos(heading_rad),
                                        -HORIZONTAL_FIELD_GA * math.sin(heading_rad),
                                        VERTICAL_FIELD_GA])


class SimCanPlant:
    """The runner's plant on the CAN path: the boards' inbox, physics, the boards' outbox."""

    def __init__(self, world: World, boards: list[SimCanBoards]) -> None:
        self.world = world
        self.boards = boards

    def step(self) -> None:
        for b in self.boards:
            b.receive()
        self.world.step()
        for b in self.boards:
            b.publish()




def bus_log_path(tlog_path: Path) -> Path:
    """The candump-style bus log beside a tlog: `flight.tlog` → `flight.can.log`."""
    return tlog_path.with_name(tlog_path.stem + ".can.log")


_instances = itertools.count()


class SitlCan:
    """SITL's CAN path: each boat's boards on a virtual bus of its own, as DroneCAN nodes,
    and the companion's `CanBoards` on it; one bus log for all, beside the tlog."""

    def __init__(self, world: World, seed: int, tlog_path: Path | None = None) -> None:
        self.world = world
        self.instance = next(_instances)
        self.seed_seq = np.random.SeedSequence([seed, 0xCA])
        self.log = open_bus_log(bus_log_path(tlog_path)) if tlog_path else None
        self.sim_side: list[SimCanBoards] = []
        self.boards: list[CanBoards] = []
        self.plant = SimCanPlant(world, self.sim_side)

    def wire(self, boat: SimBoat) -> CanBoards:
        # python-can's virtual channels are global to the process: a second SITL in the
        # same process (tests) gets channels of its own; the first, `corral sim`'s, has
        # the same names every run, so its bus log is the same every run.
        prefix = f"sitl{self.instance}-" if self.instance else ""
        channel = f"{prefix}boat{boat.index + 1}"
        rng = np.random.default_rng(self.seed_seq.spawn(1)[0])
        self.sim_side.append(SimCanBoards(
            boat, can.Bus(interface="virtual", channel=channel), self.world.clock, rng))
        spec = BusSpec("virtual", channel)
        boards = CanBoards(lambda: open_bus(spec), self.world.clock,
                           CanBoardsConfig(shared_timebase=True), self.log)
        self.boards.append(boards)
        return boards

    def configure(self, boat: Boat) -> None:
        """The node ids and rates from the boat's parameters, once they are loaded."""
        board = self.boards[len(self.boards) - 1]
        board.configure(CanBoardsConfig.from_params(boat.autopilot.params,
                                                    shared_timebase=True))

    def close(self) -> None:
        for b in self.boards:
            if b.node.bus is not None:
                b.node.bus.shutdown()
        for s in self.sim_side:
            s.bus.shutdown()
        if self.log is not None:
            self.log.stop()
