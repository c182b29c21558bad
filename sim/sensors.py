"""Sensor models at the paper's rates (section 3.1), each with its own seeded noise.

* GPS, 2 Hz: position error is a first-order Gauss–Markov process per axis (σ 1.5 m,
  τ 60 s: the paper's ±3 m class, and correlated from fix to fix as a receiver's
  error is) plus a little white noise; velocity with white noise. Each fix describes
  the boat `gps_latency_s` before it is delivered. The satellites in view wander
  (Gauss–Markov) and now and then drop out for a few seconds (a bridge, a wooded bank:
  Poisson starts, exponential lengths); HDOP follows the count, HDOP ≈ c/√(N − 3),
  the error scales with HDOP (σ = HDOP · σ_UERE), and the fix type and eph report it.
* Compass, 4 Hz: heading with white noise.
* IMU, 100 Hz: accelerometer and gyro, each with white noise and a bias that follows
  a random walk, b(k+1) = b(k) + σ_b √dt w(k) (the paper's Appendix A model); the
  accelerometer measures specific force, so gravity is projected through roll and pitch;
  the gyro measures the body rates (p, q, r) of the wave-driven roll and pitch and the yaw.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pymavlink.dialects.v20.common import (
    GPS_FIX_TYPE_2D_FIX,
    GPS_FIX_TYPE_3D_FIX,
    GPS_FIX_TYPE_NO_FIX,
)

from companion.boards import CompassReading, GpsFix, ImuSample
from companion.geo import LocalFrame
from sim.environment import GRAVITY_M_S2, GaussMarkov


@dataclass(frozen=True)
class SensorSpec:
    gps_rate_hz: float = 2.0
    gps_sigma_m: float = 1.5
    gps_tau_s: float = 60.0
    gps_white_m: float = 0.3
    gps_speed_sigma_m_s: float = 0.05
    gps_latency_s: float = 0.15
    """How old the position is when the fix arrives (u-blox class receivers: 0.1–0.2 s)."""
    gps_satellites_mean: float = 12.0
    gps_satellites_sigma: float = 1.5
    gps_satellites_tau_s: float = 120.0
    gps_hdop_coeff: float = 2.4
    """c in HDOP ≈ c/√(N − 3): 0.8 with 12 satellites in view, 2.4 with 4."""
    gps_outage_rate_per_h: float = 2.0
    gps_outage_mean_s: float = 3.0
    compass_rate_hz: float = 4.0
    compass_sigma_rad: float = math.radians(1.0)
    imu_rate_hz: float = 100.0
    accel_sigma_m_s2: float = 0.05
    accel_bias_walk_m_s2_sqrt_s: float = 0.002
    gyro_sigma_rad_s: float = math.radians(0.2)
    gyro_bias_walk_rad_s_sqrt_s: float = math.radians(0.01)
    gyro_bias_initial_rad_s: float = math.radians(0.05)


class TrueState(NamedTuple):
    """Ground truth the sensors sample from (a named tuple: one is made every step)."""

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


NO_FIX_HDOP = 99.99  # what receivers report without a solution


class GpsModel:
    """A receiver: latency, satellites in view, HDOP, dropouts, and an error that follows."""

    def __init__(self, spec: SensorSpec, frame: LocalFrame, rng: np.random.Generator) -> None:
        self.spec, self.frame, self.rng = spec, frame, rng
        self.error_ne_m = rng.normal(0.0, spec.gps_sigma_m, 2)
        """The correlated part of the error at the reference HDOP: ground truth for tests."""
        self._satellites = GaussMarkov(spec.gps_satellites_sigma, spec.gps_satellites_tau_s, rng)
        self.hdop_ref = self._hdop(round(spec.gps_satellites_mean))
        self.outage_left_s = 0.0
        self._outage_satellites = 0
        self._history: deque[TrueState] = deque()
        self._last_good: GpsFix | None = None

    def _hdop(self, satellites: int) -> float:
        if satellites < 3:
            return NO_FIX_HDOP
        return self.spec.gps_hdop_coeff / math.sqrt(max(satellites - 3, 0.5))

    def observe(self, truth: TrueState) -> None:
        """Remember the boat's state, for the fix that will describe it `latency` later."""
        self._history.append(truth)
        while (len(self._history) > 2
               and self._history[1].time_s < truth.time_s - self.spec.gps_latency_s):
            self._history.popleft()

    def _state_at(self, time_s: float) -> tuple[float, float, float, float]:
        """North, east, v_n, v_e at `time_s`, linear between the states observed around it
        (the oldest one kept, at start-up)."""
        hist = self._history
        if not hist or time_s <= hist[0].time_s:
            t = hist[0] if hist else None
            if t is None:
                raise ValueError("GpsModel.sample before any state was observed")
            return t.north_m, t.east_m, *t.vel_ne_m_s
        for a, b in zip(hist, list(hist)[1:], strict=False):
            if a.time_s <= time_s <= b.time_s:
                w = (time_s - a.time_s) / (b.time_s - a.time_s) if b.time_s > a.time_s else 0.0
                return (a.north_m + w * (b.north_m - a.north_m),
                        a.east_m + w * (b.east_m - a.east_m),
                        a.vel_ne_m_s[0] + w * (b.vel_ne_m_s[0] - a.vel_ne_m_s[0]),
                        a.vel_ne_m_s[1] + w * (b.vel_ne_m_s[1] - a.vel_ne_m_s[1]))
        t = hist[-1]
        return t.north_m, t.east_m, *t.vel_ne_m_s

    def _satellites_in_view(self, dt_s: float) -> int:
        sp = self.spec
        wander = self._satellites.step(dt_s)
        if self.outage_left_s > 0:
            self.outage_left_s -= dt_s
        elif (sp.gps_outage_rate_per_h > 0
              and self.rng.uniform() < -math.expm1(-sp.gps_outage_rate_per_h / 3600 * dt_s)):
            self.outage_left_s = float(self.rng.exponential(sp.gps_outage_mean_s))
            self._outage_satellites = int(self.rng.integers(0, 4))  # 0–2: no fix, 3: 2D
        if self.outage_left_s > 0:
            return self._outage_satellites
        return max(0, round(sp.gps_satellites_mean + wander))

    def sample(self, truth: TrueState) -> GpsFix:
        sp = self.spec
        self.observe(truth)
        dt = 1.0 / sp.gps_rate_hz
        phi = math.exp(-dt / sp.gps_tau_s)
        self.error_ne_m = phi * self.error_ne_m + self.rng.normal(
            0.0, sp.gps_sigma_m * math.sqrt(1 - phi * phi), 2)
        white = self.rng.normal(0.0, sp.gps_white_m, 2)
        vel = self.rng.normal(0.0, sp.gps_speed_sigma_m_s, 2)
        satellites = self._satellites_in_view(dt)
        hdop = self._hdop(satellites)
        fix_time = truth.time_s - sp.gps_latency_s
        if hdop == NO_FIX_HDOP:  # no solution: the receiver holds its last position
            last = self._last_good
            lat, lon = (last.lat_deg, last.lon_deg) if last else self.frame.to_lat_lon(0, 0)
            return GpsFix(truth.time_s, lat, lon, 0.0, GPS_FIX_TYPE_NO_FIX, satellites, hdop,
                          0.0, 0.0, hdop / self.hdop_ref * math.sqrt(2) * sp.gps_sigma_m,
                          fix_time)
        # σ = HDOP · σ_UERE: the error grows with HDOP, and eph, the receiver's own
        # horizontal 1-σ (drms), says so.
        scale = hdop / self.hdop_ref
        n0, e0, vn0, ve0 = self._state_at(fix_time)
        n = n0 + scale * float(self.error_ne_m[0] + white[0])
        e = e0 + scale * float(self.error_ne_m[1] + white[1])
        lat, lon = self.frame.to_lat_lon(n, e)
        vn, ve = vn0 + float(vel[0]), ve0 + float(vel[1])
        eph = scale * math.sqrt(2 * (sp.gps_sigma_m**2 + sp.gps_white_m**2))
        fix_type = GPS_FIX_TYPE_3D_FIX if satellites >= 4 else GPS_FIX_TYPE_2D_FIX
        fix = GpsFix(truth.time_s, lat, lon, 0.0, fix_type, satellites, hdop,
                     math.hypot(vn, ve), math.atan2(ve, vn) % (2 * math.pi), eph, fix_time)
        self._last_good = fix
        return fix


class CompassModel:
    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng

    def sample(self, truth: TrueState) -> CompassReading:
        noisy = truth.heading_rad + float(self.rng.normal(0.0, self.spec.compass_sigma_rad))
        return CompassReading(truth.time_s, noisy % (2 * math.pi))


class ImuModel:
    """Accelerometer and gyro, each with white noise and a bias random walk.

    Each sample takes 12 standard normals from the generator in one call, in the order
    the model uses them (accelerometer bias walk, gyro bias walk, accelerometer white
    noise, gyro white noise; three axes each), and works on plain floats: a sample is
    made every step, and four small numpy calls and array sums cost more than the model.
    """

    def __init__(self, spec: SensorSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng
        self._accel_bias = (0.0, 0.0, 0.0)
        g_x, g_y, g_z = rng.normal(0.0, spec.gyro_bias_initial_rad_s, 3).tolist()
        self._gyro_bias = (g_x, g_y, g_z)
        root_dt = math.sqrt(1.0 / spec.imu_rate_hz)
        self._walk_accel = spec.accel_bias_walk_m_s2_sqrt_s * root_dt
        self._walk_gyro = spec.gyro_bias_walk_rad_s_sqrt_s * root_dt

    @property
    def accel_bias_m_s2(self) -> np.ndarray:
        """The accelerometer bias now (ground truth)."""
        return np.array(self._accel_bias)

    def shift_accel_bias(self, delta_m_s2: tuple[float, float, float]) -> None:
        """Step the accelerometer bias by `delta_m_s2` (a knock, a temperature jump): for
        tests of how fast an estimator finds a bias it did not start with."""
        self._accel_bias = tuple(b + d for b, d in zip(self._accel_bias, delta_m_s2,
                                                        strict=True))  # type: ignore[assignment]

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        """The gyro bias now (ground truth)."""
        return np.array(self._gyro_bias)

    def sample(self, truth: TrueState) -> ImuSample:
        sp = self.spec
        (wa_x, wa_y, wa_z, wg_x, wg_y, wg_z,
         na_x, na_y, na_z, ng_x, ng_y, ng_z) = self.rng.standard_normal(12).tolist()
        # Bias random walk (Appendix A): b(k+1) = b(k) + σ_b √dt w(k)
        walk_a, walk_g = self._walk_accel, self._walk_gyro
        ba_x, ba_y, ba_z = self._accel_bias
        ba = self._accel_bias = (ba_x + walk_a * wa_x, ba_y + walk_a * wa_y, ba_z + walk_a * wa_z)
        bg_x, bg_y, bg_z = self._gyro_bias
        bg = self._gyro_bias = (bg_x + walk_g * wg_x, bg_y + walk_g * wg_y, bg_z + walk_g * wg_z)
        # Specific force f = a − g in the body frame (x fwd, y stbd, z down): gravity's
        # share on each axis follows roll φ and pitch θ.
        phi, theta = truth.roll_rad, truth.pitch_rad
        s_phi, c_phi = math.sin(phi), math.cos(phi)
        s_theta, c_theta = math.sin(theta), math.cos(theta)
        g_x, g_y, g_z = (-GRAVITY_M_S2 * s_theta, GRAVITY_M_S2 * c_theta * s_phi,
                         GRAVITY_M_S2 * c_theta * c_phi)
        a_x, a_y = truth.accel_body_m_s2
        sa, sg = sp.accel_sigma_m_s2, sp.gyro_sigma_rad_s
        accel = (a_x - g_x + ba[0] + sa * na_x, a_y - g_y + ba[1] + sa * na_y,
                 -g_z + ba[2] + sa * na_z)
        # Body rates from the Euler-angle rates, ω = T_Θ⁻¹ Θ̇ (Fossen 2011, eq. 2.29)
        d_phi, d_theta, d_psi = truth.roll_rate_rad_s, truth.pitch_rate_rad_s, \
            truth.yaw_rate_rad_s
        gyro = (d_phi - d_psi * s_theta + bg[0] + sg * ng_x,
                d_theta * c_phi + d_psi * c_theta * s_phi + bg[1] + sg * ng_y,
                -d_theta * s_phi + d_psi * c_theta * c_phi + bg[2] + sg * ng_z)
        return ImuSample(truth.time_s, accel, gyro)


GPS_CLASSES: dict[str, SensorSpec] = {
    "standard": SensorSpec(),
    "rtk": SensorSpec(gps_sigma_m=0.05, gps_white_m=0.02),
}
"""`corral sim --gps CLASS`: the paper's ±3 m receiver, or an RTK-class one (cm), which a
ring of booms a few metres across needs: each boat's standard receiver errs on its own by
metres, so neighbours' stations disagree by more than the boom's slack."""
