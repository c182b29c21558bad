"""A read-only MAVLink FTP server jailed to one directory (https://mavlink.io/en/services/ftp.html).

It exists so a GCS can download the component metadata (`component_metadata`) the
way QGroundControl does: OpenFileRO, BurstReadFile, ReadFile for the gaps, then
ResetSessions or TerminateSession. ListDirectory and CalcFileCRC32 are answered
too; every operation that would write is refused with FileProtected.

A pure state machine: `handle` takes one request payload (the 251 bytes of
FILE_TRANSFER_PROTOCOL.payload), who sent it and a time, and returns the reply
payloads; the vehicle puts them on the wire.

The jail: a path is read relative to the served directory whatever its leading
slashes; a `..` component is refused; every component is opened through the
directory above it with O_NOFOLLOW, so a symbolic link is never followed (not even
one that points inside), and nothing is resolved by name after it was checked.
Only regular files are read and only directories listed (a FIFO or device never
blocks the loop: opens are non-blocking). A refused or missing path is always
FileNotFound, so the reply says nothing about what lies outside.
"""

from __future__ import annotations

import errno
import os
import stat
import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M

# seq, session, opcode, size, req_opcode, burst_complete, padding, offset
HEADER = struct.Struct("<HBBBBBBI")
PAYLOAD_LEN = 251
DATA_MAX = PAYLOAD_LEN - HEADER.size  # 239
MAX_SESSIONS = 4
SESSION_IDLE_S = 30.0
"""A session unused this long may be taken by a new OpenFileRO when all are in use
(a GCS that vanished mid-download must not lock the others out)."""
BURST_PACKETS = 16
"""Data packets per BurstReadFile request; the client asks again for the next burst."""
BURST_WINDOW_S = 0.25
"""On a link of known capacity a burst takes at most this long to send (a radio's
buffer is not flooded; fewer packets per burst only means more requests)."""
FRAME_BYTES = 12 + 3 + PAYLOAD_LEN  # MAVLink 2 framing + FILE_TRANSFER_PROTOCOL's fields
MAX_FILE_BYTES = 1 << 20
"""Larger files are refused (Fail): sessions hold their file in memory."""

WRITE_OPCODES = frozenset({
    M.MAV_FTP_OPCODE_CREATEFILE, M.MAV_FTP_OPCODE_WRITEFILE, M.MAV_FTP_OPCODE_REMOVEFILE,
    M.MAV_FTP_OPCODE_CREATEDIRECTORY, M.MAV_FTP_OPCODE_REMOVEDIRECTORY,
    M.MAV_FTP_OPCODE_OPENFILEWO, M.MAV_FTP_OPCODE_TRUNCATEFILE, M.MAV_FTP_OPCODE_RENAME,
})
_NOT_FOUND_ERRNOS = {errno.ENOENT, errno.ELOOP, errno.ENOTDIR, errno.ENAMETOOLONG,
                     errno.EISDIR, errno.ENXIO}

Peer = tuple[int, int]


def burst_packets_for(link_bytes_per_s: float | None) -> int:
    """Packets per burst on a link of this capacity (None: not a bottleneck)."""
    if link_bytes_per_s is None:
        return BURST_PACKETS
    return max(1, min(BURST_PACKETS, int(BURST_WINDOW_S * link_bytes_per_s / FRAME_BYTES)))


def mavlink_crc32(data: bytes, crc: int = 0) -> int:
    """MAVLink's CRC32 (reflected 0xEDB88320, start 0, no final inversion).

    What PX4 writes into `fileCrc` and what FTP's CalcFileCRC32 returns; zlib's CRC32
    is the same polynomial with the register inverted before and after.
    """
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


@dataclass
class Request:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @classmethod
    def parse(cls, payload: bytes) -> Request:
        """Any bytes: short payloads are zero-padded, as MAVLink 2 trims trailing zeros."""
        raw = bytes(payload[:PAYLOAD_LEN]).ljust(PAYLOAD_LEN, b"\x00")
        seq, session, opcode, size, req_opcode, burst, _pad, offset = HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req_opcode, burst, offset, raw[HEADER.size:])

    def path(self) -> str | None:
        """The path in the data field (up to `size` and the first NUL), or None if not text."""
        text = self.data[:self.size].split(b"\x00", 1)[0]
        try:
            return text.decode("utf-8")
        except UnicodeDecodeError:
            return None


def reply(seq: int, session: int, opcode: int, req_opcode: int, offset: int = 0,
          data: bytes = b"", burst_complete: int = 0) -> bytes:
    header = HEADER.pack(seq & 0xFFFF, session, opcode, len(data), req_opcode, burst_complete,
                         0, offset & 0xFFFFFFFF)
    return (header + data).ljust(PAYLOAD_LEN, b"\x00")


class FtpRefused(Exception):
    def __init__(self, error: int) -> None:
        super().__init__(error)
        self.error = error


@dataclass
class Session:
    peer: Peer
    content: bytes
    last_used_s: float
    trusted: bool = True
    """Opened by a signed peer, or with signing not required (`FtpServer.handle`)."""


class Jail:
    """Opens paths below one directory and nowhere else (see the module docstring)."""

    def __init__(self, root: Path) -> None:
        self.root = root

    @staticmethod
    def components(path: str) -> list[str]:
        parts = [p for p in path.split("/") if p not in ("", ".")]
        if ".." in parts:
            raise FtpRefused(M.MAV_FTP_ERR_FILENOTFOUND)
        return parts

    @contextmanager
    def open(self, path: str, want_dir: bool) -> Iterator[int]:
        """A file descriptor for `path` (a regular file, or a directory if `want_dir`)."""
        parts = self.components(path)
        flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
        fds: list[int] = []
        try:
            try:
                fds.append(os.open(self.root, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC))
                for i, name in enumerate(parts):
                    last = i == len(parts) - 1
                    extra = os.O_DIRECTORY if (want_dir or not last) else 0
                    fds.append(os.open(name, flags | extra, dir_fd=fds[-1]))
                mode = os.fstat(fds[-1]).st_mode
            except OSError as e:
                raise FtpRefused(M.MAV_FTP_ERR_FILENOTFOUND if e.errno in _NOT_FOUND_ERRNOS
                                 else M.MAV_FTP_ERR_FAIL) from None
            if not (stat.S_ISDIR(mode) if want_dir else stat.S_ISREG(mode)):
                raise FtpRefused(M.MAV_FTP_ERR_FILENOTFOUND)
            yield fds[-1]
        finally:
            for fd in fds:
                os.close(fd)

    def read(self, path: str) -> bytes:
        with self.open(path, want_dir=False) as fd:
            chunks: list[bytes] = []
            total = 0
            while chunk := os.read(fd, 65536):
                chunks.append(chunk)
                total += len(chunk)
                if total > MAX_FILE_BYTES:
                    raise FtpRefused(M.MAV_FTP_ERR_FAIL)
            return b"".join(chunks)

    def list(self, path: str) -> list[bytes]:
        """Directory entries as FTP writes them: b"F<name>\\t<size>" or b"D<name>", sorted."""
        with self.open(path, want_dir=True) as fd:
            entries: list[bytes] = []
            with os.scandir(fd) as it:
                for e in sorted(it, key=lambda e: e.name):
                    st = e.stat(follow_symlinks=False)
                    name = e.name.encode("utf-8", errors="replace")
                    if stat.S_ISREG(st.st_mode):
                        entry = b"F" + name + b"\t" + str(st.st_size).encode()
                    elif stat.S_ISDIR(st.st_mode):
                        entry = b"D" + name
                    else:
                        continue  # links and devices are not served, so not listed
                    if len(entry) + 1 <= DATA_MAX:
                        entries.append(entry)
            return entries


class FtpServer:
    """Sessions and replies; `handle` is the only entry point."""

    def __init__(self, root: Path) -> None:
        self.jail = Jail(root)
        self.sessions: dict[int, Session] = {}
        self._last_open: dict[Peer, tuple[bytes, int, bytes]] = {}
        """Per peer: the last OpenFileRO request, the session it opened and the reply,
        so a retried open (its ACK was lost) gets the same session, not a second one."""

    def handle(self, payload: bytes, peer: Peer, now_s: float,
               burst_packets: int = BURST_PACKETS, trusted: bool = True) -> list[bytes]:
        """The replies to one request from `peer` at `now_s` (seconds, any monotonic clock).

        `trusted` is False for an unsigned peer while signing is required: it may still
        read, but an open from a trusted peer takes its session when all are in use, so
        an unsigned listener cannot hold the GCS out by keeping four sessions busy."""
        req = Request.parse(payload)
        if req.opcode in (M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK):
            return []  # a reply, not a request: answering it could start a loop
        if req.size > DATA_MAX:
            return [self._nak(req, M.MAV_FTP_ERR_INVALIDDATASIZE)]
        try:
            return self._dispatch(req, peer, now_s, burst_packets, trusted)
        except FtpRefused as e:
            return [self._nak(req, e.error)]

    # ------------------------------------------------------------ operations
    def _dispatch(self, req: Request, peer: Peer, now_s: float,
                  burst_packets: int, trusted: bool = True) -> list[bytes]:
        op = req.opcode
        if op == M.MAV_FTP_OPCODE_NONE:
            return [self._ack(req)]
        if op == M.MAV_FTP_OPCODE_OPENFILERO:
            return [self._open(req, peer, now_s, trusted)]
        if op == M.MAV_FTP_OPCODE_READFILE:
            return [self._read(req, peer, now_s)]
        if op == M.MAV_FTP_OPCODE_BURSTREADFILE:
            return self._burst(req, peer, now_s, burst_packets)
        if op == M.MAV_FTP_OPCODE_TERMINATESESSION:
            self._session(req, peer, now_s)
            del self.sessions[req.session]
            return [self._ack(req)]
        if op == M.MAV_FTP_OPCODE_RESETSESSION:
            # Only the asking GCS's sessions: QGC resets after every download, and one
            # GCS finishing must not cut off another that is still downloading.
            for sid in [s for s, sess in self.sessions.items() if sess.peer == peer]:
                del self.sessions[sid]
            return [self._ack(req)]
        if op == M.MAV_FTP_OPCODE_LISTDIRECTORY:
            return [self._list(req)]
        if op == M.MAV_FTP_OPCODE_CALCFILECRC:
            content = self.jail.read(self._path(req))
            return [self._ack(req, data=struct.pack("<I", mavlink_crc32(content)))]
        if op in WRITE_OPCODES:
            raise FtpRefused(M.MAV_FTP_ERR_FILEPROTECTED)
        raise FtpRefused(M.MAV_FTP_ERR_UNKNOWNCOMMAND)

    def _open(self, req: Request, peer: Peer, now_s: float, trusted: bool = True) -> bytes:
        key = req.data[:req.size] + req.seq.to_bytes(2, "little")
        last = self._last_open.get(peer)
        if last is not None and last[0] == key and last[1] in self.sessions \
                and self.sessions[last[1]].peer == peer:
            return last[2]
        content = self.jail.read(self._path(req))
        sid = self._free_session(now_s, trusted)
        self.sessions[sid] = Session(peer, content, now_s, trusted)
        out = self._ack(req, session=sid, data=struct.pack("<I", len(content)))
        # Only the opens whose session is still theirs can be retried: the others are
        # forgotten, so a sweep of system ids does not grow this table without end.
        self._last_open = {p: last for p, last in self._last_open.items()
                           if last[1] in self.sessions and self.sessions[last[1]].peer == p}
        self._last_open[peer] = (key, sid, out)
        return out

    def _read(self, req: Request, peer: Peer, now_s: float) -> bytes:
        content = self._session(req, peer, now_s).content
        if req.offset >= len(content):
            raise FtpRefused(M.MAV_FTP_ERR_EOF)
        want = req.size or DATA_MAX  # 0: as much as one reply carries
        data = content[req.offset:req.offset + min(want, DATA_MAX)]
        return self._ack(req, offset=req.offset, data=data)

    def _burst(self, req: Request, peer: Peer, now_s: float, packets: int) -> list[bytes]:
        """Packets from `offset` on, each with the next sequence number.

        The last packet of a full burst is flagged burst_complete and the client asks
        for the next; reaching the end of the file ends the burst with an EOF NAK
        instead (which is how QGC and pymavlink both recognise the end).
        """
        content = self._session(req, peer, now_s).content
        chunk = min(req.size or DATA_MAX, DATA_MAX)
        out: list[bytes] = []
        offset = req.offset
        seq = req.seq + 1
        while offset < len(content) and len(out) < packets:
            data = content[offset:offset + chunk]
            complete = int(len(out) == packets - 1 and offset + len(data) < len(content))
            out.append(reply(seq, req.session, M.MAV_FTP_OPCODE_ACK, req.opcode, offset, data,
                             complete))
            offset += len(data)
            seq += 1
        if offset >= len(content):
            out.append(reply(seq, req.session, M.MAV_FTP_OPCODE_NAK, req.opcode, offset,
                             bytes([M.MAV_FTP_ERR_EOF])))
        return out

    def _list(self, req: Request) -> bytes:
        entries = self.jail.list(self._path(req))
        if req.offset >= len(entries):
            raise FtpRefused(M.MAV_FTP_ERR_EOF)
        data = b""
        for entry in entries[req.offset:]:
            if len(data) + len(entry) + 1 > DATA_MAX:
                break
            data += entry + b"\x00"
        return self._ack(req, offset=req.offset, data=data)

    # ------------------------------------------------------------ helpers
    @staticmethod
    def _path(req: Request) -> str:
        path = req.path()
        if path is None:
            raise FtpRefused(M.MAV_FTP_ERR_FILENOTFOUND)
        return path

    def _session(self, req: Request, peer: Peer, now_s: float) -> Session:
        session = self.sessions.get(req.session)
        if session is None or session.peer != peer:
            raise FtpRefused(M.MAV_FTP_ERR_INVALIDSESSION)
        session.last_used_s = now_s
        return session

    def _free_session(self, now_s: float, trusted: bool = True) -> int:
        for sid in range(MAX_SESSIONS):
            if sid not in self.sessions:
                return sid
        untrusted = [s for s, sess in self.sessions.items() if not sess.trusted]
        if trusted and untrusted:
            sid = min(untrusted, key=lambda s: self.sessions[s].last_used_s)
            del self.sessions[sid]
            return sid
        idle_sid = min(self.sessions, key=lambda s: self.sessions[s].last_used_s)
        if now_s - self.sessions[idle_sid].last_used_s < SESSION_IDLE_S:
            raise FtpRefused(M.MAV_FTP_ERR_NOSESSIONSAVAILABLE)
        del self.sessions[idle_sid]
        return idle_sid

    @staticmethod
    def _ack(req: Request, session: int | None = None, offset: int = 0,
             data: bytes = b"") -> bytes:
        return reply(req.seq + 1, req.session if session is None else session,
                     M.MAV_FTP_OPCODE_ACK, req.opcode, offset, data)

    @staticmethod
    def _nak(req: Request, error: int) -> bytes:
        return reply(req.seq + 1, req.session, M.MAV_FTP_OPCODE_NAK, req.opcode, req.offset,
                     bytes([error]))
