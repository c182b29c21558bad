"""The mission microservice as a pure state machine: messages in, replies out, on a fake clock."""

from __future__ import annotations

import heapq
import math

import numpy as np

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.mission_service import (
    BURST_SPACING_S,
    FINAL_ACK_COPIES,
    FINAL_ACK_DELAY_S,
    FIRST_RETRY_S,
    ITEM_GIVE_UP_S,
    ITEM_TIMEOUT_S,
    PUSH_S,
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


def test_request_is_retransmitted_on_its_timers_then_cancelled() -> None:
    """The first item is asked again every 0.5 s (MAVSDK's own timer; the spec's 1.5 s
    let MAVSDK give up first); later items every 250 ms (no round trip measured yet), and
    the upload let go 3 s (12 spec timeouts) without progress."""
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 2, 0), now_s=0.0)
    h.service.update(FIRST_RETRY_S - 0.01)
    assert len(h.sent) == 1  # not yet
    h.service.update(FIRST_RETRY_S)
    assert len(h.sent) == 2 and h.sent[1].seq == 0
    h.deliver(h.item(0), now_s=2.0)
    assert h.sent[-1].seq == 1
    h.service.update(2.0 + ITEM_TIMEOUT_S - 0.01)
    assert h.sent[-1].seq == 1 and len(h.sent) == 3  # not yet
    t, retries = 2.0 + ITEM_TIMEOUT_S, 0
    while h.sent[-1].get_type() != "MISSION_ACK":
        before = len(h.sent)
        for k in range(3):  # a retry: the one before, then the one wanted twice, spaced
            h.service.update(t + k * BURST_SPACING_S)
        if h.sent[-1].get_type() == "MISSION_ACK":
            break
        assert [m.seq for m in h.sent[before:]] == [0, 1, 1]
        retries += 1
        t = h.service.upload.deadline_s  # type: ignore[union-attr]
    assert retries == ITEM_GIVE_UP_S // (ITEM_TIMEOUT_S + 2 * BURST_SPACING_S)
    assert ITEM_GIVE_UP_S < t - 2.0 < ITEM_GIVE_UP_S + ITEM_TIMEOUT_S + 0.02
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


def lossy_service(h: Harness) -> None:
    h.service.loss_estimate = 0.5  # as retries that worked would have measured it


def test_requests_go_once_even_on_a_lossy_link_but_the_final_ack_goes_several_times() -> None:
    """Seen with MAVSDK through the emulator: the second copy of a request, held back,
    reached it after it had sent the next item and moved its cursor back; and a lost
    final ACK is never asked for again (MAVSDK resends items only when asked)."""
    h = Harness()
    lossy_service(h)
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    assert requests(h.deliver(h.item(0))) == [1]
    assert requests(h.deliver(h.item(1))) == [2]
    assert acks(h.deliver(h.item(2))) == []  # held back a moment: see the next test
    before = len(h.sent)
    h.service.update(FINAL_ACK_DELAY_S)
    assert acks(h.sent[before:]) == [M.MAV_MISSION_ACCEPTED] * FINAL_ACK_COPIES
    clean = Harness()
    assert acks(upload(clean, [clean.item(0)])) == [M.MAV_MISSION_ACCEPTED]  # clean: once


def test_a_late_request_before_the_final_ack_gets_the_gcs_cursor_walked_to_the_end() -> None:
    """Seen in the MAVSDK model at 25 % loss: a late copy of our request for item 3 (of 5)
    reached MAVSDK after item 4 had gone and moved its cursor back to 4; an ACK then is a
    protocol error to it. On a lossy link the final ACK waits, the old item it sends
    back tells us, and the vehicle walks it to the end (asking again on its timer) before
    the ACK goes."""
    h = Harness()
    lossy_service(h)
    h.deliver(M.MAVLink_mission_count_message(1, 1, 5, 0))
    for seq in range(5):
        h.deliver(h.item(seq), 0.0)
    assert len(h.store.get(MissionType.MISSION)) == 5  # stored: the ACK alone waits
    assert requests(h.deliver(h.item(3), 0.01)) == [4]  # its cursor is at 4: ask for 4
    before = len(h.sent)
    h.service.update(0.01 + ITEM_TIMEOUT_S)  # that request was lost: again, no ACK yet
    assert requests(h.sent[before:]) == [4] and acks(h.sent[before:]) == []
    assert acks(h.deliver(h.item(4), 0.3)) == []  # at the end again: the ACK is due
    before = len(h.sent)
    h.service.update(0.3 + FINAL_ACK_DELAY_S)
    assert acks(h.sent[before:]) == [M.MAV_MISSION_ACCEPTED] * FINAL_ACK_COPIES


def test_an_old_item_again_walks_a_gcs_cursor_forward() -> None:
    """Seen with MAVSDK at 0 % loss: a late copy of request 48 reached it after it had
    sent item 49; it sent 48 again and ignored our request for 50 ("sequence incorrect")
    until it gave up. The old item tells where its cursor is: ask from there, in turn."""
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 6, 0))
    for seq in range(4):
        h.deliver(h.item(seq))  # the vehicle now asks for 4
    assert requests(h.deliver(h.item(2))) == [3]  # its cursor is at 3: ask for 3
    assert requests(h.deliver(h.item(3))) == [4]  # then, in turn, the one we need
    assert requests(h.deliver(h.item(3))) == []  # a mere duplicate asks nothing
    assert requests(h.deliver(h.item(4))) == [5]
    assert set(acks(h.deliver(h.item(5)))) == {M.MAV_MISSION_ACCEPTED}


def test_an_upload_survives_one_item_lost_more_often_than_the_gcs_resends_it() -> None:
    """MAVSDK sends one item at most 5 times (a request behind its cursor, or its own
    0.5 s timeout, counts one), and starts counting again only when asked for the item
    at its cursor: the vehicle's retry asks for the one before first, so six losses of
    the same item in a row do not end the upload."""
    h = Harness()
    items = [h.item(i) for i in range(3)]
    to_vehicle: list = []
    gcs = MavsdkUploader(items, to_vehicle.append)
    lost = 0
    t = 0.0
    while gcs.result is None and t < 30.0:
        before = len(h.sent)
        for msg in to_vehicle[:]:
            to_vehicle.remove(msg)
            if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 1 and lost < 6:
                lost += 1  # the radio loses item 1, six times
                continue
            h.deliver(msg, t)
        h.service.update(t)
        for reply in h.sent[before:]:
            gcs.receive(reply, t)
        t = round(t + 0.05, 6)
        gcs.tick(t)
    assert lost == 6 and gcs.result is True
    assert len(h.store.get(MissionType.MISSION)) == 3


def test_the_same_count_after_a_stall_starts_the_upload_again() -> None:
    """Seen with MAVSDK: it gave up at item 58 and began again with the same COUNT; the
    vehicle took it for a repeat and asked for 58, which MAVSDK (at 0) ignored."""
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0), now_s=0.0)
    h.deliver(h.item(0), now_s=0.0)
    h.deliver(h.item(1), now_s=0.0)
    h.service.update(ITEM_TIMEOUT_S)  # item 2 does not come: a retry
    count = M.MAVLink_mission_count_message(1, 1, 3, 0)
    assert requests(h.deliver(count, ITEM_TIMEOUT_S)) == [0]
    for seq in range(3):
        out = h.deliver(h.item(seq), ITEM_TIMEOUT_S)
    assert set(acks(out)) == {M.MAV_MISSION_ACCEPTED}


def test_a_quiet_download_on_a_lossy_link_pushes_the_last_item_and_the_next() -> None:
    """MAVSDK asks for an item 5 times, 0.5 s apart, and takes the one it wants whenever
    it comes: at 25 % loss each way its own retries end one download in four."""
    h = Harness()
    upload(h, [h.item(i) for i in range(5)])
    lossy_service(h)
    h.service.rtt_s = None  # no round trip measured: the spec's 250 ms
    answer = h.deliver(M.MAVLink_mission_request_int_message(1, 1, 1, 0), 0.0)
    assert [m.seq for m in answer if m.get_type() == "MISSION_ITEM_INT"] == [1, 1]
    before = len(h.sent)
    h.service.update(PUSH_S - 0.01)
    assert len(h.sent) == before  # not yet
    h.service.update(PUSH_S)
    assert [m.seq for m in h.sent[before:]] == [1, 2]
    before = len(h.sent)
    h.service.update(2 * PUSH_S)
    assert [m.seq for m in h.sent[before:]] == [1, 2, 3]  # one more each time
    h.deliver(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0), 2 * PUSH_S)
    before = len(h.sent)
    h.service.update(5 * PUSH_S)
    assert len(h.sent) == before  # it spoke: no more pushes


def test_pushes_follow_the_measured_round_trip() -> None:
    """A download's round trip (our answer to the next request) sets the push timer:
    3 x 10 ms + 30 ms, no less than 80 ms, rather than 250 ms."""
    h = Harness()
    upload(h, [h.item(i) for i in range(5)])
    lossy_service(h)
    h.service.rtt_s = None
    h.deliver(M.MAVLink_mission_request_int_message(1, 1, 0, 0), 0.0)
    h.deliver(M.MAVLink_mission_request_int_message(1, 1, 1, 0), 0.01)
    assert h.service.rtt_s == 0.01
    before = len(h.sent)
    h.service.update(0.01 + 0.079)
    assert len(h.sent) == before
    h.service.update(0.01 + 0.08)
    assert [m.seq for m in h.sent[before:]] == [1, 2]


def test_a_download_on_a_clean_link_pushes_nothing() -> None:
    h = Harness()
    upload(h, [h.item(0), h.item(1)])
    h.deliver(M.MAVLink_mission_request_int_message(1, 1, 0, 0), 0.0)
    before = len(h.sent)
    h.service.update(10 * PUSH_S)
    assert len(h.sent) == before


class LossyChannel:
    """One direction of a bad radio, as sim/link_emulator.py with `corral bench --lossy`'s
    settings: seeded loss, duplication, jitter, and reordering (a datagram held back past
    the ones behind it), on a clock."""

    def __init__(self, rng, loss: float, dup: float = 0.05, reorder: float = 0.05,  # type: ignore[no-untyped-def]
                 delay_s: float = 0.005, hold_s: float = 0.02, jitter_s: float = 0.002) -> None:
        self.rng, self.loss, self.dup, self.reorder = rng, loss, dup, reorder
        self.delay_s, self.hold_s, self.jitter_s = delay_s, hold_s, jitter_s
        self.now_s = 0.0
        self.queue: list = []
        self.n = 0

    def put(self, msg) -> None:  # type: ignore[no-untyped-def]
        lost, dup, reorder, *jitter = self.rng.random(5)
        if lost < self.loss:
            return
        for copy in range(2 if dup < self.dup else 1):
            # Each copy its own jitter, as the emulator: two datagrams sent back to back
            # arrive in either order half the time.
            t = self.now_s + self.delay_s + self.jitter_s * jitter[copy]
            if copy == 0 and reorder < self.reorder:
                t += self.hold_s
            self.n += 1
            heapq.heappush(self.queue, (t, self.n, msg))

    def take(self, now_s: float) -> list:
        self.now_s = now_s
        out = []
        while self.queue and self.queue[0][0] <= now_s:
            out.append(heapq.heappop(self.queue)[2])
        return out


class MavsdkUploader:
    """MAVSDK's mission upload client, rule for rule (MAVSDK cpp/src/mavsdk/core/
    mavlink_mission_transfer_client.cpp, UploadWorkItem): it sends an item only when
    asked; a request beyond its cursor is ignored; a request behind it moves the cursor
    back; each send or 0.5 s timeout counts one of 5 retries, reset only by a request
    for the item at the cursor; an ACCEPTED ACK is success only with the cursor at the
    end."""

    TIMEOUT_S, RETRIES = 0.5, 5

    def __init__(self, items: list, send) -> None:  # type: ignore[no-untyped-def]
        self.items, self.send = items, send
        self.next = 0
        self.retries = 0
        self.sending_count = True
        self.result: bool | None = None
        self.deadline_s = self.TIMEOUT_S
        self._send_count()

    def _send_count(self) -> None:
        self.send(M.MAVLink_mission_count_message(1, 1, len(self.items), 0))
        self.retries += 1

    def receive(self, msg, now_s: float) -> None:  # type: ignore[no-untyped-def]
        kind = msg.get_type()
        if kind == "MISSION_ACK":
            self.result = msg.type == M.MAV_MISSION_ACCEPTED and self.next == len(self.items)
            return
        if kind != "MISSION_REQUEST_INT":
            return
        self.sending_count = False
        if self.next < msg.seq:
            return  # "sequence incorrect": ignored, the timer keeps running
        if self.next > msg.seq:
            if self.retries >= self.RETRIES:
                self.result = False
                return
        else:
            self.retries = 0
        self.deadline_s = now_s + self.TIMEOUT_S
        self.next = msg.seq
        self.send(self.items[self.next])
        self.next += 1
        self.retries += 1

    def tick(self, now_s: float) -> None:
        if self.result is not None or now_s < self.deadline_s:
            return
        if self.retries >= self.RETRIES:
            self.result = False
            return
        self.deadline_s = now_s + self.TIMEOUT_S
        if self.sending_count:
            self._send_count()
        else:
            self.retries += 1


class MavsdkDownloader:
    """MAVSDK's mission download client (DownloadWorkItem): it asks for the item at its
    cursor, takes only that one, and asks again after 0.5 s of silence (any item heard
    restarts the timer), at most 5 times an item; a COUNT restarts the cursor at 0."""

    TIMEOUT_S, RETRIES = 0.5, 5

    def __init__(self, send) -> None:  # type: ignore[no-untyped-def]
        self.send = send
        self.items: list = []
        self.next = 0
        self.expected = -1
        self.result: list | None = None
        self.failed = False
        self.retries = 1
        self.deadline_s = self.TIMEOUT_S
        send(M.MAVLink_mission_request_list_message(1, 1, 0))

    def _request(self) -> None:
        self.send(M.MAVLink_mission_request_int_message(1, 1, self.next, 0))
        self.retries += 1

    def receive(self, msg, now_s: float) -> None:  # type: ignore[no-untyped-def]
        if self.result is not None or self.failed:
            return  # done: its result went to the caller already
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self.deadline_s = now_s + self.TIMEOUT_S
            self.next, self.retries, self.expected = 0, 0, msg.count
            self._request()
        elif kind == "MISSION_ITEM_INT":
            self.deadline_s = now_s + self.TIMEOUT_S
            if msg.seq != self.next:
                return
            self.items.append(msg)
            if self.next + 1 == self.expected:
                self.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0))
                self.result = self.items
            else:
                self.next, self.retries = msg.seq + 1, 0
                self._request()

    def tick(self, now_s: float) -> None:
        if self.result is not None or self.failed or now_s < self.deadline_s:
            return
        if self.retries >= self.RETRIES:
            self.failed = True
            return
        self.deadline_s = now_s + self.TIMEOUT_S
        if self.expected < 0:
            self.retries += 1
            self.send(M.MAVLink_mission_request_list_message(1, 1, 0))
        else:
            self._request()


def over_lossy_link(h: Harness, loss: float, seed: int, start, done, limit_s: float = 120.0):  # type: ignore[no-untyped-def]
    """Run a MAVSDK-like client (`start(send)`) against the service through a lossy link."""
    rng = np.random.default_rng(seed)
    up, down = LossyChannel(rng, loss), LossyChannel(rng, loss)
    h.service._send = down.put  # type: ignore[method-assign]
    client = start(up.put)
    t = 0.0
    while not done(client) and t < limit_s:
        t = round(t + 0.002, 6)
        for msg in up.take(t):
            h.deliver(msg, t)
        for msg in down.take(t):
            client.receive(msg, t)
        client.tick(t)
        h.service.update(t)
    return client


def mavsdk_upload_over(loss: float, seed: int, count: int = 200) -> bool:
    h = Harness()
    items = [h.item(i) for i in range(count)]
    client = over_lossy_link(h, loss, seed, lambda send: MavsdkUploader(items, send),
                             lambda c: c.result is not None)
    return bool(client.result) and len(h.store.get(MissionType.MISSION)) == count


def mavsdk_download_over(loss: float, seed: int, count: int = 200) -> bool:
    h = Harness()
    items = [h.item(i) for i in range(count)]
    upload(h, items)
    h.service.loss_estimate = loss  # as a lossy upload before it would have measured
    client = over_lossy_link(h, loss, seed, MavsdkDownloader,
                             lambda c: c.result is not None or c.failed)
    got = client.result or []
    return [(m.seq, m.x) for m in got] == [(m.seq, m.x) for m in items]


def test_mavsdk_uploads_through_a_lossy_link() -> None:
    """5 % duplication and reordering each way, and loss: 20 seeded tries per rate.

    Before the cursor walk and the retry rules, 11/20 at 0 % loss and 0/20 at 10 %
    (real MAVSDK through sim/link_emulator.py: 3/5 at 0 %, 1/5 at 2 %). With the
    emulator's per-datagram jitter modelled and back-to-back retry requests: 18 of 40
    seeds at 25 % (real MAVSDK: 1/5); spaced 5 ms apart: 33 of 40 (18 of these 20)."""
    assert sum(mavsdk_upload_over(0.0, seed) for seed in range(20)) == 20
    assert sum(mavsdk_upload_over(0.10, seed) for seed in range(20)) >= 18
    assert sum(mavsdk_upload_over(0.25, seed) for seed in range(20)) >= 16


def test_mavsdk_downloads_through_a_lossy_link() -> None:
    """Before the vehicle pushed on silence, 13/20 at 25 % loss."""
    assert sum(mavsdk_download_over(0.0, seed) for seed in range(20)) == 20
    assert sum(mavsdk_download_over(0.10, seed) for seed in range(20)) == 20
    assert sum(mavsdk_download_over(0.25, seed) for seed in range(20)) >= 16


def test_the_next_item_is_asked_for_before_this_one_is_checked() -> None:
    """Clean loopback: the GCS prepares the next item while the vehicle checks this one
    (100 items: 2.2x the C++ reference's upload time before). A refused item still ends
    the upload with its precise result, and the item that request brought gets nothing."""
    h = Harness()
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, 0))
    h.deliver(h.item(0))
    out = h.deliver(jump_item(1, math.nan, 1))
    assert [m.get_type() for m in out][:2] == ["MISSION_REQUEST_INT", "MISSION_ACK"]
    assert out[0].seq == 2 and out[1].type == M.MAV_MISSION_INVALID_PARAM1
    assert h.deliver(h.item(2)) == []
    assert h.store.get(MissionType.MISSION) == []


def _fence_vertex(h: Harness, seq: int, count: int, lat_e7: int, lon_e7: int):  # type: ignore[no-untyped-def]
    return M.MAVLink_mission_item_int_message(
        1, 1, seq, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 0, 1,
        count, 0, 0, 0, lat_e7, lon_e7, 0, M.MAV_MISSION_TYPE_FENCE)


def test_a_fence_that_makes_no_zone_is_refused_at_upload_and_the_old_one_kept() -> None:
    """Three vertices on one line enclose no water: refused with MAV_MISSION_INVALID and
    the reason, not stored to be reported "not enforced" later."""
    h = Harness()
    good = [(306190000, -963390000), (306200000, -963390000), (306200000, -963380000)]
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, M.MAV_MISSION_TYPE_FENCE))
    for seq, (lat, lon) in enumerate(good):
        out = h.deliver(_fence_vertex(h, seq, 3, lat, lon))
    assert out[-1].type == M.MAV_MISSION_ACCEPTED
    line = [(306190000, -963390000), (306195000, -963390000), (306200000, -963390000)]
    h.deliver(M.MAVLink_mission_count_message(1, 1, 3, M.MAV_MISSION_TYPE_FENCE))
    for seq, (lat, lon) in enumerate(line):
        out = h.deliver(_fence_vertex(h, seq, 3, lat, lon))
    assert out[-1].get_type() == "MISSION_ACK" and out[-1].type == M.MAV_MISSION_INVALID
    assert [(i.x, i.y) for i in h.store.get(MissionType.FENCE)] == good
    assert any(t.startswith("Fence refused") and "encloses no water" in t for t in h.texts)
