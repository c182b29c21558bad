"""Sensor models at the paper's rates (section 3.1), each with its own seeded noise.

GPS 2 Hz with a metre-level error that wanders (first-order Gauss–Markov, so
successive fixes are correlated as a real receiver's are); compass 4 Hz; IMU
(accelerometer + gyro) at 100 Hz. Fuller error models are a later issue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.boards import CompassReading, GpsFix, ImuSample
from companion.geo import LocalFrame

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class SensorSpec:
    gps_rate_hz: float = 2.0
    gps_sigma_m: float = 1.0
    gps_tau_s: float = 60.0
    gps_white_m: float = 0.2
    gps_speed_sigma_m_s: float = 0.05
    compass_rate_hz: float = 4.0
    compass_sigma_rad: float = math.radians(1.0)
    imu_rate_hz: float = 100.0
    accel_sigma_m_s2: float = 0.05
    gyro_sigma_rad_s: float = math.radians(0.2)
    gyro_bias_rad_s: float = math.radians(0.05)


@dataclass(frozen=True)
class TrueState:
    """Ground truth the sensors sample from."""

    time_s: float
    north_m: float
    east_m: float
    vel_ne_m_s: tuple[float, float]
    accel_body_m_s2: tuple[float, float]
    heading_rad: float
    yaw_rate_rad_s: float


class GpsModel:
    def __init__(self, spec: SensorSpec, frame: LocalFrame, rng: np.random.Generator) -> None:
        self.spec, self.frame, self.rng = spec, frame, rng
        self.error_ne_m = rng.normal(0.0, spec.gps_sigma_m, 2)

    def sample(self, truth: TrueState) -> GpsFix:
        sp = self.spec
        dt = 1.0 / sp.gps_rate_hz
        phi = math.exp(-dt / sp.gps_tau_s)
        self.error_ne_m = phi * self.error_ne_m + self.rng.normal(
            0.0, sp.gps_sigma_m * math.sqrt(1 - phi * phi), 2)
        n = truth.north_m + self.error_ne_m[0] + self.rng.normal(0.0, sp.gps_white_m)
        e = truth.east_m + self.error_ne_m[1] + self.rng.normal(0.0, sp.gps_white_m)
        lat, lon = self.frame.to_lat_lon(float(n), float(e))
        vn = truth.vel_ne_m_s[0] + self.rng.normal(0.0, sp.gps_speed_sigma_m_s)
        ve = truth.vel_ne_m_s[1] + self.rng.normal(0.0, sp.gps_speed_sigma_m_s)
        return GpsFix(truth.time_s, lat, lon, 0.0, 3, 12, 0.8, float(math.hypot(vn, ve)),
                      float(math.atan2(ve, vn) % (2 * math.pi)), sp.gps_sigma_m)


class CompassModel:
    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng

    def sample(self, truth: TrueState) -> CompassReading:
        noisy = truth.heading_rad + self.rng.normal(0.0, self.spec.compass_sigma_rad)
        return CompassReading(truth.time_s, noisy % (2 * math.pi))


class ImuModel:
    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng
        self.gyro_bias_rad_s = rng.normal(0.0, spec.gyro_bias_rad_s, 3)

    def sample(self, truth: TrueState) -> ImuSample:
        sp = self.spec
        a = self.rng.normal(0.0, sp.accel_sigma_m_s2, 3)
        g = self.rng.normal(0.0, sp.gyro_sigma_rad_s, 3) + self.gyro_bias_rad_s
        # Specific force on level water: motion acceleration minus gravity (z down).
        accel = (truth.accel_body_m_s2[0] + a[0], truth.accel_body_m_s2[1] + a[1],
                 -GRAVITY_M_S2 + a[2])
        gyro = (g[0], g[1], truth.yaw_rate_rad_s + g[2])
        return ImuSample(truth.time_s, accel, gyro)
