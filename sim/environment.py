"""The river: current, wind and waves, each seeded, each with its ground truth exposed.

* Current: a steady speed and direction plus slow variation (first-order Gauss–Markov
  processes on both), uniform in space, as a river reach is.
* Wind: a mean plus gusts from a first-order filtered noise process (as VRX models
  gusts); force ∝ V_rw|V_rw| and a yaw moment from the relative wind's angle of attack
  (Fossen 2011, 8.1: X = q C_X A_F, Y = q C_Y A_L, N = q C_N A_L L).
* Waves: a Pierson–Moskowitz sea (or the two-parameter ITTC spectrum when a peak period
  is given), sampled as many components at seeded, irregularly spaced frequencies with
  seeded phases and spread directions, so the sea never repeats within an experiment.
  The Froude–Krylov pressure of each component is integrated over a box hull (length,
  beam, draft), which gives sinc-type factors: waves shorter than the hull cancel along
  it, and long waves push it down the slope with m g ∇η (Faltinsen 1990, Sea Loads,
  3.1; Fossen 2011, 8.2). The waterplane-averaged slope gives roll and pitch, quasi-
  static, and their rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY_M_S2 = 9.80665
RHO_AIR_KG_M3 = 1.225
RHO_WATER_KG_M3 = 1000.0  # fresh: lakes and rivers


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
    wave_peak_period_s: float = 0.0
    """Modal period T_p of the spectrum; 0 for a fully developed sea (T_p from H_s)."""
    wave_from_rad: float = 0.0
    wave_components: int = 128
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


SHORTEST_WAVE_M = 0.25
"""Shorter waves are left out: over a hull a few times longer they cancel (the sinc)."""


@dataclass(frozen=True)
class HullWaveLoads:
    """Wave loads and attitude of each hull (arrays over hulls), body frame."""

    force_x_n: np.ndarray
    force_y_n: np.ndarray
    moment_n_nm: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    roll_rate_rad_s: np.ndarray
    """Euler-angle rates φ̇, θ̇ (not body rates)."""
    pitch_rate_rad_s: np.ndarray


def _sinc_and_slope(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """s(u) = sin(u)/u and s'(u) = (cos u − s(u))/u, with their limits 1 and −u/3 at 0."""
    tiny = np.abs(u) < 1e-4
    if not tiny.any():
        s = np.sin(u) / u
        return s, (np.cos(u) - s) / u
    safe = np.where(tiny, 1.0, u)
    s = np.sin(safe) / safe
    ds = (np.cos(safe) - s) / safe
    return np.where(tiny, 1.0, s), np.where(tiny, -u / 3, ds)


def wave_spectrum(omega_rad_s: np.ndarray, hs_m: float, omega_peak_rad_s: float) -> np.ndarray:
    """S(ω) = 5/16 H_s² ω_p⁴ ω⁻⁵ exp(−5/4 (ω_p/ω)⁴), m² s (ITTC two-parameter form).

    With ω_p⁴ = 0.8 · 3.11/H_s² it is Pierson–Moskowitz, A = 8.1e-3 g², B = 3.11/H_s²;
    its area is m₀ = H_s²/16 whatever ω_p.
    """
    return (5 / 16 * hs_m**2 * omega_peak_rad_s**4 / omega_rad_s**5
            * np.exp(-1.25 * (omega_peak_rad_s / omega_rad_s) ** 4))


class Waves:
    """η(x, t) = Σ a_i cos(k_i · x − ω_i t + φ_i), a_i = √(2 S(ω_i) Δω_i), deep water."""

    def __init__(self, spec: EnvironmentSpec, rng: np.random.Generator) -> None:
        n = spec.wave_components
        hs = spec.wave_height_m
        self._decay_key, self._decay = b"", np.zeros(0)
        if hs <= 0 or n == 0:
            self.amplitude_m = np.zeros(0)
            self.k_en = np.zeros((0, 2))
            self.k = self.omega = self.phase = np.zeros(0)
            return
        if spec.wave_peak_period_s > 0:
            omega_peak = 2 * math.pi / spec.wave_peak_period_s
        else:
            omega_peak = (0.8 * 3.11 / hs**2) ** 0.25  # Pierson–Moskowitz: dS/dω = 0
        omega_max = max(3.0 * omega_peak, math.sqrt(2 * math.pi * GRAVITY_M_S2 / SHORTEST_WAVE_M))
        # One component at a random frequency inside each of n log-spaced bands: no
        # common period, so the sea does not repeat (evenly spaced ones repeat every 2π/Δω).
        edges = np.geomspace(0.5 * omega_peak, omega_max, n + 1)
        omega = edges[:-1] + rng.uniform(0, 1, n) * np.diff(edges)
        self.amplitude_m = np.sqrt(2 * wave_spectrum(omega, hs, omega_peak) * np.diff(edges))
        self.omega = omega
        self.k = omega**2 / GRAVITY_M_S2  # deep-water dispersion
        toward = spec.wave_from_rad + math.pi + rng.uniform(-1, 1, n) * spec.wave_spread_rad
        self.k_en = np.stack([self.k * np.sin(toward), self.k * np.cos(toward)], axis=1)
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

    def hull_loads(self, east_m: np.ndarray, north_m: np.ndarray, vel_en_m_s: np.ndarray,
                   angle_rad: np.ndarray, yaw_rate_rad_s: np.ndarray, length_m: np.ndarray,
                   beam_m: np.ndarray, draft_m: np.ndarray, displaced_kg: np.ndarray,
                   time_s: float) -> HullWaveLoads:
        """Froude–Krylov loads on box hulls, one row per hull.

        `angle_rad` is pymunk's (counter-clockwise from east), `vel_en_m_s` is (hulls, 2).
        Per component, with κ = (κ_x, κ_y) its wavenumber in the body frame, u_x = κ_x L/2,
        u_y = κ_y B/2, θ₀ its phase at the hull centre and D = (1 − e^(−kT))/(kT) the
        pressure's decay over the draft, integrating p = ρ g a e^(kz) cos θ over the hull:
            X, Y = m g a D (κ_x, κ_y) s(u_x) s(u_y) sin θ₀                    s(u) = sin u/u
            N = m g a D ½ (κ_x B s(u_x) s'(u_y) − κ_y L s'(u_x) s(u_y)) cos θ₀
        For kL → 0 these are −m g ∇η and m g a κ_x κ_y (L² − B²)/12 cos θ₀. The waterplane's
        least-squares slope, ∫x η dA / ∫x² dA, is Σ a (6/L) s'(u_x) s(u_y) sin θ₀ (and so on
        in y), which for kL → 0 is ∇η.
        """
        n = len(east_m)
        if self.amplitude_m.size == 0:
            z = np.zeros(n)
            return HullWaveLoads(z, z, z, z, z, z, z)
        c, s = np.cos(angle_rad)[:, None], np.sin(angle_rad)[:, None]
        ke, kn = self.k_en[:, 0], self.k_en[:, 1]
        kx, ky = ke * c + kn * s, ke * s - kn * c  # Hull.to_body, per component
        length, beam = length_m[:, None], beam_m[:, None]
        ux, uy = kx * length / 2, ky * beam / 2
        (sx, dsx), (sy, dsy) = _sinc_and_slope(ux), _sinc_and_slope(uy)
        key = draft_m.tobytes()
        if key != self._decay_key:  # the same hulls step after step
            kt = self.k * draft_m[:, None]
            self._decay, self._decay_key = -np.expm1(-kt) / kt, key
        decay = self._decay
        theta0 = (np.outer(east_m, ke) + np.outer(north_m, kn) - self.omega * time_s
                  + self.phase)
        sin0, cos0 = np.sin(theta0), np.cos(theta0)
        a = self.amplitude_m
        mg = (displaced_kg * GRAVITY_M_S2)[:, None]
        common = mg * a * decay * sx * sy * sin0
        force_x = (common * kx).sum(axis=1)
        force_y = (common * ky).sum(axis=1)
        moment = (mg * a * decay * 0.5 * (kx * beam * sx * dsy - ky * length * dsx * sy)
                  * cos0).sum(axis=1)
        gain_x, gain_y = a * 6 / length * dsx * sy, a * 6 / beam * sx * dsy
        slope_x, slope_y = (gain_x * sin0).sum(axis=1), (gain_y * sin0).sum(axis=1)
        # d/dt at the moving hull: each phase runs at k · v − ω (the encounter frequency),
        # and the body axes turn under the slope at −r (exact for waves long against the hull).
        rate = vel_en_m_s[:, :1] * ke + vel_en_m_s[:, 1:] * kn - self.omega
        r = yaw_rate_rad_s
        dslope_x = (gain_x * cos0 * rate).sum(axis=1) + r * slope_y
        dslope_y = (gain_y * cos0 * rate).sum(axis=1) - r * slope_x
        # Bow up when the water rises ahead; starboard down when it falls to starboard.
        return HullWaveLoads(force_x, force_y, moment, -np.arctan(slope_y), np.arctan(slope_x),
                             -dslope_y / (1 + slope_y**2), dslope_x / (1 + slope_x**2))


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
        self._steady = (self._current_speed.sigma <= 0 and self._current_dir.sigma <= 0
                        and self._gust.sigma <= 0)
        """No process varies (a lake's drift): current and wind stand as set at the start."""
        self._update(0.0)

    def step(self, dt_s: float) -> None:
        if not self._steady:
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
