"""The router over real sockets: what reaches handlers, what is counted, what is forgotten."""

from __future__ import annotations

import socket
from collections.abc import Callable

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import free_loopback_port, open_link
from autopilot_bridge.router import Router
from companion.clock import SimClock

GCS_MAV = M.MAVLink(None, srcSystem=255, srcComponent=190)


def heartbeat() -> bytes:
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, 8, 0, 0, 0, 3).pack(GCS_MAV)


def listener() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(1.0)
    return s


def test_a_frame_sent_on_one_link_reaches_only_that_link() -> None:
    a, b = listener(), listener()
    router = Router([open_link(f"udpout:127.0.0.1:{s.getsockname()[1]}") for s in (a, b)],
                    SimClock())
    try:
        router.send(b"to b only", link=1)
        router.send(b"to all")
        assert b.recv(100) == b"to b only"
        assert a.recv(100) == b"to all" and b.recv(100) == b"to all"
        assert [s.sent for s in router.stats().values()] == [1, 2]
    finally:
        router.close()
        a.close()
        b.close()


def test_a_handler_that_raises_is_counted_and_the_next_message_still_handled() -> None:
    port = free_loopback_port()
    router = Router([open_link(f"udpin:127.0.0.1:{port}")], SimClock())
    seen: list[tuple[str, int]] = []

    def buggy(msg: object, link: int) -> None:
        if msg.get_type() == "PING":  # type: ignore[attr-defined]
            raise ZeroDivisionError

    router.subscribe(buggy)
    router.subscribe(lambda msg, link: seen.append((msg.get_type(), link)))
    gcs = listener()
    try:
        gcs.sendto(M.MAVLink_ping_message(0, 0, 0, 0).pack(GCS_MAV) + heartbeat(),
                   ("127.0.0.1", port))
        for _ in range(20):
            router.poll(0.01)
        assert seen == [("PING", 0), ("HEARTBEAT", 0)]
        assert router.totals().handler_errors == 1 and router.totals().received == 2
    finally:
        router.close()
        gcs.close()


def test_tcp_clients_that_leave_take_their_parsers_with_them() -> None:
    """Forty clients come, each sends half a frame, and leave: the router keeps no parser
    for any of them (today's leak was one parser per client ever seen)."""
    port = free_loopback_port(socket.SOCK_STREAM)
    router = Router([open_link(f"tcpin:127.0.0.1:{port}")], SimClock())
    try:
        for _ in range(40):
            with socket.create_connection(("127.0.0.1", port)) as c:
                for _ in range(5):
                    router.poll(0.01)
                c.sendall(heartbeat()[:7])
                for _ in range(5):
                    router.poll(0.01)
            for _ in range(5):
                router.poll(0.01)
        assert router.peers(0) == 0
        assert len(router.links[0].fileobjs()) == 1  # only the listening socket
    finally:
        router.close()


def test_a_telemetry_log_on_a_full_disk_stops_logging_says_so_once_and_the_frames_fly_on(
        tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pathlib import Path

    from autopilot_bridge.tlog import TelemetryLog

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(2.0)
    tlog = TelemetryLog(Path("/dev/full"))  # every write: ENOSPC, as a full SD card gives
    router = Router([open_link(f"udpout:127.0.0.1:{gcs.getsockname()[1]}")], SimClock(), tlog)
    notices: list[str] = []
    router.subscribe_notices(notices.append)
    frame = M.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3).pack(M.MAVLink(None))
    for _ in range(2000):  # past the 64 KiB write buffer
        router.send(frame)
    tlog.flush()
    for _ in range(3):
        router.poll(0.0)
    assert tlog.failure is not None and "No space left on device" in tlog.failure
    assert notices == [tlog.failure]
    assert gcs.recv(512) == frame  # the link still carries every frame
    router.close()
    gcs.close()


def test_an_unchanged_set_of_sockets_is_left_registered_and_a_new_client_is_added() -> None:
    """Every poll asks the links what to wait on; the same answer as last time leaves the
    selector alone (walking its map cost ~4 µs a turn of the loop, in every round trip)."""
    port = free_loopback_port(socket.SOCK_STREAM)
    router = Router([open_link(f"tcpin:127.0.0.1:{port}")], SimClock())
    selector = router._selector
    calls: list[str] = []

    def spy(name: str) -> Callable[..., object]:
        original = getattr(selector, name)

        def call(*args: object) -> object:
            calls.append(name)
            return original(*args)
        return call

    for name in ("register", "modify", "unregister", "get_map"):
        setattr(selector, name, spy(name))
    seen: list[str] = []
    router.subscribe(lambda msg, link: seen.append(msg.get_type()))
    try:
        for _ in range(5):
            router.poll(0.0)
        assert calls == []
        with socket.create_connection(("127.0.0.1", port)) as client:
            for _ in range(5):
                router.poll(0.01)
            assert "register" in calls
            settled = len(calls)
            client.sendall(heartbeat())
            for _ in range(5):
                router.poll(0.01)
            assert seen == ["HEARTBEAT"] and len(calls) == settled
        for _ in range(5):
            router.poll(0.01)
        assert "unregister" in calls and len(router.links[0].fileobjs()) == 1
    finally:
        router.close()


def test_a_datagram_of_one_whole_frame_skips_the_byte_stream_parser() -> None:
    """~3 µs of every round trip of a transfer: the frame is decoded in one step."""
    router = Router([open_link(f"udpout:127.0.0.1:{free_loopback_port()}")], SimClock())
    seen: list[str] = []
    router.subscribe(lambda msg, link: seen.append(msg.get_type()))
    try:
        router.feed(0, "gcs", heartbeat())  # the peer's parser is made
        parser = router._links[0].parsers["gcs"]
        streamed = parser.parse_buffer

        def refuse(data: bytes) -> object:
            raise AssertionError("byte-stream parsed")
        parser.parse_buffer = refuse  # type: ignore[method-assign]
        router.feed(0, "gcs", heartbeat())
        parser.parse_buffer = streamed  # type: ignore[method-assign]
        router.feed(0, "gcs", heartbeat() + heartbeat())  # two frames: the stream parser
        assert seen == ["HEARTBEAT"] * 4 and router.totals().dropped == 0
    finally:
        router.close()
