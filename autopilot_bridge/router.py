"""The one I/O loop: waits on every link, parses frames, hands messages to the vehicles.

Event-driven: `poll(timeout_s)` returns as soon as data arrives, so a reply leaves
within the same call rather than at the next control tick. Frames that fail to
parse (bad CRC, garbage) are dropped and counted per link.
"""

from __future__ import annotations

import logging
import selectors
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot_bridge.dialect import mavlink
from autopilot_bridge.link import Link
from autopilot_bridge.tlog import TelemetryLog

Handler = Callable[[object], None]
log = logging.getLogger(__name__)


@dataclass
class LinkStats:
    received: int = 0
    sent: int = 0
    dropped: int = 0
    handler_errors: int = 0


@dataclass
class _LinkState:
    link: Link
    parsers: dict[object, mavlink.MAVLink] = field(default_factory=dict)
    stats: LinkStats = field(default_factory=LinkStats)


class Router:
    def __init__(self, links: list[Link], tlog: TelemetryLog | None = None) -> None:
        self._selector = selectors.DefaultSelector()
        self._links = [_LinkState(link) for link in links]
        self._registered: dict[object, _LinkState] = {}
        self._handlers: list[Handler] = []
        self.tlog = tlog
        for state in self._links:
            self._register(state)

    @property
    def links(self) -> list[Link]:
        return [s.link for s in self._links]

    def stats(self) -> dict[str, LinkStats]:
        return {str(s.link.spec): s.stats for s in self._links}

    @property
    def dropped(self) -> int:
        return sum(s.stats.dropped for s in self._links)

    def bytes_per_s(self) -> float | None:
        caps = [s.link.bytes_per_s for s in self._links if s.link.bytes_per_s]
        return min(caps) if caps else None

    def subscribe(self, handler: Handler) -> None:
        self._handlers.append(handler)

    def send(self, frame: bytes) -> None:
        for state in self._links:
            state.link.send(frame)
            state.stats.sent += 1
        if self.tlog:
            self.tlog.write(frame)

    def poll(self, timeout_s: float) -> int:
        """Wait up to `timeout_s` for data; dispatch it; return messages handled."""
        handled = 0
        for key, _ in self._selector.select(max(0.0, timeout_s)):
            state = self._registered.get(key.fileobj)
            if state is None:
                continue
            for data, peer in state.link.receive(key.fileobj):
                handled += self._parse(state, data, peer)
            if getattr(state.link, "changed", False):
                state.link.changed = False  # type: ignore[attr-defined]
                self._register(state)
        return handled

    def _parse(self, state: _LinkState, data: bytes, peer: object) -> int:
        parser = state.parsers.get(peer)
        if parser is None:
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            state.parsers[peer] = parser
        try:
            msgs = parser.parse_buffer(data) or []
        except mavlink.MAVError:
            state.stats.dropped += 1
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
                    handler(msg)
                except Exception:
                    # A message that trips a bug must not take the boat down: drop it, count
                    # it, and leave the traceback in the log for the bug report.
                    state.stats.handler_errors += 1
                    log.exception("error handling %s", msg.get_type())
            count += 1
        return count

    def _register(self, state: _LinkState) -> None:
        for fileobj, owner in list(self._registered.items()):
            if owner is state:
                self._selector.unregister(fileobj)
                del self._registered[fileobj]
        for fileobj in state.link.fileobjs():
            self._selector.register(fileobj, selectors.EVENT_READ)  # type: ignore[arg-type]
            self._registered[fileobj] = state

    def close(self) -> None:
        for state in self._links:
            state.link.close()
        self._selector.close()
        if self.tlog:
            self.tlog.close()
