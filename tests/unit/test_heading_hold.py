"""Keeping station as a docking target: the heading held, the point held along the bow.

Setpoints checked against the hand geometry of each case (north-east metres).
"""

from __future__ import annotations

import math

import pytest

from companion.heading_hold import ASTERN_SHARE, OFF_STATION, SteadyHeadingKeeping
from companion.navigation import BodyState, SensorAges
from companion.station_keeping import APPROACH_GAIN_1_S, LOITER_SPEED_M_S

HOLD_RAD = math.radians(90)  # east
RADIUS_M = 2.0


def at(north: float, east: float, heading_rad: float) -> BodyState:
    return BodyState(0.0, north, east, heading_rad, 0.0, 0.0, 0.0, SensorAges(0, 0, 0))


def keeper() -> SteadyHeadingKeeping:
    return SteadyHeadingKeeping((0.0, 0.0), HOLD_RAD, RADIUS_M, lambda: 1.0)


def test_on_station_she_keeps_the_heading_and_backs_onto_a_point_astern() -> None:
    k = keeper()
    k.on_station = True
    # 0.5 m east of the point, bow east: the point is astern; she backs, heading kept.
    sp = k.update(at(0.0, 0.5, HOLD_RAD))
    assert sp.heading_rad == pytest.approx(HOLD_RAD)
    assert sp.surge_m_s == pytest.approx(-APPROACH_GAIN_1_S * 0.5)
    # 1.5 m east: backing is capped at ASTERN_SHARE of the station-keeping speed.
    sp = k.update(at(0.0, 1.5, HOLD_RAD))
    assert sp.surge_m_s == pytest.approx(-ASTERN_SHARE * LOITER_SPEED_M_S)
    # 1.5 m north of it (abeam): the heading is kept, nothing to close along the bow.
    sp = k.update(at(1.5, 0.0, HOLD_RAD))
    assert sp.heading_rad == pytest.approx(HOLD_RAD) and sp.surge_m_s == pytest.approx(0.0)


def test_carried_off_station_she_faces_the_point_then_turns_back_to_the_heading() -> None:
    k = keeper()
    k.on_station = True
    off_m = OFF_STATION * RADIUS_M + 0.5
    sp = k.update(at(off_m, 0.0, math.pi))  # north of it, bow south: the point ahead
    assert sp.heading_rad == pytest.approx(math.pi)
    assert sp.surge_m_s == pytest.approx(min(LOITER_SPEED_M_S, APPROACH_GAIN_1_S * off_m))
    sp = k.update(at(RADIUS_M + 0.5, 0.0, math.pi))  # not yet back within the radius
    assert sp.heading_rad == pytest.approx(math.pi)
    sp = k.update(at(RADIUS_M - 0.5, 0.0, math.pi))
    assert sp.heading_rad == pytest.approx(HOLD_RAD)
