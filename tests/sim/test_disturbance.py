"""The disturbance measurement against the simulator's true disturbance, and its health."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.autopilot import StatusText
from companion.boards import SensorFrame
from companion.compensator import (
    FORCE_LAW_MIN_N,
    HEADING_OFFSET_MAX_RAD,
    Compensator,
    CompensatorGains,
    force_law,
)
from companion.disturbance import Health
from companion.geo import wrap_pi
from companion.hull_model import DATA_SHEET
from companion.modes import Mode
from companion.setpoints import HeadingSpeed
from sim.hydrodynamics import HullSpec, acceleration, thruster_forces
from sim.scenarios import SCENARIOS
from tests.sim.test_autopilot_at_sea import AtSea


def _leg(sea: AtSea, north_m: float = 60.0, east_m: float = 20.0) -> None:
    lat, lon = sea.world.frame.to_lat_lon(north_m, east_m)
    assert sea.ap.arm().accepted and sea.ap.go_to(lat, lon).accepted


@pytest.mark.parametrize(("scenario", "rmse_share", "corr_min"),
                         [("river", 0.5, 0.88), ("choppy", 0.45, 0.89)])
def test_disturbance_estimate_tracks_the_true_disturbance_on_a_leg(
        scenario: str, rmse_share: float, corr_min: float) -> None:
    """100 s of a way-point leg, estimate beside truth at every 10 ms step.

    Measured (seed 1), RMSE / σ of the truth / correlation: river x 0.107 / 0.269 / 0.93,
    y 0.104 / 0.320 / 0.95; choppy x 0.103 / 0.445 / 0.98, y 0.137 / 0.377 / 0.94 (m/s²).
    (Before the gyro biases had their reference, `companion.gyro_bias`, and Q_ba was
    raised to 0.03, `companion.disturbance`: river x 0.21 / 0.80, y 0.18 / 0.86; choppy
    x 0.15 / 0.95, y 0.23 / 0.85, which these bounds fail.)
    The bound: the RMSE below `rmse_share` of the truth's own σ (so the estimate explains
    at least 1 − share² of its variance, more than a constant could) and the correlation
    above `corr_min`, each with a margin of about 0.05 on what was measured; and the
    estimate not late: the correlation with the truth is highest at a lag of at most
    20 ms (measured: 0 ms on every axis), against gusts of τ 5 s and waves of 1.4-2.5 s.
    """
    sea = AtSea(SCENARIOS[scenario].environment, seed=1)
    sea.run(4.0)
    _leg(sea)
    sea.run(10.0)  # the filter settles on the new motion
    est, true = [], []
    end = sea.world.time_s + 100.0
    while sea.world.time_s < end:
        sea.world.step()
        sea.ap.step()
        est.append(sea.ap.disturbance.disturbance_m_s2)
        true.append(sea.boat.disturbance_m_s2)
    e, t = np.array(est), np.array(true)
    for axis in range(2):
        rmse = float(np.sqrt(np.mean((e[:, axis] - t[:, axis]) ** 2)))
        corr = float(np.corrcoef(e[:, axis], t[:, axis])[0, 1])
        assert rmse < rmse_share * float(t[:, axis].std()), (axis, rmse)
        assert corr > corr_min, (axis, corr)
        x, y = e[:, axis] - e[:, axis].mean(), t[:, axis] - t[:, axis].mean()
        lagged = [float(np.dot(x[lag:], y[:len(y) - lag])
                        / math.sqrt(np.dot(x[lag:], x[lag:]) * np.dot(y[:len(y) - lag],
                                                                      y[:len(y) - lag])))
                  for lag in range(50)]  # the estimate behind the truth by 0-490 ms
        assert int(np.argmax(lagged)) <= 2, (axis, int(np.argmax(lagged)))


def test_finds_an_accelerometer_bias_that_appears_after_start_within_ten_seconds() -> None:
    """Calm water, a 0.2 / −0.15 m/s² step of the bias after Eq. 4 has summed.

    Measured: 0.067 / 0.033 m/s² off 10 s later; over the next two minutes within 0.105.
    (With Q_ba at 0.005 it was 0.04 / 0.03 and within 0.1: at 0.03, `KF_ABIAS_PNSE`, the
    state also takes up the hull model's error while she gets under way, the price of
    a disturbance estimate with a third less error; see `companion.disturbance`.)"""
    sea = AtSea(SCENARIOS["calm"].environment, seed=2)
    sea.run(4.0)
    assert sea.ap.disturbance.ready
    sea.boat.imu.shift_accel_bias((0.2, -0.15, 0.0))
    _leg(sea, 80.0)
    sea.run(10.0)
    error = np.array(sea.ap.disturbance.accel_bias_m_s2[:2]) - sea.boat.imu.accel_bias_m_s2[:2]
    assert np.all(np.abs(error) < 0.08), error
    for _ in range(12):
        sea.run(10.0)
        error = (np.array(sea.ap.disturbance.accel_bias_m_s2[:2])
                 - sea.boat.imu.accel_bias_m_s2[:2])
        assert np.all(np.abs(error) < 0.12), error


def test_companion_hull_model_describes_the_simulated_hull() -> None:
    """The data sheet the companion carries gives the simulator's ν̇ (a transcription
    check: the physics is the simulator's own)."""
    rng = np.random.default_rng(0)
    spec = HullSpec()
    for _ in range(200):
        u, v, r = rng.uniform(-1.2, 1.2), rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6)
        left, right = rng.uniform(-1, 1, 2)
        want = acceleration(spec, u, v, r, thruster_forces(left, right, spec))
        got = DATA_SHEET.nu_dot(u, v, r, left, right)
        assert got == pytest.approx(want, abs=1e-12)


def test_inner_controller_is_algorithm_2() -> None:
    """θ_d = θ_t − g_x D(starboard), ẋ_d = ṡ − g_y D(ahead), by hand; ±1 rad at most."""
    gains = CompensatorGains(True, g_x=1.0, g_y=0.5, tc_s=0.0)
    out = Compensator().adjust(HeadingSpeed(0.5, 1.0), (0.2, 0.4), 0.0, gains)
    assert out.heading_rad == pytest.approx(0.1)
    assert out.surge_m_s == pytest.approx(0.9)
    out = Compensator().adjust(HeadingSpeed(0.5, 1.0), (0.0, -3.0), 0.0, gains)
    assert out.heading_rad == pytest.approx(1.5)  # offset held at 1 rad


FORCE = CompensatorGains(True, g_x=0.4, g_y=0.0, tc_s=0.0, force_law=True)
M_11 = DATA_SHEET.mass_kg + DATA_SHEET.added_mass_surge_kg  # 16.5 kg
M_22 = DATA_SHEET.mass_kg + DATA_SHEET.added_mass_sway_kg  # 37.5 kg


def _push_d_m_s2(east_n: float, heading_rad: float) -> tuple[float, float]:
    """D in the body frame (fwd, stbd) of a steady force `east_n` (N) setting east on a
    hull whose bow is at `heading_rad`: its part along each axis over that axis's mass."""
    return east_n * math.sin(heading_rad) / M_11, east_n * math.cos(heading_rad) / M_22


def test_force_law_at_rest_turns_the_bow_into_a_push_from_the_side() -> None:
    """At rest, bow north, a 7.5 N push setting east: D = (0, 0.2) m/s², F = −M D = 7.5 N
    to port. Nothing ahead to lean on (T₀ = 0, Y_δ = 0), so α = atan2(−7.5, 20 N floor)
    = −0.359 rad: the bow turns to port, up into the push, and the speed stays the
    outer loop's."""
    alpha = math.atan2(-7.5, FORCE_LAW_MIN_N)
    out = force_law(HeadingSpeed(0.0, 0.0), _push_d_m_s2(7.5, 0.0), 0.0, FORCE)
    assert out.heading_rad == pytest.approx(2 * math.pi + alpha)
    assert out.surge_m_s == 0.0
    # Turned, the same push reads differently in the body frame, D = (7.5 sin α / 16.5,
    # 7.5 cos α / 37.5), but seen from θ_t (north) it is still 7.5 N across and none
    # along: she holds the same turn.
    out = force_law(HeadingSpeed(0.0, 0.0), _push_d_m_s2(7.5, alpha), alpha, FORCE)
    assert out.heading_rad == pytest.approx(2 * math.pi + alpha)
    # Turned the other way by the outer loop (θ_t = 0.5 rad, bow still north), the turn
    # is worked out from θ_t: the push is 7.5 cos 0.5 across and 7.5 sin 0.5 against.
    out = force_law(HeadingSpeed(0.5, 0.0), _push_d_m_s2(7.5, 0.0), 0.0, FORCE)
    f_a, f_s = -7.5 * math.sin(0.5), -7.5 * math.cos(0.5)
    assert out.heading_rad == pytest.approx(0.5 + math.atan2(f_s, max(20.0, f_a)))


def test_force_law_at_rest_leans_in_proportion_to_a_small_push() -> None:
    """0.75 N from the side at rest: α = atan2(−0.75, 20) = −0.0375 rad. (With the first
    0.5 N floor it was −0.98 rad: every small push flung the bow a radian, and the sign
    of a zero-mean swing flipped it from side to side.) A push held at 1 rad."""
    out = force_law(HeadingSpeed(0.0, 0.0), _push_d_m_s2(0.75, 0.0), 0.0, FORCE)
    assert wrap_pi(out.heading_rad) == pytest.approx(math.atan2(-0.75, 20.0))
    out = force_law(HeadingSpeed(0.0, 0.0), _push_d_m_s2(-60.0, 0.0), 0.0, FORCE)
    assert out.heading_rad == pytest.approx(HEADING_OFFSET_MAX_RAD)


def test_force_law_at_cruise_leans_as_much_as_algorithm_2() -> None:
    """At 1 m/s the hull's drag T₀ = 6 + 14 = 20 N and the crab's lift Y_δ = (25 + 50)
    = 75 N per rad: a 0.1 m/s² push to starboard (F_s = −3.75 N) turns her by
    atan2(−3.75, 95) = −0.0394 rad, Alg. 2's −g_x D = −0.04 within 2 %; a push along
    the bow does not turn her, and the speed is left to the speed PI."""
    out = force_law(HeadingSpeed(0.0, 1.0), (0.0, 0.1), 0.0, FORCE)
    assert wrap_pi(out.heading_rad) == pytest.approx(math.atan2(-3.75, 95.0))
    alg2 = Compensator().adjust(HeadingSpeed(0.0, 1.0), (0.0, 0.1), 0.0,
                                CompensatorGains(True, 0.4, 0.0, 0.0))
    assert wrap_pi(out.heading_rad) == pytest.approx(wrap_pi(alg2.heading_rad), rel=0.02)
    out = force_law(HeadingSpeed(0.0, 1.0), (0.1, 0.0), 0.0, FORCE)
    assert out.heading_rad == pytest.approx(0.0)
    assert out.surge_m_s == 1.0


def test_force_law_needs_the_bow_and_is_chosen_by_dist_law() -> None:
    with pytest.raises(ValueError, match="heading"):
        Compensator().adjust(HeadingSpeed(0.0, 0.0), (0.0, 0.2), 0.0, FORCE)
    out = Compensator().adjust(HeadingSpeed(0.0, 0.0), (0.0, 0.2), 0.0, FORCE, 0.0)
    assert out.heading_rad == pytest.approx(2 * math.pi + math.atan2(-7.5, 20.0))


def test_autopilot_runs_the_force_law_on_the_bow_the_navigation_gives() -> None:
    """DIST_LAW = 1 in the river, no low- or high-pass: the autopilot's compensated
    setpoint is `force_law` of the filter's D at the navigation's heading (the bow, not
    the setpoint's), and Alg. 2's with DIST_LAW = 0."""
    sea = AtSea(SCENARIOS["river"].environment, seed=1)
    ap = sea.ap
    for name, value in (("DIST_ENABLE", 1), ("DIST_LAW", 1), ("DIST_TC", 0.0),
                        ("DIST_HP_TC", 0.0)):
        ap.params.set(name, value)
    sea.run(4.0)
    assert ap.arm().accepted and ap.set_mode(Mode.LOITER).accepted
    sea.run(20.0)
    now = sea.world.time_s
    state = ap.nav.state(now)
    assert state is not None and ap.disturbance.health(now) is Health.OK
    target = HeadingSpeed((state.heading_rad + 0.5) % (2 * math.pi), 0.0)
    gains = CompensatorGains.from_params(ap.params)
    assert gains.force_law
    ap.compensator.reset()
    got = ap._compensated(target, now, state)
    want = force_law(target, ap.disturbance.disturbance_m_s2, state.heading_rad, gains)
    assert got == want
    assert got != force_law(target, ap.disturbance.disturbance_m_s2, target.heading_rad,
                            gains)
    ap.params.set("DIST_LAW", 0)
    ap.compensator.reset()
    alg2 = Compensator().adjust(target, ap.disturbance.disturbance_m_s2, now,
                                CompensatorGains.from_params(ap.params))
    assert ap._compensated(target, now, state) == alg2


class FaultyBoards:
    """The simulator's boards with a fault injected into what they deliver."""

    def __init__(self, boards: object) -> None:
        self.boards = boards
        self.drop_imu = False
        self.accel_offset = (0.0, 0.0, 0.0)
        self.alternate = False
        """Flip the offset's sign every sample (vibration far above the noise modelled)."""
        self._sign = 1.0

    def read(self) -> SensorFrame:
        frame: SensorFrame = self.boards.read()  # type: ignore[attr-defined]
        if self.drop_imu:
            frame.imu = []
        elif self.accel_offset != (0.0, 0.0, 0.0):
            imu = []
            for s in frame.imu:
                self._sign = -self._sign if self.alternate else 1.0
                imu.append(replace(s, accel_m_s2=tuple(a + self._sign * d for a, d in zip(
                    s.accel_m_s2, self.accel_offset, strict=True))))
            frame.imu = imu
        return frame

    def command_thrusters(self, left: float, right: float) -> None:
        self.boards.command_thrusters(left, right)  # type: ignore[attr-defined]


@pytest.mark.parametrize(("fault", "health"), [
    ("stale", Health.STALE), ("saturated", Health.SATURATED),
    ("vibration", Health.DIVERGING)])
def test_compensator_drops_out_on_a_bad_imu_and_comes_back(fault: str, health: Health) -> None:
    sea = AtSea(SCENARIOS["river"].environment, seed=3)
    faulty = FaultyBoards(sea.ap.boards)
    sea.ap.boards = faulty  # type: ignore[assignment]
    ap = sea.ap
    ap.params.set("DIST_ENABLE", 1)
    sea.run(4.0)
    assert ap.arm().accepted and ap.set_mode(Mode.LOITER).accepted
    sea.run(5.0)
    assert ap.disturbance_health is Health.OK
    ap.events.clear()
    if fault == "stale":
        faulty.drop_imu = True
    elif fault == "saturated":
        faulty.accel_offset = (25.0, 0.0, 0.0)  # beyond a 2 g part's range
    else:  # vibration of ±2 m/s² sample to sample: 40 σ of the noise the filter expects
        faulty.accel_offset, faulty.alternate = (2.0, -2.0, 0.0), True
    sea.run(0.5)
    assert ap.disturbance_health is health
    assert ap.compensator.d_lf_m_s2 is None  # dropped out: nothing passed to the thrusters
    texts = [e.text for e in ap.events if isinstance(e, StatusText)]
    assert any(health.value in t and "compensator off" in t for t in texts), texts
    faulty.drop_imu, faulty.accel_offset = False, (0.0, 0.0, 0.0)
    sea.run(15.0)
    assert ap.disturbance_health is Health.OK
    assert any("compensator on" in e.text for e in ap.events if isinstance(e, StatusText))
    assert ap.compensator.d_lf_m_s2 is not None
    assert math.isfinite(ap.disturbance.disturbance_m_s2[0])
