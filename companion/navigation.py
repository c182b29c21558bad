"""The boat's estimate of its motion: a signed body-frame state, and how old each input is.

The inner loop needs the state *now*, at its own rate, while GPS arrives at 2 Hz (each
fix describing the boat `fix_time_s`, some 0.15 s before it arrives) and the compass at
4 Hz. `Navigation.state(now)` brings the latest of each to `now`:

* ground velocity: `ImuVelocity` integrates the 100 Hz accelerometer, levelled by
  `Tilt` and turned north-east by the heading, from the last fix's time to now; each
  fix corrects it at the instant it describes (see there). So the inner loop sees the
  deceleration its own brake causes within one IMU sample, not one GPS fix later;
* position: the GPS Kalman filter (`position_filter`) at the last fix, advanced from
  the time the fix describes by the mean of the velocities then and now;
* heading ψ: the last compass heading, advanced by the gyro's yaw rate over
  (now - compass time);
* body-frame velocity (Fossen's ν = [u, v, r]): the ground velocity rotated into the
  bow's frame, u = v_n cos ψ + v_e sin ψ, v = -v_n sin ψ + v_e cos ψ, so surge is
  negative when she moves astern, with u's 1-σ uncertainty; r is the mean gyro z rate
  since the last read.

`ImuVelocity` is a seam: the paper's full IMU Kalman filter (Appendix A) replaces it
in a later issue, behind the same three calls (`imu`, `gps`, `velocity_ne_m_s`).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from companion.boards import BatteryReading, CompassReading, GpsFix, ImuSample, SensorFrame
from companion.geo import LocalFrame, wrap_pi
from companion.position_filter import PositionFilter

GPS_STALE_S = 2.0
COMPASS_STALE_S = 1.0
IMU_STALE_S = 0.2

GRAVITY_M_S2 = 9.80665
TILT_TAU_S = 3.0
"""Where the tilt filter hands over from the gyro (faster) to gravity (slower): longer
than the river's and lake's wave periods (about 1 s), so their roll and pitch come from
the gyro, and short enough that the gyro's bias is found within half a minute."""
GPS_VELOCITY_SIGMA_M_S = 0.06
"""1 σ of a fix's velocity per axis (u-blox class receivers: 0.05 m/s)."""
VELOCITY_WALK_M_S_SQRT_S = 0.03
"""Velocity random walk of the integrated acceleration: the accelerometer's white
noise (0.05 m/s² at 100 Hz gives 0.005), plus the tilt filter's error through g.
Chosen so the surge error stays within 2 σ (measured: all but 0.1 % of the time in
the river with waves)."""
ACCEL_BIAS_SIGMA_M_S2 = 0.1
"""1 σ of the accelerometer bias before the first fix, tilt offset included."""
ACCEL_BIAS_WALK_M_S2_SQRT_S = 0.005
"""How fast that bias may wander (the sensor's own walk is 0.002)."""
IMU_HISTORY_S = 2.0
"""How far back a late fix may reach into the stored accelerometer history."""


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
    surge_sigma_m_s: float = math.inf
    """1 σ of u; inf when unknown (then nothing may rely on its sign)."""

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.surge_m_s, self.sway_m_s)


class Tilt:
    """Roll φ and pitch θ, in two parts: the gyro's (fast) and gravity's (slow).

    A complementary filter with time constant τ and the gyro's bias b estimated. The
    fast part integrates the Euler rates from the body rates (p, q, r) (Fossen 2011,
    eq. 2.29), φ̇ = p + tan θ (q sin φ + r cos φ), θ̇ = q cos φ - r sin φ, less b, and
    leaks away over τ: x_f ← x_f + (ẋ - b) Δt - (Δt / τ) x_f. The slow part follows the
    accelerometer's gravity direction, φ_a = atan2(-f_y, -f_z),
    θ_a = atan2(f_x, √(f_y² + f_z²)), through a first-order lag:
    x_s ← x_s + (Δt / τ)(x_a - x_s). Their sum is the attitude (what telemetry reports).
    An unestimated bias would hold the fast part at b τ (0.25 °/s makes 2.5°), and the
    yaw rate, through r sin φ, turns a roll error into a pitch drift; so b integrates
    what gravity disagrees with, b ← b - k_i (x_a - x_f - x_s) Δt, k_i = 1 / (4 τ²),
    which makes the error loop s² + s / τ + k_i critically damped (Mahony's PI
    correction, per Euler angle).

    The slow part reads every sustained acceleration of the hull as tilt (a_x / g rad:
    a brake of 0.3 m/s² for 2 s tilts it by 0.3°, which is 0.06 m/s² on the velocity;
    a turn's u r reads as roll), so levelling the accelerometer and the Euler rates' r
    sin φ use only the fast part, the waves' roll and pitch. (With the whole φ, a turn
    at 0.3 rad/s drifted the pitch by a few tenths of a degree and tripled the surge
    error.) The true slow tilt's share of gravity, nearly constant, is one more
    accelerometer bias for `ImuVelocity` to estimate from the fixes.
    """

    def __init__(self) -> None:
        self.fast_rad = [0.0, 0.0]
        self.slow_rad = [0.0, 0.0]
        self.rate_bias_rad_s = [0.0, 0.0]
        """b: the gyro's bias on φ̇ and θ̇."""
        self._last_s: float | None = None

    @property
    def roll_rad(self) -> float:
        return self.fast_rad[0] + self.slow_rad[0]

    @property
    def pitch_rad(self) -> float:
        return self.fast_rad[1] + self.slow_rad[1]

    def update(self, sample: ImuSample) -> None:
        fx, fy, fz = sample.accel_m_s2
        gravity = [math.atan2(-fy, -fz), math.atan2(fx, math.hypot(fy, fz))]
        if self._last_s is None:
            self.slow_rad = gravity
        else:
            dt = max(0.0, sample.time_s - self._last_s)
            p, q, r = sample.gyro_rad_s
            phi, theta = self.fast_rad  # see below for why not the slow part
            rates = (p + math.tan(theta) * (q * math.sin(phi) + r * math.cos(phi)),
                     q * math.cos(phi) - r * math.sin(phi))
            k = min(1.0, dt / TILT_TAU_S)
            k_i = 1.0 / (4.0 * TILT_TAU_S**2)
            for i in range(2):
                error = gravity[i] - self.fast_rad[i] - self.slow_rad[i]
                self.rate_bias_rad_s[i] -= k_i * error * dt
                self.fast_rad[i] += (rates[i] - self.rate_bias_rad_s[i]) * dt \
                    - k * self.fast_rad[i]
                self.slow_rad[i] += k * (gravity[i] - self.slow_rad[i])
        self._last_s = sample.time_s

    def level_accel_m_s2(self, accel_m_s2: tuple[float, float, float]) -> tuple[float, float]:
        """The specific force along the bow and to starboard, levelled by the fast tilt:
        the horizontal rows of R(φ, θ) f = R_y(θ) R_x(φ) f (Fossen 2011, eq. 2.18 with
        ψ = 0). On a level frame gravity is vertical, so these rows are the horizontal
        acceleration, plus the slow tilt's g sin θ_s and the sensor's bias."""
        fx, fy, fz = accel_m_s2
        phi, theta = self.fast_rad
        sp, cp = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        return ct * fx + st * sp * fy + st * cp * fz, cp * fy - sp * fz


class ImuVelocity:
    """Ground velocity between fixes from the accelerometer, corrected by each fix at the
    instant it describes.

    State x = [v_n, v_e, b_x, b_y] at t_x, the time of the last fix: the ground velocity
    and the accelerometer bias in the bow's level frame. With R(ψ) the rotation from the
    bow's frame to north-east and a_k the levelled acceleration of IMU sample k,

        v(t) = v(t_x) + Σ_k R(ψ_k) a_k Δt_k - (Σ_k R(ψ_k) Δt_k) b        (1)

    over the samples in (t_x, t], Δt_k their measured spacing. Running sums of
    R(ψ_k) a_k Δt_k and R(ψ_k) Δt_k, kept per sample for `IMU_HISTORY_S`, make (1) two
    subtractions for any interval. A fix that describes t_f > t_x is one Kalman step
    (filterpy): predict from t_x to t_f with F = [[I, -Σ R Δt], [0, I]] and the control
    input Σ R a Δt, then update with the fix's velocity. The samples after t_f carry
    the estimate on to now through (1), so the fix's latency costs nothing.
    """

    def __init__(self) -> None:
        self.kf = KalmanFilter(dim_x=4, dim_z=2, dim_u=2)
        self.kf.H = np.hstack([np.eye(2), np.zeros((2, 2))])
        self.kf.B = np.vstack([np.eye(2), np.zeros((2, 2))])
        self.kf.R = np.eye(2) * GPS_VELOCITY_SIGMA_M_S**2
        self._t_x: float | None = None
        # (t, Σ R a Δt north, east, Σ cos ψ Δt, Σ sin ψ Δt) after each sample
        self._sums: deque[tuple[float, float, float, float, float]] = deque()
        self._x = [0.0] * 4
        self._p = [[0.0] * 4 for _ in range(4)]
        self._sums_x: tuple[float, float, float, float] | None = None
        """The sums at t_x, once samples past t_x have fixed them."""

    @property
    def ready(self) -> bool:
        return self._t_x is not None

    def imu(self, time_s: float, accel_m_s2: tuple[float, float], heading_rad: float) -> None:
        """One sample: levelled acceleration along the bow and to starboard, at heading ψ."""
        sums = self._sums
        if sums and time_s <= sums[-1][0]:
            return  # not newer than the last sample
        if not sums:
            sums.append((time_s, 0.0, 0.0, 0.0, 0.0))
            return
        t0, fn, fe, cs, sn = sums[-1]
        dt = time_s - t0
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        ax, ay = accel_m_s2
        sums.append((time_s, fn + (c * ax - s * ay) * dt, fe + (s * ax + c * ay) * dt,
                     cs + c * dt, sn + s * dt))
        if self._t_x is not None and time_s - self._t_x > IMU_HISTORY_S:
            self._predict_to(time_s - IMU_HISTORY_S / 2)  # no fix for long: fold the past in
        horizon = self._t_x if self._t_x is not None else time_s - IMU_HISTORY_S
        while len(sums) > 2 and sums[1][0] <= horizon:
            sums.popleft()

    def gps(self, fix: GpsFix) -> None:
        """Correct the velocity at the instant the fix describes."""
        if fix.fix_type < 2:
            return
        t_f = fix.time_s if fix.fix_time_s is None else fix.fix_time_s
        z = np.array([fix.speed_m_s * math.cos(fix.course_rad),
                      fix.speed_m_s * math.sin(fix.course_rad)])
        if self._t_x is None:
            self.kf.x = np.array([z[0], z[1], 0.0, 0.0])
            self.kf.P = np.diag([GPS_VELOCITY_SIGMA_M_S**2] * 2 + [ACCEL_BIAS_SIGMA_M_S2**2] * 2)
            self._t_x = t_f
            self._cache()
            return
        if t_f <= self._t_x:
            return  # older than what the estimate already stands on
        self._predict_to(t_f)
        self.kf.update(z)
        self._cache()

    def _predict_to(self, time_s: float) -> None:
        assert self._t_x is not None
        fn, fe, cs, sn = self._delta(self._t_x, time_s)
        dt = time_s - self._t_x
        kf = self.kf
        kf.F = np.array([[1.0, 0.0, -cs, sn], [0.0, 1.0, -sn, -cs],
                         [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
        kf.Q = np.diag([VELOCITY_WALK_M_S_SQRT_S**2 * dt] * 2
                       + [ACCEL_BIAS_WALK_M_S2_SQRT_S**2 * dt] * 2)
        kf.predict(u=np.array([fn, fe]))
        self._t_x = time_s
        self._cache()

    def _cache(self) -> None:
        """Plain floats of x and P, for the fast per-tick queries."""
        self._x = [float(v) for v in self.kf.x.ravel()]
        self._p = self.kf.P.tolist()
        self._sums_x = None

    def _sums_at(self, time_s: float) -> tuple[float, float, float, float]:
        """The running sums at `time_s`, linear between the samples around it; held
        beyond the newest (nothing measured there yet) and before the oldest."""
        sums = self._sums
        if not sums:
            return 0.0, 0.0, 0.0, 0.0
        if time_s >= sums[-1][0]:
            return sums[-1][1:]
        i = bisect.bisect_right(sums, time_s, key=lambda row: row[0])
        if i == 0:
            return sums[0][1:]
        a, b = sums[i - 1], sums[i]
        w = (time_s - a[0]) / (b[0] - a[0])
        return tuple(a[j] + w * (b[j] - a[j]) for j in range(1, 5))  # type: ignore[return-value]

    def _delta(self, t0_s: float, t1_s: float) -> tuple[float, float, float, float]:
        if t0_s == self._t_x:
            if self._sums_x is None and self._sums and self._sums[-1][0] >= t0_s:
                self._sums_x = self._sums_at(t0_s)  # later samples no longer change it
            s0 = self._sums_x if self._sums_x is not None else self._sums_at(t0_s)
        else:
            s0 = self._sums_at(t0_s)
        s1 = self._sums_at(t1_s)
        return s1[0] - s0[0], s1[1] - s0[1], s1[2] - s0[2], s1[3] - s0[3]

    @property
    def time_s(self) -> float:
        """Where the estimate stands: the newest sample (or the last fix, if later)."""
        newest = self._sums[-1][0] if self._sums else -math.inf
        return max(newest, self._t_x if self._t_x is not None else -math.inf)

    def velocity_ne_m_s(self, at_s: float | None = None) -> tuple[float, float]:
        """v(t) by eq. (1), at `at_s` or the newest sample (before t_x, (1) runs backwards
        over the history kept)."""
        if self._t_x is None:
            return 0.0, 0.0
        fn, fe, cs, sn = self._delta(self._t_x, self.time_s if at_s is None else at_s)
        vn, ve, bx, by = self._x
        return vn + fn - (cs * bx - sn * by), ve + fe - (sn * bx + cs * by)

    def sigma_along_m_s(self, heading_rad: float, now_s: float) -> float:
        """1 σ of the velocity along ψ at `now_s`: d^T P_vv(now) d, d = (cos ψ, sin ψ).

        P_vv(now) is the velocity block of F P F^T + Q, F = [[I, -B], [0, I]] with
        B = Σ R Δt since t_x: d^T P_vv d - 2 d^T P_vb g + g^T P_bb g + q Δt, g = B^T d.
        """
        if self._t_x is None:
            return math.inf
        _, _, cs, sn = self._delta(self._t_x, self.time_s)
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        g0, g1 = cs * c + sn * s, -sn * c + cs * s
        p = self._p
        dpd = c * c * p[0][0] + 2 * c * s * p[0][1] + s * s * p[1][1]
        dpg = (c * (p[0][2] * g0 + p[0][3] * g1) + s * (p[1][2] * g0 + p[1][3] * g1))
        gpg = g0 * g0 * p[2][2] + 2 * g0 * g1 * p[2][3] + g1 * g1 * p[3][3]
        var = dpd - 2 * dpg + gpg + VELOCITY_WALK_M_S_SQRT_S**2 * max(0.0, now_s - self._t_x)
        return math.sqrt(max(0.0, var))


class Navigation:
    """Holds the latest readings of each sensor and propagates them to the time asked."""

    def __init__(self) -> None:
        self.gps: GpsFix | None = None
        self.compass: CompassReading | None = None
        self.imu: ImuSample | None = None
        self.battery: BatteryReading | None = None
        self.yaw_rate_rad_s = 0.0
        self.filter = PositionFilter()
        self.tilt = Tilt()
        self.velocity = ImuVelocity()
        self._yaw_since_compass_rad = 0.0
        self._position_fix_s: float | None = None
        """The instant the filter's last position describes."""

    def update(self, frame: SensorFrame) -> None:
        """Take in everything the boards delivered since the last read.

        Compass and IMU readings are taken in time order (each sample is turned north-east
        by the heading at its own time); fixes last, as they reach back into the samples.
        """
        if frame.battery:
            self.battery = frame.battery[-1]
        if len(frame.compass) + len(frame.imu) == 1:
            attitude: list[CompassReading | ImuSample] = [*frame.compass, *frame.imu]
        else:
            attitude = sorted([*frame.compass, *frame.imu], key=lambda m: m.time_s)
        for reading in attitude:
            if isinstance(reading, CompassReading):
                self.compass = reading
                self._yaw_since_compass_rad = 0.0
            else:
                self._take_imu(reading)
        if frame.imu:
            self.yaw_rate_rad_s = sum(s.gyro_rad_s[2] for s in frame.imu) / len(frame.imu)
        for fix in frame.gps:
            self.filter.update(fix)
            self.velocity.gps(fix)
            if fix.fix_type >= 2:
                self._position_fix_s = fix.time_s if fix.fix_time_s is None else fix.fix_time_s
        if frame.gps:
            self.gps = frame.gps[-1]

    def _take_imu(self, sample: ImuSample) -> None:
        previous, self.imu = self.imu, sample
        self.tilt.update(sample)
        if self.compass is None:
            return  # no heading yet to turn the acceleration north-east by
        since_s = max(self.compass.time_s, previous.time_s if previous else sample.time_s)
        self._yaw_since_compass_rad += sample.gyro_rad_s[2] * max(0.0, sample.time_s - since_s)
        self.velocity.imu(sample.time_s, self.tilt.level_accel_m_s2(sample.accel_m_s2),
                          self.compass.heading_rad + self._yaw_since_compass_rad)

    @property
    def roll_rad(self) -> float:
        return self.tilt.roll_rad

    @property
    def pitch_rad(self) -> float:
        return self.tilt.pitch_rad

    # ------------------------------------------------------------ the state now
    def ages(self, now_s: float) -> SensorAges:
        def age(reading: GpsFix | CompassReading | ImuSample | None) -> float:
            return math.inf if reading is None else now_s - reading.time_s
        return SensorAges(age(self.gps), age(self.compass), age(self.imu))

    def state(self, now_s: float) -> BodyState | None:
        """The body-frame state propagated to `now_s`; None before a position and a heading.

        During an outage the last fix is carried on by the IMU's velocity, however old
        (`ages` says how old): the inner loop may still brake by it. Steering to a place
        needs `has_position(now_s)`, which a stale fix fails."""
        if not self._has_fix() or self.compass is None or self.filter.frame is None:
            return None
        psi = self.heading_at(now_s)
        n, e = self.filter.north_east_m()
        vn, ve = self.velocity.velocity_ne_m_s()
        fix_s = self.filter.time_s if self._position_fix_s is None else self._position_fix_s
        vn0, ve0 = self.velocity.velocity_ne_m_s(fix_s)
        dt_gps = max(0.0, now_s - fix_s)
        # from the instant the fix describes, at the mean of the velocities then and now
        n, e = n + 0.5 * (vn0 + vn) * dt_gps, e + 0.5 * (ve0 + ve) * dt_gps
        c, s = math.cos(psi), math.sin(psi)
        return BodyState(now_s, n, e, psi, vn * c + ve * s, -vn * s + ve * c,
                         self.yaw_rate_rad_s, self.ages(now_s),
                         self.velocity.sigma_along_m_s(psi, now_s))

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

    def has_position(self, now_s: float) -> bool:
        """A position to steer by at `now_s`: the receiver's last word was a fix (2D or
        better) and it arrived within `GPS_STALE_S`. A receiver gone silent leaves its last
        fix behind; after `GPS_STALE_S` that is history, not a position."""
        return self._has_fix() and now_s - self.gps.time_s <= GPS_STALE_S  # type: ignore[union-attr]

    def _has_fix(self) -> bool:
        """The receiver's last word was a fix, and the filter has one."""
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
        # A fix that says "no position" (an outage) is news, but not a position to steer by.
        return {"gps": self.has_position(now_s),
                "compass": a.compass_s <= COMPASS_STALE_S,
                "imu": a.imu_s <= IMU_STALE_S}
