"""The mission protocol's ground side, message by message (mavlink.io mission protocol):
items only when asked, silence re-sends what went last, copies are dropped, give-ups."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import all as mavlink_module

from autopilot_bridge.dialect import mavlink as M
from mission.items import item
from mission.station import transfer
from mission.station.transfer import Download, Upload

BOAT = 7
_mav = mavlink_module.MAVLink(None, srcSystem=BOAT, srcComponent=1)


def from_boat(msg):  # type: ignore[no-untyped-def]
    """The message as the station's parser would hand it over: packed by system BOAT."""
    return _mav.parse_char(msg.pack(_mav))


def items(n: int):  # type: ignore[no-untyped-def]
    return [item(i, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 2, 0, math.nan,
                 300000000 + i, -960000000, 0) for i in range(n)]


def test_upload_sends_each_item_when_asked_and_ends_on_the_ack() -> None:
    up = Upload(BOAT, items(3))
    (count,) = up.start(0.0)
    assert count.get_type() == "MISSION_COUNT" and count.count == 3
    for seq in range(3):
        (out,) = up.handle(from_boat(M.MAVLink_mission_request_int_message(255, 190, seq)),
                           0.1 * seq)
        assert out.get_type() == "MISSION_ITEM_INT" and out.seq == seq
        assert out.x == 300000000 + seq
    assert not up.done
    up.handle(from_boat(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_ACCEPTED)), 0.5)
    assert up.ok


def test_upload_silence_resends_the_count_then_the_last_item_then_gives_up() -> None:
    up = Upload(BOAT, items(2))
    up.start(0.0)
    assert up.update(transfer.TIMEOUT_S - 0.01) == []
    (again,) = up.update(transfer.TIMEOUT_S + 0.01)
    assert again.get_type() == "MISSION_COUNT"
    up.handle(from_boat(M.MAVLink_mission_request_int_message(255, 190, 0)), 2.0)
    (again,) = up.update(2.0 + transfer.ITEM_TIMEOUT_S + 0.01)
    assert again.get_type() == "MISSION_ITEM_INT" and again.seq == 0
    t = 3.0
    while not up.done:
        t += transfer.TIMEOUT_S
        up.update(t)
    assert up.result is None and "no answer" in up.error
    assert up.retransmissions == 1 + transfer.MAX_RETRIES  # the COUNT once, then the item


def test_upload_ignores_an_earlier_operations_ack_and_reports_a_refusal() -> None:
    up = Upload(BOAT, items(3))
    up.start(0.0)
    up.handle(from_boat(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_ACCEPTED)), 0.1)
    assert not up.done  # nothing asked for yet: that ACK was not ours
    up.handle(from_boat(M.MAVLink_mission_request_int_message(255, 190, 0)), 0.2)
    up.handle(from_boat(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_INVALID_PARAM1)),
              0.3)
    assert up.done and not up.ok and "MAV_MISSION_INVALID_PARAM1" in up.error


def test_download_requests_in_order_drops_copies_and_acks_at_the_end() -> None:
    dn = Download(BOAT)
    (req,) = dn.start(0.0)
    assert req.get_type() == "MISSION_REQUEST_LIST"
    (r0,) = dn.handle(from_boat(M.MAVLink_mission_count_message(255, 190, 2)), 0.1)
    assert r0.get_type() == "MISSION_REQUEST_INT" and r0.seq == 0
    sent = items(2)

    def item_msg(i):  # type: ignore[no-untyped-def]
        it = sent[i]
        return from_boat(M.MAVLink_mission_item_int_message(
            255, 190, it.seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3,
            it.param4, it.x, it.y, it.z))

    (r1,) = dn.handle(item_msg(0), 0.2)
    assert r1.seq == 1
    assert dn.handle(item_msg(0), 0.25) == []  # a copy of one already held
    (ack,) = dn.handle(item_msg(1), 0.3)
    assert ack.get_type() == "MISSION_ACK" and dn.ok
    assert transfer.differences(sent, dn.items) == []


def test_another_boats_messages_are_not_ours() -> None:
    up = Upload(BOAT + 1, items(1))
    up.start(0.0)
    assert up.handle(from_boat(M.MAVLink_mission_request_int_message(255, 190, 0)), 0.1) == []


def test_a_float64_speed_compares_equal_after_float32_on_the_wire() -> None:
    sent = [item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.4, -1)]
    back = [item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.4000000059604645, -1)]
    assert sent[0].param2 != back[0].param2
    assert transfer.differences(sent, back) == []
    wrong = [item(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 1, 0.41, -1)]
    assert transfer.differences(sent, wrong)
