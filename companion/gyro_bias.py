"""The gyro biases against a second reference: the compass for yaw, the rest attitude
for roll and pitch.

The IMU filter (`companion.imu_filter`) sees the gyro only as ω + b_ω (H_m's second
row): from the gyro alone the bias cannot be told from the rate. What tells them apart
is an angle measured some other way. Integrate the raw gyro, θ_I(t) = ∫ ω_meas dt;
then c = θ_I − θ grows as ∫ b dt (plus the angle random walk of the gyro's white
noise), and an independent angle θ_ref = θ + v measures it. Per axis, with state
x = [c, b]ᵀ:

    x(k+1) = [[1, T], [0, 1]] x(k) + n(k),   Q = diag(σ_g² T_imu T, q_b² T)
    z(k)   = θ_I(k) − θ_ref(k) = [1 0] x(k) + v(k)

(a double integrator, on filterpy's `KalmanFilter`). The references:

* yaw: the compass, white noise of `KF_GBREF_HDG` per reading (4 Hz); the heading's
  wrap is taken off against the prediction;
* roll and pitch: the rest attitude of Eq. 4. A floating hull rights itself, so the
  waves' roll and pitch average to where she floated at rest; measured in the
  simulator, σ 0.05 / 0.025 rad in the river and 0.07 / 0.02 in a chop, uncorrelated
  after 2 s, so the reference is sampled every `TILT_REFERENCE_PERIOD_S` with R =
  `KF_GBREF_TILT`². Departure worth knowing on a real boat: a trim that changes with
  speed (squat, a load moved) is read as bias for as long as it takes to settle.

Decision where the issue was silent: zero-rate updates at rest were not used, because
a boat at rest in a river is not at rest in rate (she yaws with the gusts and rolls
with the waves, 0.01-0.06 rad/s against biases of 0.001); the references above hold
under way as well.

How well it can track is set by the bias's own random walk q_b against the
reference's noise r (spectral densities): in steady state P_bb → √2 q_b^(3/2) r^(1/2),
for the simulated part (0.01 °/s/√s) about 0.5 mrad/s for yaw and 1 mrad/s for roll
and pitch. Measured in the river (seeds 1-3, from 60 s to 180 s), RMS error roll /
pitch / yaw 1.44 / 0.71 / 0.81 mrad/s, against 2.67 / 1.68 / 1.90 for the IMU filter
alone (`tests/sim/test_gyro_bias.py`). `KF_GBREF_TILT` is 0.1 rad, above the waves'
measured 0.05-0.07: readings 2 s apart are not quite independent, and with 0.06 the
sway disturbance in a chop tracked worse (correlation 0.80 against 0.82).
The estimate is handed to the IMU filter's b_ω states (`ImuKalman.set_gyro_bias`).
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter

from companion.geo import wrap_pi
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("KF_GBREF_HDG", ParamType.REAL32, 0.0175, 0.0001, 1.0, "rad",
             "Gyro bias reference: compass heading noise, 1 sigma per reading."),
    ParamDef("KF_GBREF_TILT", ParamType.REAL32, 0.1, 0.0001, 1.0, "rad",
             "Gyro bias reference: how far the waves roll and pitch the hull from its rest "
             "attitude, 1 sigma (0.05-0.07 rad in the simulated river and chop)."),
)

TILT_REFERENCE_PERIOD_S = 2.0
"""How often the rest attitude is taken as a reading of roll and pitch: the waves'
tilt is uncorrelated after about 2 s (measured, river and chop), so readings that far
apart count as independent."""
ROLL, PITCH, YAW = range(3)


class GyroBiasReference:
    """Three [c, b] filters; `gyro` every sample, `compass` on every heading."""

    def __init__(self, params: ParamStore, gyro_noise_rad_s: float, bias_walk_rad_s: float,
                 bias_sigma_rad_s: float) -> None:
        self.params = params
        self._gyro_noise = gyro_noise_rad_s
        self._bias_walk = bias_walk_rad_s
        self.kf = []
        tilt = params.get("KF_GBREF_TILT")
        for axis in range(3):
            kf = KalmanFilter(dim_x=2, dim_z=1)
            kf.x = np.zeros(2)
            kf.H = np.array([[1.0, 0.0]])
            # c starts at minus the tilt of the moment (roll, pitch); yaw's at the first
            # compass reading
            kf.P = np.diag([tilt**2 if axis != YAW else 1.0, bias_sigma_rad_s**2])
            self.kf.append(kf)
        self._heading_seen = False
        self.updates = 0
        """Updates so far: the IMU filter takes the biases over when this changes."""
        self.theta_i = [0.0, 0.0, 0.0]
        """∫ ω_meas dt per axis since the start (rad)."""
        self._imu_period_s = 0.01
        self._predicted_s = [0.0, 0.0, 0.0]
        self._last_s: float | None = None
        self._last_rate = (0.0, 0.0, 0.0)
        self._tilt_due_s = TILT_REFERENCE_PERIOD_S
        self.started = False

    def start(self, time_s: float) -> None:
        """At rest after Eq. 4: the integrals and the attitude reference start here."""
        self._last_s = time_s
        self._predicted_s = [time_s] * 3
        self._tilt_due_s = time_s + TILT_REFERENCE_PERIOD_S
        self.started = True

    def gyro(self, time_s: float, rate_rad_s: tuple[float, float, float]) -> None:
        if self._last_s is None or time_s <= self._last_s:
            return
        dt = time_s - self._last_s
        self._imu_period_s += 0.01 * (dt - self._imu_period_s)
        self._last_s = time_s
        ti = self.theta_i
        ti[0] += rate_rad_s[0] * dt
        ti[1] += rate_rad_s[1] * dt
        ti[2] += rate_rad_s[2] * dt
        self._last_rate = rate_rad_s
        if time_s >= self._tilt_due_s:
            self._tilt_due_s = time_s + TILT_REFERENCE_PERIOD_S
            r = self.params.get("KF_GBREF_TILT") ** 2
            for axis in (ROLL, PITCH):
                self._update(axis, time_s, ti[axis], r)  # θ_ref = the rest attitude, 0

    def compass(self, time_s: float, heading_rad: float) -> None:
        if self._last_s is None or not math.isfinite(heading_rad):
            return
        # θ_I at the reading's time: back along the last rate from the newest sample
        theta_i = self.theta_i[YAW] - self._last_rate[YAW] * (self._last_s - time_s)
        kf = self.kf[YAW]
        self._predict(YAW, time_s)
        z = theta_i - heading_rad
        r = self.params.get("KF_GBREF_HDG") ** 2
        if not self._heading_seen:  # c is θ_I − ψ: the first reading gives it
            self._heading_seen = True
            kf.x[0] = z
            kf.P[0, 0] = r
            return
        z = float(kf.x[0]) + wrap_pi(z - float(kf.x[0]))  # the heading's wrap, taken off
        kf.update(np.array([z]), R=np.array([[r]]))
        self.updates += 1

    def _update(self, axis: int, time_s: float, z: float, r: float) -> None:
        self._predict(axis, time_s)
        self.kf[axis].update(np.array([z]), R=np.array([[r]]))
        self.updates += 1

    def _predict(self, axis: int, time_s: float) -> None:
        dt = time_s - self._predicted_s[axis]
        if dt <= 0.0:
            return
        self._predicted_s[axis] = time_s
        kf = self.kf[axis]
        kf.F = np.array([[1.0, dt], [0.0, 1.0]])
        # the angle walks by the gyro's white noise (σ_g per sample of T_imu), the bias
        # by its random walk
        kf.Q = np.diag([self._gyro_noise**2 * self._imu_period_s * dt,
                        self._bias_walk**2 * dt])
        kf.predict()

    @property
    def bias_rad_s(self) -> tuple[float, float, float]:
        return (float(self.kf[0].x[1]), float(self.kf[1].x[1]), float(self.kf[2].x[1]))

    def bias_sigma_rad_s(self, axis: int) -> float:
        return math.sqrt(float(self.kf[axis].P[1, 1]))

