"""Navigation between fixes, against motions worked out by hand.

Each test drives `Navigation` with the readings a real IMU, compass and late GPS
would give for a motion whose surge is known in closed form, and compares the
propagated surge with that closed form.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import pytest

from companion.boards import CompassReading, GpsFix, ImuSample, SensorFrame
from companion.geo import LocalFrame
from companion.heading_speed import brake_limit
from companion.navigation import GRAVITY_M_S2, Navigation

G = GRAVITY_M_S2
ORIGIN = LocalFrame(52.0, 4.0)
LATENCY_S = 0.15
HEADING_RAD = math.pi / 2  # due east: surge is v_e


class Motion:
    """Straight running due east: surge u(t), its derivative and its integral, and pitch."""

    def __init__(self, surge: Callable[[float], float], accel: Callable[[float], float],
                 east: Callable[[float], float],
                 pitch: Callable[[float], float] = lambda t: 0.0,
                 pitch_rate: Callable[[float], float] = lambda t: 0.0,
                 accel_bias_m_s2: float = 0.0) -> None:
        self.surge, self.accel, self.east = surge, accel, east
        self.pitch, self.pitch_rate = pitch, pitch_rate
        self.accel_bias_m_s2 = accel_bias_m_s2

    def imu(self, t: float) -> ImuSample:
        # Specific force in a frame pitched by θ: f = R^T (a - g), a along the bow.
        th = self.pitch(t)
        a = self.accel(t)
        f = (a * math.cos(th) + G * math.sin(th) + self.accel_bias_m_s2, 0.0,
             a * math.sin(th) - G * math.cos(th))
        return ImuSample(t, f, (0.0, self.pitch_rate(t), 0.0))

    def fix(self, t: float) -> GpsFix:
        t_f = t - LATENCY_S
        lat, lon = ORIGIN.to_lat_lon(0.0, self.east(t_f))
        u = self.surge(t_f)
        return GpsFix(t, lat, lon, 0.0, 3, 12, 0.8, abs(u),
                      HEADING_RAD if u >= 0 else HEADING_RAD + math.pi, 1.0, t_f)


def fly(nav: Navigation, motion: Motion, t0_s: float, t1_s: float,
        gps: bool = True) -> list[tuple[float, float, float]]:
    """100 Hz reads from t0 to t1: (time, propagated surge, its σ) after each."""
    out = []
    for k in range(round(t0_s * 100), round(t1_s * 100)):
        t = k / 100
        frame = SensorFrame(imu=[motion.imu(t)])
        if k % 25 == 0:
            frame.compass.append(CompassReading(t, HEADING_RAD))
        if gps and k % 50 == 0:
            frame.gps.append(motion.fix(t))
        nav.update(frame)
        state = nav.state(t)
        if state is not None:
            out.append((t, state.surge_m_s, state.surge_sigma_m_s))
    return out


def braking() -> Motion:
    """0.6 m/s until t = 5 s, then 0.5 m/s² of braking for 1 s, then 0.1 m/s."""
    def surge(t: float) -> float:
        return 0.6 - 0.5 * min(1.0, max(0.0, t - 5.0))

    def east(t: float) -> float:
        s = min(1.0, max(0.0, t - 5.0))
        return 0.6 * t - 0.25 * s * s - 0.5 * max(0.0, t - 6.0)

    return Motion(surge, lambda t: -0.5 if 5.0 < t <= 6.0 else 0.0, east)


def test_surge_follows_the_brake_between_late_fixes() -> None:
    """Constant velocity from the last fix lags a 0.5 m/s² brake by up to 0.5 × 0.65 s
    (the fix's 0.15 s latency plus its 0.5 s spacing) = 0.33 m/s. What is left is the
    brake's own deceleration, read by gravity as 3° of pitch, leaking through the tilt
    filter's gyro-bias loop (0.1° of it: 0.015 m/s² for a few seconds): within σ."""
    nav = Navigation()
    motion = braking()
    track = fly(nav, motion, 0.0, 8.0)
    errors = [abs(u - motion.surge(t)) for t, u, _ in track if t > 1.0]
    assert max(errors) < 0.02
    # σ covers the error throughout, and is small once the first fixes found the bias.
    assert all(abs(u - motion.surge(t)) < sigma for t, u, sigma in track)
    assert all(sigma < 0.07 for t, _, sigma in track if t > 3.0)


def test_a_swell_pitching_the_boat_at_rest_moves_nothing() -> None:
    """3° of pitch at 1.2 s gives f_x = g sin θ, ±0.51 m/s²; integrated raw, it would
    read as ±0.1 m/s of surge. Levelled by the gyro's pitch, the boat is at rest."""
    w = 2 * math.pi / 1.2
    amplitude = math.radians(3.0)
    motion = Motion(lambda t: 0.0, lambda t: 0.0, lambda t: 0.0,
                    pitch=lambda t: amplitude * math.sin(w * t),
                    pitch_rate=lambda t: amplitude * w * math.cos(w * t))
    nav = Navigation()
    track = fly(nav, motion, 0.0, 40.0)
    assert max(abs(u) for t, u, _ in track if t > 20.0) < 0.02
    assert nav.pitch_rad == pytest.approx(motion.pitch(39.99), abs=math.radians(0.3))


def test_an_accelerometer_bias_is_learned_from_the_fixes() -> None:
    """0.1 m/s² of bias, unlearned, reads 0.065 m/s of surge 0.65 s after a fix."""
    motion = Motion(lambda t: 0.0, lambda t: 0.0, lambda t: 0.0, accel_bias_m_s2=0.1)
    nav = Navigation()
    track = fly(nav, motion, 0.0, 60.0)
    assert max(abs(u) for t, u, _ in track if t > 40.0) < 0.01


def test_without_fixes_the_surge_becomes_too_uncertain_to_brake_by() -> None:
    motion = Motion(lambda t: 0.3, lambda t: 0.0, lambda t: 0.3 * t)
    nav = Navigation()
    with_fixes = fly(nav, motion, 0.0, 20.0)
    _, u, sigma = with_fixes[-1]
    assert u == pytest.approx(0.3, abs=0.01) and brake_limit(u, sigma) == 1.0
    outage = fly(nav, motion, 20.0, 30.0, gps=False)
    sigmas = [s for _, _, s in outage]
    assert all(b >= a for a, b in itertools.pairwise(sigmas))
    assert sigmas[-1] > 0.15  # at 2 σ she is no longer surely ahead at 0.3 m/s
    assert brake_limit(outage[-1][1], sigmas[-1]) == 0.0


def test_a_steady_tilt_is_found_from_gravity() -> None:
    """A boat at rest with a 5° list and 2° trim: telemetry's attitude."""
    nav = Navigation()
    roll, pitch = math.radians(5.0), math.radians(2.0)
    f = (G * math.sin(pitch), -G * math.cos(pitch) * math.sin(roll),
         -G * math.cos(pitch) * math.cos(roll))
    for k in range(3000):
        nav.update(SensorFrame(imu=[ImuSample(k / 100, f, (0.0, 0.0, 0.0))]))
    assert nav.roll_rad == pytest.approx(roll, abs=1e-3)
    assert nav.pitch_rad == pytest.approx(pitch, abs=1e-3)
