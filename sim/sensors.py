"""Sensor models at the paper's rates (section 3.1), each with its own seeded noise.

* GPS, 2 Hz: position error is a first-order Gauss–Markov process per axis (σ 1.5 m,
  τ 60 s: the paper's ±3 m class, and correlated from fix to fix as a receiver's
  error is) plus a little white noise; velocity with white noise.
* Compass, 4 Hz: heading with white noise.
* IMU, 100 Hz: accelerometer and gyro, each with white noise and a bias that follows
  a random walk, b(k+1) = b(k) + σ_b √dt w(k) (the paper's Appendix A model); the
  accelerometer measures specific force, so gravity is projected through roll and pitch;
  the gyro measures the body rates (p, q, r) of the wave-driven roll and pitch and the yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.boards import CompassReading, GpsFix, ImuSample
from companion.geo import LocalFrame
from sim.environment import GRAVITY_M_S2


@dataclass(frozen=True)
class SensorSpec:
    gps_rate_hz: float = 2.0
    gps_sigma_m: float = 1.5
    gps_tau_s: float = 60.0
    gps_white_m: float = 0.3
    gps_speed_sigma_m_s: float = 0.05
    compass_rate_hz: float = 4.0
    compass_sigma_rad: float = math.radians(1.0)
    imu_rate_hz: float = 100.0
    accel_sigma_m_s2: float = 0.05
    accel_bias_walk_m_s2_sqrt_s: float = 0.002
    gyro_sigma_rad_s: float = math.radians(0.2)
    gyro_bias_walk_rad_s_sqrt_s: float = math.radians(0.01)
    gyro_bias_initial_rad_s: float = math.radians(0.05)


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
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    roll_rate_rad_s: float = 0.0
    """Euler-angle rate φ̇."""
    pitch_rate_rad_s: float = 0.0
    """Euler-angle rate θ̇."""


class GpsModel:
    def __init__(self, spec: SensorSpec, frame: LocalFrame, rng: np.random.Generator) -> None:
        self.spec, self.frame, self.rng = spec, frame, rng
        self.error_ne_m = rng.normal(0.0, spec.gps_sigma_m, 2)
        """The correlated part of the error now: ground truth for tests."""

    def sample(self, truth: TrueState) -> GpsFix:
        sp = self.spec
        dt = 1.0 / sp.gps_rate_hz
        phi = math.exp(-dt / sp.gps_tau_s)
        self.error_ne_m = phi * self.error_ne_m + self.rng.normal(
            0.0, sp.gps_sigma_m * math.sqrt(1 - phi * phi), 2)
        white = self.rng.normal(0.0, sp.gps_white_m, 2)
        n = truth.north_m + float(self.error_ne_m[0] + white[0])
        e = truth.east_m + float(self.error_ne_m[1] + white[1])
        lat, lon = self.frame.to_lat_lon(n, e)
        vel = self.rng.normal(0.0, sp.gps_speed_sigma_m_s, 2)
        vn, ve = truth.vel_ne_m_s[0] + float(vel[0]), truth.vel_ne_m_s[1] + float(vel[1])
        return GpsFix(truth.time_s, lat, lon, 0.0, 3, 12, 0.8, math.hypot(vn, ve),
                      math.atan2(ve, vn) % (2 * math.pi), 2.0 * sp.gps_sigma_m)


class CompassModel:
    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng

    def sample(self, truth: TrueState) -> CompassReading:
        noisy = truth.heading_rad + float(self.rng.normal(0.0, self.spec.compass_sigma_rad))
        return CompassReading(truth.time_s, noisy % (2 * math.pi))


class ImuModel:
    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng
        self.accel_bias_m_s2 = np.zeros(3)
        self.gyro_bias_rad_s = rng.normal(0.0, spec.gyro_bias_initial_rad_s, 3)

    def sample(self, truth: TrueState) -> ImuSample:
        sp = self.spec
        dt = 1.0 / sp.imu_rate_hz
        # Bias random walk (Appendix A): b(k+1) = b(k) + σ_b √dt w(k)
        self.accel_bias_m_s2 = self.accel_bias_m_s2 + self.rng.normal(
            0.0, sp.accel_bias_walk_m_s2_sqrt_s * math.sqrt(dt), 3)
        self.gyro_bias_rad_s = self.gyro_bias_rad_s + self.rng.normal(
            0.0, sp.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(dt), 3)
        # Specific force f = a − g in the body frame (x fwd, y stbd, z down): gravity's
        # share on each axis follows roll φ and pitch θ.
        phi, theta = truth.roll_rad, truth.pitch_rad
        g_body = (-GRAVITY_M_S2 * math.sin(theta),
                  GRAVITY_M_S2 * math.cos(theta) * math.sin(phi),
                  GRAVITY_M_S2 * math.cos(theta) * math.cos(phi))
        white_a = self.rng.normal(0.0, sp.accel_sigma_m_s2, 3)
        accel = (truth.accel_body_m_s2[0] - g_body[0], truth.accel_body_m_s2[1] - g_body[1],
                 -g_body[2])
        accel = tuple(float(a + b + w) for a, b, w in
                      zip(accel, self.accel_bias_m_s2, white_a, strict=True))
        white_g = self.rng.normal(0.0, sp.gyro_sigma_rad_s, 3)
        # Body rates from the Euler-angle rates, ω = T_Θ⁻¹ Θ̇ (Fossen 2011, eq. 2.29)
        d_phi, d_theta, d_psi = truth.roll_rate_rad_s, truth.pitch_rate_rad_s, \
            truth.yaw_rate_rad_s
        rates = (d_phi - d_psi * math.sin(theta),
                 d_theta * math.cos(phi) + d_psi * math.cos(theta) * math.sin(phi),
                 -d_theta * math.sin(phi) + d_psi * math.cos(theta) * math.cos(phi))
        gyro = tuple(float(r + b + w) for r, b, w in
                     zip(rates, self.gyro_bias_rad_s, white_g, strict=True))
        return ImuSample(truth.time_s, accel, gyro)  # type: ignore[arg-type]
