"""The mission protocol's ground side, one transfer per boat, with its timeouts and retries.

Pure state machines (mavlink.io, mission protocol, "Timeouts and Retries"): each is given
the messages from its boat and the link time, and returns the messages to send; `update`
retransmits what went unanswered. A station runs one per boat side by side on one link, so
a fleet's uploads overlap instead of queueing.

Upload: MISSION_COUNT, then each item only when the boat asks for it (MISSION_REQUEST_INT,
or the legacy MISSION_REQUEST, answered in the INT form as the spec allows), until its
MISSION_ACK. Silence re-sends what we sent last: the COUNT before the first request (the
same COUNT restarts the boat's upload), the last item after it (a boat that missed our
item asks again; one that already acked repeats its final ACK for it).

Download: MISSION_REQUEST_LIST, MISSION_COUNT, one MISSION_REQUEST_INT per item in order
(copies of items already held are dropped), then our MISSION_ACK.

Each gives up after `MAX_RETRIES` silent timeouts in a row; any progress resets the count.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from autopilot_bridge.dialect import mavlink as M
from mission.items import MissionItem, item

TIMEOUT_S = 1.5
"""The spec's default for a missing reply; items go faster (`ITEM_TIMEOUT_S`)."""
ITEM_TIMEOUT_S = 0.5
MAX_RETRIES = 8
"""More than the spec's 5: a 57.6 kbit/s radio with 25 % loss needs them, and a give-up
costs an operator a whole new try."""
MISSION = M.MAV_MISSION_TYPE_MISSION


@dataclass
class Transfer:
    """What both directions share: the boat, the retry clock, the outcome."""

    target_system: int
    target_component: int = M.MAV_COMP_ID_AUTOPILOT1
    mission_type: int = MISSION
    deadline_s: float = 0.0
    retries: int = 0
    retransmissions: int = 0
    done: bool = False
    result: int | None = None
    """The MAV_MISSION_RESULT (ACCEPTED on success), or None after a give-up."""
    error: str = ""
    _last: list[object] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.done and self.result == M.MAV_MISSION_ACCEPTED

    def _mine(self, msg: object) -> bool:
        return (msg.get_srcSystem() == self.target_system  # type: ignore[attr-defined]
                and getattr(msg, "mission_type", MISSION) == self.mission_type)

    def _send(self, msgs: list[object], now_s: float, timeout_s: float) -> list[object]:
        self._last = msgs
        self.deadline_s = now_s + timeout_s
        return msgs

    def _finish(self, result: int | None, error: str = "") -> None:
        self.done, self.result, self.error = True, result, error

    def update(self, now_s: float) -> list[object]:
        """Re-send the last messages if their answer is overdue; give up after the retries."""
        if self.done or now_s < self.deadline_s:
            return []
        self.retries += 1
        if self.retries > MAX_RETRIES:
            self._finish(None, f"no answer from boat {self.target_system} after "
                               f"{MAX_RETRIES} retries")
            return []
        self.retransmissions += 1
        self.deadline_s = now_s + self._timeout_s()
        return list(self._last)

    def _timeout_s(self) -> float:
        return TIMEOUT_S


class Upload(Transfer):
    def __init__(self, target_system: int, items: list[MissionItem],
                 mission_type: int = MISSION) -> None:
        super().__init__(target_system, mission_type=mission_type)
        self.items = [it.with_seq(i) for i, it in enumerate(items)]
        self.sent_upto = -1
        """The highest item the boat has asked for."""

    def start(self, now_s: float) -> list[object]:
        return self._send([self._count()], now_s, TIMEOUT_S)

    def _count(self) -> object:
        return M.MAVLink_mission_count_message(self.target_system, self.target_component,
                                               len(self.items), self.mission_type)

    def _timeout_s(self) -> float:
        return ITEM_TIMEOUT_S if self.sent_upto >= 0 else TIMEOUT_S

    def handle(self, msg: object, now_s: float) -> list[object]:
        if self.done or not self._mine(msg):
            return []
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "MISSION_ACK":
            if msg.type == M.MAV_MISSION_ACCEPTED and self.sent_upto < len(self.items) - 1 \
                    and self.items:  # type: ignore[attr-defined]
                return []  # a stray ACK of an earlier operation, not of this one
            self._finish(msg.type, "" if msg.type == M.MAV_MISSION_ACCEPTED else  # type: ignore[attr-defined]
                         f"boat {self.target_system} refused the mission: "
                         f"{_result_name(msg.type)}")  # type: ignore[attr-defined]
            return []
        if kind not in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return []
        seq = msg.seq  # type: ignore[attr-defined]
        if not 0 <= seq < len(self.items):
            return []
        if seq > self.sent_upto:
            self.retries = 0  # progress
            self.sent_upto = seq
        return self._send([self._item_message(self.items[seq])], now_s, ITEM_TIMEOUT_S)

    def _item_message(self, it: MissionItem) -> object:
        return M.MAVLink_mission_item_int_message(
            self.target_system, self.target_component, it.seq, it.frame, it.command,
            it.current, it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x,
            it.y, it.z, self.mission_type)


class Download(Transfer):
    def __init__(self, target_system: int, mission_type: int = MISSION) -> None:
        super().__init__(target_system, mission_type=mission_type)
        self.count: int | None = None
        self.items: list[MissionItem] = []

    def start(self, now_s: float) -> list[object]:
        return self._send([M.MAVLink_mission_request_list_message(
            self.target_system, self.target_component, self.mission_type)], now_s, TIMEOUT_S)

    def _timeout_s(self) -> float:
        return ITEM_TIMEOUT_S if self.count is not None else TIMEOUT_S

    def _request(self, seq: int, now_s: float) -> list[object]:
        return self._send([M.MAVLink_mission_request_int_message(
            self.target_system, self.target_component, seq, self.mission_type)], now_s,
            ITEM_TIMEOUT_S)

    def _ack(self) -> object:
        return M.MAVLink_mission_ack_message(self.target_system, self.target_component,
                                             M.MAV_MISSION_ACCEPTED, self.mission_type)

    def handle(self, msg: object, now_s: float) -> list[object]:
        if self.done or not self._mine(msg):
            return []
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "MISSION_COUNT" and self.count is None:
            self.count = msg.count  # type: ignore[attr-defined]
            self.retries = 0
            if self.count == 0:
                self._finish(M.MAV_MISSION_ACCEPTED)
                return [self._ack()]
            return self._request(0, now_s)
        if kind == "MISSION_ACK" and self.count is None and msg.type != M.MAV_MISSION_ACCEPTED:  # type: ignore[attr-defined]
            self._finish(msg.type, f"boat {self.target_system} refused the download: "  # type: ignore[attr-defined]
                         f"{_result_name(msg.type)}")  # type: ignore[attr-defined]
            return []
        if kind == "MISSION_ITEM_INT" and self.count is not None \
                and msg.seq == len(self.items):  # type: ignore[attr-defined]
            m = msg
            self.items.append(item(m.seq, m.frame, m.command, m.param1, m.param2, m.param3,  # type: ignore[attr-defined]
                                   m.param4, m.x, m.y, m.z, m.current, m.autocontinue,  # type: ignore[attr-defined]
                                   self.mission_type))
            self.retries = 0
            if len(self.items) == self.count:
                self._finish(M.MAV_MISSION_ACCEPTED)
                return [self._ack()]
            return self._request(len(self.items), now_s)
        return []


def _result_name(result: int) -> str:
    e = M.enums["MAV_MISSION_RESULT"].get(result)
    return e.name if e is not None else str(result)


def _f32(v: float) -> object:
    """A float as MAVLink carries it (float32), NaN made comparable."""
    if math.isnan(v):
        return "nan"
    return struct.unpack("<f", struct.pack("<f", v))[0]


def wire_form(it: MissionItem) -> tuple:
    """The fields a download must return unchanged, as the wire carries them: params and z
    in float32, so a plan computed in float64 compares with what went over the air."""
    return (it.seq, it.frame, it.command, *(_f32(v) for v in (it.param1, it.param2,
                                                              it.param3, it.param4, it.z)),
            it.x, it.y, it.autocontinue)


def differences(sent: list[MissionItem], back: list[MissionItem]) -> list[str]:
    """What differs between the mission sent and the one downloaded back (empty: identical)."""
    if len(sent) != len(back):
        return [f"{len(back)} items back for {len(sent)} sent"]
    out = []
    for i, (a, b) in enumerate(zip(sent, back, strict=True)):
        if wire_form(a.with_seq(i)) != wire_form(b):
            out.append(f"item {i}: sent {wire_form(a.with_seq(i))}, back {wire_form(b)}")
    return out
