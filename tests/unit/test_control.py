"""The cascade's blocks one at a time, each against a hand calculation."""

from __future__ import annotations

import dataclasses
import math

import pytest

from companion.guidance import LineOfSight, leg_geometry, tapered_speed
from companion.heading_speed import (
    BRAKE_DECEL_FULL_M_S2,
    HeadingSpeedController,
    HeadingSpeedGains,
    brake_limit,
)
from companion.limits import SPEED_MAX_M_S
from companion.loop_rates import GUIDANCE, INNER_LOOP, Schedule
from companion.manual import ManualLoop, Sticks
from companion.mixer import mix_differential
from companion.navigation import BodyState, SensorAges
from companion.setpoints import STOP, HeadingSpeed, SurgeYaw
from companion.station_keeping import StationKeeping
from params import ParamStore
from params.catalog import all_params

GAINS = HeadingSpeedGains(1.2, 0.5, 0.45, 0.4, math.radians(60), speed_i=0.2)
FRESH = SensorAges(0.0, 0.0, 0.0)


def state(time_s: float = 0.0, north_m: float = 0.0, east_m: float = 0.0,
          heading_rad: float = 0.0, surge_m_s: float = 0.0, yaw_rate_rad_s: float = 0.0,
          surge_sigma_m_s: float = 0.01) -> BodyState:
    return BodyState(time_s, north_m, east_m, heading_rad, surge_m_s, 0.0, yaw_rate_rad_s,
                     FRESH, surge_sigma_m_s)


def one_step(sp: HeadingSpeed, nav: BodyState) -> SurgeYaw:
    return HeadingSpeedController().update(sp, nav, GAINS)


def test_mixer_keeps_yaw_authority_when_saturated() -> None:
    left, right = mix_differential(1.0, 0.5)
    assert (left, right) == (1.0, 0.0)
    assert mix_differential(0.3, 0.0) == (0.3, 0.3)
    left, right = mix_differential(0.0, -2.0)
    assert (left, right) == (-1.0, 1.0)


def test_heading_error_to_starboard_turns_clockwise() -> None:
    d = one_step(HeadingSpeed(math.radians(30), 1.0), state(surge_m_s=1.0))
    assert d.yaw == pytest.approx(1.2 * math.radians(30)) and d.surge > 0


def test_heading_error_wraps_the_short_way() -> None:
    d = one_step(HeadingSpeed(math.radians(350), 1.0),
                 state(heading_rad=math.radians(10), surge_m_s=1.0))
    assert d.yaw == pytest.approx(1.2 * math.radians(-20))


def test_far_off_heading_turns_nearly_in_place() -> None:
    aligned = one_step(HeadingSpeed(0.0, 1.0), state(surge_m_s=1.0))
    behind = one_step(HeadingSpeed(math.pi * 0.9, 1.0), state(surge_m_s=1.0))
    assert behind.surge < 0.3 * aligned.surge


def test_speed_pi_integrates_over_the_measured_time_between_states() -> None:
    """Uneven ticks (0.05 s, 0.02 s, 0.10 s) against the backward-Euler sums by hand."""
    pi = HeadingSpeedController()
    sp = HeadingSpeed(0.0, 1.0)
    # t = 0: no previous state, so no time has passed and nothing is integrated.
    assert pi.update(sp, state(0.00, surge_m_s=0.5), GAINS).surge == pytest.approx(
        0.45 + 0.4 * 0.5)
    # I = 0.2 * 0.4 * 0.05 = 0.004; τ = 0.45 + 0.4 * 0.4 + 0.004
    assert pi.update(sp, state(0.05, surge_m_s=0.6), GAINS).surge == pytest.approx(0.614)
    # I = 0.004 + 0.2 * 0.2 * 0.02 = 0.0048; τ = 0.45 + 0.4 * 0.2 + 0.0048
    assert pi.update(sp, state(0.07, surge_m_s=0.8), GAINS).surge == pytest.approx(0.5348)
    # I = 0.0048 + 0.2 * 0.1 * 0.10 = 0.0068; τ = 0.45 + 0.4 * 0.1 + 0.0068
    assert pi.update(sp, state(0.17, surge_m_s=0.9), GAINS).surge == pytest.approx(0.4968)
    assert pi.speed_integral == pytest.approx(0.0068)


def test_speed_integral_does_not_wind_up_while_saturated() -> None:
    pi = HeadingSpeedController()
    for k in range(200):  # 10 s stuck at zero speed against full demand
        out = pi.update(HeadingSpeed(0.0, 3.0), state(k * 0.05, surge_m_s=0.0), GAINS)
        assert out.surge == 1.0
    assert pi.speed_integral == 0.0


def test_brakes_way_ahead_but_never_pushes_astern_while_moving_astern() -> None:
    stop = HeadingSpeed(0.0, 0.0)
    assert one_step(stop, state(surge_m_s=0.5)).surge == pytest.approx(-0.2)
    pi = HeadingSpeedController()
    pi.speed_integral = -0.3  # wound down by a long brake
    # Not surely ahead (u ≤ 2 σ), stopped, astern: no astern thrust at all.
    for k, u in enumerate((0.02, 0.0, -0.1, -0.3)):
        assert pi.update(stop, state(k * 0.05, surge_m_s=u), GAINS).surge >= 0.0
    # Moving astern with a setpoint ahead is pushed ahead, by P on the signed error.
    assert one_step(stop, state(surge_m_s=-0.5)).surge == pytest.approx(0.2)
    # Ahead, but not surely: σ 0.3 m/s leaves nothing to brake by.
    assert one_step(stop, state(surge_m_s=0.5, surge_sigma_m_s=0.3)).surge == 0.0
    # An unknown uncertainty (the default) never brakes.
    nav = BodyState(0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, FRESH)
    assert one_step(stop, nav).surge == 0.0


def test_the_brake_never_pushes_harder_than_stops_her_within_one_period() -> None:
    # u = 0.05, σ = 0.01: 0.03 m/s surely ahead; full astern takes 1.1 m/s² × 0.05 s
    # = 0.055 m/s per period, so at most 0.03 / 0.055 = 0.545 of full astern.
    assert BRAKE_DECEL_FULL_M_S2 == 1.1
    assert brake_limit(0.05, 0.01) == pytest.approx(0.03 / 0.055)
    pi = HeadingSpeedController()
    pi.speed_integral = -0.3  # the PI alone would ask -0.3 - 0.4 × 0.05 = -0.32
    assert pi.update(HeadingSpeed(0.0, 0.0), state(surge_m_s=0.05), GAINS).surge == \
        pytest.approx(-0.32)
    pi.speed_integral = -0.3
    out = pi.update(HeadingSpeed(0.0, 0.0), state(surge_m_s=0.03), GAINS)
    assert out.surge == pytest.approx(-0.01 / 0.055)  # asked -0.312, limited: u_lo 0.01
    # The hull's data sheet, by hand: 2 × 8.4 N × c² on 16.5 kg for 0.05 s takes
    # 0.0017 m/s off the 0.01 m/s she surely has: she is still moving ahead.
    c = -out.surge
    assert 2 * 8.4 * c * c / 16.5 * 0.05 < 0.01
    assert brake_limit(0.5, 0.02) == 1.0
    assert brake_limit(0.03, 0.02) == 0.0
    assert brake_limit(0.5, math.inf) == 0.0


def test_the_speed_pi_acts_on_the_wave_filtered_surge() -> None:
    """τ_w = 1 s: after a step from 0 to 0.2 m/s the PI sees 0.2 × 0.05 / 1.05 at first,
    while the brake still judges the surge as it is."""
    gains = dataclasses.replace(GAINS, surge_filter_s=1.0)
    pi = HeadingSpeedController()
    sp = HeadingSpeed(0.0, 0.3)
    assert pi.update(sp, state(0.0, surge_m_s=0.0), gains).surge == pytest.approx(
        0.45 * 0.3 + 0.4 * 0.3)
    u_f = 0.2 * 0.05 / 1.05
    # I = 0.2 (0.3 - u_f) 0.05; τ = 0.45 × 0.3 + 0.4 (0.3 - u_f) + I
    expected = 0.45 * 0.3 + 0.4 * (0.3 - u_f) + 0.2 * (0.3 - u_f) * 0.05
    assert pi.update(sp, state(0.05, surge_m_s=0.2), gains).surge == pytest.approx(expected)
    # A wave throwing her astern at 0.05 m/s while the filtered surge is ahead: no brake.
    pi = HeadingSpeedController()
    stop = HeadingSpeed(0.0, 0.0)
    pi.update(stop, state(0.0, surge_m_s=0.5), gains)
    assert pi.update(stop, state(0.05, surge_m_s=-0.05), gains).surge >= 0.0


def test_speed_tapers_near_the_waypoint() -> None:
    assert tapered_speed(50.0, 1.0, 6.0) == 1.0
    assert tapered_speed(3.0, 1.0, 6.0) == 0.5
    assert tapered_speed(0.1, 1.0, 6.0) == 0.25


def test_cross_track_error_is_positive_to_the_right_of_the_leg() -> None:
    # Leg due east from the origin; a boat 2 m south of it is to the leg's right.
    g = leg_geometry((0.0, 0.0), (0.0, 10.0), -2.0, 3.0)
    assert g.azimuth_rad == pytest.approx(math.pi / 2)
    assert (g.along_m, g.cross_m, g.length_m) == pytest.approx((3.0, 2.0, 10.0))


def test_los_steers_back_onto_the_leg_and_integrates_the_offset() -> None:
    params = ParamStore(all_params(), None)  # Δ = 4 m, κ = 1
    los = LineOfSight((0.0, 0.0), (100.0, 0.0), params, lambda: 1.0)
    # 2 m east (right) of a leg due north: ψ_d = 0 - atan(2 / 4), left of north.
    first = los.update(state(0.0, 10.0, 2.0))
    assert first.heading_rad == pytest.approx(2 * math.pi - math.atan(0.5))
    assert los.y_int_m == 0.0  # no time has passed yet
    los.update(state(0.5, 10.0, 2.0))
    # ẏ_int = Δ y_e / (Δ² + y_e²) = 4 * 2 / 20 over the measured 0.5 s
    assert los.y_int_m == pytest.approx(0.5 * 8 / 20)
    third = los.update(state(1.0, 10.0, 2.0))
    assert third.heading_rad == pytest.approx(2 * math.pi - math.atan((2 + 0.2) / 4))


def test_los_past_the_end_of_the_leg_makes_for_the_waypoint() -> None:
    params = ParamStore(all_params(), None)
    los = LineOfSight((0.0, 0.0), (10.0, 0.0), params, lambda: 1.0)
    sp = los.update(state(0.0, 11.0, 1.0))  # beyond the way-point, east of it
    assert sp.heading_rad == pytest.approx(math.atan2(-1.0, -1.0) % (2 * math.pi))


def test_station_keeping_faces_a_point_drifted_off_and_never_backs() -> None:
    params = ParamStore(all_params(), None)  # LOIT_RADIUS 1 m
    keeper = StationKeeping((0.0, 0.0), params, lambda: 1.0)
    # Drifted 2 m east, facing north: turn to face west, creep at k_x * ahead = 0.
    sp = keeper.update(state(0.0, 0.0, 2.0, heading_rad=0.0))
    assert sp.heading_rad == pytest.approx(1.5 * math.pi)
    assert sp.surge_m_s == pytest.approx(0.0, abs=1e-12)
    # Facing it 2 m off: 0.3 1/s * 2 m = 0.6, capped at 0.5 m/s.
    assert keeper.update(state(0.5, 0.0, 2.0, heading_rad=1.5 * math.pi)).surge_m_s == 0.5
    # Overshot, the point astern: she stops and turns rather than backing onto it.
    sp = keeper.update(state(1.0, 0.0, -2.0, heading_rad=1.5 * math.pi))
    assert sp.surge_m_s == 0.0 and sp.heading_rad == pytest.approx(math.pi / 2)
    # Near the point the bearing is noise: she keeps the heading last aimed.
    assert keeper.update(state(1.5, 0.1, 0.0, heading_rad=1.0)).heading_rad == pytest.approx(
        math.pi / 2)


def test_manual_ignores_sticks_sent_before_the_mode_was_entered() -> None:
    loop = ManualLoop(entered_s=10.0, timeout_s=1.0)
    loop.move(Sticks(1.0, 0.0, 9.8))
    assert loop.setpoint(10.1) == STOP
    loop.move(Sticks(0.5, -0.2, 10.2))
    assert loop.setpoint(10.5) == SurgeYaw(0.5, -0.2)
    assert loop.setpoint(11.3) == STOP  # the pilot fell silent for over MANUAL_TIMEOUT


def test_one_speed_limit_bounds_the_cruise_parameter() -> None:
    params = ParamStore(all_params(), None)
    assert params.definition("WP_SPEED").max == SPEED_MAX_M_S


def test_loop_rates_schedule_without_drift() -> None:
    s = Schedule()
    ticks = sum(s.due(INNER_LOOP.name, i * 0.01) for i in range(1000))
    guidance = sum(s.due(GUIDANCE.name, i * 0.01) for i in range(1000))
    assert ticks == 200 and guidance == 20
