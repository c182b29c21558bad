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
        before = len(h.sent)
        h.service.update(t)
        assert [m.seq for m in h.sent[before:]] == [1]  # a stalled GCS: once, each timeout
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


# ------------------------------------------------------------ bad items
def jump_item(seq: int, target: float, repeats: float):  # type: ignore[no-untyped-def]
    return M.MAVLink_mission_item_int_message(1, 1, seq, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP,
                                              0, 1, target, repeats, 0, 0, 0, 0, 0, 0)


def upload(h: Harness, msgs: list, now_s: float = 0.0) -> list:
    out = h.deliver(M.MAVLink_mission_count_message(1, 1, len(msgs), 0), now_s)
    for m in msgs:
        out += h.deliver(m, now_s)
    return out


def acks(out: list) -> list[int]:
    return [m.type for m in out if m.get_type() == "MISSION_ACK"]


def test_jump_with_nan_target_as_last_item_gets_a_precise_ack() -> None:
    h = Harness()
    out = upload(h, [h.item(0), jump_item(1, math.nan, 1)])
    assert set(acks(out)) == {M.MAV_MISSION_INVALID_PARAM1}
    assert h.store.get(MissionType.MISSION) == []


def test_jump_with_nan_repeat_count_is_refused_before_it_can_run() -> None:
    h = Harness()
    out = upload(h, [jump_item(0, 1, math.nan), h.item(1)])
    assert set(acks(out)) == {M.MAV_MISSION_INVALID_PARAM2}
    assert h.store.get(MissionType.MISSION) == []


def legacy_item(seq: int, x: float, y: float, command: int = M.MAV_CMD_NAV_WAYPOINT):  # type: ignore[no-untyped-def]
    return M.MAVLink_mission_item_message(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, command,
                                          0, 1, 0, 0, 0, 0, x, y, 0, 0)


def test_legacy_item_outside_int32_is_refused_not_wrapped() -> None:
    h = Harness()
    out = upload(h, [legacy_item(0, 1e30, -96.339)])
    assert set(acks(out)) == {M.MAV_MISSION_INVALID_PARAM5_X}
    out = upload(h, [legacy_item(0, 30.619, math.nan)])
    assert set(acks(out)) == {M.MAV_MISSION_INVALID_PARAM6_Y}
    out = upload(h, [legacy_item(0, 30.619, -215.0)])  # 2.15e9 degE7 does not fit an int32
    assert set(acks(out)) == {M.MAV_MISSION_INVALID_PARAM6_Y}
    assert h.store.get(MissionType.MISSION) == []


def test_legacy_item_downloads_as_the_same_position() -> None:
    h = Harness()
    sent = legacy_item(0, 30.619, -96.339)
    out = upload(h, [sent])
    assert acks(out) == [M.MAV_MISSION_ACCEPTED]
    wire = M.MAVLink(None).parse_char(sent.pack(h.mav))  # float32, as it travelled
    got = h.deliver(M.MAVLink_mission_request_message(1, 1, 0, 0))[0]
    assert got.get_type() == "MISSION_ITEM"
    assert abs(got.x - wire.x) < 1e-6 and abs(got.y - wire.y) < 1e-6


# ------------------------------------------------------------ bad radio
def requests(out: list) -> list[int]:
    return [m.seq for m in out if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")]


def test_a_duplicate_item_is_ignored_and_asks_for_nothing() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    assert requests(h.deliver(h.item(0))) == [1]
    assert h.deliver(h.item(0)) == []  # the link doubled it: not an error, no extra request
    assert requests(h.deliver(h.item(1))) == [2]
    assert set(acks(h.deliver(h.item(2)))) == {M.MAV_MISSION_ACCEPTED}


def test_items_overtaking_a_lost_one_get_it_asked_for_once() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 5, 0))
    h.deliver(h.item(0))
    strays = [h.deliver(h.item(seq)) for seq in (2, 3, 4)]  # item 1 was lost
    assert [requests(o) for o in strays] == [[1], [], []]
    assert requests(h.deliver(h.item(1))) == [2]


def test_the_last_item_again_gets_the_final_ack_again_not_denied() -> None:
    h = Harness()
    out = upload(h, [h.item(0), h.item(1)], now_s=1.0)
    assert acks(out) == [M.MAV_MISSION_ACCEPTED]
    assert acks(h.deliver(h.item(1), now_s=1.3)) == [M.MAV_MISSION_ACCEPTED]
    assert h.deliver(h.item(0), now_s=1.4) == []  # a late duplicate: nothing to say
    assert h.replaced == [MissionType.MISSION]  # stored once


def test_a_repeated_count_mid_upload_does_not_restart_it() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    h.deliver(h.item(0))
    out = h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    assert requests(out) == [1]
    h.deliver(h.item(1))
    assert set(acks(h.deliver(h.item(2)))) == {M.MAV_MISSION_ACCEPTED}


def test_a_late_accepted_ack_from_a_download_does_not_cancel_an_upload() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 2, 0))
    h.deliver(h.item(0))
    h.deliver(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0))
    assert set(acks(h.deliver(h.item(1)))) == {M.MAV_MISSION_ACCEPTED}


def test_download_answers_a_repeated_request_again() -> None:
    h = Harness()
    upload(h, [h.item(0), h.item(1)])
    first = h.deliver(M.MAVLink_mission_request_int_message(1, 1, 0, 0))
    again = h.deliver(M.MAVLink_mission_request_int_message(1, 1, 0, 0))
    assert [m.seq for m in first] == [0] and 0 in [m.seq for m in again]


def test_requests_go_twice_once_the_link_is_measured_lossy() -> None:
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 10, 0), now_s=0.0)
    assert requests(h.deliver(h.item(0))) == [1]  # clean so far: once
    t = 0.0
    for seq in (1, 2):  # two items arrive only after a re-request: frames were lost
        t += ITEM_TIMEOUT_S
        h.service.update(t)
        assert not h.service.lossy or seq == 2
        h.deliver(h.item(seq), now_s=t)
    assert h.service.lossy
    assert requests(h.deliver(h.item(3), now_s=t)) == [4, 4]


class LossyChannel:
    """Seeded loss, duplication and reordering, one direction."""

    def __init__(self, rng, loss: float, dup: float = 0.05, reorder: float = 0.05) -> None:  # type: ignore[no-untyped-def]
        self.rng, self.loss, self.dup, self.reorder = rng, loss, dup, reorder
        self.queue: list = []

    def put(self, msg) -> None:  # type: ignore[no-untyped-def]
        if self.rng.random() < self.loss:
            return
        copies = 2 if self.rng.random() < self.dup else 1
        for _ in range(copies):
            if self.queue and self.rng.random() < self.reorder:
                self.queue.insert(len(self.queue) - 1, msg)
            else:
                self.queue.append(msg)

    def take(self) -> list:
        out, self.queue = self.queue, []
        return out


def gcs_upload_over(loss: float, seed: int, count: int = 200) -> bool:
    """Upload through a lossy link to a GCS that answers requests as MAVSDK does.

    The GCS sends an item only when asked, each at most 5 times; it resends COUNT
    every 1.5 s until the first request comes; it gives up after 5 s with no request.
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    up, down = LossyChannel(rng, loss), LossyChannel(rng, loss)
    h = Harness()
    h.service._send = down.put  # type: ignore[method-assign]
    items = [h.item(i) for i in range(count)]
    sends = [0] * count
    t = last_request_s = count_sent_s = 0.0
    count_msg = M.MAVLink_mission_count_message(1, 1, count, 0)
    up.put(count_msg)
    while t - last_request_s < 5.0:
        if sum(sends) == 0 and t - count_sent_s >= 1.5:
            up.put(count_msg)
            count_sent_s = t
        for msg in up.take():
            h.deliver(msg, t)
        for msg in down.take():
            if msg.get_type() == "MISSION_ACK":
                return msg.type == M.MAV_MISSION_ACCEPTED
            last_request_s = t
            if sends[msg.seq] >= 5:
                return False
            sends[msg.seq] += 1
            up.put(items[msg.seq])
        t += 0.02
        h.service.update(t)
    return False


def test_upload_through_a_lossy_link_mostly_succeeds() -> None:
    """At 10 % loss each way (and 5 % duplication and reordering), 20 seeded tries."""
    done = sum(gcs_upload_over(0.10, seed) for seed in range(20))
    assert done >= 19
