"""MAVLink FTP under a crowd: every system id on the radio opening and resetting in turn."""

from __future__ import annotations

import struct
import tracemalloc
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.ftp_server import MAX_SESSIONS, FtpServer
from tests.unit.test_ftp_server import INSIDE, download, nak_error, op, open_ro, parse, tree

__all__ = ["tree"]  # the fixture, used by name


def test_a_sweep_of_system_ids_leaves_no_memory_behind(tree: Path) -> None:
    server = FtpServer(tree)

    def sweep(first: int, count: int) -> None:
        for k in range(first, first + count):
            peer = (k % 250 + 1, k // 250)
            _, session, opcode, *_ = parse(open_ro(server, "data.bin", peer=peer))
            assert opcode == M.MAV_FTP_OPCODE_ACK
            [reset] = server.handle(op(M.MAV_FTP_OPCODE_RESETSESSION, 1, session), peer, 0.0)
            assert parse(reset)[2] == M.MAV_FTP_OPCODE_ACK

    sweep(0, 200)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    sweep(200, 2000)
    grown = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(before, "filename"))
    tracemalloc.stop()
    assert grown < 100_000  # before: ~0.8 MB, a table entry for each peer ever seen
    assert download(server, "data.bin") == INSIDE  # the GCS still gets its file


def test_a_retried_open_still_gets_its_session_among_other_peers(tree: Path) -> None:
    server = FtpServer(tree)
    first = open_ro(server, "data.bin", seq=5)
    for k in range(MAX_SESSIONS - 1):
        open_ro(server, "data.bin", peer=(100 + k, 1))
    assert open_ro(server, "data.bin", seq=5) == first  # the ACK was lost: same reply
    assert nak_error(open_ro(server, "data.bin", peer=(200, 1))) == \
        M.MAV_FTP_ERR_NOSESSIONSAVAILABLE
    assert struct.unpack("<I", parse(first)[7])[0] == len(INSIDE)
