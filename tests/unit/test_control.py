from __future__ import annotations

import math

from companion.guidance import waypoint_setpoint
from companion.heading_speed import HeadingSpeedGains, heading_speed_demand
from companion.loop_rates import GUIDANCE, INNER_LOOP, Schedule
from companion.mixer import mix_differential

GAINS = HeadingSpeedGains(1.2, 0.5, 0.45, 0.4, math.radians(60))


def test_mixer_keeps_yaw_authority_when_saturated() -> None:
    left, right = mix_differential(1.0, 0.5)
    assert (left, right) == (1.0, 0.0)
    assert mix_differential(0.3, 0.0) == (0.3, 0.3)
    left, right = mix_differential(0.0, -2.0)
    assert (left, right) == (-1.0, 1.0)


def test_heading_error_to_starboard_turns_clockwise() -> None:
    d = heading_speed_demand(math.radians(30), 1.0, 0.0, 0.0, 1.0, GAINS)
    assert d.yaw > 0 and d.surge > 0


def test_heading_error_wraps_the_short_way() -> None:
    d = heading_speed_demand(math.radians(350), 1.0, math.radians(10), 0.0, 1.0, GAINS)
    assert d.yaw < 0


def test_far_off_heading_turns_nearly_in_place() -> None:
    aligned = heading_speed_demand(0.0, 1.0, 0.0, 0.0, 1.0, GAINS)
    behind = heading_speed_demand(math.pi * 0.9, 1.0, 0.0, 0.0, 1.0, GAINS)
    assert behind.surge < 0.3 * aligned.surge


def test_speed_tapers_near_the_waypoint() -> None:
    assert waypoint_setpoint(50.0, 0.0, 1.0, 6.0).speed_m_s == 1.0
    assert waypoint_setpoint(3.0, 0.0, 1.0, 6.0).speed_m_s == 0.5
    assert waypoint_setpoint(0.1, 0.0, 1.0, 6.0).speed_m_s == 0.25


def test_loop_rates_schedule_without_drift() -> None:
    s = Schedule()
    ticks = sum(s.due(INNER_LOOP.name, i * 0.01) for i in range(1000))
    guidance = sum(s.due(GUIDANCE.name, i * 0.01) for i in range(1000))
    assert ticks == 200 and guidance == 20
