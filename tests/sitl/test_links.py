"""Several links at once, of every kind a boat uses: UDP, TCP and a serial device."""

from __future__ import annotations

import os
import select
import socket
import subprocess
import tty
from pathlib import Path

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import free_loopback_port
from companion.clock import WallClock
from mission.gcs_client import Gcs
from tests.sitl.sim_process import corral_command, free_udp_port


def free_tcp_port() -> int:
    return free_loopback_port(socket.SOCK_STREAM)


def read_messages(read, seconds: float) -> list:  # type: ignore[no-untyped-def]
    parser = M.MAVLink(None)
    clock = WallClock()
    end = clock.now_s() + seconds
    out = []
    while clock.now_s() < end:
        data = read()
        if data:
            out += parser.parse_buffer(data) or []
    return out


def test_udp_tcp_and_serial_links_at_once(tmp_path: Path) -> None:
    udp_port, tcp_port = free_udp_port(), free_tcp_port()
    master, slave = os.openpty()
    tty.setraw(slave)
    device = os.ttyname(slave)
    proc = subprocess.Popen(
        [*corral_command(), "sim", "--speedup", "0", "--state-dir", str(tmp_path / "s"),
         "--gcs", f"udpout:127.0.0.1:{udp_port}", "--gcs", f"tcpin:127.0.0.1:{tcp_port}",
         "--gcs", f"{device}:57600"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        gcs = Gcs(udp_port)
        assert gcs.heartbeat(15.0) is not None
        gcs.close()
        with socket.create_connection(("127.0.0.1", tcp_port), timeout=10) as tcp:
            tcp.settimeout(0.2)

            def read_tcp() -> bytes:
                try:
                    return tcp.recv(4096)
                except TimeoutError:
                    return b""

            assert any(m.get_type() == "HEARTBEAT" for m in read_messages(read_tcp, 3.0))

        def read_pty() -> bytes:
            ready, _, _ = select.select([master], [], [], 0.2)
            return os.read(master, 4096) if ready else b""

        # Ask over the serial link for the parameters: they come back on it, paced for 57600.
        request = M.MAVLink_param_request_list_message(1, 1).pack(
            M.MAVLink(None, srcSystem=255, srcComponent=190))
        os.write(master, request)
        msgs = read_messages(read_pty, 4.0)
        assert any(m.get_type() == "HEARTBEAT" for m in msgs)
        values = {m.param_index for m in msgs if m.get_type() == "PARAM_VALUE"}
        count = next(m.param_count for m in msgs if m.get_type() == "PARAM_VALUE")
        assert values == set(range(count))
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        os.close(master)
        os.close(slave)


def test_a_port_in_use_is_reported_clearly(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        result = subprocess.run(
            [*corral_command(), "sim", "--state-dir", str(tmp_path / "s"), "--gcs",
             f"udpin:127.0.0.1:{port}"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert f"port {port} is already in use" in result.stderr


def test_a_bad_connection_string_is_reported_clearly(tmp_path: Path) -> None:
    result = subprocess.run(
        [*corral_command(), "sim", "--state-dir", str(tmp_path / "s"), "--gcs", "carrier-pigeon"],
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "not a connection string" in result.stderr


def test_a_tcp_client_link_comes_back_after_the_gcs_closes_it(tmp_path: Path) -> None:
    """`--gcs tcp:HOST:PORT` connects out to a listening GCS; when the GCS drops the
    connection the boat connects again on its own and carries on."""
    port = free_tcp_port()
    server = socket.socket()
    server.bind(("127.0.0.1", port))
    server.listen(1)
    server.settimeout(20.0)
    proc = subprocess.Popen(
        [*corral_command(), "sim", "--speedup", "1", "--state-dir", str(tmp_path / "s"),
         "--gcs", f"tcp:127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        for _ in range(2):  # the first connection, then the one after the GCS hung up
            conn, _ = server.accept()
            conn.settimeout(0.2)

            def read_tcp(conn: socket.socket = conn) -> bytes:
                try:
                    return conn.recv(4096)
                except TimeoutError:
                    return b""

            assert any(m.get_type() == "HEARTBEAT" for m in read_messages(read_tcp, 2.5))
            conn.close()
        assert proc.poll() is None
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        server.close()
