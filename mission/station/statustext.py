"""Long STATUSTEXTs put back together: the MAVLink 2 chunks of one text become one text.

A sender splits a text longer than the 50-byte field into chunks that share one nonzero
`id`, with `chunk_seq` counting from 0; a NUL in the field (so a chunk shorter than 50
bytes) ends the text (common.xml, STATUSTEXT; QGroundControl and MAVSDK join them so).
`id` 0 is a text on its own. Corral's boats send so (`autopilot_bridge.vehicle`).

Pure, and clocked by the caller: `add(...)` one chunk, `expire(now_s)` the texts whose next
chunk did not come. A text that breaks (a chunk lost, a new id from the same sender, or
silence for `CHUNK_TIMEOUT_S`) comes out as far as it got, with "…" where a piece is
missing: never dropped, never held for ever. One text is in flight per sender (system,
component) and at most `MAX_PENDING` senders at once, so a boat sending endless ids or
component ids cannot grow the station's memory.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass, field

TEXT_BYTES = 50
"""STATUSTEXT.text: char[50]."""
CHUNK_TIMEOUT_S = 2.0
"""A text's next chunk must come within this, or the text is out as far as it got (a boat
sends all chunks of a text in one go, so this only waits out a lost chunk)."""
MAX_PENDING = 64
"""Texts in flight at once, over all senders; one more pushes out the stalest."""
MISSING = "…"
"""Where a piece of a text never came."""
LAST_SEQ = 255
"""chunk_seq is a uint8: a text has at most 256 chunks."""


@dataclass(frozen=True)
class StatusText:
    """One whole text (or as much of it as came), as the operator should read it."""

    system_id: int
    component_id: int
    severity: int
    text: str
    t_s: float
    """When its last piece was heard (station time, s)."""
    complete: bool = True
    """False when a piece is missing (`MISSING` marks where)."""


@dataclass
class _Partial:
    text_id: int
    severity: int
    heard_s: float
    chunks: dict[int, bytes] = field(default_factory=dict)
    end_seq: int | None = None
    """The seq of the chunk that ends the text, once heard."""
    ended: bool = True
    """False when the last possible chunk came full, without the NUL that ends a text."""


class StatusTextJoiner:
    """The texts of every sender, joined from their chunks."""

    def __init__(self, timeout_s: float = CHUNK_TIMEOUT_S,
                 max_pending: int = MAX_PENDING) -> None:
        self.timeout_s = timeout_s
        self.max_pending = max_pending
        self._partial: dict[tuple[int, int], _Partial] = {}
        self._done: dict[tuple[int, int], tuple[int, int, float]] = {}
        """Per sender, the text it last finished: id, last seq, and when. A late copy of one
        of its chunks (a duplicated or overtaken frame) is not a new text."""

    def add(self, system_id: int, component_id: int, severity: int, text_id: int,
            chunk_seq: int, raw: object, now_s: float) -> list[StatusText]:
        """One STATUSTEXT (`raw`: its text field's bytes); the texts it finished, in order
        (with any it pushed out or that timed out before it)."""
        out = self.expire(now_s)
        text_id, chunk_seq = text_id & 0xFFFF, chunk_seq & LAST_SEQ  # uint16, uint8
        data, ends = _field(raw)
        if text_id == 0:
            out.append(StatusText(system_id, component_id, severity, _readable(data), now_s))
            return out
        key = (system_id, component_id)
        p = self._partial.get(key)
        done_id, done_seq, _ = self._done.get(key, (0, 0, 0.0))
        if (p is None or p.text_id != text_id) and done_id == text_id and chunk_seq <= done_seq:
            return out  # a late copy of a chunk of the text just out
        if p is not None and p.text_id != text_id:  # a new text: the old one will not end
            out.append(self._finish(key))
            p = None
        if p is None:
            if len(self._partial) >= self.max_pending:
                out.append(self._finish(min(self._partial,
                                            key=lambda k: self._partial[k].heard_s)))
            p = self._partial[key] = _Partial(text_id, severity, now_s)
        p.severity = min(p.severity, severity)  # never understate a failure
        if chunk_seq not in p.chunks:  # a copy of a chunk changes nothing, nor waits longer
            p.chunks[chunk_seq] = data
            p.heard_s = now_s
        if ends or chunk_seq == LAST_SEQ:  # the end is here: whole, or with its gaps marked
            p.end_seq, p.ended = chunk_seq, ends
            out.append(self._finish(key))
        return out

    def expire(self, now_s: float) -> list[StatusText]:
        """The texts whose next chunk is overdue, as far as they got."""
        for key in [k for k, (_, _, t) in self._done.items() if now_s - t > self.timeout_s]:
            del self._done[key]
        stale = [k for k, p in self._partial.items() if now_s - p.heard_s > self.timeout_s]
        return [self._finish(k) for k in stale]

    def _finish(self, key: tuple[int, int]) -> StatusText:
        p = self._partial.pop(key)
        self._done.pop(key, None)
        if len(self._done) >= self.max_pending:
            del self._done[next(iter(self._done))]
        last = p.end_seq if p.end_seq is not None else max(p.chunks)
        self._done[key] = (p.text_id, last, p.heard_s)
        pieces: list[str] = []
        gap = False
        run: bytes | None = b""  # the bytes since the last gap; None inside a gap
        for seq in range(last + 1):  # chunks after the end cannot be the text's
            chunk = p.chunks.get(seq)
            if chunk is None and run is not None:
                pieces += [_readable(run), MISSING]
                run, gap = None, True
            elif chunk is not None:
                run = (run or b"") + chunk  # as bytes: a character may span two chunks
        pieces.append(_readable(run or b""))
        complete = p.end_seq is not None and p.ended and not gap
        if p.end_seq is None or not p.ended:
            pieces.append(MISSING)
        return StatusText(key[0], key[1], p.severity, "".join(pieces), p.heard_s, complete)


def _field(raw: object) -> tuple[bytes, bool]:
    """The text field's bytes before its NUL, and whether they end a chunked text."""
    if isinstance(raw, bytes | bytearray):
        data = bytes(raw)
    elif isinstance(raw, str):
        data = raw.encode(errors="replace")
    else:  # not what pymavlink decodes, but a text anyway rather than a crash
        data = str(raw).encode(errors="replace")
    data = data[:TEXT_BYTES]
    nul = data.find(b"\x00")
    if nul >= 0:
        return data[:nul], True
    return data, len(data) < TEXT_BYTES


def _readable(data: bytes) -> str:
    """UTF-8 as the field is defined, bad bytes and control characters as U+FFFD: one
    text is one line of the events log and the live table, never a terminal escape."""
    text = data.decode(errors="replace")
    return "".join("\ufffd" if unicodedata.category(c) == "Cc" else c for c in text)
