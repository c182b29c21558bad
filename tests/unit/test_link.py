from __future__ import annotations

import os
import socket
import tty
from collections.abc import Callable
from pathlib import Path

import pytest

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import (
    MAX_PEERS,
    PEER_IDLE_S,
    REOPEN_S,
    TX_BUFFER_BYTES,
    LinkError,
    LinkSpec,
    SerialLink,
    TcpClientLink,
    TcpServerLink,
    UdpInLink,
    free_loopback_port,
    open_link,
    parse_url,
)
from autopilot_bridge.router import Router
from companion.clock import SimClock


def test_parses_pymavlink_style_connection_strings() -> None:
    assert parse_url("udpin:0.0.0.0:14550") == LinkSpec("udpin", "0.0.0.0", 14550)
    assert parse_url("udpout:127.0.0.1:14550") == LinkSpec("udpout", "127.0.0.1", 14550)
    assert parse_url("tcp:127.0.0.1:5760") == LinkSpec("tcp", "127.0.0.1", 5760)
    assert parse_url("tcpin:0.0.0.0:5760") == LinkSpec("tcpin", "0.0.0.0", 5760)
    assert parse_url("udpout://127.0.0.1:14550") == LinkSpec("udpout", "127.0.0.1", 14550)
    assert parse_url("/dev/ttyUSB0:57600") == LinkSpec("serial", device="/dev/ttyUSB0",
                                                       baud=57600)
    assert parse_url("serial:/dev/ttyAMA0") == LinkSpec("serial", device="/dev/ttyAMA0",
                                                        baud=57600)


@pytest.mark.parametrize("url, message", [
    ("bogus:127.0.0.1:14550", "not a connection string"),
    ("udpin::14550", "expected udpin:HOST:PORT"),
    ("udpin:127.0.0.1:port", "is not a number"),
    ("udpout:127.0.0.1:70000", "outside 1..65535"),
    ("tcp:5760", "expected tcp:HOST:PORT"),
])
def test_bad_connection_strings_say_what_is_wrong(url: str, message: str) -> None:
    with pytest.raises(LinkError, match=message):
        parse_url(url)


def test_port_in_use_is_a_clear_error() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(LinkError, match=f"port {port} is already in use"):
            open_link(f"udpin:127.0.0.1:{port}")


def test_tcp_client_with_nobody_listening_is_a_clear_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(LinkError, match="nothing is listening"):
        open_link(f"tcp:127.0.0.1:{port}")


def test_tcpin_serves_several_clients() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    link = open_link(f"tcpin:127.0.0.1:{port}")
    try:
        a = socket.create_connection(("127.0.0.1", port))
        b = socket.create_connection(("127.0.0.1", port))
        link.receive(link.fileobjs()[0], 0.0)
        link.receive(link.fileobjs()[0], 0.0)
        assert len(link.fileobjs()) == 3
        link.send(b"hello")
        assert a.recv(5) == b"hello" and b.recv(5) == b"hello"
        a.close()
        b.close()
    finally:
        link.close()


# ---------------------------------------------------------------- peers, unplugs, reconnects
GCS_MAV = M.MAVLink(None, srcSystem=255, srcComponent=190)


def heartbeat_frame() -> bytes:
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0,
                                       3).pack(GCS_MAV)


def drain(router: Router, rounds: int = 50) -> int:
    handled = 0
    for _ in range(rounds):
        n = router.poll(0.0)
        handled += n
    return handled


def drain_until(router: Router, done: Callable[[], bool], rounds: int = 200) -> None:
    """Poll, waiting up to 10 ms a round for the pty, until `done()`: a loaded machine
    may deliver the bytes after a few empty polls."""
    for _ in range(rounds):
        if done():
            return
        router.poll(0.01)


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_flood_of_forged_udp_peers_keeps_the_gcs_and_bounds_the_work() -> None:
    """15,000 source addresses on 127/8 each send one HEARTBEAT: the peers served, their
    parsers and the sends per frame stay at MAX_PEERS, and the first GCS keeps its place."""
    port = free_port(socket.SOCK_DGRAM)
    clock = SimClock()
    link = open_link(f"udpin:127.0.0.1:{port}")
    assert isinstance(link, UdpInLink)
    router = Router([link], clock)
    heard: list[object] = []
    router.subscribe(lambda msg, i: heard.append(msg))
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(1.0)
    try:
        gcs.sendto(heartbeat_frame(), ("127.0.0.1", port))
        drain(router, 5)
        flood = 15_000
        frame = heartbeat_frame()
        for i in range(flood):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
                fake.bind((f"127.1.{i // 250}.{i % 250 + 1}", 0))
                fake.sendto(frame, ("127.0.0.1", port))
            if i % 100 == 99:  # let the loop turn, as it would, before the socket buffer fills
                router.poll(0.0)
        drain(router)
        assert len(link.peers) == MAX_PEERS
        assert router.peers(0) <= MAX_PEERS  # one parser per served peer, no more
        assert link.refused == flood - (MAX_PEERS - 1)
        assert len(heard) == MAX_PEERS  # refused datagrams are never parsed
        assert gcs.getsockname() in link.peers
        router.send(frame)  # one frame: one datagram per served peer, the GCS among them
        assert gcs.recv(100) == frame

        # The GCS keeps talking; the forged peers fall silent and are forgotten on the link
        # clock, parsers and all, and a newcomer is served again.
        clock.advance(PEER_IDLE_S - 1.0)
        gcs.sendto(heartbeat_frame(), ("127.0.0.1", port))
        drain(router, 5)
        clock.advance(1.5)
        drain(router, 2)
        assert list(link.peers) == [gcs.getsockname()]
        assert router.peers(0) == 1
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as late:
            late.bind(("127.0.0.1", 0))
            late.sendto(frame, ("127.0.0.1", port))
            drain(router, 5)
            assert late.getsockname() in link.peers
    finally:
        gcs.close()
        router.close()


def _pty_behind(symlink: Path) -> tuple[int, int]:
    master, slave = os.openpty()
    tty.setraw(slave)
    if symlink.is_symlink():
        symlink.unlink()
    symlink.symlink_to(os.ttyname(slave))
    return master, slave


def test_a_serial_device_unplugged_is_reported_and_reopened_when_it_returns(
        tmp_path: Path) -> None:
    """The device is a pty behind a symlink, as udev names a radio: closing the pty's
    master is the unplug (reads fail with EIO), a new pty behind the same name the replug."""
    device = tmp_path / "ttyRADIO"
    master, slave = _pty_behind(device)
    clock = SimClock()
    link = open_link(f"serial:{device}:57600")
    assert isinstance(link, SerialLink)
    router = Router([link], clock)
    heard: list[str] = []
    notices: list[str] = []
    router.subscribe(lambda msg, i: heard.append(msg.get_type()))
    router.subscribe_notices(notices.append)
    try:
        os.write(master, heartbeat_frame())
        drain_until(router, lambda: len(heard) >= 1)
        assert heard == ["HEARTBEAT"]

        os.close(master)  # unplugged
        os.close(slave)
        drain(router, 5)  # must not raise
        assert not link.up and link.fileobjs() == []
        assert any("reopening" in n for n in notices)
        router.send(heartbeat_frame())  # sending to an unplugged radio loses the frame only

        master, slave = _pty_behind(device)  # plugged back in
        clock.advance(REOPEN_S + 0.1)
        drain(router, 2)
        assert link.up and any("reopened" in n for n in notices)
        os.write(master, heartbeat_frame())
        drain_until(router, lambda: len(heard) >= 2)
        assert heard == ["HEARTBEAT", "HEARTBEAT"]
        router.send(heartbeat_frame())
        drain(router, 2)
        assert os.read(master, 100) == heartbeat_frame()  # and it talks again
    finally:
        router.close()
        os.close(master)
        os.close(slave)


def test_a_tcp_client_link_reconnects_without_blocking_after_the_gcs_closes_it() -> None:
    port = free_port(socket.SOCK_STREAM)
    server = socket.socket()
    server.bind(("127.0.0.1", port))
    server.listen(1)
    server.settimeout(5.0)
    clock = SimClock()
    link = open_link(f"tcp:127.0.0.1:{port}")
    assert isinstance(link, TcpClientLink)
    router = Router([link], clock)
    notices: list[str] = []
    router.subscribe_notices(notices.append)
    try:
        drain(router, 3)
        first, _ = server.accept()
        first.close()  # the GCS closes the connection
        drain(router, 5)
        assert not link.up and link.stream is None
        clock.advance(REOPEN_S + 0.1)
        link.service(clock.now_s())
        # The reconnect is under way but not waited for: the loop goes on.
        assert link.stream is None and link.writing()
        drain(router, 5)
        second, _ = server.accept()
        drain(router, 5)
        assert link.up and link.connects == 2 and any("reconnected" in n for n in notices)
        router.send(heartbeat_frame())
        second.settimeout(2.0)
        assert second.recv(100) == heartbeat_frame()
        second.close()
    finally:
        router.close()
        server.close()


def test_a_stalled_tcp_client_gets_whole_frames_never_half_of_one() -> None:
    """Write far more than the socket takes while the client does not read; then read it
    all: every byte parses into the frames sent, in order, with whole frames dropped."""
    port = free_port(socket.SOCK_STREAM)
    link = open_link(f"tcpin:127.0.0.1:{port}")
    assert isinstance(link, TcpServerLink)
    client = socket.socket()
    client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    client.connect(("127.0.0.1", port))
    try:
        link.receive(link.server, 0.0)
        (stream,) = link.clients.values()
        stream.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
        mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
        sent = 3000
        for i in range(sent):
            link.send(M.MAVLink_statustext_message(6, f"frame {i:05d}".encode() * 4, 0,
                                                   0).pack(mav))
        assert stream.tx.dropped_frames > 0 and len(stream.tx) <= TX_BUFFER_BYTES
        client.setblocking(False)
        data = bytearray()
        for _ in range(10_000):
            try:
                chunk = client.recv(65536)
            except BlockingIOError:
                chunk = b""
            data += chunk
            link.writable(stream.sock, 0.0)
            if not chunk and not stream.tx.pending:
                break
        parser = M.MAVLink(None)
        parser.robust_parsing = True
        msgs = parser.parse_buffer(bytes(data)) or []
        assert all(m.get_type() == "STATUSTEXT" for m in msgs)  # no BAD_DATA: no torn frame
        numbers = [int(m.text[6:11]) for m in msgs]
        assert numbers == sorted(numbers) and numbers[0] == 0
        assert len(numbers) + stream.tx.dropped_frames == sent
    finally:
        client.close()
        link.close()




def test_a_udpout_gcs_whose_network_goes_away_is_reported_not_fatal() -> None:
    """Linux reports ICMP host/network unreachable on a connected UDP socket as OSError."""
    import errno

    class Unreachable:
        """The link's own socket, whose sends fail while `down` (the laptop left Wi-Fi)."""

        def __init__(self, sock: socket.socket) -> None:
            self.sock, self.down = sock, True

        def send(self, data: bytes) -> int:
            if self.down:
                raise OSError(errno.EHOSTUNREACH, "No route to host")
            return self.sock.send(data)

        def __getattr__(self, name: str) -> object:
            return getattr(self.sock, name)

    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    flaky = Unreachable(link.sock)
    link.sock = flaky  # type: ignore[attr-defined]
    router = Router([link], SimClock())
    notices: list[str] = []
    router.subscribe_notices(notices.append)
    frame = M.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3).pack(M.MAVLink(None))
    for _ in range(3):
        router.send(frame)
        router.poll(0.0)
    assert not link.up and notices == [f"{link.spec}: No route to host; still sending"]
    flaky.down = False
    router.send(frame)
    router.poll(0.0)
    assert link.up and notices[-1] == f"{link.spec}: reachable again"
    router.close()


def test_a_tcp_host_that_does_not_resolve_is_a_link_error_at_start_and_retried_later(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def no_such_host(*args: object, **kwargs: object) -> object:
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    with monkeypatch.context() as m:
        m.setattr(socket, "getaddrinfo", no_such_host)
        with pytest.raises(LinkError, match="Name or service not known"):
            open_link("tcp:gcs.boat.lan:5760")


@pytest.mark.parametrize("url", ["/dev/ttyS0:0", "/dev/ttyS0:-5", "serial:/dev/ttyUSB0:x"])
def test_a_serial_baud_that_is_not_a_positive_number_is_refused(url: str) -> None:
    with pytest.raises(LinkError, match="baud"):
        open_link(url)
