"""The MAVLink mission microservice (vehicle side) for mission, fence and rally lists.

A protocol state machine with no I/O: it is handed messages and the link-level
time (wall time, so a fast simulation never confuses a real GCS) and sends replies
through a callback. Uploads go to a staging list that replaces the stored one only
when every item has arrived and passed its checks, so a failed or cancelled upload
leaves the previous mission in place.

Built for a bad radio (mavlink.io, mission protocol, "Timeouts and Retries"), and for
the GCS clients as they are, MAVSDK's above all (its mission transfer client sends an
item only when asked, ignores a request beyond its cursor, moves the cursor back on a
request behind it, and gives up after 5 sends of one item or 5 silent 0.5 s timeouts; a
request for the item at its cursor restarts that count). The vehicle re-requests on its
own timer (the first item every 0.5 s, MAVSDK's own period; later ones on the measured
round trip, at most the spec's 250 ms; let go after 7.5 s and 3 s without progress) and
each retry asks for the item before first and the wanted one twice, 5 ms apart (back to
back, a link's jitter swaps them); an item already accepted that arrives again means
the GCS's cursor sits just after it, so the vehicle walks it forward item by item; an
item from beyond the one expected gets the expected one re-requested once; the same
COUNT during a stall starts the upload again. Requests otherwise go once: a late second
copy moves MAVSDK's cursor back. When the service's own retry count says the link loses
frames, the final ACK waits a moment (a late request that moved the GCS back is walked
to the end first) and goes several times (nothing asks for it again), each downloaded
item goes twice, and a download gone quiet is pushed on (the last item again and the
ones after it). On a clean link nothing goes twice: a naive client reads a stray second
ACK as the answer to its next operation. The estimate learns only from losses that a
retry recovered, so a GCS that merely stalls does not count.

Each item is asked for before it is checked, and checked and encoded for the mission
file as it arrives (`MissionStore.check_ahead`): on a clean link the GCS prepares the
next item meanwhile, and the ACK waits only for the durable write. The write stays on
the loop thread: the ACK must report what reached the disk, and a worker's result would
come back at the loop's next turn, up to a control tick later.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot_bridge.dialect import mavlink
from autopilot_bridge.param_service import notice_severity
from companion.fence import Fence, FenceError
from mission.items import (
    DO_SET_HOME,
    GLOBAL_FRAMES,
    INT32_MAX,
    INT32_MIN,
    POSITIONED_COMMANDS,
    MissionItem,
    MissionResult,
    MissionType,
    check_item,
    check_plan,
)
from mission.store import MissionStore, MissionStoreError
from params import StateWriteError

DEFAULT_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5
"""Re-requests of the first item before the vehicle gives up (the spec's 5)."""
ITEM_MAX_RETRIES = 12
"""Re-requests of a later item without progress, at the spec's 250 ms. More than 5: the
GCS counts its own budget (MAVSDK: 5 sends of one item), and the vehicle must never be
the first to give up, or at 25 % loss each way one item in 140 would end an upload."""
ITEM_GIVE_UP_S = ITEM_MAX_RETRIES * ITEM_TIMEOUT_S
"""The same as a time, whatever the retry timer: the upload ends after this without progress."""
FIRST_RETRY_S = 0.5
"""The wait for the first item, shorter than the spec's 1.5 s: MAVSDK spends one of its 5
sends of item 0 on each silent 0.5 s, so at 1.5 s and 3 s it would have given up (and a
duplicate request of item 0 costs any GCS only a duplicate item, which we ignore)."""
FIRST_GIVE_UP_S = MAX_RETRIES * DEFAULT_TIMEOUT_S
"""A GCS silent this long after its COUNT is let go (the spec's 5 retries of 1.5 s)."""
RTT_GAIN = 0.125
RTT_RETRY_FACTOR = 3.0
RTT_RETRY_MARGIN_S = 0.03  # a reordered datagram is held back about this long
ITEM_RETRY_MIN_S = 0.08
BURST_SPACING_S = 0.005  # above the emulator's 2 ms jitter, below a 10 ms control tick
FINAL_ACK_COPIES = 4  # on a lossy link: 25 % loss leaves 1 in 256 GCSs without an answer
MAX_ITEMS = 1000
MISSION_TYPE_ALL = mavlink.MAV_MISSION_TYPE_ALL
FINAL_ACK_DELAY_S = 0.06
"""On a lossy link, how long the final ACK waits for late copies of our requests to
arrive first (the emulator holds a reordered datagram 20 ms; a radio's worst, more)."""
FINAL_ACK_WINDOW_S = DEFAULT_TIMEOUT_S * (MAX_RETRIES + 1)
"""How long after an upload the last item arriving again gets the final ACK repeated."""
PUSH_S = ITEM_TIMEOUT_S
"""On a lossy link, silence this long after a download answer has the next item pushed."""
MAX_PUSHES = 8  # of PUSH_S: after 2 s a GCS that went away is let go
MAX_PUSH_AHEAD = 8  # items a push sends beyond the last one asked for
LOSS_GAIN = 0.1  # weight of one request's fate in the running loss estimate
LOSSY_ABOVE = 0.1  # estimated share of lost round trips above which answers go twice
LOSSY_BELOW = 0.05  # ... and below which they go once again


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: MissionType
    count: int
    items: list[MissionItem] = field(default_factory=list)
    use_int: bool = True
    deadline_s: float = 0.0
    retries: int = 0
    rerequested: int = -1
    """The seq last re-requested because a later one came first: asked again only once."""
    asked: int = 0
    """The seq last requested: below `len(items)` while walking the GCS's cursor forward."""
    chain: range = range(0)
    """The items before `asked` asked for on the last retry: their answers ask nothing."""
    silent: int = 0
    """Retries in a row with no item heard at all."""
    asked_s: float = 0.0
    """When `asked` was last requested (the round-trip sample's start)."""
    progress_s: float = 0.0
    """When an item last came that moved the upload on."""
    burst: list[int] = field(default_factory=list)
    """The requests of a retry still to send, `BURST_SPACING_S` apart."""
    burst_due_s: float = 0.0


@dataclass
class _Download:
    """The item last sent in a download, pushed again with the next one on silence."""

    partner: tuple[int, int]
    mission_type: MissionType
    seq: int
    deadline_s: float
    until_s: float
    """After this the GCS is taken to have gone: no more pushes."""
    pushes: int = 0


@dataclass
class _Finished:
    """An upload that has ended, kept to answer a repeat of its last item."""

    partner: tuple[int, int]
    mission_type: MissionType
    last_seq: int
    until_s: float
    ack_due_s: float | None = None
    """On a lossy link, when the held-back final ACK goes (None: sent, or walking)."""
    asked: int = -1
    """While walking the GCS's cursor to the end after a late request: the seq asked."""
    walk_due_s: float = 0.0
    """When that request goes again if its item has not come."""
    use_int: bool = True


class MissionService:
    def __init__(
        self, store: MissionStore, system_id: int, component_id: int,
        send: Callable[[object], None], statustext: Callable[[int, str], None],
        on_replaced: Callable[[MissionType], None],
        on_set_current: Callable[[int], bool],
        home_item: Callable[[], MissionItem | None],
    ) -> None:
        self.store = store
        self.system_id = system_id
        self.component_id = component_id
        self._send = send
        self._statustext = statustext
        self._on_replaced = on_replaced
        self._on_set_current = on_set_current
        self._home_item = home_item
        self.upload: _Upload | None = None
        self._finished: _Finished | None = None
        self._last_ack: tuple[tuple[int, int], int, int] | None = None  # partner, type, result
        self.rtt_s: float | None = None
        """Smoothed round trip of an upload's request and item (None: not measured yet)."""
        self.loss_estimate = 0.0
        self._lossy = False
        """Running share of round trips (request to answer) that needed a retry."""
        self._last_download: tuple[tuple[int, int], int, int] | None = None  # partner, type, seq
        self._download: _Download | None = None
        self._answered_s = 0.0  # when the last download request was answered
        self._pushed = False  # ... and whether pushes followed (no round-trip sample then)
        self._now_s = 0.0  # the time of the message or update being handled
        self.say_notices()

    def say_notices(self) -> None:
        """What went wrong with the mission file on start: at boot and on every download."""
        for n in self.store.notices:
            self._statustext(notice_severity(n), n.short)

    @property
    def lossy(self) -> bool:
        """With hysteresis: at 10 % loss each way the estimate wanders about the threshold,
        and a download that stopped pushing mid-way was left to MAVSDK's 5 requests."""
        if self.loss_estimate > LOSSY_ABOVE:
            self._lossy = True
        elif self.loss_estimate < LOSSY_BELOW:
            self._lossy = False
        return self._lossy

    def _sample_rtt(self, rtt_s: float) -> None:
        """Smoothed round trip, request to item (RFC 6298's gain), from first answers only."""
        self.rtt_s = rtt_s if self.rtt_s is None else self.rtt_s + RTT_GAIN * (rtt_s - self.rtt_s)

    def _item_timeout_s(self) -> float:
        """How long to wait for a later item: the spec's 250 ms, or less on a link whose
        round trip is known. MAVSDK spends one of its 5 sends of an item on each of our
        re-requests that arrive, and one on each 0.5 s without one: more rounds in the
        same time leave more chances before it gives up."""
        if self.rtt_s is None:
            return ITEM_TIMEOUT_S
        return min(ITEM_TIMEOUT_S, max(ITEM_RETRY_MIN_S, RTT_RETRY_FACTOR * self.rtt_s
                                       + RTT_RETRY_MARGIN_S))


    def _sample_loss(self, lost: bool) -> None:
        self.loss_estimate += LOSS_GAIN * (float(lost) - self.loss_estimate)

    def _send_answer(self, msg: object) -> None:
        """A reply the peer waits on: twice on a link measured lossy."""
        self._send(msg)
        if self.lossy:
            self._send(msg)

    @property
    def busy(self) -> bool:
        return self.upload is not None or self._download is not None

    def handle(self, msg: object, now_s: float) -> bool:
        name = _HANDLERS.get(msg.get_type())  # type: ignore[attr-defined]
        if name is None:
            return False
        handler = getattr(self, name)
        if (msg.target_system != self.system_id  # type: ignore[attr-defined]
                or msg.target_component not in (0, self.component_id)):  # type: ignore[attr-defined]
            return True
        self._now_s = now_s
        d = self._download
        if d is not None and d.partner == _partner(msg):
            self._download = None  # it spoke: its own answer (or a new operation) follows
        handler(msg, now_s)
        return True

    # ------------------------------------------------------------- upload
    def _count(self, msg: object, now_s: float) -> None:
        partner = _partner(msg)
        mtype = _mission_type(msg)
        if mtype is None:
            self._send_ack(partner, MissionResult.UNSUPPORTED, msg.mission_type)  # type: ignore[attr-defined]
            return
        if self.upload is not None and self.upload.partner != partner:
            self._send_ack(partner, MissionResult.DENIED, mtype)
            self._statustext(mavlink.MAV_SEVERITY_WARNING, "Mission upload refused: busy")
            return
        count = msg.count  # type: ignore[attr-defined]
        if count > MAX_ITEMS:
            self.upload = None
            self._send_ack(partner, MissionResult.NO_SPACE, mtype)
            self._statustext(mavlink.MAV_SEVERITY_ERROR,
                             f"Mission refused: {count} items, max {MAX_ITEMS}")
            return
        if count == 0:
            self.upload = None
            self._commit(mtype, [], partner)
            return
        up = self.upload
        if (up is not None and (up.mission_type, up.count) == (mtype, count)
                and (not up.items or up.retries == 0)):
            # The same COUNT again, before any item or while items flow: the GCS missed
            # our first request, or the link duplicated it. Ask again for what we need.
            # The same COUNT while we wait in vain is a GCS that gave up and starts over.
            self._request_next(now_s, self._item_timeout_s() if up.items
                               else FIRST_RETRY_S)
            return
        self._finished = None
        self.upload = _Upload(partner, mtype, count, progress_s=now_s)
        self._request_next(now_s, FIRST_RETRY_S)

    def _item(self, msg: object, now_s: float) -> None:
        up = self.upload
        partner = _partner(msg)
        mtype = _mission_type(msg)
        seq = msg.seq  # type: ignore[attr-defined]
        if up is None or up.partner != partner:
            if up is None:
                self._item_after_upload(partner, mtype, seq, now_s)
            return
        if mtype != up.mission_type:
            return
        if msg.get_type() == "MISSION_ITEM":  # type: ignore[attr-defined]
            up.use_int = False
        up.silent = 0
        expected = len(up.items)
        if seq < expected:
            # Already have it. A GCS that sends only what it is asked for (MAVSDK) moves
            # its cursor back to seq + 1 when a late copy of an old request reaches it,
            # and then ignores any request beyond that cursor. So an old item heard
            # means "my cursor is at seq + 1": walk it forward one item at a time, each
            # request the one at its cursor, up to the item we need. The answer to our
            # own step (seq == asked) takes the next step; a duplicate of the item just
            # before the one asked for asks nothing.
            if seq == up.asked or (seq + 1 < up.asked and seq not in up.chain):
                up.retries = 0  # it answered: the link is alive
                up.progress_s = now_s
                self._request_seq(seq + 1, now_s, self._item_timeout_s())
            return
        if up.asked < expected:
            return  # walking: a late item beyond the step; the walk comes back to it
        if seq > expected:
            # One we asked for was lost and a later one overtook it: ask again, once.
            if up.rerequested != expected:
                up.rerequested = expected
                self._request_next(now_s, self._item_timeout_s())
            return
        self._sample_loss(up.retries > 0)  # a retry that worked: a frame was lost
        if up.retries == 0 and seq == up.asked:
            self._sample_rtt(now_s - up.asked_s)  # unambiguous: asked once, answered
        up.retries = 0
        up.progress_s = now_s
        up.chain = range(0)
        if seq + 1 < up.count:
            # Ask for the next one first: this item's checks then run while the GCS
            # answers, not before it is asked. A refusal below ends the upload, and
            # the item that request brings gets no answer (see `_item_after_upload`).
            self._request_seq(seq + 1, now_s, self._item_timeout_s())
        item = _from_message(msg)
        result = item if isinstance(item, MissionResult) else check_item(item, up.mission_type)
        if result is not MissionResult.ACCEPTED:
            self._end(up, result, now_s)
            self._statustext(mavlink.MAV_SEVERITY_ERROR,
                             f"Mission item {seq} refused: {result.name}")
            return
        assert isinstance(item, MissionItem)
        up.items.append(item)
        try:
            self.store.check_ahead(item, up.mission_type, accepted=True)
        except MissionStoreError:
            pass  # the whole-list check at the end refuses it, with the store's reason
        if len(up.items) < up.count:
            return
        result = check_plan(up.items, up.mission_type)
        if result is not MissionResult.ACCEPTED:
            self._end(up, result, now_s)
            self._statustext(mavlink.MAV_SEVERITY_ERROR, f"Mission refused: {result.name}")
            return
        if up.mission_type is MissionType.FENCE:
            # Zones are checked here, not only when the failsafe builds them: a fence that
            # makes none would be stored, reported "not enforced", and guard nothing.
            try:
                Fence.from_items(up.items)
            except FenceError as e:
                self._end(up, MissionResult.INVALID, now_s)
                self._statustext(mavlink.MAV_SEVERITY_ERROR, f"Fence refused: {e}")
                return
        self._end(up, MissionResult.ACCEPTED, now_s)
        self._commit(up.mission_type, up.items, partner)

    def _item_after_upload(self, partner: tuple[int, int], mtype: MissionType | None,
                           seq: int, now_s: float) -> None:
        """An item when no upload from this sender is under way."""
        done = self._finished
        if done is not None and now_s > done.until_s:
            done = self._finished = None
        if done is not None and (done.partner, done.mission_type) == (partner, mtype):
            last = self._last_ack
            if last is None or last[:2] != (partner, mtype):
                return
            if seq == done.last_seq:
                if last[2] is MissionResult.ACCEPTED and self.lossy:
                    done.asked = -1  # its cursor is at the end again
                    done.ack_due_s = now_s + FINAL_ACK_DELAY_S  # held back, as in `_commit`
                else:
                    self._send_ack(partner, last[2], mtype)  # it missed our final ACK: again
            elif (done.ack_due_s is not None or done.asked >= 0) and (
                    seq == done.asked or seq < done.last_seq):
                # A late request moved the GCS's cursor back before our ACK reached it
                # (MAVSDK then takes the ACK as a protocol error): walk it to the end,
                # as `_item` does, and hold the ACK until the last item comes again. (A
                # mere duplicate costs one needless request: cheaper than a failure.)
                done.ack_due_s = None
                done.asked = seq + 1
                done.walk_due_s = now_s + self._item_timeout_s()
                self._send(self._request_message(partner, mtype, seq + 1, done.use_int))
            return  # a late duplicate of an earlier item: nothing to say
        self._send_ack(partner, MissionResult.DENIED, mtype or 0)

    def _end(self, up: _Upload, result: MissionResult, now_s: float) -> None:
        """Close the upload; on success the ACK follows the store write, in `_commit`."""
        self.upload = None
        last = len(up.items) if result is not MissionResult.ACCEPTED else up.count - 1
        self._finished = _Finished(up.partner, up.mission_type, last,
                                   now_s + FINAL_ACK_WINDOW_S, use_int=up.use_int)
        if result is not MissionResult.ACCEPTED:
            self._send_ack(up.partner, result, up.mission_type)

    def _commit(self, mtype: MissionType, items: list[MissionItem],
                partner: tuple[int, int]) -> None:
        if not self._store(mtype, items, partner):
            return
        # Nothing answers a final ACK, so a GCS that missed it times out although the
        # mission is stored: on a lossy link it goes several times, back to back, so
        # every copy arrives before the GCS can start its next operation. And it is
        # held back a moment, so that a late copy of one of our requests, which moves
        # MAVSDK's cursor back, reaches it first and its answer tells us (see
        # `_item_after_upload`).
        done = self._finished
        if (self.lossy and items and done is not None
                and (done.partner, done.mission_type) == (partner, mtype)):
            self._last_ack = (partner, mtype, MissionResult.ACCEPTED)
            done.ack_due_s = self._now_s + FINAL_ACK_DELAY_S
        else:
            self._send_ack(partner, MissionResult.ACCEPTED, mtype)
        self._on_replaced(mtype)
        self._statustext(mavlink.MAV_SEVERITY_INFO,
                         f"{mtype.name.capitalize()} of {len(items)} items stored")

    def _request_next(self, now_s: float, timeout_s: float) -> None:
        assert self.upload is not None
        self._request_seq(len(self.upload.items), now_s, timeout_s)

    def _request_seq(self, seq: int, now_s: float, timeout_s: float) -> None:
        up = self.upload
        assert up is not None
        up.asked = seq
        req = self._request_message(up.partner, up.mission_type, seq, up.use_int)
        up.asked_s = now_s
        up.burst = []  # an answer moved us on: what was left of a retry is stale
        # Once only, even on a lossy link: a late second copy would move MAVSDK's cursor
        # back (see `_item`), and each copy spends one of its 5 sends of the item.
        self._send(req)
        up.deadline_s = now_s + timeout_s

    @staticmethod
    def _request_message(partner: tuple[int, int], mtype: MissionType, seq: int,
                         use_int: bool) -> object:
        if use_int:
            return mavlink.MAVLink_mission_request_int_message(partner[0], partner[1], seq,
                                                               mtype)
        return mavlink.MAVLink_mission_request_message(partner[0], partner[1], seq, mtype)

    def update(self, now_s: float) -> None:
        """Retransmit a request the GCS has not answered; give up after the retries."""
        self._now_s = now_s
        self._push(now_s)
        done = self._finished
        if done is not None and done.ack_due_s is not None and now_s >= done.ack_due_s:
            done.ack_due_s = None
            self._send_ack(done.partner, MissionResult.ACCEPTED, done.mission_type,
                           copies=FINAL_ACK_COPIES)
        elif (done is not None and done.asked >= 0 and now_s >= done.walk_due_s
                and now_s < done.until_s):
            done.walk_due_s = now_s + self._item_timeout_s()
            self._send(self._request_message(done.partner, done.mission_type, done.asked,
                                             done.use_int))
        up = self.upload
        if up is None:
            return
        self._send_burst(up, now_s)
        if now_s < up.deadline_s:
            return
        if now_s - up.progress_s > (ITEM_GIVE_UP_S if up.items else FIRST_GIVE_UP_S):
            self._end(up, MissionResult.OPERATION_CANCELLED, now_s)
            self._statustext(mavlink.MAV_SEVERITY_ERROR,
                             "Mission upload timed out: previous kept")
            return
        up.retries += 1
        want = up.asked
        # Ask for the item before too: MAVSDK's count of sends of an item (5 at most)
        # starts again from 0 when it is asked for right after the one before it, so a
        # bad patch of radio never exhausts it. While nothing at all comes back, one
        # more before each time: a cursor that a late old request moved back (and
        # whose answer was lost) is reached.
        up.silent += 1
        up.chain = range(max(0, want - up.silent), want)
        # The requests of one retry go BURST_SPACING_S apart, in order: sent back to back,
        # a link's jitter swaps them half the time, and a request for an earlier item
        # arriving after the wanted one moves MAVSDK's cursor back and spends its sends.
        # A second copy of the wanted one covers a lost first.
        up.burst = [*up.chain, want, want] if up.chain else [want]
        # A re-request of the first item waits as long as MAVSDK's own timer (0.5 s):
        # after 1.5 s and 1.5 s more it would have given up (5 silent 0.5 s timeouts).
        timeout_s = self._item_timeout_s() if up.items else FIRST_RETRY_S
        up.asked = want
        up.deadline_s = now_s + (len(up.burst) - 1) * BURST_SPACING_S + timeout_s
        up.burst_due_s = now_s
        self._send_burst(up, now_s)

    def _send_burst(self, up: _Upload, now_s: float) -> None:
        """The next request of a retry's burst, if it is due: one at a time."""
        if not up.burst or now_s < up.burst_due_s:
            return
        seq = up.burst.pop(0)
        up.burst_due_s = now_s + BURST_SPACING_S
        up.asked_s = now_s
        self._send(self._request_message(up.partner, up.mission_type, seq, up.use_int))

    def _ack(self, msg: object, now_s: float) -> None:
        up = self.upload
        if (up is not None and up.partner == _partner(msg)
                and _mission_type(msg) == up.mission_type
                and msg.type != MissionResult.ACCEPTED):  # type: ignore[attr-defined]
            # The GCS cancelled (or failed) its own upload: keep the previous list. An
            # ACCEPTED is the late end of some download, and says nothing about this.
            self.upload = None
            self._statustext(mavlink.MAV_SEVERITY_WARNING, "Mission upload cancelled")

    # ----------------------------------------------------------- download
    def _request_list(self, msg: object, now_s: float) -> None:
        mtype = _mission_type(msg)
        partner = _partner(msg)
        if mtype is None:
            self._send_ack(partner, MissionResult.UNSUPPORTED, msg.mission_type)  # type: ignore[attr-defined]
            return
        if mtype is MissionType.MISSION:
            self.say_notices()  # a GCS that connects later downloads the mission first
        self._send(mavlink.MAVLink_mission_count_message(
            partner[0], partner[1], len(self._items_for_download(mtype)), mtype))

    def _request(self, msg: object, now_s: float) -> None:
        mtype = _mission_type(msg)
        partner = _partner(msg)
        if mtype is None:
            self._send_ack(partner, MissionResult.UNSUPPORTED, msg.mission_type)  # type: ignore[attr-defined]
            return
        items = self._items_for_download(mtype)
        seq = msg.seq  # type: ignore[attr-defined]
        if not 0 <= seq < len(items):
            self._send_ack(partner, MissionResult.INVALID_SEQUENCE, mtype)
            return
        legacy = msg.get_type() == "MISSION_REQUEST"  # type: ignore[attr-defined]
        # The same seq asked again means our answer (or its request) was lost.
        if self._last_download is not None and self._last_download[:2] == (partner, mtype):
            self._sample_loss(self._last_download[2] == seq)
            if seq == self._last_download[2] + 1 and not self._pushed:
                self._sample_rtt(now_s - self._answered_s)  # answer to the next request
        self._last_download = (partner, mtype, seq)
        self._answered_s, self._pushed = now_s, False
        self._send_answer(_to_message(items[seq], partner, legacy))
        if self.lossy and not legacy:
            self._download = _Download(partner, mtype, seq, now_s + self._item_timeout_s(),
                                       now_s + MAX_PUSHES * PUSH_S)

    def _push(self, now_s: float) -> None:
        """A download gone quiet on a lossy link: send the last item again and the next.

        MAVSDK asks for an item at most 5 times, 0.5 s apart, so at 25 % loss each way
        one item in 600 loses every request and a 200-item download fails one time in
        four. It takes the item it wants whenever it arrives, so the vehicle sends the
        last item again (its answer was lost) and the ones after it (the request was
        lost), in order, one more each time, since each item heard restarts its timer
        and so holds back its own requests.
        """
        d = self._download
        if d is None or now_s < d.deadline_s:
            return
        items = self._items_for_download(d.mission_type)
        if now_s > d.until_s or d.seq >= len(items):
            self._download = None
            return
        d.pushes += 1
        self._pushed = True
        # On the round-trip timer, as upload retries: every silent 0.5 s costs MAVSDK one
        # of its 5 requests of an item, and any item heard restarts that timer.
        d.deadline_s = now_s + self._item_timeout_s()
        for seq in range(d.seq, min(len(items), d.seq + 1 + min(d.pushes, MAX_PUSH_AHEAD))):
            self._send(_to_message(items[seq], d.partner, legacy=False))

    def _items_for_download(self, mtype: MissionType) -> list[MissionItem]:
        items = self.store.get(mtype)
        if mtype is MissionType.MISSION:
            home = self._home_item()
            if home is not None and items:
                items[0] = home
        return items

    # -------------------------------------------------------------- other
    def _clear_all(self, msg: object, now_s: float) -> None:
        partner = _partner(msg)
        raw_type = msg.mission_type  # type: ignore[attr-defined]
        types = list(MissionType) if raw_type == MISSION_TYPE_ALL else [_mission_type(msg)]
        if None in types:
            self._send_ack(partner, MissionResult.UNSUPPORTED, raw_type)
            return
        for t in types:
            if not self._store(t, [], partner):  # type: ignore[arg-type]
                return
            self._on_replaced(t)  # type: ignore[arg-type]
        self._send_ack(partner, MissionResult.ACCEPTED, raw_type)

    def _store(self, mtype: MissionType, items: list[MissionItem],
               partner: tuple[int, int]) -> bool:
        """Replace the stored list; on a failed write, MAV_MISSION_ERROR and the old list stays."""
        try:
            self.store.replace(mtype, items)
        except (StateWriteError, MissionStoreError) as e:
            self._send_ack(partner, MissionResult.ERROR, mtype)
            reason = e.reason if isinstance(e, StateWriteError) else "would not load back"
            self._statustext(mavlink.MAV_SEVERITY_ERROR,
                             f"{mtype.name.capitalize()} not saved: {reason}")
            return False
        return True

    def _set_current(self, msg: object, now_s: float) -> None:
        if not self._on_set_current(msg.seq):  # type: ignore[attr-defined]
            self._statustext(mavlink.MAV_SEVERITY_WARNING,
                             f"No mission item {msg.seq}")  # type: ignore[attr-defined]

    def _send_ack(self, partner: tuple[int, int], result: MissionResult, mtype: int,
                  copies: int | None = None) -> None:
        self._last_ack = (partner, mtype, result)
        ack = mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mtype)
        if copies is None:
            self._send_answer(ack)
            return
        for _ in range(copies):
            self._send(ack)


_HANDLERS = {
    "MISSION_COUNT": "_count",
    "MISSION_ITEM_INT": "_item",
    "MISSION_ITEM": "_item",
    "MISSION_REQUEST_LIST": "_request_list",
    "MISSION_REQUEST_INT": "_request",
    "MISSION_REQUEST": "_request",
    "MISSION_CLEAR_ALL": "_clear_all",
    "MISSION_SET_CURRENT": "_set_current",
    "MISSION_ACK": "_ack",
}


def _partner(msg: object) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()  # type: ignore[attr-defined]


def _mission_type(msg: object) -> MissionType | None:
    try:
        return MissionType(getattr(msg, "mission_type", 0))
    except ValueError:
        return None


def _from_message(msg: object) -> MissionItem | MissionResult:
    """The item a MISSION_ITEM(_INT) carries, or why it cannot be stored."""
    m = msg
    frame, command = m.frame, m.command  # type: ignore[attr-defined]
    if m.get_type() == "MISSION_ITEM":  # type: ignore[attr-defined]
        # Float positions: degrees in global frames, plain values otherwise, scaled into
        # the int32 x/y that MISSION_ITEM_INT carries, so a download gives them back.
        scale = 1e7 if frame in GLOBAL_FRAMES else 1e4
        position_used = command in POSITIONED_COMMANDS or command == DO_SET_HOME
        x = _to_int(m.x, scale, position_used)  # type: ignore[attr-defined]
        y = _to_int(m.y, scale, position_used)  # type: ignore[attr-defined]
        if x is None:
            return MissionResult.INVALID_PARAM5_X
        if y is None:
            return MissionResult.INVALID_PARAM6_Y
    else:
        x, y = m.x, m.y  # type: ignore[attr-defined]
    return MissionItem(m.seq, frame, command, m.current, m.autocontinue,  # type: ignore[attr-defined]
                       m.param1, m.param2, m.param3, m.param4,  # type: ignore[attr-defined]
                       x, y, m.z, getattr(m, "mission_type", 0))  # type: ignore[attr-defined]


def _to_int(value: float, scale: float, required: bool) -> int | None:
    """`value` scaled to an int32, or None when it does not fit (or is NaN where used)."""
    if math.isnan(value):
        return None if required else 0  # an unused param 5/6 may be NaN ("unset")
    if math.isinf(value):
        return None
    scaled = round(value * scale)
    return scaled if INT32_MIN <= scaled <= INT32_MAX else None


def _to_message(item: MissionItem, partner: tuple[int, int], legacy: bool) -> object:
    if legacy:
        scale = 1e7 if item.frame in GLOBAL_FRAMES else 1e4
        return mavlink.MAVLink_mission_item_message(
            partner[0], partner[1], item.seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x / scale, item.y / scale, item.z, item.mission_type)
    return mavlink.MAVLink_mission_item_int_message(
        partner[0], partner[1], item.seq, item.frame, item.command, item.current,
        item.autocontinue, item.param1, item.param2, item.param3, item.param4,
        item.x, item.y, item.z, item.mission_type)
