"""The boat's estimate of where it is, which way it points and how fresh that is.

Position and velocity come from GPS through a constant-velocity Kalman filter
(`position_filter`); heading from the compass, yaw rate from the gyro. The IMU
Kalman filter of the paper's Appendix A joins in a later issue behind this interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from companion.boards import BatteryReading, CompassReading, GpsFix, ImuSample, SensorFrame
from companion.position_filter import PositionFilter

GPS_STALE_S = 2.0
COMPASS_STALE_S = 1.0
IMU_STALE_S = 0.2


@dataclass
class NavState:
    gps: GpsFix | None = None
    compass: CompassReading | None = None
    imu: ImuSample | None = None
    battery: BatteryReading | None = None
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    filter: PositionFilter = field(default_factory=PositionFilter)

    def update(self, frame: SensorFrame) -> None:
        for fix in frame.gps:
            self.filter.update(fix)
        if frame.gps:
            self.gps = frame.gps[-1]
        if frame.compass:
            self.compass = frame.compass[-1]
            self.yaw_rad = self.compass.heading_rad
        if frame.battery:
            self.battery = frame.battery[-1]
        if frame.imu:
            self.imu = frame.imu[-1]
            n = len(frame.imu)
            self.yaw_rate_rad_s = sum(s.gyro_rad_s[2] for s in frame.imu) / n
            ax = sum(s.accel_m_s2[0] for s in frame.imu) / n
            ay = sum(s.accel_m_s2[1] for s in frame.imu) / n
            az = sum(s.accel_m_s2[2] for s in frame.imu) / n
            # Static tilt from the gravity direction: fine while accelerations are small.
            self.roll_rad = math.atan2(-ay, -az) if az else 0.0
            self.pitch_rad = math.atan2(ax, math.hypot(ay, az)) if (ay or az) else 0.0

    def has_position(self) -> bool:
        return self.gps is not None and self.gps.fix_type >= 2

    def position(self) -> tuple[float, float]:
        """Filtered latitude and longitude (degrees)."""
        assert self.gps is not None
        return self.filter.lat_lon() if self.filter.ready else (self.gps.lat_deg,
                                                                 self.gps.lon_deg)

    def velocity_ne_m_s(self) -> tuple[float, float]:
        return self.filter.velocity_ne_m_s() if self.filter.ready else (0.0, 0.0)

    def speed_m_s(self) -> float:
        return math.hypot(*self.velocity_ne_m_s())

    def fresh(self, now_s: float) -> dict[str, bool]:
        """Which sensors have delivered recently enough to be trusted."""
        return {
            "gps": self.gps is not None and now_s - self.gps.time_s <= GPS_STALE_S,
            "compass": self.compass is not None and now_s - self.compass.time_s <= COMPASS_STALE_S,
            "imu": self.imu is not None and now_s - self.imu.time_s <= IMU_STALE_S,
        }
