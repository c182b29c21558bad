"""The read-only MAVLink FTP server: its replies, its sessions and its jail.

Requests are packed with pymavlink's own FTP_OP (the client's encoding, not ours).
The jail is tested against a real directory holding symbolic links, a FIFO and a
sibling directory whose name starts like the served one; a secret file sits outside
and its bytes must never come back, whatever the path.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, find, given, settings
from hypothesis import strategies as st
from pymavlink.mavftp_op import FTP_OP

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.ftp_server import (
    BURST_PACKETS,
    DATA_MAX,
    MAX_SESSIONS,
    SESSION_IDLE_S,
    FtpRefused,
    FtpServer,
    Jail,
    burst_packets_for,
    mavlink_crc32,
)
from tests.unit.test_handler_fuzz import EXAMPLES, FUZZ, LONG_RUN

GCS = (255, 190)
OTHER_GCS = (254, 1)
SECRET = b"SECRET-OUTSIDE-THE-JAIL-7f3a"
INSIDE = bytes(range(256)) * 12 + b"tail"  # 3076 bytes: several bursts, a short last packet


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """tmp/root (served), tmp/secret.txt, tmp/rootx/secret.txt, links and a FIFO in root."""
    root = tmp_path / "root"
    (root / "sub").mkdir(parents=True)
    (root / "data.bin").write_bytes(INSIDE)
    (root / "sub" / "small.txt").write_bytes(b"hello")
    (tmp_path / "secret.txt").write_bytes(SECRET)
    (tmp_path / "rootx").mkdir()
    (tmp_path / "rootx" / "secret.txt").write_bytes(SECRET)
    os.symlink(tmp_path / "secret.txt", root / "link_out")
    os.symlink(tmp_path / "rootx", root / "dirlink_out")
    os.symlink("data.bin", root / "link_in")
    os.symlink("/etc/passwd", root / "passwd")
    os.mkfifo(root / "fifo")
    return root


def op(opcode: int, seq: int = 0, session: int = 0, offset: int = 0, size: int | None = None,
       data: bytes = b"") -> bytes:
    payload = bytearray(data) if data else None
    n = len(data) if size is None else size
    return bytes(FTP_OP(seq, session, opcode, n, 0, 0, offset, payload).pack())


def parse(reply: bytes) -> tuple[int, int, int, int, int, int, int, bytes]:
    seq, session, opcode, size, req_opcode, burst, _pad, offset = struct.unpack_from(
        "<HBBBBBBI", reply)
    return seq, session, opcode, size, req_opcode, burst, offset, reply[12:12 + size]


def nak_error(reply: bytes) -> int:
    _, _, opcode, size, _, _, _, data = parse(reply)
    assert opcode == M.MAV_FTP_OPCODE_NAK and size == 1
    return data[0]


def open_ro(server: FtpServer, path: str, seq: int = 0, peer=GCS, now_s: float = 0.0) -> bytes:
    [reply] = server.handle(op(M.MAV_FTP_OPCODE_OPENFILERO, seq, data=path.encode()), peer, now_s)
    return reply


def download(server: FtpServer, path: str) -> bytes:
    """OpenFileRO then bursts until the EOF NAK, as QGC's FTPManager does."""
    _, session, opcode, _, _, _, _, data = parse(open_ro(server, path))
    assert opcode == M.MAV_FTP_OPCODE_ACK
    size = struct.unpack("<I", data)[0]
    out = bytearray()
    seq = 2
    while True:
        replies = server.handle(op(M.MAV_FTP_OPCODE_BURSTREADFILE, seq, session, len(out),
                                   DATA_MAX), GCS, 0.0)
        for i, r in enumerate(replies):
            rseq, _, ropcode, _, req, burst, offset, rdata = parse(r)
            assert rseq == (seq + 1 + i) & 0xFFFF and req == M.MAV_FTP_OPCODE_BURSTREADFILE
            if ropcode == M.MAV_FTP_OPCODE_NAK:
                assert rdata[0] == M.MAV_FTP_ERR_EOF and i == len(replies) - 1
                assert len(out) == size
                return bytes(out)
            assert offset == len(out)
            out += rdata
            assert burst == (i == BURST_PACKETS - 1)
        seq += len(replies) + 1


# ------------------------------------------------------------ protocol
def test_download_by_bursts_returns_the_file_byte_for_byte(tree: Path) -> None:
    assert download(FtpServer(tree), "/data.bin") == INSIDE


def test_read_file_serves_one_block_at_the_offset_asked(tree: Path) -> None:
    server = FtpServer(tree)
    session = parse(open_ro(server, "data.bin"))[1]
    [r] = server.handle(op(M.MAV_FTP_OPCODE_READFILE, 7, session, 1000, 50), GCS, 0.0)
    seq, _, opcode, size, req, _, offset, data = parse(r)
    assert (seq, opcode, req, offset, size) == (8, M.MAV_FTP_OPCODE_ACK,
                                                 M.MAV_FTP_OPCODE_READFILE, 1000, 50)
    assert data == INSIDE[1000:1050]
    [r] = server.handle(op(M.MAV_FTP_OPCODE_READFILE, 9, session, len(INSIDE), 50), GCS, 0.0)
    assert nak_error(r) == M.MAV_FTP_ERR_EOF


def test_open_reports_the_file_size_and_a_retry_gets_the_same_session(tree: Path) -> None:
    server = FtpServer(tree)
    first = open_ro(server, "/sub/small.txt", seq=4)
    assert parse(first)[7] == struct.pack("<I", 5)
    assert open_ro(server, "/sub/small.txt", seq=4) == first  # the ACK was lost: same answer
    assert len(server.sessions) == 1
    assert parse(open_ro(server, "/sub/small.txt", seq=6))[1] != parse(first)[1]


def test_list_directory_lists_files_and_folders_but_not_links_or_fifos(tree: Path) -> None:
    server = FtpServer(tree)
    [r] = server.handle(op(M.MAV_FTP_OPCODE_LISTDIRECTORY, data=b"/"), GCS, 0.0)
    entries = parse(r)[7].split(b"\x00")[:-1]
    assert entries == [b"Fdata.bin\t3076", b"Dsub"]
    [r] = server.handle(op(M.MAV_FTP_OPCODE_LISTDIRECTORY, offset=2, data=b"/"), GCS, 0.0)
    assert nak_error(r) == M.MAV_FTP_ERR_EOF


def test_crc32_is_mavlinks_as_px4_computes_it(tree: Path) -> None:
    table = []
    for i in range(256):  # PX4's Tools/component_general_json.py, written out again
        k = i
        for _ in range(8):
            k = (k >> 1) ^ 0xEDB88320 if k & 1 else k >> 1
        table.append(k)
    crc = 0
    for byte in INSIDE:
        crc = (crc >> 8) ^ table[(crc & 0xFF) ^ byte]
    assert mavlink_crc32(INSIDE) == crc
    [r] = FtpServer(tree).handle(op(M.MAV_FTP_OPCODE_CALCFILECRC, data=b"data.bin"), GCS, 0.0)
    assert parse(r)[7] == struct.pack("<I", crc)


def test_reply_sequence_wraps_at_65535(tree: Path) -> None:
    [r] = FtpServer(tree).handle(op(M.MAV_FTP_OPCODE_NONE, seq=0xFFFF), GCS, 0.0)
    assert parse(r)[0] == 0


# ------------------------------------------------------------ sessions
def test_unknown_foreign_terminated_and_reset_sessions_are_invalid(tree: Path) -> None:
    server = FtpServer(tree)
    read = op(M.MAV_FTP_OPCODE_READFILE, session=3, size=10)
    assert nak_error(server.handle(read, GCS, 0.0)[0]) == M.MAV_FTP_ERR_INVALIDSESSION
    session = parse(open_ro(server, "data.bin"))[1]
    read = op(M.MAV_FTP_OPCODE_READFILE, session=session, size=10)
    assert nak_error(server.handle(read, OTHER_GCS, 0.0)[0]) == M.MAV_FTP_ERR_INVALIDSESSION
    # Another GCS's reset leaves our session alone; ours ends it.
    server.handle(op(M.MAV_FTP_OPCODE_RESETSESSION), OTHER_GCS, 0.0)
    assert parse(server.handle(read, GCS, 0.0)[0])[2] == M.MAV_FTP_OPCODE_ACK
    server.handle(op(M.MAV_FTP_OPCODE_RESETSESSION), GCS, 0.0)
    assert nak_error(server.handle(read, GCS, 0.0)[0]) == M.MAV_FTP_ERR_INVALIDSESSION
    session = parse(open_ro(server, "data.bin", seq=9))[1]
    end = op(M.MAV_FTP_OPCODE_TERMINATESESSION, session=session)
    assert parse(server.handle(end, GCS, 0.0)[0])[2] == M.MAV_FTP_OPCODE_ACK
    assert nak_error(server.handle(end, GCS, 0.0)[0]) == M.MAV_FTP_ERR_INVALIDSESSION


def test_sessions_run_out_until_one_has_been_idle_long_enough(tree: Path) -> None:
    server = FtpServer(tree)
    for i in range(MAX_SESSIONS):
        assert parse(open_ro(server, "data.bin", seq=2 * i))[2] == M.MAV_FTP_OPCODE_ACK
    full = open_ro(server, "data.bin", seq=100, now_s=SESSION_IDLE_S - 1)
    assert nak_error(full) == M.MAV_FTP_ERR_NOSESSIONSAVAILABLE
    late = open_ro(server, "data.bin", seq=102, peer=OTHER_GCS, now_s=SESSION_IDLE_S + 1)
    assert parse(late)[2] == M.MAV_FTP_OPCODE_ACK


def test_an_unsigned_peer_holding_every_session_cannot_keep_a_signed_gcs_out(tree: Path) -> None:
    """With signing required, unsigned peers may read, but a trusted (signed) open takes
    the least recently used of their sessions; the spoofer's session is then invalid."""
    server = FtpServer(tree)
    spoofer = (77, 190)
    sessions = []
    for i in range(MAX_SESSIONS):
        [r] = server.handle(op(M.MAV_FTP_OPCODE_OPENFILERO, 2 * i, data=b"data.bin"), spoofer,
                            float(i), trusted=False)
        sessions.append(parse(r)[1])
    [refused] = server.handle(op(M.MAV_FTP_OPCODE_OPENFILERO, 50, data=b"data.bin"), spoofer,
                              5.0, trusted=False)
    assert nak_error(refused) == M.MAV_FTP_ERR_NOSESSIONSAVAILABLE  # no eviction among equals
    got = open_ro(server, "data.bin", seq=100, now_s=5.0)  # a trusted GCS, within 30 s
    _, sid, opcode, *_ = parse(got)
    assert opcode == M.MAV_FTP_OPCODE_ACK and sid == sessions[0]  # the oldest unsigned one
    [stale] = server.handle(op(M.MAV_FTP_OPCODE_READFILE, 60, sid, 0, DATA_MAX), spoofer, 6.0,
                            trusted=False)
    assert nak_error(stale) == M.MAV_FTP_ERR_INVALIDSESSION


# ------------------------------------------------------------ malformed requests
def test_malformed_and_write_requests_get_the_right_nak(tree: Path) -> None:
    server = FtpServer(tree)
    too_big = op(M.MAV_FTP_OPCODE_OPENFILERO, size=DATA_MAX + 1, data=b"data.bin")
    assert nak_error(server.handle(too_big, GCS, 0.0)[0]) == M.MAV_FTP_ERR_INVALIDDATASIZE
    assert nak_error(server.handle(op(99), GCS, 0.0)[0]) == M.MAV_FTP_ERR_UNKNOWNCOMMAND
    for write in (M.MAV_FTP_OPCODE_CREATEFILE, M.MAV_FTP_OPCODE_WRITEFILE,
                  M.MAV_FTP_OPCODE_REMOVEFILE, M.MAV_FTP_OPCODE_OPENFILEWO,
                  M.MAV_FTP_OPCODE_RENAME, M.MAV_FTP_OPCODE_TRUNCATEFILE):
        reply = server.handle(op(write, data=b"data.bin"), GCS, 0.0)[0]
        assert nak_error(reply) == M.MAV_FTP_ERR_FILEPROTECTED
    assert (tree / "data.bin").read_bytes() == INSIDE
    assert nak_error(open_ro(server, "\xff\xfe")) == M.MAV_FTP_ERR_FILENOTFOUND
    short = bytes([1, 0, 0, M.MAV_FTP_OPCODE_READFILE])  # trimmed: the rest is zeros
    assert nak_error(server.handle(short, GCS, 0.0)[0]) == M.MAV_FTP_ERR_INVALIDSESSION
    # A reply (ACK or NAK) is never answered: two servers must not talk forever.
    assert server.handle(op(M.MAV_FTP_OPCODE_ACK), GCS, 0.0) == []
    assert server.handle(op(M.MAV_FTP_OPCODE_NAK), GCS, 0.0) == []


def test_huge_offsets_are_end_of_file(tree: Path) -> None:
    server = FtpServer(tree)
    session = parse(open_ro(server, "data.bin"))[1]
    for opcode in (M.MAV_FTP_OPCODE_READFILE, M.MAV_FTP_OPCODE_BURSTREADFILE):
        [r] = server.handle(op(opcode, session=session, offset=0xFFFFFFFF, size=DATA_MAX),
                            GCS, 0.0)
        assert nak_error(r) == M.MAV_FTP_ERR_EOF


# ------------------------------------------------------------ the jail
ESCAPES = ["../secret.txt", "/../secret.txt", "sub/../../secret.txt", "//..//secret.txt",
           "./../secret.txt", "../rootx/secret.txt", "link_out", "dirlink_out/secret.txt",
           "passwd", "/etc/passwd", str(Path("/etc/passwd")), "fifo", "sub", "/",
           "link_in", "%2e%2e/secret.txt", "..\\secret.txt", "sub/small.txt/.."]


@pytest.mark.parametrize("path", ESCAPES)
def test_no_path_reads_outside_the_jail(tree: Path, path: str) -> None:
    server = FtpServer(tree)
    for opcode in (M.MAV_FTP_OPCODE_OPENFILERO, M.MAV_FTP_OPCODE_CALCFILECRC):
        [r] = server.handle(op(opcode, data=path.encode()), GCS, 0.0)
        assert nak_error(r) == M.MAV_FTP_ERR_FILENOTFOUND
    assert server.sessions == {}


@pytest.mark.parametrize("path", ["..", "/..", "dirlink_out", "sub/../..", "fifo"])
def test_no_directory_outside_the_jail_is_listed(tree: Path, path: str) -> None:
    [r] = FtpServer(tree).handle(op(M.MAV_FTP_OPCODE_LISTDIRECTORY, data=path.encode()), GCS,
                                 0.0)
    assert nak_error(r) == M.MAV_FTP_ERR_FILENOTFOUND


# Weighted towards what escapes a jail, as a fuzzer's dictionary is: `..`, links, the
# sibling whose name starts like the root's, the secret's name; the rest varies the paths.
COMPONENTS = ["..", "..", "..", "../rootx", "secret.txt", "secret.txt", "rootx", "link_out",
              "dirlink_out", "passwd", "sub", "small.txt", "data.bin", "link_in", "fifo", ".",
              "", "etc", "%2e%2e", "\\..", "..\x00", "/"]
PATH_OPCODES = [M.MAV_FTP_OPCODE_OPENFILERO, M.MAV_FTP_OPCODE_CALCFILECRC,
                M.MAV_FTP_OPCODE_LISTDIRECTORY]
OTHER_OPCODES = [M.MAV_FTP_OPCODE_READFILE, M.MAV_FTP_OPCODE_BURSTREADFILE,
                 M.MAV_FTP_OPCODE_TERMINATESESSION, M.MAV_FTP_OPCODE_RESETSESSION,
                 M.MAV_FTP_OPCODE_NONE, M.MAV_FTP_OPCODE_CREATEFILE]
OFFSETS = st.sampled_from([0, 1, 100, 3075, 3076, 3077, 0xFFFFFFFF]) | st.integers(0, 2**32 - 1)
paths = st.builds(lambda lead, parts: "/" * lead + "/".join(parts),
                  st.integers(0, 3), st.lists(st.sampled_from(COMPONENTS), min_size=1,
                                              max_size=5))
requests = st.builds(
    lambda opcode, seq, session, offset, size, path, raw: (
        op(opcode, seq, session, offset, size, path.encode()[:DATA_MAX])
        if raw is None else raw),
    st.sampled_from(PATH_OPCODES) | st.sampled_from(OTHER_OPCODES) | st.integers(0, 255),
    st.integers(0, 0xFFFF), st.integers(0, 4) | st.integers(0, 255), OFFSETS,
    st.none() | st.integers(0, 255), paths, st.none() | st.none() | st.binary(max_size=260))
scripts = st.lists(st.tuples(requests, st.sampled_from([GCS, OTHER_GCS])), max_size=25)
path_requests = st.builds(lambda opcode, path: op(opcode, data=path.encode()[:DATA_MAX]),
                          st.sampled_from(PATH_OPCODES), paths)
path_scripts = st.lists(st.tuples(path_requests, st.just(GCS)), min_size=1, max_size=25)
FUZZ_SLICE = settings(FUZZ, max_examples=EXAMPLES if LONG_RUN else 150,
                      suppress_health_check=[HealthCheck.function_scoped_fixture,
                                             HealthCheck.too_slow, HealthCheck.data_too_large])


def leaks(server: FtpServer, script: list) -> str:
    """What of the outside `script` got out of `server` ("" for nothing); asserts the
    replies are well formed on the way."""
    secret_crc = struct.pack("<I", mavlink_crc32(SECRET))
    inside_crcs = {struct.pack("<I", mavlink_crc32(b)) for b in (INSIDE, b"hello")}
    for now_s, (payload, peer) in enumerate(script):
        for r in server.handle(payload, peer, float(now_s)):
            assert len(r) == 251
            _, _, opcode, size, req, _, _, data = parse(r)
            assert opcode in (M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK) and size <= DATA_MAX
            if b"SECRET" in data or b"root:" in data:
                return "file content"
            if req == M.MAV_FTP_OPCODE_LISTDIRECTORY and (b"secret" in data or b"rootx" in data):
                return "directory listing"
            if req == M.MAV_FTP_OPCODE_CALCFILECRC and data == secret_crc \
                    and data not in inside_crcs:
                return "CRC"
        if any(s.content not in (INSIDE, b"hello") for s in server.sessions.values()):
            return "open session"
    assert len(server.sessions) <= MAX_SESSIONS
    return ""


@FUZZ_SLICE
@given(scripts)
def test_fuzz_finds_no_escape_and_no_crash(tree: Path, script: list) -> None:
    assert leaks(FtpServer(tree), script) == ""


@FUZZ_SLICE
@given(path_scripts)
def test_fuzz_of_paths_alone_finds_no_escape(tree: Path, script: list) -> None:
    assert leaks(FtpServer(tree), script) == ""


class FollowsLinks(Jail):
    """The naive jail: refuses `..` but opens the joined path, following links."""

    def read(self, path: str) -> bytes:
        target = self.root / "/".join(self.components(path))
        if not target.is_file():  # (a FIFO would block the test)
            raise FtpRefused(M.MAV_FTP_ERR_FILENOTFOUND)
        return target.read_bytes()


class PrefixCheck(Jail):
    """The other classic: resolve, then check the *string* prefix ("root" matches "rootx")."""

    def read(self, path: str) -> bytes:
        real = os.path.realpath(self.root / path.lstrip("/"))
        if not real.startswith(str(self.root)) or not os.path.isfile(real):
            raise FtpRefused(M.MAV_FTP_ERR_FILENOTFOUND)
        return Path(real).read_bytes()


@pytest.mark.parametrize("broken", [FollowsLinks, PrefixCheck])
def test_the_fuzz_catches_a_jail_with_a_classic_hole(tree: Path, broken: type) -> None:
    """The fuzz's power: the paths' search finds the hole in two naive jails."""
    def escapes(script: list) -> bool:
        server = FtpServer(tree)
        server.jail = broken(tree)
        return leaks(server, script) != ""

    search = settings(FUZZ, max_examples=EXAMPLES * 20, phases=[Phase.generate])  # no shrinking
    assert find(path_scripts, escapes, settings=search)


def test_a_slow_radio_gets_short_bursts_that_still_add_up_to_the_file(tree: Path) -> None:
    radio_57600_baud = 57600 / 10  # bytes per second on the wire
    packets = burst_packets_for(radio_57600_baud)
    assert packets == 5 and burst_packets_for(None) == BURST_PACKETS
    server = FtpServer(tree)
    session = parse(open_ro(server, "data.bin"))[1]
    replies = server.handle(op(M.MAV_FTP_OPCODE_BURSTREADFILE, 2, session, 0, DATA_MAX), GCS,
                            0.0, burst_packets=packets)
    assert len(replies) == packets and parse(replies[-1])[5] == 1  # burst_complete
