from __future__ import annotations

import math

import pytest

from companion.geo import LocalFrame
from companion.mission_executor import (
    CurrentChanged,
    ItemReached,
    MissionExecutor,
    MissionFinished,
    SpeedChanged,
)
from mission import chain
from mission.items import (
    DO_CHANGE_SPEED,
    DO_JUMP,
    NAV_RETURN_TO_LAUNCH,
    NAV_WAYPOINT,
    MissionItem,
)

FRAME = LocalFrame(30.0, -96.0)
HOME = FRAME.to_lat_lon(0.0, 0.0)


def wp(seq: int, north: float, east: float, hold_s: float = 0.0) -> MissionItem:
    lat, lon = FRAME.to_lat_lon(north, east)
    return MissionItem(seq, 6, NAV_WAYPOINT, 0, 1, hold_s, 0.0, 0.0, math.nan,
                       round(lat * 1e7), round(lon * 1e7), 0.0)


def do(seq: int, command: int, p1: float = 0.0, p2: float = 0.0) -> MissionItem:
    return MissionItem(seq, 2, command, 0, 1, p1, p2, 0.0, 0.0, 0, 0, 0.0)


def at(north: float, east: float) -> tuple[float, float]:
    return FRAME.to_lat_lon(north, east)


def test_reaches_waypoints_in_order_then_finishes_loitering() -> None:
    ex = MissionExecutor([do(0, DO_CHANGE_SPEED, 1, 0.8), wp(1, 10, 0), wp(2, 10, 10)])
    target, events = ex.step(0.0, *at(0, 0), HOME, 2.0)
    assert SpeedChanged(0.8) in events and ItemReached(0) in events
    assert target is not None and not target.loiter
    assert math.isclose(FRAME.to_ne_m(target.lat_deg, target.lon_deg)[0], 10, abs_tol=0.01)
    target, events = ex.step(1.0, *at(9, 0), HOME, 2.0)
    assert ItemReached(1) in events and CurrentChanged(2) in events
    target, events = ex.step(2.0, *at(10, 9), HOME, 2.0)
    assert ItemReached(2) in events and MissionFinished() in events
    assert target.loiter and ex.finished
    # Station is kept on the last way-point itself, not where she was on reaching it.
    assert math.isclose(FRAME.to_ne_m(target.lat_deg, target.lon_deg)[1], 10, abs_tol=0.01)


def test_hold_time_keeps_station_before_moving_on() -> None:
    ex = MissionExecutor([wp(0, 5, 0, hold_s=10.0), wp(1, 20, 0)])
    _, events = ex.step(0.0, *at(5, 0), HOME, 2.0)
    assert events == []
    target, events = ex.step(5.0, *at(5, 0), HOME, 2.0)
    assert target.loiter and events == []
    _, events = ex.step(10.5, *at(5, 0), HOME, 2.0)
    assert ItemReached(0) in events


def test_jump_repeats_then_falls_through() -> None:
    ex = MissionExecutor([wp(0, 5, 0), wp(1, 10, 0), do(2, DO_JUMP, 0, 1), wp(3, 0, 0)])
    reached = []
    for t, pos in enumerate([(5, 0), (10, 0), (5, 0), (10, 0), (0, 0)]):
        _, events = ex.step(float(t), *at(*pos), HOME, 2.0)
        reached += [e.seq for e in events if isinstance(e, ItemReached)]
    assert reached == [0, 1, 2, 0, 1, 2, 3]
    assert ex.finished


def test_return_to_launch_goes_home_and_ends() -> None:
    ex = MissionExecutor([wp(0, 10, 0), do(1, NAV_RETURN_TO_LAUNCH)])
    ex.step(0.0, *at(10, 0), HOME, 2.0)
    target, _ = ex.step(1.0, *at(10, 0), HOME, 2.0)
    assert math.isclose(target.lat_deg, HOME[0]) and not target.loiter
    target, events = ex.step(2.0, *at(0.5, 0), HOME, 2.0)
    assert MissionFinished() in events and target.loiter


def test_ardupilot_convention_starts_after_home_item() -> None:
    ex = MissionExecutor([wp(0, 0, 0), wp(1, 10, 0)], first_seq=1)
    _, events = ex.step(0.0, *at(0, 0), HOME, 2.0)
    assert events == [] and ex.current == 1


def test_the_chain_summary_is_the_missions_and_its_list_cannot_be_swapped_under_it() -> None:
    ex = MissionExecutor([wp(0, 5, 0), do(1, chain.WAIT_FORMATION_START, 7),
                          do(2, chain.NAV_DOCK, 3), wp(3, 10, 0)])
    assert ex.chain_summary == (7, 2)  # formation 7; the last chain item is seq 2
    assert MissionExecutor([wp(0, 5, 0)]).chain_summary == (0, -1)
    with pytest.raises(AttributeError):  # a new mission is a new executor
        ex.items = [wp(0, 1, 1)]  # type: ignore[misc]
