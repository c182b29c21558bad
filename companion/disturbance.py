"""The disturbance measurement D_m: what the thrusters did not cause, body frame, m/s².

    D_m = f − g_b − a_F(ν, τ) − b_a                     (§4.3, the IMU filter's a_m)

f is the accelerometer's specific force, g_b the local gravity (`companion.gravity`:
Eq. 4 turned by the integrated rates), a_F the acceleration the commanded thrust gives
the hull at its present velocity by the hull's model (`companion.hull_model`, the
boat's data sheet) and b_a the accelerometer's bias; the IMU Kalman filter
(`companion.imu_filter`) estimates D_m and b_a together with the velocity and the rates.
What a wrong hull model leaves is in `companion.hull_model`.

Q_ba (`KF_ABIAS_PNSE`) is 0.03 m/s²/√s, fifteen times the simulated part's own walk
(0.002): b_a is then also where the slow errors go that are not the disturbance's, the
gravity a small attitude error leaks in (0.01 rad is 0.1 m/s²) and the hull model's
error at the filter's velocity error, so D_m keeps what changes faster. Measured (river,
seed 1, 100 s of a leg; RMSE / correlation with the truth / RMSE after a 1 s mean), to
starboard: 0.143 / 0.90 / 0.131 m/s² at 0.005, 0.104 / 0.95 / 0.080 at 0.03; along the
bow 0.181 / 0.84 / 0.170 and 0.107 / 0.93 / 0.086 (0.001: 0.23 / 0.72; 0.1: 0.14 /
0.91). The price: b_a is no longer the sensor's bias alone (`tests/sim/test_disturbance.py`
holds how close it stays).

Health, checked every time the compensator asks (`health`), so it drops out instead
of pushing garbage to the thrusters and comes back by itself:

* stale: no IMU sample for `IMU_STALE_S`;
* saturated: an accelerometer axis at its range (`KF_ACC_RANGE`) within the last
  `SATURATION_HOLD_S`; such samples only predict, they do not update;
* diverging: the normalised innovation squared of the accelerometer and gyro update,
  averaged over `NIS_WINDOW_S`, above `KF_NIS_MAX` (its mean is 6 when the filter's
  noises are right); healthy again below half of that;
* starting: fewer than `KF_GRAV_N` samples at rest so far (Eq. 4 is still summing).

A hull striking another reads as one of these, and should: the soak's one "saturated"
and one "diverging" (`corral bench --soak`, 3 boats, seed 1, at 311 s and 315 s) are two
boats of its fleet touching, 0.7 m between centres, 28 and 18 m/s² for one 10 ms step.
The first is past the 2 g range; the second is not, but no noise the filter assumes
explains it, so its innovation lifts the averaged NIS over `KF_NIS_MAX` for 1.5 s.
Either way the compensator is out for the second or two of the knock and back after.
"""

from __future__ import annotations

import math
from collections import deque
from enum import Enum

import numpy as np

from companion.boards import GpsFix, ImuSample
from companion.gravity import Attitude, InitialGravity
from companion.gyro_bias import GyroBiasReference
from companion.hull_model import DATA_SHEET, HullModel
from companion.imu_filter import BA, BW, A, ImuKalman, ImuNoise, V, W
from companion.navigation import GPS_VELOCITY_SIGMA_M_S, IMU_STALE_S
from params import ParamDef, ParamStore, ParamType

PARAMS = (
    ParamDef("KF_ACC_NSE", ParamType.REAL32, 0.05, 0.001, 5.0, "m/s/s",
             "IMU filter: accelerometer white noise, 1 sigma per sample (R_a)."),
    ParamDef("KF_GYR_NSE", ParamType.REAL32, 0.0035, 0.0001, 1.0, "rad/s",
             "IMU filter: gyro white noise, 1 sigma per sample (R_w)."),
    ParamDef("KF_VEL_PNSE", ParamType.REAL32, 0.02, 0.0, 5.0, "m/s",
             "IMU filter: unmodelled velocity change in one second (Q_v)."),
    ParamDef("KF_DIST_PNSE", ParamType.REAL32, 3.0, 0.001, 50.0, "m/s/s",
             "IMU filter: how far the disturbance acceleration may move in one second "
             "(Q_a)."),
    ParamDef("KF_ABIAS_PNSE", ParamType.REAL32, 0.03, 0.0, 1.0, "m/s/s",
             "IMU filter: accelerometer bias random walk in one second (Q_ba); above the "
             "part's own walk, so the state also takes up the slow errors of the gravity "
             "and hull models (see companion.disturbance)."),
    ParamDef("KF_RATE_PNSE", ParamType.REAL32, 2.0, 0.001, 50.0, "rad/s",
             "IMU filter: how far a body rate may move in one second (Q_w)."),
    ParamDef("KF_TILT_RATE", ParamType.REAL32, 0.3, 0.001, 5.0, "rad/s",
             "IMU filter: 1 sigma of the roll and pitch rates the waves give (Q_w of x, y)."),
    ParamDef("KF_GBIAS_PNSE", ParamType.REAL32, 0.0002, 0.0, 0.1, "rad/s",
             "IMU filter: gyro bias random walk in one second (Q_bw); the part's data "
             "sheet: 0.01 deg/s per root second."),
    ParamDef("KF_GRAV_N", ParamType.INT32, 300, 10, 10000, "",
             "Samples at rest averaged for the initial gravity (Eq. 4): 3 s at 100 Hz."),
    ParamDef("KF_NIS_MAX", ParamType.REAL32, 30.0, 6.0, 1000.0, "",
             "Mean normalised innovation (6 when healthy) above which the IMU filter "
             "counts as diverging and the compensator drops out."),
    ParamDef("KF_ACC_RANGE", ParamType.REAL32, 19.6, 2.0, 200.0, "m/s/s",
             "Accelerometer range: a reading at it is saturated (2 g parts: 19.6)."),
)

FILTER_PERIOD_S = 0.01
"""T_s: how often the filter steps, on the mean of the samples since its last step (R / n).
Every 100 Hz sample: at the paper's 50 ms (Table 1's sampling time) the step costs a
fifth, but the estimate lags the waves by 25-50 ms more and, measured in the river
(seed 1), the correlation along the bow fell from 0.81 to 0.70."""
NIS_WINDOW_S = 2.0
SATURATION_HOLD_S = 1.0
SATURATION_SHARE = 0.99  # a reading within 1 % of the range counts as at the range
HISTORY_S = 0.5  # how far back a fix's latency may reach into the filter's velocity
FLOAT_VELOCITY_SIGMA_M_S = 0.05  # v_z = 0: a floating hull does not sink or rise for long
GYRO_BIAS_START_SIGMA_RAD_S = 0.002
"""The gyro biases start at zero with 2 σ of the part's data sheet (0.05 °/s): the mean
rate over a few seconds at rest in waves is further off than that (the roll and pitch
of one wave period do not average out)."""


class Health(Enum):
    OK = "healthy"
    STARTING = "starting"
    STALE = "IMU stale"
    SATURATED = "accelerometer saturated"
    DIVERGING = "filter diverging"


HEALTH_CODE = {Health.OK: 0, Health.STARTING: 1, Health.STALE: 2, Health.SATURATED: 3,
               Health.DIVERGING: 4}
"""The health as one number (telemetry's NAMED_VALUE_FLOAT "DIST_HLTH")."""


def noise_from_params(p: ParamStore) -> ImuNoise:
    return ImuNoise(p.get("KF_ACC_NSE"), p.get("KF_GYR_NSE"), p.get("KF_VEL_PNSE"),
                    p.get("KF_DIST_PNSE"), p.get("KF_ABIAS_PNSE"), p.get("KF_RATE_PNSE"),
                    p.get("KF_TILT_RATE"), p.get("KF_GBIAS_PNSE"))


class DisturbanceEstimator:
    """Feeds the IMU filter from the boards' samples and the thrust in effect."""

    def __init__(self, params: ParamStore, hull: HullModel = DATA_SHEET) -> None:
        self.params = params
        self.hull = hull
        self.filter = ImuKalman(noise_from_params(params))
        self.bias_reference = self._new_reference()
        self._reference_updates = 0
        self.gravity = InitialGravity(int(params.get("KF_GRAV_N")))
        self.attitude: Attitude | None = None
        self.nis_mean = 0.0
        self._last_s: float | None = None
        self._saturated_s = -math.inf
        self._diverging = False
        self._v_gps_body: np.ndarray | None = None
        self._history: deque[tuple[float, float, float, float]] = deque()
        """(t, ψ, v_x, v_y) after each sample, for fixes that describe the past."""
        self._window = [0.0] * 9
        """Sums over the samples since the last step: n, f − a_F (3), gyro (3), ν̇_F (2)."""
        self._window_saturated = False
        self._step_s = 0.0
        self._accel_limit_m_s2 = SATURATION_SHARE * params.get("KF_ACC_RANGE")
        self.dropped_samples = 0
        """IMU samples with a NaN or infinite field, not used: one would leave the
        filter's state NaN for good, and the compensator's clamps turn NaN into their
        limits (full speed, the largest heading offset)."""
        self.time_jumps = 0
        """Samples earlier than the last one (a boards clock that went back)."""
        self.imu_gaps = 0
        """Samples that came after the IMU had been silent longer than IMU_STALE_S."""

    def _new_reference(self) -> GyroBiasReference:
        p = self.params
        return GyroBiasReference(p, p.get("KF_GYR_NSE"), p.get("KF_GBIAS_PNSE"),
                                 GYRO_BIAS_START_SIGMA_RAD_S)

    def retune(self) -> None:
        """The filter's parameters changed: use them from the next sample on."""
        self._accel_limit_m_s2 = SATURATION_SHARE * self.params.get("KF_ACC_RANGE")
        self.filter.noise = noise_from_params(self.params)
        self.filter._ts_s = None  # rebuild Q for the next step
        self.filter._r_by_samples.clear()

    @property
    def ready(self) -> bool:
        return self.attitude is not None

    # ------------------------------------------------------------------ inputs
    def imu(self, sample: ImuSample, thrust: tuple[float, float], heading_rad: float) -> None:
        """One IMU sample, taken while the thrusters had demands `thrust` (left, right),
        with the bow at `heading_rad`."""
        f = sample.accel_m_s2
        if not all(map(math.isfinite, (sample.time_s, heading_rad, *thrust, *f,
                                       *sample.gyro_rad_s))):
            self.dropped_samples += 1
            return
        limit = self._accel_limit_m_s2
        saturated = abs(f[0]) >= limit or abs(f[1]) >= limit or abs(f[2]) >= limit
        if saturated:
            self._saturated_s = sample.time_s
        last, self._last_s = self._last_s, sample.time_s
        hist = self._history
        if self.attitude is None:
            hist.append((sample.time_s, heading_rad, 0.0, 0.0))
            while len(hist) > 2 and hist[0][0] < sample.time_s - HISTORY_S:
                hist.popleft()
            if not saturated:
                self.gravity.add(f)
            if self.gravity.done:
                self._start()
            return
        if last is not None and sample.time_s - last > IMU_STALE_S:
            # The IMU was silent (health said STALE): step from here, not across the gap,
            # and let the compass and rest references start afresh. One step over seconds
            # of no samples, and a gyro-bias reference integrated across them, read as a
            # diverging filter for seconds after the IMU came back.
            self.imu_gaps += 1
            self._step_s = sample.time_s
            self.bias_reference.start(sample.time_s)
            self._window = [0.0] * 9
            self._window_saturated = False
            self.nis_mean = 0.0
            self._diverging = False
            return
        if last is None or sample.time_s <= last:
            if last is not None and sample.time_s < last:
                # The samples' clock went back: step from here on, and forget a history
                # that now lies in the future (else no step for as long as it went back)
                self.time_jumps += 1
                self._step_s = sample.time_s
                self.bias_reference.start(sample.time_s)
                self._window = [0.0] * 9
                self._window_saturated = False
                hist.clear()
                hist.append((sample.time_s, heading_rad, self.filter.get(V, 0),
                             self.filter.get(V, 1)))
            return
        self.bias_reference.gyro(sample.time_s, sample.gyro_rad_s)
        kf = self.filter
        u, v, r = kf.get(V, 0), kf.get(V, 1), kf.get(W, 2)
        left, right = thrust
        du, dv, _ = self.hull.nu_dot(u, v, r, left, right)
        # a_F = ν̇_F + ω × ν (`HullModel.accel_m_s2`), and y_a = f − (g + a_F) once g is
        # known: the paper's u taken off the measurement (see `imu_filter`)
        w = self._window
        w[0] += 1.0
        w[1] += f[0] - (du - r * v)
        w[2] += f[1] - (dv + r * u)
        w[3] += f[2]
        g = sample.gyro_rad_s
        w[4] += g[0]
        w[5] += g[1]
        w[6] += g[2]
        w[7] += du
        w[8] += dv
        self._window_saturated = self._window_saturated or saturated
        dt = sample.time_s - self._step_s
        if dt < FILTER_PERIOD_S - 1e-9:
            return
        self._step(dt, heading_rad, sample.time_s)

    def _step(self, dt: float, heading_rad: float, time_s: float) -> None:
        """One filter step over the window's samples, at the paper's T_s (their means,
        with R / n: the mean of n samples of white noise)."""
        w = self._window
        n = w[0]
        kf = self.filter
        ref = self.bias_reference
        if ref.updates != self._reference_updates:  # b_ω as the second reference has it
            self._reference_updates = ref.updates
            kf.set_gyro_bias(ref.bias_rad_s, (ref.bias_sigma_rad_s(0), ref.bias_sigma_rad_s(1),
                                              ref.bias_sigma_rad_s(2)))
        nu_dot_f = np.array([w[7] / n, w[8] / n, 0.0])
        assert self.attitude is not None
        if self._window_saturated:
            kf.predict(dt, nu_dot_f)
        else:
            gx, gy, gz = self.attitude.gravity_m_s2()
            y = np.array([w[1] / n - gx, w[4] / n, w[2] / n - gy, w[5] / n,
                          w[3] / n - gz, w[6] / n])
            nis = kf.step(dt, nu_dot_f, y, int(n))
            k = min(1.0, dt / NIS_WINDOW_S)
            self.nis_mean += k * (min(nis, 1e6) - self.nis_mean)
        self.attitude.integrate(kf.get(W, 0), kf.get(W, 1), kf.get(W, 2), dt)
        hist = self._history
        hist.append((time_s, heading_rad, kf.get(V, 0), kf.get(V, 1)))
        while len(hist) > 2 and hist[0][0] < time_s - HISTORY_S:
            hist.popleft()
        self._window = [0.0] * 9
        self._window_saturated = False
        self._step_s = time_s

    def gps(self, fix: GpsFix) -> None:
        """The fix's velocity over ground, at the instant it describes, into the body frame.

        The fix is late by its latency: its innovation is taken against the filter's
        velocity then, z − v̂(t_f), and applied now, as z + v̂(now) − v̂(t_f).
        """
        if fix.fix_type < 2:
            return
        t_f = fix.time_s if fix.fix_time_s is None else fix.fix_time_s
        vn, ve = fix.speed_m_s * math.cos(fix.course_rad), fix.speed_m_s * math.sin(fix.course_rad)
        then = self._at(t_f)
        if then is None:
            return
        _, psi, vx_then, vy_then = then
        c, s = math.cos(psi), math.sin(psi)
        z_x, z_y = vn * c + ve * s, -vn * s + ve * c
        self._v_gps_body = np.array([z_x, z_y, 0.0])
        if self.attitude is None:
            return
        kf = self.filter
        z = np.array([z_x + kf.get(V, 0) - vx_then, z_y + kf.get(V, 1) - vy_then, 0.0])
        kf.velocity(z, np.array([GPS_VELOCITY_SIGMA_M_S, GPS_VELOCITY_SIGMA_M_S,
                                 FLOAT_VELOCITY_SIGMA_M_S]))

    def compass(self, time_s: float, heading_rad: float) -> None:
        """A compass heading: the yaw gyro's bias reference (`companion.gyro_bias`)."""
        self.bias_reference.compass(time_s, heading_rad)

    def _at(self, time_s: float) -> tuple[float, float, float, float] | None:
        """The newest history entry not after `time_s` (the oldest if all are later)."""
        hist = self._history
        if not hist:
            return None
        best = hist[0]
        for row in hist:
            if row[0] > time_s:
                break
            best = row
        return best

    def _start(self) -> None:
        """Eq. 4 is summed: the attitude at rest, and the filter from there."""
        g0 = self.gravity.g0_m_s2
        self.attitude = Attitude(g0)
        v0 = self._v_gps_body if self._v_gps_body is not None else np.zeros(3)
        self._step_s = self._last_s if self._last_s is not None else 0.0
        self.filter.start(np.zeros(3), GYRO_BIAS_START_SIGMA_RAD_S, v0)
        self.bias_reference.start(self._step_s)

    # ----------------------------------------------------------------- outputs
    def health(self, now_s: float) -> Health:
        if self._last_s is None or now_s - self._last_s > IMU_STALE_S:
            return Health.STALE
        if not self.ready:
            return Health.STARTING
        if now_s - self._saturated_s <= SATURATION_HOLD_S:
            return Health.SATURATED
        limit = self.params.get("KF_NIS_MAX")
        if self._diverging:
            self._diverging = self.nis_mean > 0.5 * limit
        else:
            self._diverging = self.nis_mean > limit
        return Health.DIVERGING if self._diverging else Health.OK

    @property
    def disturbance_m_s2(self) -> tuple[float, float]:
        """D_m along the bow and to starboard (0 before the filter has started)."""
        if not self.ready:
            return 0.0, 0.0
        return self.filter.get(A, 0), self.filter.get(A, 1)

    @property
    def accel_bias_m_s2(self) -> tuple[float, float, float]:
        return self.filter.get(BA, 0), self.filter.get(BA, 1), self.filter.get(BA, 2)

    @property
    def gyro_bias_rad_s(self) -> tuple[float, float, float]:
        return self.filter.get(BW, 0), self.filter.get(BW, 1), self.filter.get(BW, 2)
