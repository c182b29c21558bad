"""Chain-formation items at upload: what the vehicle accepts, and the precise refusal."""

from __future__ import annotations

import math
import struct

import pytest

from companion.geo import LocalFrame
from companion.mission_executor import ItemReached, MissionExecutor, MissionFinished
from mission import chain
from mission.dialect import corral
from mission.items import (
    DO_JUMP,
    NAV_WAYPOINT,
    MissionItem,
    MissionResult,
    MissionType,
    check_item,
    check_plan,
    item,
)
from tests.unit.test_mission_service import Harness, acks

G = corral.MAV_FRAME_GLOBAL_INT
LAT, LON = 306190000, -963390000
R = MissionResult


def dock(p1: float = 4, p2: float = 120, p3: float = 3, p4: float = 0, frame: int = G,
         x: int = LAT, cmd: int = chain.NAV_DOCK) -> MissionItem:
    return item(0, frame, cmd, p1, p2, p3, p4, x, LON, 0.0)


def check(i: MissionItem, t: MissionType = MissionType.MISSION) -> MissionResult:
    return check_item(i, t)


@pytest.mark.parametrize(("it", "result"), [
    (dock(), R.ACCEPTED),
    (dock(p2=0), R.ACCEPTED),  # 0: never give up
    (dock(cmd=chain.NAV_CLOSE_RING, p1=1), R.ACCEPTED),
    (dock(p1=math.nan), R.INVALID_PARAM1),  # a target is required, NaN is not "unset" here
    (dock(p1=0), R.INVALID_PARAM1),  # system 0 is broadcast, not a boat
    (dock(p1=256), R.INVALID_PARAM1),
    (dock(p1=4.5), R.INVALID_PARAM1),
    (dock(p2=-1), R.INVALID_PARAM2),
    (dock(p2=math.inf), R.INVALID_PARAM2),
    (dock(p3=4), R.INVALID_PARAM3),  # no such CORRAL_APPROACH_SIDE
    (dock(p3=1.5), R.INVALID_PARAM3),
    (dock(p4=7), R.ACCEPTED),  # reserved: ignored, as the spec asks of a receiver
    (dock(frame=corral.MAV_FRAME_MISSION), R.UNSUPPORTED_FRAME),  # it has a position
    (dock(x=91 * 10**7), R.INVALID_PARAM5_X),
])
def test_dock_params(it: MissionItem, result: MissionResult) -> None:
    assert check(it) is result


def test_chain_items_belong_in_a_mission_not_a_fence_or_rally_list() -> None:
    assert check(dock(), MissionType.FENCE) is R.UNSUPPORTED
    assert check(dock(), MissionType.RALLY) is R.UNSUPPORTED


def test_wait_for_start_needs_no_position_and_a_whole_formation_id() -> None:
    wait = item(0, corral.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 2, 600)
    assert check(wait) is R.ACCEPTED
    assert check(item(0, corral.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, math.nan)) \
        is R.INVALID_PARAM1
    assert check(item(0, corral.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 0.5)) \
        is R.INVALID_PARAM1
    assert check(item(0, corral.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 0, -5)) \
        is R.INVALID_PARAM2


def test_separate_speed_is_zero_or_one_the_boat_can_do() -> None:
    def sep(speed: float, boom_m: float = 30.0, radius_m: float = 2.0) -> MissionResult:
        return check(item(0, G, chain.NAV_SEPARATE, boom_m, speed, radius_m, 0, LAT, LON))
    assert sep(0.0) is R.ACCEPTED and sep(0.4) is R.ACCEPTED
    assert sep(0.01) is R.INVALID_PARAM2  # below DO_CHANGE_SPEED's floor (0.05 m/s)
    assert sep(3.5) is R.INVALID_PARAM2  # above SPEED_MAX_M_S (3 m/s)
    assert sep(math.nan) is R.INVALID_PARAM2
    assert sep(0.4, boom_m=-1) is R.INVALID_PARAM1
    assert sep(0.4, radius_m=-2) is R.INVALID_PARAM3


def test_hold_heading_may_be_unset_but_not_off_the_compass() -> None:
    def hold(heading_deg: float) -> MissionResult:
        return check(item(0, G, chain.NAV_HOLD_DOCK_TARGET, 5, 0, 0, heading_deg, LAT, LON))
    assert hold(math.nan) is R.ACCEPTED  # NaN is the declared default: keep the heading
    assert hold(270) is R.ACCEPTED
    assert hold(400) is R.INVALID_PARAM4
    assert hold(-10) is R.INVALID_PARAM4


def test_a_jump_loop_through_a_separate_moves_the_boat_but_one_through_a_wait_does_not() -> None:
    sep = item(0, G, chain.NAV_SEPARATE, 30, 0.4, 2, 0, LAT, LON)
    wait = item(0, corral.MAV_FRAME_MISSION, chain.WAIT_FORMATION_START, 0, 10)
    jump = item(1, corral.MAV_FRAME_MISSION, DO_JUMP, 0, 2)
    assert check_plan([sep, jump], MissionType.MISSION) is R.ACCEPTED
    assert check_plan([wait, jump], MissionType.MISSION) is R.INVALID_PARAM1


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def chain_mission() -> list:
    """One boat's formation: to its way-point, wait, dock, separate, hold, close."""
    m = corral
    mission = [
        (G, m.MAV_CMD_NAV_WAYPOINT, 0, 2, 0, math.nan, LAT, LON),
        (m.MAV_FRAME_MISSION, m.MAV_CMD_CORRAL_WAIT_FORMATION_START, 1, 0, 0, 0, 0, 0),
        (m.MAV_FRAME_MISSION, m.MAV_CMD_DO_CHANGE_SPEED, 1, 0.4, -1, 0, 0, 0),
        (G, m.MAV_CMD_CORRAL_NAV_DOCK, 3, 300, m.CORRAL_APPROACH_SIDE_STERN, 0,
         LAT + 500, LON),
        (G, m.MAV_CMD_CORRAL_NAV_SEPARATE, 30, 0.3, 2, 0, LAT + 3000, LON),
        (G, m.MAV_CMD_CORRAL_NAV_HOLD_DOCK_TARGET, 5, 0, 0, math.nan, LAT + 3000, LON),
        (G, m.MAV_CMD_CORRAL_NAV_CLOSE_RING, 2, 300, m.CORRAL_APPROACH_SIDE_STERN, 0,
         LAT, LON + 3000),
        (G, m.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 2, math.nan, LAT, LON + 3000),
    ]
    return [corral.MAVLink_mission_item_int_message(1, 1, seq, f, c, 0, 1, p1, p2, p3, p4,
                                                    x, y, 0.0, 0)
            for seq, (f, c, p1, p2, p3, p4, x, y) in enumerate(mission)]


def test_a_gcs_using_the_dialect_uploads_a_formation_and_gets_it_back_unchanged() -> None:
    h = Harness()
    gcs = corral.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = chain_mission()
    out = h.deliver(corral.MAVLink_mission_count_message(1, 1, len(msgs), 0))
    for m in msgs:  # packed with the Corral dialect, parsed by the vehicle's own
        before = len(h.sent)
        h.service.handle(h.mav.parse_char(m.pack(gcs)), 0.0)
        out += h.sent[before:]
    assert acks(out) and set(acks(out)) == {corral.MAV_MISSION_ACCEPTED}
    stored = h.store.get(MissionType.MISSION)
    assert [i.command for i in stored] == [m.command for m in msgs]
    for i, m in zip(stored, msgs, strict=True):
        sent = (m.param1, m.param2, m.param3, m.param4)  # as float32 on the wire
        got = (i.param1, i.param2, i.param3, i.param4)
        assert [("nan" if math.isnan(v) else v) for v in got] == \
            [("nan" if math.isnan(v) else _f32(v)) for v in sent]
        assert (i.x, i.y) == (m.x, m.y)


def test_a_bad_dock_in_an_upload_gets_the_precise_result_and_keeps_nothing() -> None:
    h = Harness()
    gcs = corral.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = chain_mission()
    msgs[3].param3 = 9.0  # no such approach side
    out = h.deliver(corral.MAVLink_mission_count_message(1, 1, len(msgs), 0))
    for m in msgs:
        before = len(h.sent)
        h.service.handle(h.mav.parse_char(m.pack(gcs)), 0.0)
        out += h.sent[before:]
    assert set(acks(out)) == {corral.MAV_MISSION_INVALID_PARAM3}
    assert h.store.get(MissionType.MISSION) == []


FRAME = LocalFrame(30.0, -96.0)


def test_the_executor_keeps_station_at_a_chain_step_it_cannot_run_yet() -> None:
    """Until the executor learns the steps, a dock must not sail onto the target's planned
    position and count itself done: she keeps station where the step found her."""
    lat, lon = FRAME.to_lat_lon(10.0, 0.0)
    t_lat, t_lon = FRAME.to_lat_lon(40.0, 0.0)
    items = [
        item(0, G, NAV_WAYPOINT, 0, 2, 0, math.nan, round(lat * 1e7), round(lon * 1e7)),
        item(1, G, chain.NAV_DOCK, 3, 300, 3, 0, round(t_lat * 1e7), round(t_lon * 1e7)),
        item(2, G, NAV_WAYPOINT, 0, 2, 0, math.nan, round(lat * 1e7), round(lon * 1e7)),
    ]
    ex = MissionExecutor(items)
    home = FRAME.to_lat_lon(0.0, 0.0)
    _, events = ex.step(0.0, *FRAME.to_lat_lon(9.5, 0.0), home, 2.0)
    assert ItemReached(0) in events and ex.current == 1
    for k, north in enumerate((9.5, 15.0, 40.0)):  # even drifting onto the target's spot
        target, events = ex.step(1.0 + k * 100, *FRAME.to_lat_lon(north, 0.0), home, 2.0)
        assert target is not None and target.loiter
        assert math.isclose(FRAME.to_ne_m(target.lat_deg, target.lon_deg)[0], 9.5, abs_tol=0.01)
        assert ex.current == 1 and ItemReached(1) not in events
        assert MissionFinished() not in events
