"""The boards seam: sensors in, thrusters out.

The companion sees the boat only through `Boards`. On a boat that is the CAN
implementation (`companion.can.boards`); in SITL the simulator implements it, in-process
or as DroneCAN nodes on a CAN bus. Readings are small timestamped messages with units in
their names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable


@dataclass(frozen=True)
class GpsFix:
    time_s: float
    """When the boards delivered it."""
    lat_deg: float
    lon_deg: float
    alt_m: float
    fix_type: int
    """GPS_FIX_TYPE: 0 no GPS, 1 no fix, 2 2D, 3 3D."""
    satellites: int
    hdop: float
    speed_m_s: float
    course_rad: float
    """Course over ground, clockwise from true north."""
    eph_m: float
    """The receiver's own horizontal accuracy estimate (1 σ, drms)."""
    fix_time_s: float | None = None
    """The instant the position describes: earlier than `time_s` by the receiver's
    latency. None when the receiver does not say."""


@dataclass(frozen=True)
class CompassReading:
    time_s: float
    heading_rad: float
    """Magnetic heading of the bow, clockwise from north, already declination-corrected."""


@dataclass(frozen=True)
class ImuSample:
    time_s: float
    accel_m_s2: tuple[float, float, float]
    """Specific force in the body frame (x forward, y starboard, z down)."""
    gyro_rad_s: tuple[float, float, float]
    """Body rates (p, q, r): roll, pitch and yaw rate about x, y and z."""

    @property
    def roll_rate_rad_s(self) -> float:
        return self.gyro_rad_s[0]

    @property
    def pitch_rate_rad_s(self) -> float:
        return self.gyro_rad_s[1]

    @property
    def yaw_rate_rad_s(self) -> float:
        return self.gyro_rad_s[2]


@dataclass(frozen=True)
class BatteryReading:
    time_s: float
    voltage_v: float
    current_a: float
    remaining_pct: float


@dataclass(frozen=True)
class ContactReading:
    """The bow's contact switch: True while the hull touches another (the dock's end).

    On a boat a microswitch or a thruster current spike; on the simulator its contact
    sensor (`sim.fleet.ContactSensor`)."""

    time_s: float
    touching: bool


@dataclass
class SensorFrame:
    """Everything the boards delivered since the previous read, oldest first."""

    gps: list[GpsFix] = field(default_factory=list)
    compass: list[CompassReading] = field(default_factory=list)
    imu: list[ImuSample] = field(default_factory=list)
    battery: list[BatteryReading] = field(default_factory=list)
    contact: list[ContactReading] = field(default_factory=list)


class Boards(Protocol):
    def read(self) -> SensorFrame:
        """New readings since the last call (never blocks)."""
        ...

    def command_thrusters(self, left: float, right: float) -> None:
        """Normalised thrust demand per thruster, -1 (full astern) .. 1 (full ahead)."""
        ...


def clamp_demand(demand: float) -> float:
    """A thrust demand within -1..1, and NaN as 0: clamped with min and max a NaN comes
    out as full ahead, and a demand nobody can read is no reason to go anywhere."""
    return max(-1.0, min(1.0, demand)) if demand == demand else 0.0


@dataclass(frozen=True)
class BoardsNotice:
    """Something the boards want the operator told (a STATUSTEXT): a lost bus, a node gone."""

    severity: str
    """A MAV_SEVERITY name without its prefix: "CRITICAL", "WARNING", "INFO"."""
    text: str


@dataclass(frozen=True)
class EscReading:
    """What one thruster's ESC last said about itself (DroneCAN esc.Status)."""

    time_s: float
    rpm: int
    voltage_v: float
    current_a: float
    error_count: int
    temperature_k: float = float("nan")
    reports: int = 1
    """esc.Status messages heard from this ESC so far."""


@runtime_checkable
class SupervisedBoards(Protocol):
    """Boards that watch their own bus (the CAN boards). The autopilot relays `notices` as
    STATUSTEXT; SYS_STATUS clears the motor-outputs health bit while `outputs_ok` is
    False; `stale_sensors` is what a failsafe acts on (simulated boards never go stale)."""

    def notices(self) -> list[BoardsNotice]:
        """What happened since the last call (drained)."""
        ...

    @property
    def outputs_ok(self) -> bool: ...

    def escs(self) -> dict[int, EscReading]:
        """The ESCs heard so far by index (0 left, 1 right), each with its last report."""
        ...

    def stale_sensors(self) -> dict[str, bool]:
        """Per sensor ("gps", "compass", "imu", "battery"): True when its board has gone
        quiet for longer than its expected rate allows."""
        ...
