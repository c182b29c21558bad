"""The river: current, wind and waves, each seeded, each with its ground truth exposed.

* Current: a steady speed and direction plus slow variation (first-order Gauss–Markov
  processes on both), uniform in space, as a river reach is.
* Wind: a mean plus gusts from a first-order filtered noise process (as VRX models
  gusts); force ∝ V_rw|V_rw| and a yaw moment from the relative wind's angle of attack
  (Fossen 2011, 8.1: X = q C_X A_F, Y = q C_Y A_L, N = q C_N A_L L).
* Waves: a Pierson–Moskowitz spectrum for the significant height, sampled as a sum of
  components with seeded phases and spread directions (as VRX does); the local slope
  gives surge/sway forces and a yaw moment on a hull small against the wavelength, and
  the roll and pitch that move the camera and the IMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY_M_S2 = 9.80665
RHO_AIR_KG_M3 = 1.225


@dataclass(frozen=True)
class EnvironmentSpec:
    current_speed_m_s: float = 0.0
    current_toward_rad: float = 0.0
    """Direction the current flows toward, clockwise from north."""
    current_speed_sigma_m_s: float = 0.0
    current_direction_sigma_rad: float = 0.0
    current_tau_s: float = 300.0
    wind_speed_m_s: float = 0.0
    wind_from_rad: float = 0.0
    """Direction the wind blows from, clockwise from north (meteorological)."""
    gust_sigma_m_s: float = 0.0
    gust_tau_s: float = 5.0
    wave_height_m: float = 0.0
    """Significant wave height H_s of the Pierson–Moskowitz sea."""
    wave_from_rad: float = 0.0
    wave_components: int = 12
    wave_spread_rad: float = math.radians(30.0)


class GaussMarkov:
    """x' = −x/τ + noise, stationary standard deviation σ; exact discretisation."""

    def __init__(self, sigma: float, tau_s: float, rng: np.random.Generator) -> None:
        self.sigma, self.tau_s, self.rng = sigma, tau_s, rng
        self.value = float(rng.normal(0.0, sigma)) if sigma > 0 else 0.0

    def step(self, dt_s: float) -> float:
        if self.sigma > 0:
            phi = math.exp(-dt_s / self.tau_s)
            self.value = phi * self.value + float(
                self.rng.normal(0.0, self.sigma * math.sqrt(1 - phi * phi)))
        return self.value


class Waves:
    """η(x, t) = Σ a_i cos(k_i · x − ω_i t + φ_i) from a Pierson–Moskowitz spectrum."""

    def __init__(self, spec: EnvironmentSpec, rng: np.random.Generator) -> None:
        n = spec.wave_components
        hs = spec.wave_height_m
        if hs <= 0 or n == 0:
            self.amplitude_m = np.zeros(0)
            self.k_en = np.zeros((0, 2))
            self.omega = self.phase = np.zeros(0)
            return
        # S(ω) = A/ω⁵ exp(−B/ω⁴), A = 8.1e-3 g², B = 3.11/H_s² (ITTC form of Pierson–Moskowitz)
        a_pm, b_pm = 8.1e-3 * GRAVITY_M_S2**2, 3.11 / hs**2
        omega_peak = (4 * b_pm / 5) ** 0.25
        omega = np.linspace(0.6 * omega_peak, 2.5 * omega_peak, n)
        d_omega = omega[1] - omega[0]
        spectrum = a_pm / omega**5 * np.exp(-b_pm / omega**4)
        self.amplitude_m = np.sqrt(2 * spectrum * d_omega)
        self.omega = omega
        k = omega**2 / GRAVITY_M_S2  # deep water dispersion
        toward = spec.wave_from_rad + math.pi + rng.uniform(-1, 1, n) * spec.wave_spread_rad
        self.k_en = np.stack([k * np.sin(toward), k * np.cos(toward)], axis=1)
        self.phase = rng.uniform(0, 2 * math.pi, n)

    def elevation_and_slope(self, east_m: np.ndarray, north_m: np.ndarray,
                            time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """η and its gradient (∂η/∂east, ∂η/∂north) at each point."""
        if self.amplitude_m.size == 0:
            z = np.zeros_like(east_m)
            return z, z, z
        arg = (np.outer(east_m, self.k_en[:, 0]) + np.outer(north_m, self.k_en[:, 1])
               - self.omega * time_s + self.phase)
        eta = np.cos(arg) @ self.amplitude_m
        s = -np.sin(arg) * self.amplitude_m
        return eta, s @ self.k_en[:, 0], s @ self.k_en[:, 1]


class Environment:
    def __init__(self, spec: EnvironmentSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self._current_speed = GaussMarkov(spec.current_speed_sigma_m_s, spec.current_tau_s, rng)
        self._current_dir = GaussMarkov(spec.current_direction_sigma_rad, spec.current_tau_s,
                                        rng)
        self._gust = GaussMarkov(spec.gust_sigma_m_s, spec.gust_tau_s, rng)
        self.waves = Waves(spec, rng)
        self.current_en_m_s = (0.0, 0.0)
        self.wind_en_m_s = (0.0, 0.0)
        """Velocity of the air (where it blows toward), east/north."""
        self._update(0.0)

    def step(self, dt_s: float) -> None:
        self._update(dt_s)

    def _update(self, dt_s: float) -> None:
        sp = self.spec
        speed = max(0.0, sp.current_speed_m_s + self._current_speed.step(dt_s))
        toward = sp.current_toward_rad + self._current_dir.step(dt_s)
        self.current_en_m_s = (speed * math.sin(toward), speed * math.cos(toward))
        wind = max(0.0, sp.wind_speed_m_s + self._gust.step(dt_s))
        toward_w = sp.wind_from_rad + math.pi
        self.wind_en_m_s = (wind * math.sin(toward_w), wind * math.cos(toward_w))


def wind_forces(wind_body: tuple[float, float], vel_body: tuple[float, float],
                length_m: float, front_m2: float, side_m2: float) -> tuple[float, float, float]:
    """τ_wind = (X, Y, N) on the hull from the air's and the boat's body-frame velocities."""
    u_rw, v_rw = vel_body[0] - wind_body[0], vel_body[1] - wind_body[1]
    speed2 = u_rw * u_rw + v_rw * v_rw
    if speed2 == 0.0:
        return 0.0, 0.0, 0.0
    gamma = -math.atan2(v_rw, u_rw)  # angle of the relative wind, 0 = from dead ahead
    q = 0.5 * RHO_AIR_KG_M3 * speed2
    c_x, c_y, c_n = 0.6, 0.9, 0.1
    return (-q * c_x * math.cos(gamma) * front_m2,
            q * c_y * math.sin(gamma) * side_m2,
            q * c_n * math.sin(2 * gamma) * side_m2 * length_m)
