"""The mission microservice as a pure state machine: messages in, replies out, on a fake clock."""

from __future__ import annotations

import math

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.mission_service import (
    DEFAULT_TIMEOUT_S,
    ITEM_TIMEOUT_S,
    MAX_RETRIES,
    MissionService,
)
from mission.items import MissionType
from mission.store import MissionStore

GCS = (255, 190)


class Harness:
    def __init__(self) -> None:
        self.sent: list = []
        self.texts: list[str] = []
        self.replaced: list[MissionType] = []
        self.store = MissionStore()
        self.mav = M.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
        self.service = MissionService(self.store, 1, 1, self.sent.append,
                                      lambda sev, text: self.texts.append(text),
                                      self.replaced.append, lambda seq: True, lambda: None)

    def deliver(self, msg, now_s: float = 0.0) -> list:  # type: ignore[no-untyped-def]
        # Through the wire format, as a GCS's frame would arrive.
        decoded = M.MAVLink(None).parse_char(msg.pack(self.mav))
        before = len(self.sent)
        self.service.handle(decoded, now_s)
        return self.sent[before:]

    def item(self, seq: int, command: int = M.MAV_CMD_NAV_WAYPOINT, frame: int = 6):  # type: ignore[no-untyped-def]
        return M.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, 0, 0, 0,
                                                  math.nan, 306190000 + seq, -963390000, 0, 0)


def test_upload_requests_each_item_then_acks_and_stores() -> None:
    h = Harness()
    out = h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    assert out[0].get_type() == "MISSION_REQUEST_INT" and out[0].seq == 0
    for seq in range(3):
        out = h.deliver(h.item(seq))
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == M.MAV_MISSION_ACCEPTED
    assert len(h.store.get(MissionType.MISSION)) == 3 and h.replaced == [MissionType.MISSION]


def test_request_is_retransmitted_on_the_specs_timeouts_then_cancelled() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 2, 0), now_s=0.0)
    h.service.update(DEFAULT_TIMEOUT_S - 0.01)
    assert len(h.sent) == 1  # not yet
    h.service.update(DEFAULT_TIMEOUT_S)
    assert len(h.sent) == 2 and h.sent[1].seq == 0
    h.deliver(h.item(0), now_s=2.0)
    assert h.sent[-1].seq == 1
    t = 2.0
    for _ in range(MAX_RETRIES):
        t += ITEM_TIMEOUT_S
        h.service.update(t)
    assert [m.seq for m in h.sent[3:]] == [1] * MAX_RETRIES
    h.service.update(t + ITEM_TIMEOUT_S)
    assert h.sent[-1].get_type() == "MISSION_ACK"
    assert h.sent[-1].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert h.store.get(MissionType.MISSION) == []


def test_unsupported_item_gets_the_precise_result_and_keeps_the_old_mission() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 1, 0))
    h.deliver(h.item(0))
    out = h.deliver(M.MAVLink_mission_count_message(1, 1, 2, 0))
    h.deliver(h.item(0))
    out = h.deliver(h.item(1, command=M.MAV_CMD_NAV_LAND))
    assert out[-1].type == M.MAV_MISSION_UNSUPPORTED
    assert len(h.store.get(MissionType.MISSION)) == 1


def test_too_many_items_is_no_space() -> None:
    h = Harness()
    out = h.deliver(M.MAVLink_mission_count_message(1, 1, 5000, 0))
    assert out[0].type == M.MAV_MISSION_NO_SPACE


def test_request_beyond_the_list_is_invalid_sequence() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 1, 0))
    h.deliver(h.item(0))
    out = h.deliver(M.MAVLink_mission_request_int_message(1, 1, 7, 0))
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == M.MAV_MISSION_INVALID_SEQUENCE


def test_items_without_an_upload_are_denied() -> None:
    h = Harness()
    out = h.deliver(h.item(0))
    assert out[0].type == M.MAV_MISSION_DENIED


def test_a_second_gcs_is_refused_while_an_upload_is_under_way() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    other = M.MAVLink(None, srcSystem=254, srcComponent=190)
    frame = M.MAVLink_mission_count_message(1, 1, 2, 0).pack(other)
    h.service.handle(M.MAVLink(None).parse_char(frame), 0.0)
    assert h.sent[-1].type == M.MAV_MISSION_DENIED and h.sent[-1].target_system == 254
