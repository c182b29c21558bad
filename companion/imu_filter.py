"""The IMU model of the paper's §4.3.1 and Appendix A, as a filterpy Kalman filter.

Per body axis m ∈ {x, y, z} (x ahead, y starboard, z down) the state is

    x_m = [v_m, a_m, b_am, ω_m, b_ωm]ᵀ                                    (Eq. 1)

velocity over ground, the disturbance acceleration, the accelerometer's bias, the body
rate and the gyro's bias; x = [x_xᵀ x_yᵀ x_zᵀ]ᵀ has 15 states. Every block is the
paper's, per axis, so Φ, G, H are block diagonal and Q, R diagonal:

    x(k+1) = Φ x(k) + G u(k) + n(k)                                       (Eq. 8)
    y(k)   = H x(k) + v(k)                                                (Eq. 9)
    Φ_m = I₅ + T_s e₁e₂ᵀ     (v integrates a)                             (Eq. 10)
    G_m = [T_s 0 0 0 0]ᵀ     H_m = [[0 1 1 0 0], [0 0 0 1 1]]

Where this departs from the paper, and why:

* Φ is kept. Eq. 2 in the body of the paper drops it (x(k+1) = x(k) + G u + n), which
  would never integrate the acceleration into the velocity; Appendix A's Eq. 8 has it.
* G_m has five rows. The paper prints G_m = [T_s 0 0 0]ᵀ, four rows against Φ_m's five
  states; the one T_s belongs to the velocity (the input is an acceleration), so the
  missing zero goes to the rates' rows.
* What `a_m` and `u` mean. The paper's u = g + a_F (local gravity and the acceleration
  the drive gives). The accelerometer measures specific force, which holds both, so
  the measurement is taken less u before the filter sees it, y_a = f − g − a_F, and
  H_m's first row [0 1 1 0 0] then says y_a = a_m + b_am: a_m is what neither gravity
  nor the thrusters explain, the disturbance D_m that Alg. 2 acts on. The velocity
  integrates all the hull's acceleration, so the input through G is the thrusters'
  share, ν̇_F (from `companion.hull_model`), and a_m adds the rest. Gravity never
  enters the velocity (the paper's G u would integrate g into it).
* Two measurements the paper does not list, because without them the biases cannot
  be told apart from what they bias: the accelerometer sees only a + b_a and the gyro
  only ω + b_ω (H_m's rows). The GPS's velocity over ground, turned into the body frame,
  measures v_x and v_y (with v_z = 0 for a floating hull), which pins a_m to what
  the velocity does and leaves b_am the rest; `velocity` applies it at the instant the
  fix describes. The gyro biases start from the data sheet's zero (`start`; the mean
  rate over Eq. 4's window at rest was tried, as the rate sensors' counterpart of the
  initial gravity, and is worse: in the river the hull yaws with the wind and rolls
  with the waves at rest, 0.007-0.06 rad/s, where the biases are 0.001). Within this
  filter the yaw gyro's bias is not observed. Roll and pitch rates
  are not random walks but return to zero, ω(k+1) = e^(−T_s/τ_ω) ω(k)
  (a floating hull rights itself, `RATE_RESTORE_S`), so what the gyro holds for
  longer than that is bias. That alone makes them observable only slowly (against rates of
  σ 0.3 rad/s, `KF_TILT_RATE`, the bias's time constant is some 10³ s; measured 2-3
  mrad/s off after two minutes), so the gyro biases come from a second reference,
  the compass and the rest attitude (`companion.gyro_bias`), which sets b_ωm here
  (`set_gyro_bias`).

Noises are per second of the random walks (Q = q² T_s) and per sample (R); all come from
parameters (`companion.disturbance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

AXES = 3
STATES = 5  # per axis: v, a, b_a, ω, b_ω
V, A, BA, W, BW = range(STATES)


@dataclass(frozen=True)
class ImuNoise:
    """Standard deviations of the model's noises."""

    accel_m_s2: float
    """R_am: the accelerometer's white noise, per sample."""
    gyro_rad_s: float
    """R_ωm: the gyro's white noise, per sample."""
    velocity_walk_m_s: float
    """Q_vm: unmodelled change of the velocity in one second."""
    disturbance_walk_m_s2: float
    """Q_am: how far the disturbance may move in one second."""
    accel_bias_walk_m_s2: float
    """Q_bam: the accelerometer bias's random walk in one second."""
    rate_walk_rad_s: float
    """Q_ωz: how far the yaw rate may move in one second."""
    tilt_rate_rad_s: float
    """σ of the roll and pitch rates, which return to zero (Q_ωx,y follows from it)."""
    gyro_bias_walk_rad_s: float
    """Q_bωm: the gyro bias's random walk in one second."""


def _block_diag(block: np.ndarray, n: int = AXES) -> np.ndarray:
    rows, cols = block.shape
    out = np.zeros((rows * n, cols * n))
    for i in range(n):
        out[i * rows:(i + 1) * rows, i * cols:(i + 1) * cols] = block
    return out


RATE_RESTORE_S = 1.0
"""τ_ω: how fast a floating hull's roll and pitch rates return to zero (a wave period)."""


def phi_m(ts_s: float, restoring: bool = False) -> np.ndarray:
    """Φ_m, Eq. 10; for roll and pitch (`restoring`), ω decays as e^(−T_s/τ_ω)."""
    phi = np.eye(STATES)
    phi[V, A] = ts_s
    if restoring:
        phi[W, W] = math.exp(-ts_s / RATE_RESTORE_S)
    return phi


def g_m(ts_s: float) -> np.ndarray:
    """G_m with the fifth row the paper leaves out (see the module's notes)."""
    g = np.zeros((STATES, 1))
    g[V, 0] = ts_s
    return g


H_M = np.array([[0.0, 1.0, 1.0, 0.0, 0.0],   # accelerometer: a_m + b_am
                [0.0, 0.0, 0.0, 1.0, 1.0]])  # gyro: ω_m + b_ωm
H_VELOCITY = _block_diag(np.array([[1.0, 0.0, 0.0, 0.0, 0.0]]))  # GPS velocity: v_m


class ImuKalman:
    """The 15-state filter; `dt` is the caller's (the samples' measured spacing)."""

    def __init__(self, noise: ImuNoise) -> None:
        self.noise = noise
        kf = self.kf = KalmanFilter(dim_x=AXES * STATES, dim_z=AXES * 2, dim_u=AXES)
        kf.H = _block_diag(H_M)
        kf.R = np.diag([noise.accel_m_s2**2, noise.gyro_rad_s**2] * AXES)
        kf.x = np.zeros(AXES * STATES)
        self._x: list[float] = kf.x.tolist()
        kf.P = np.diag([1.0, 1.0, 0.05**2, 0.1**2, 0.01**2] * AXES)
        self._ts_s: float | None = None
        self._r_by_samples: dict[int, np.ndarray] = {}

    def _set_period(self, ts_s: float) -> None:
        """Φ, G and Q for a sample period T_s (rebuilt only when it changes)."""
        if ts_s == self._ts_s:
            return
        self._ts_s = ts_s
        n = self.noise
        kf = self.kf
        kf.F = np.zeros((AXES * STATES, AXES * STATES))
        for m in range(AXES):
            kf.F[m * STATES:(m + 1) * STATES, m * STATES:(m + 1) * STATES] = phi_m(ts_s, m < 2)
        kf.B = _block_diag(g_m(ts_s))
        # Gauss–Markov roll and pitch rates: q² = 2σ²/τ_ω keeps their variance at σ²
        q_tilt = n.tilt_rate_rad_s * math.sqrt(2.0 / RATE_RESTORE_S)
        q = [[n.velocity_walk_m_s, n.disturbance_walk_m_s2, n.accel_bias_walk_m_s2, rate,
              n.gyro_bias_walk_rad_s] for rate in (q_tilt, q_tilt, n.rate_walk_rad_s)]
        kf.Q = np.diag(np.array(q).ravel() ** 2) * ts_s

    def step(self, ts_s: float, nu_dot_f: np.ndarray, y: np.ndarray, samples: int = 1) -> float:
        """One sample: predict over T_s with the thrusters' ν̇_F (3,) and update with
        y = [y_ax, ω_x, y_ay, ω_y, y_az, ω_z] (accelerations less g and a_F), the mean
        of `samples` readings (R / samples).

        Returns the normalised innovation squared yᵀ S⁻¹ y of this update (6 degrees
        of freedom), for the health monitor.
        """
        self._set_period(ts_s)
        kf = self.kf
        kf.predict(u=nu_dot_f)                    # Eq. 8
        kf.update(y, R=self._r(samples))          # Eq. 9
        self._x = kf.x.tolist()
        return float(kf.y @ kf.SI @ kf.y)

    def predict(self, ts_s: float, nu_dot_f: np.ndarray) -> None:
        """Only Eq. 8 (a sample not to be trusted)."""
        self._set_period(ts_s)
        self.kf.predict(u=nu_dot_f)
        self._x = self.kf.x.tolist()

    def _r(self, samples: int) -> np.ndarray:
        r = self._r_by_samples.get(samples)
        if r is None:
            n = self.noise
            r = self._r_by_samples[samples] = np.diag(
                [n.accel_m_s2**2, n.gyro_rad_s**2] * AXES) / samples
        return r

    def velocity(self, v_body_m_s: np.ndarray, sigma_m_s: np.ndarray) -> None:
        """The velocity over ground in the body frame (3,), with its 1 σ per axis."""
        self.kf.update(v_body_m_s, R=np.diag(sigma_m_s**2), H=H_VELOCITY)
        self._x = self.kf.x.tolist()

    def start(self, gyro_bias_rad_s: np.ndarray, gyro_bias_sigma_rad_s: float,
              velocity_m_s: np.ndarray) -> None:
        """Begin from rest: the roll and pitch gyros' biases measured there (their rates
        average to zero), the velocity known."""
        x = np.zeros(AXES * STATES)
        for m in range(AXES):
            x[m * STATES + V] = velocity_m_s[m]
            if m < 2:  # roll and pitch: at rest ω averages to zero
                x[m * STATES + BW] = gyro_bias_rad_s[m]
                self.kf.P[m * STATES + BW, m * STATES + BW] = gyro_bias_sigma_rad_s**2
        self.kf.x = x
        self._x = x.tolist()

    def set_gyro_bias(self, bias_rad_s: tuple[float, float, float],
                      sigma_rad_s: tuple[float, float, float]) -> None:
        """b_ωm from a second reference (`companion.gyro_bias`), which sees what this
        filter cannot: its value and variance replace the state's, uncorrelated with
        the rest (the reference's information is its own, not this filter's)."""
        kf = self.kf
        for m in range(AXES):
            i = m * STATES + BW
            kf.x[i] = bias_rad_s[m]
            kf.P[i, :] = 0.0
            kf.P[:, i] = 0.0
            kf.P[i, i] = sigma_rad_s[m] ** 2
        self._x = kf.x.tolist()

    def get(self, state: int, axis: int) -> float:
        return self._x[axis * STATES + state]  # plain floats, refreshed after each change

    def sigma(self, state: int, axis: int) -> float:
        i = axis * STATES + state
        return float(np.sqrt(self.kf.P[i, i]))
