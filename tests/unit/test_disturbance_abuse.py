"""The IMU filter's input from a board that misbehaves: a NaN sample, a clock that goes
back, a long gap. Judged against the wave put into the specific force (a hand value): the
GPS holds the hull at rest and there is no thrust, so a_F = 0 and D_m = f − g_b − b_a is
the wave (a 4 s wave is far too quick for the bias random walk to take)."""

from __future__ import annotations

import math

import numpy as np

from companion.boards import GpsFix, ImuSample
from companion.disturbance import DisturbanceEstimator, Health
from params import ParamStore
from params.catalog import all_params

G_M_S2 = 9.80665
WAVE_M_S2, WAVE_PERIOD_S = 0.5, 4.0  # along the bow
DT_S = 0.01


def wave_m_s2(t_s: float) -> float:
    return WAVE_M_S2 * math.sin(2 * math.pi * t_s / WAVE_PERIOD_S)


class Feed:
    """Samples at 100 Hz and 5 Hz fixes at rest, on a clock the test may set back."""

    def __init__(self) -> None:
        self.est = DisturbanceEstimator(ParamStore(all_params()))
        self.t_s = 0.0
        self.wave_s = 0.0
        """The wave's own time: it goes on when the boards' clock goes back."""

    def run(self, seconds: float, wave: bool = True) -> float:
        """RMS error (m/s²) of D_m along the bow against the wave over these seconds."""
        errors = []
        for k in range(round(seconds / DT_S)):
            truth = wave_m_s2(self.wave_s) if wave else 0.0
            self.sample((truth, 0.0, -G_M_S2))
            if k % 20 == 0:
                self.est.gps(GpsFix(self.t_s, 30.0, -96.0, 0.0, 3, 12, 0.8, 0.0, 0.0, 0.5,
                                    self.t_s))
            errors.append(self.est.disturbance_m_s2[0] - truth)
            self.t_s += DT_S
            self.wave_s += DT_S
        return float(np.sqrt(np.mean(np.square(errors))))

    def sample(self, accel: tuple[float, float, float],
               gyro: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.est.imu(ImuSample(self.t_s, accel, gyro), (0.0, 0.0), 0.0)


TRACKED_RMS_M_S2 = 0.2
"""Measured 0.17 once settled (0.12 with Q_ba at 0.005: at 0.03, `KF_ABIAS_PNSE`, the
bias state takes up some of a wave the GPS says did not move her); an estimate held at
any constant is 0.35 or more (A / √2)."""


def started() -> Feed:
    f = Feed()
    f.run(4.0, wave=False)  # KF_GRAV_N = 300 samples at rest, then the filter runs
    f.run(4.0)
    assert f.run(4.0) < TRACKED_RMS_M_S2
    return f


def test_a_nan_sample_is_dropped_and_counted_and_the_estimate_stays() -> None:
    f = started()
    f.sample((math.nan, 0.0, -G_M_S2))
    f.sample((0.0, 0.0, -G_M_S2), gyro=(0.0, math.inf, 0.0))
    assert f.run(4.0) < TRACKED_RMS_M_S2  # before: NaN for good, health still OK
    assert f.est.dropped_samples == 2 and f.est.health(f.t_s) is Health.OK


def test_nan_samples_while_summing_gravity_do_not_poison_the_start() -> None:
    f = Feed()
    for _ in range(5):
        f.sample((math.nan, math.nan, math.nan))
        f.t_s += DT_S
    f.run(4.0, wave=False)
    f.run(4.0)
    assert f.run(4.0) < TRACKED_RMS_M_S2
    assert f.est.dropped_samples == 5


def test_a_clock_that_goes_back_does_not_freeze_the_filter() -> None:
    f = started()
    f.t_s -= 60.0  # the boards' clock went back a minute; the waves did not
    f.run(2.0)
    # before: no step until the clock caught up, the estimate held, health OK
    assert f.run(4.0) < TRACKED_RMS_M_S2
    assert f.est.time_jumps == 1 and f.est.health(f.t_s) is Health.OK


def test_an_hour_without_samples_then_the_filter_carries_on() -> None:
    f = started()
    f.t_s += 3600.0
    f.wave_s += 3600.0
    assert f.est.health(f.t_s) is Health.STALE
    f.run(4.0)  # one step of dt = 1 h: the covariance blows up, and is measured down
    assert f.run(4.0) < TRACKED_RMS_M_S2
    assert f.est.health(f.t_s) is Health.OK
