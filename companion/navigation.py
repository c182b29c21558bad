"""The boat's estimate of its motion: a signed body-frame state, and how old each input is.

The inner loop needs the state *now*, at its own rate, while GPS arrives at 2 Hz and
the compass at 4 Hz, each stamped with when it was measured. `Navigation.state(now)`
propagates the latest of each to `now` with the measured time since it was taken:

* position and ground velocity: the GPS Kalman filter (`position_filter`) holds them
  at the last fix; a constant-velocity step over (now - fix time) brings them to now;
* heading ψ: the last compass heading, advanced by the gyro's yaw rate over
  (now - compass time);
* body-frame velocity (Fossen's ν = [u, v, r]): the ground velocity rotated into the
  bow's frame, u = v_n cos ψ + v_e sin ψ, v = -v_n sin ψ + v_e cos ψ, so surge is
  negative when she moves astern; r is the mean gyro z rate since the last read.

The IMU Kalman filter of the paper's Appendix A replaces the constant-velocity step
in a later issue, behind this interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.boards import BatteryReading, CompassReading, GpsFix, ImuSample, SensorFrame
from companion.geo import LocalFrame, wrap_pi
from companion.position_filter import PositionFilter

GPS_STALE_S = 2.0
COMPASS_STALE_S = 1.0
IMU_STALE_S = 0.2


@dataclass(frozen=True)
class SensorAges:
    """Seconds since each input was measured (inf when it never was)."""

    gps_s: float
    compass_s: float
    imu_s: float

    @property
    def fresh(self) -> bool:
        """All three recent enough to steer by."""
        return (self.gps_s <= GPS_STALE_S and self.compass_s <= COMPASS_STALE_S
                and self.imu_s <= IMU_STALE_S)


@dataclass(frozen=True)
class BodyState:
    """Pose in the local north-east frame and signed body-frame velocity, at `time_s`."""

    time_s: float
    north_m: float
    east_m: float
    heading_rad: float
    """ψ, the bow's heading, clockwise from north."""
    surge_m_s: float
    """u, over ground along the bow; negative when moving astern."""
    sway_m_s: float
    """v, over ground to starboard."""
    yaw_rate_rad_s: float
    """r, positive turning clockwise (to starboard)."""
    ages: SensorAges

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.surge_m_s, self.sway_m_s)


class Navigation:
    """Holds the latest readings of each sensor and propagates them to the time asked."""

    def __init__(self) -> None:
        self.gps: GpsFix | None = None
        self.compass: CompassReading | None = None
        self.imu: ImuSample | None = None
        self.battery: BatteryReading | None = None
        self.yaw_rate_rad_s = 0.0
        self.roll_rad = 0.0
        self.pitch_rad = 0.0
        self.filter = PositionFilter()

    def update(self, frame: SensorFrame) -> None:
        """Take in everything the boards delivered since the last read."""
        for fix in frame.gps:
            self.filter.update(fix)
        if frame.gps:
            self.gps = frame.gps[-1]
        if frame.compass:
            self.compass = frame.compass[-1]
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

    # ------------------------------------------------------------ the state now
    def ages(self, now_s: float) -> SensorAges:
        def age(reading: GpsFix | CompassReading | ImuSample | None) -> float:
            return math.inf if reading is None else now_s - reading.time_s
        return SensorAges(age(self.gps), age(self.compass), age(self.imu))

    def state(self, now_s: float) -> BodyState | None:
        """The body-frame state propagated to `now_s`; None before a position and a heading."""
        if not self.has_position() or self.compass is None or self.filter.frame is None:
            return None
        psi = self.heading_at(now_s)
        n, e = self.filter.north_east_m()
        vn, ve = self.filter.velocity_ne_m_s()
        dt_gps = max(0.0, now_s - self.filter.time_s)
        n, e = n + vn * dt_gps, e + ve * dt_gps  # constant velocity since the fix
        c, s = math.cos(psi), math.sin(psi)
        return BodyState(now_s, n, e, psi, vn * c + ve * s, -vn * s + ve * c,
                         self.yaw_rate_rad_s, self.ages(now_s))

    def heading_at(self, now_s: float) -> float:
        """ψ: the last compass heading advanced by the gyro rate since it was read."""
        if self.compass is None:
            return 0.0
        dt = max(0.0, now_s - self.compass.time_s)
        return wrap_pi(self.compass.heading_rad + self.yaw_rate_rad_s * dt) % (2 * math.pi)

    def to_ne_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """A geographic point in the frame `state` reports positions in."""
        return self._frame().to_ne_m(lat_deg, lon_deg)

    def to_lat_lon(self, north_m: float, east_m: float) -> tuple[float, float]:
        return self._frame().to_lat_lon(north_m, east_m)

    def _frame(self) -> LocalFrame:
        if self.filter.frame is None:
            raise RuntimeError("no local frame before the first GPS fix")
        return self.filter.frame

    # ----------------------------------------------- views for telemetry and arming
    @property
    def yaw_rad(self) -> float:
        """The last compass heading (telemetry's view)."""
        return self.compass.heading_rad if self.compass else 0.0

    def has_position(self) -> bool:
        return self.gps is not None and self.gps.fix_type >= 2 and self.filter.ready

    def position(self) -> tuple[float, float]:
        """Filtered latitude and longitude (degrees) at the last fix."""
        return self.filter.lat_lon()

    def velocity_ne_m_s(self) -> tuple[float, float]:
        return self.filter.velocity_ne_m_s() if self.filter.ready else (0.0, 0.0)

    def speed_m_s(self) -> float:
        """Speed over ground (never negative): what VFR_HUD shows."""
        return math.hypot(*self.velocity_ne_m_s())

    def fresh(self, now_s: float) -> dict[str, bool]:
        """Which sensors have delivered recently enough to be trusted."""
        a = self.ages(now_s)
        return {"gps": a.gps_s <= GPS_STALE_S, "compass": a.compass_s <= COMPASS_STALE_S,
                "imu": a.imu_s <= IMU_STALE_S}
