"""The one I/O loop: waits on every link, parses frames, hands messages to the vehicles.

Event-driven: `poll(timeout_s)` returns as soon as data arrives, so a reply leaves
within the same call rather than at the next control tick. Frames that fail to
parse (bad CRC, garbage, a parser that throws) are dropped and counted per link;
nothing a peer sends escapes `poll`. Each peer has its own parser, dropped when the
link forgets the peer, so the parsers are bounded as the links' peers are.

Handlers are told which link a message came from (its index in `links`), so replies
and stream-rate requests can stay on the link they belong to.
"""

from __future__ import annotations

import logging
import selectors
from collections.abc import Callable
from dataclasses import dataclass, field, fields

from autopilot_bridge.dialect import mavlink
from autopilot_bridge.link import Link
from autopilot_bridge.tlog import TelemetryLog
from companion.clock import Clock

V2_MIN_FRAME = mavlink.HEADER_LEN_V2 + 2  # header and checksum, empty payload, unsigned
Handler = Callable[[object, int], None]
NoticeHandler = Callable[[str], None]
LocalHandler = Callable[[object], None]
log = logging.getLogger(__name__)


@dataclass
class LinkStats:
    received: int = 0
    sent: int = 0
    dropped: int = 0
    handler_errors: int = 0

    def __add__(self, other: LinkStats) -> LinkStats:
        return LinkStats(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)))


@dataclass
class _LinkState:
    link: Link
    index: int
    parsers: dict[object, mavlink.MAVLink] = field(default_factory=dict)
    stats: LinkStats = field(default_factory=LinkStats)


def new_parser() -> mavlink.MAVLink:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True  # garbage becomes BAD_DATA, not an exception
    return parser


class Router:
    def __init__(self, links: list[Link], clock: Clock, tlog: TelemetryLog | None = None) -> None:
        """`clock` is the link clock: peer expiry and reconnects run on it."""
        self._selector = selectors.DefaultSelector()
        self._links = [_LinkState(link, i) for i, link in enumerate(links)]
        self._registered: dict[object, tuple[_LinkState, int]] = {}
        self._handlers: list[Handler] = []
        self._notice_handlers: list[NoticeHandler] = []
        self._local: list[tuple[int, LocalHandler]] = []
        self._local_parser = new_parser()
        self.clock = clock
        self.tlog = tlog
        self._tlog_said = False
        self._synced: list[tuple[object, int]] | None = None
        """What `_sync_selector` last registered, when every part of it took."""
        self._sync_selector()

    @property
    def links(self) -> list[Link]:
        return [s.link for s in self._links]

    def stats(self) -> dict[str, LinkStats]:
        return {str(s.link.spec): s.stats for s in self._links}

    def totals(self) -> LinkStats:
        """Every link's counters summed: what SYS_STATUS reports."""
        return sum((s.stats for s in self._links), LinkStats())

    def peers(self, link: int) -> int:
        """Peers with a parser on `link` (bounded by the link's own cap)."""
        return len(self._links[link].parsers)

    @property
    def dropped(self) -> int:
        return self.totals().dropped

    def bytes_per_s(self, link: int | None = None) -> float | None:
        """Capacity of `link`, or of the slowest link when None (None: not a bottleneck)."""
        if link is not None:
            return self._links[link].link.bytes_per_s
        caps = [s.link.bytes_per_s for s in self._links if s.link.bytes_per_s]
        return min(caps) if caps else None

    def subscribe(self, handler: Handler) -> None:
        """`handler(msg, link_index)` for every message parsed on any link."""
        self._handlers.append(handler)

    def subscribe_notices(self, handler: NoticeHandler) -> None:
        """`handler(text)` when a link goes down, comes back or refuses peers."""
        self._notice_handlers.append(handler)

    def subscribe_local(self, system_id: int, handler: LocalHandler) -> None:
        """`handler(msg)` for every frame another vehicle of this process sends.

        The vehicles of one process share this router as boats share a radio channel:
        what one sends, the others hear, as a MAVLink router forwards a frame to every
        channel but the one it came in on; so a frame is never echoed to its sender
        (the handler registered under the frame's own source system).
        """
        self._local.append((system_id, handler))

    def send(self, frame: bytes, link: int | None = None) -> None:
        """Send one frame on `link`, or on every link when None."""
        targets = self._links if link is None else [self._links[link]]
        for state in targets:
            state.link.send(frame)
            state.stats.sent += 1
        if self.tlog:
            self.tlog.write(frame)
        if len(self._local) > 1 and (link is None or link == 0):  # once per frame, signed or not
            self._deliver_locally(frame)

    def _deliver_locally(self, frame: bytes) -> None:
        try:
            msgs = self._local_parser.parse_buffer(frame) or []
        except Exception:
            self._local_parser = new_parser()
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                continue
            for system_id, handler in self._local:
                if system_id == msg.get_srcSystem():
                    continue
                try:
                    handler(msg)
                except Exception:
                    log.exception("error handling local %s", msg.get_type())

    def poll(self, timeout_s: float) -> int:
        """Wait up to `timeout_s` for data; dispatch it; return messages handled."""
        handled = 0
        for key, events in self._selector.select(max(0.0, timeout_s)):
            state, _ = self._registered.get(key.fileobj, (None, 0))
            if state is None:
                continue
            now_s = self.clock.now_s()
            if events & selectors.EVENT_WRITE:
                state.link.writable(key.fileobj, now_s)
            if events & selectors.EVENT_READ:
                for data, peer in state.link.receive(key.fileobj, now_s):
                    handled += self.feed(state.index, peer, data)
        now_s = self.clock.now_s()
        for state in self._links:
            state.link.service(now_s)
            self._forget(state)
            self._report(state)
        self._sync_selector()
        return handled

    def feed(self, link: int, peer: object, data: bytes) -> int:
        """Parse bytes heard from `peer` on `link` and dispatch them; return messages handled.

        What `poll` does with every read; public so the parser can be fuzzed without sockets.
        """
        state = self._links[link]
        parser = state.parsers.get(peer)
        if parser is None:
            parser = state.parsers[peer] = new_parser()
        try:
            msgs = _one_whole_frame(parser, data)
            if msgs is None:
                msgs = parser.parse_buffer(data) or []
        except Exception:
            # pymavlink raises for some malformed frames even when robust: the bytes so far
            # are lost, and a fresh parser resynchronises on the next magic byte.
            state.stats.dropped += 1
            state.parsers[peer] = new_parser()
            return 0
        count = 0
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data) or msg.get_type() == "BAD_DATA":
                state.stats.dropped += 1
                continue
            state.stats.received += 1
            if self.tlog:
                self.tlog.write(msg.get_msgbuf())
            for handler in self._handlers:
                try:
                    handler(msg, state.index)
                except Exception:
                    # A message that trips a bug must not take the boat down: drop it, count
                    # it, and leave the traceback in the log for the bug report.
                    state.stats.handler_errors += 1
                    log.exception("error handling %s", msg.get_type())
            count += 1
        return count

    def _forget(self, state: _LinkState) -> None:
        for peer in state.link.forgotten:
            state.parsers.pop(peer, None)
        state.link.forgotten.clear()

    def _report(self, state: _LinkState) -> None:
        if self.tlog is not None and self.tlog.failure and not self._tlog_said:
            state.link.notices.append(self.tlog.failure)  # said once; frames fly on unlogged
            self._tlog_said = True
        for text in state.link.notices:
            log.warning("%s", text)
            for handler in self._notice_handlers:
                handler(text)
        state.link.notices.clear()

    def _sync_selector(self) -> None:
        """Register what each link wants waited on now (it changes on connects and drops)."""
        wanted: dict[object, tuple[_LinkState, int]] = {}
        for state in self._links:
            for fileobj in state.link.fileobjs():
                wanted[fileobj] = (state, selectors.EVENT_READ)
            for fileobj in state.link.writing():
                _, events = wanted.get(fileobj, (state, 0))
                wanted[fileobj] = (state, events | selectors.EVENT_WRITE)
        # Called after every poll: the same wish as last time, all of it registered, is
        # the usual case, and is left as it is (the selector's map is not walked).
        signature = [(fileobj, events) for fileobj, (_, events) in wanted.items()]
        if signature == self._synced:
            return
        for fileobj, (_, events) in list(self._registered.items()):
            if fileobj not in wanted:
                self._unregister(fileobj)
            elif wanted[fileobj][1] != events:
                self._selector.modify(fileobj, wanted[fileobj][1])  # type: ignore[arg-type]
        for fileobj, entry in wanted.items():
            if fileobj not in self._registered:
                try:
                    self._selector.register(fileobj, entry[1])  # type: ignore[arg-type]
                except (ValueError, OSError):  # closed under us: the link notices next time
                    continue
        self._registered = {f: e for f, e in wanted.items() if _is_registered(self._selector, f)}
        self._synced = signature if len(self._registered) == len(wanted) else None

    def _unregister(self, fileobj: object) -> None:
        # A link may have closed it already (a closed pyserial port cannot even say its
        # fileno), so find it by identity and unregister its descriptor number.
        for key in list(self._selector.get_map().values()):
            if key.fileobj is fileobj:
                self._selector.unregister(key.fd)
        self._registered.pop(fileobj, None)

    def close(self) -> None:
        for state in self._links:
            state.link.close()
        self._selector.close()
        if self.tlog:
            self.tlog.close()


def _one_whole_frame(parser: mavlink.MAVLink, data: bytes) -> list | None:
    """The one MAVLink 2 frame `data` is, exactly, decoded as `parse_buffer` would, or None.

    A UDP datagram is one whole frame in the usual case, and pymavlink's byte-stream state
    machine costs about 3 µs of each round trip of a transfer on top of the decode itself;
    anything else (several frames, part of one, MAVLink 1, junk, or bytes the parser holds
    from before) is None, left to `parse_buffer`.
    """
    if (len(data) < V2_MIN_FRAME or data[0] != mavlink.PROTOCOL_MARKER_V2
            or parser.buf_len() != 0):
        return None
    flags = data[2]
    if flags & ~mavlink.MAVLINK_IFLAG_SIGNED:
        return None  # unknown incompatibility flags: parse_buffer's BAD_DATA
    signature = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if flags & mavlink.MAVLINK_IFLAG_SIGNED else 0
    if len(data) != V2_MIN_FRAME + data[1] + signature:
        return None
    frame = bytearray(data)
    parser.total_bytes_received += len(frame)
    parser.total_packets_received += 1  # as parse_char counts, BAD_DATA included
    try:
        return [parser.decode(frame)]
    except mavlink.MAVError as e:  # what robust parsing makes of it
        parser.total_receive_errors += 1
        return [mavlink.MAVLink_bad_data(frame, e.message)]


def _is_registered(selector: selectors.BaseSelector, fileobj: object) -> bool:
    return any(key.fileobj is fileobj for key in selector.get_map().values())
