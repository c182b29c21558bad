"""Local gravity in the body frame: the initial gravity (Eq. 4) turned by the attitude.

The paper (§4.3, §4.3.3) knows gravity at the start and follows the attitude by
integrating the estimated body rates. At rest, the accelerometer reads only gravity
(as specific force: (0, 0, −g) on a level hull, z down), so

    g₀ = (1/N) Σ a(n)                                                     (Eq. 4)

and with φ₀ = atan2(−g₀y, −g₀z), θ₀ = atan2(g₀x, √(g₀y² + g₀z²)) the attitude then.
Roll and pitch since then come from the Euler rates of the filtered body rates
(p, q, r) (Fossen 2011, eq. 2.29), φ̇ = p + tan θ (q sin φ + r cos φ), θ̇ = q cos φ − r sin φ.
Gravity as the accelerometer sees it at (φ, θ) is

    g_b = |g₀| (sin θ, −cos θ sin φ, −cos θ cos φ)

Departure: the integral leaks back to the attitude at rest, δ ← δ + (Θ̇ − δ/τ) Δt
(`ATT_LEAK_S`). A pure integral of a rate that still carries a bias error of
0.01 °/s walks 6° in ten minutes, and every degree leaks 0.17 m/s² of gravity into
the disturbance; the leak bounds that at b τ while the waves' roll and pitch (periods
of 1-3 s, inside τ) pass through it. What stays of a tilt error is steady in the body
frame, and the filter's accelerometer bias takes it up.
"""

from __future__ import annotations

import math

ATT_LEAK_S = 5.0
"""τ of the leak: 2-4 times the waves' periods (1.4 s in the river, 2.5 s in a chop),
so their tilt passes with 5-10° of phase, while a bias error b leaves only b τ."""


class InitialGravity:
    """Eq. 4: the mean of the first N accelerometer samples."""

    def __init__(self, samples: int) -> None:
        self.samples = samples
        self._n = 0
        self._accel = [0.0, 0.0, 0.0]

    @property
    def done(self) -> bool:
        return self._n >= self.samples

    def add(self, accel_m_s2: tuple[float, float, float]) -> None:
        self._n += 1
        for i in range(3):
            self._accel[i] += accel_m_s2[i]

    @property
    def g0_m_s2(self) -> tuple[float, float, float]:
        n = max(1, self._n)
        return self._accel[0] / n, self._accel[1] / n, self._accel[2] / n


class Attitude:
    """Roll and pitch from g₀ and the integrated rates; the gravity they imply."""

    def __init__(self, g0_m_s2: tuple[float, float, float], leak_s: float = ATT_LEAK_S) -> None:
        gx, gy, gz = g0_m_s2
        self.g_m_s2 = math.sqrt(gx * gx + gy * gy + gz * gz)
        self.roll0_rad = math.atan2(-gy, -gz)
        self.pitch0_rad = math.atan2(gx, math.hypot(gy, gz))
        self.leak_s = leak_s
        self.d_roll_rad = 0.0
        self.d_pitch_rad = 0.0

    @property
    def roll_rad(self) -> float:
        return self.roll0_rad + self.d_roll_rad

    @property
    def pitch_rad(self) -> float:
        return self.pitch0_rad + self.d_pitch_rad

    def integrate(self, p: float, q: float, r: float, dt_s: float) -> None:
        """Advance by the body rates (rad/s) over `dt_s` (Fossen 2011, eq. 2.29)."""
        phi, theta = self.roll_rad, self.pitch_rad
        s, c = math.sin(phi), math.cos(phi)
        d_phi = p + math.tan(theta) * (q * s + r * c)
        d_theta = q * c - r * s
        k = dt_s / self.leak_s
        self.d_roll_rad += d_phi * dt_s - k * self.d_roll_rad
        self.d_pitch_rad += d_theta * dt_s - k * self.d_pitch_rad

    def gravity_m_s2(self) -> tuple[float, float, float]:
        """g_b: what the accelerometer reads of gravity at this attitude."""
        phi, theta = self.roll_rad, self.pitch_rad
        g, ct = self.g_m_s2, math.cos(theta)
        return g * math.sin(theta), -g * ct * math.sin(phi), -g * ct * math.cos(phi)
