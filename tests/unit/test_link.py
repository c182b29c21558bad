from __future__ import annotations

import socket

import pytest

from autopilot_bridge.link import LinkError, LinkSpec, open_link, parse_url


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
