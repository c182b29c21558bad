"""Stream rates per link, TIMESYNC and SYS_STATUS, for one boat served over real links.

The boat is the SITL stack (world, simulated boards, autopilot, vehicle) on a router
whose link clock the test advances; the ground stations are pymavlink peers on UDP
sockets and on a pty standing in for a 57600-baud radio.
"""

from __future__ import annotations

import os
import select
import socket
import tty
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import open_link
from autopilot_bridge.router import Router
from autopilot_bridge.telemetry import TELEMETRY_SHARE
from autopilot_bridge.vehicle import MavlinkVehicle
from companion.autopilot import Autopilot
from companion.clock import SimClock
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.world import SimBoards, World

GCS_MAV = M.MAVLink(None, srcSystem=255, srcComponent=190)
BAUD = 57600
TICK_S = 0.01


class UdpGcs:
    """A ground station listening where the boat's udpout link sends."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.parser = M.MAVLink(None)
        self.boat: tuple[str, int] | None = None

    def read(self) -> list:
        out = []
        while True:
            try:
                data, self.boat = self.sock.recvfrom(65535)
            except BlockingIOError:
                return out
            out += self.parser.parse_buffer(data) or []

    def send(self, msg: object) -> None:
        assert self.boat is not None, "the boat has not been heard yet"
        self.sock.sendto(msg.pack(GCS_MAV), self.boat)  # type: ignore[attr-defined]


class RadioGcs:
    """A ground station on the far end of a pty: what a telemetry radio delivers."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.device = os.ttyname(self.slave)
        self.parser = M.MAVLink(None)
        self.bytes_read = 0

    def read(self) -> list:
        out = []
        while select.select([self.master], [], [], 0)[0]:
            data = os.read(self.master, 65536)
            self.bytes_read += len(data)
            out += self.parser.parse_buffer(data) or []
        return out

    def send(self, msg: object) -> None:
        os.write(self.master, msg.pack(GCS_MAV))  # type: ignore[attr-defined]

    def close(self) -> None:
        os.close(self.master)
        os.close(self.slave)


@dataclass
class Boat:
    world: World
    router: Router
    vehicle: MavlinkVehicle
    link_clock: SimClock

    def run(self, seconds: float, gcss: list, step_world: bool = False) -> list[list]:
        """Serve the links for `seconds` of link time; what each GCS heard."""
        heard: list[list] = [[] for _ in gcss]
        for _ in range(round(seconds / TICK_S)):
            if step_world:
                self.world.step()
            self.link_clock.advance(TICK_S)
            self.router.poll(0.0)
            self.vehicle.update()
            self.router.poll(0.0)  # flush what the radio could not take at once
            for out, gcs in zip(heard, gcss, strict=True):
                out += gcs.read()
        return heard


def make_boat(urls: list[str]) -> Boat:
    world = World(seed=1)
    params = ParamStore(all_params(), None)
    params.set("SYSID_THISMAV", 1)
    ap = Autopilot(params, SimBoards(world.add_boat(0.0, 0.0, 0.0)), world.clock,
                   MissionStore(None))
    clock = SimClock()
    router = Router([open_link(u) for u in urls], clock)
    return Boat(world, router, MavlinkVehicle(ap, router, clock), clock)


@pytest.fixture
def two_gcs() -> Iterator[tuple[Boat, UdpGcs, UdpGcs]]:
    a, b = UdpGcs(), UdpGcs()
    boat = make_boat([f"udpout:127.0.0.1:{a.port}", f"udpout:127.0.0.1:{b.port}"])
    boat.run(1.5, [a, b])  # both hear the boat, so they know where to answer
    yield boat, a, b
    boat.router.close()


def set_interval(msg_id: int, interval_us: float) -> object:
    return M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                          interval_us, 0, 0, 0, 0, 0)


def of_type(msgs: list, kind: str) -> list:
    return [m for m in msgs if m.get_type() == kind]


def test_stopping_attitude_on_one_link_leaves_the_other_link_streaming(two_gcs) -> None:  # type: ignore[no-untyped-def]
    boat, a, b = two_gcs
    a.send(set_interval(M.MAVLINK_MSG_ID_ATTITUDE, -1))
    heard_a, heard_b = boat.run(2.0, [a, b])
    (ack,) = of_type(heard_a, "COMMAND_ACK")
    assert ack.result == M.MAV_RESULT_ACCEPTED
    late_a = of_type(heard_a, "ATTITUDE")
    assert len(late_a) <= 1  # at most one already due as the request arrived
    assert len(of_type(heard_b, "ATTITUDE")) >= 18  # the default 10 Hz over 2 s


def test_a_gcs_cannot_stop_or_slow_the_heartbeat(two_gcs) -> None:  # type: ignore[no-untyped-def]
    boat, a, b = two_gcs
    a.send(set_interval(M.MAVLINK_MSG_ID_HEARTBEAT, -1))
    heard_a, _ = boat.run(1.0, [a, b])
    a.send(set_interval(M.MAVLINK_MSG_ID_HEARTBEAT, 5e6))
    later_a, _ = boat.run(5.0, [a, b])
    acks = of_type(heard_a + later_a, "COMMAND_ACK")
    assert [ack.result for ack in acks] == [M.MAV_RESULT_DENIED, M.MAV_RESULT_DENIED]
    assert any("HEARTBEAT" in m.text for m in of_type(heard_a, "STATUSTEXT"))
    assert len(of_type(later_a, "HEARTBEAT")) >= 4  # still 1 Hz over 5 s


def test_a_radio_link_caps_a_flood_request_and_says_so() -> None:
    """ATTITUDE at 1 kHz asked over a 57600-baud radio: granted no faster than the link's
    telemetry budget allows, told back as MESSAGE_INTERVAL and STATUSTEXT, and the bytes
    that come out of the radio over 10 s stay within it. The UDP GCS is unaffected."""
    radio, udp = RadioGcs(), UdpGcs()
    boat = make_boat([f"serial:{radio.device}:{BAUD}", f"udpout:127.0.0.1:{udp.port}"])
    try:
        boat.run(1.0, [radio, udp])
        radio.send(set_interval(M.MAVLINK_MSG_ID_ATTITUDE, 1000))
        first, _ = boat.run(0.5, [radio, udp])
        (ack,) = of_type(first, "COMMAND_ACK")
        assert ack.result == M.MAV_RESULT_ACCEPTED
        (granted,) = of_type(first, "MESSAGE_INTERVAL")
        assert granted.message_id == M.MAVLINK_MSG_ID_ATTITUDE and granted.interval_us > 1000
        assert any("capped" in m.text for m in of_type(first, "STATUSTEXT"))
        start = radio.bytes_read
        heard_radio, heard_udp = boat.run(10.0, [radio, udp])
        budget_bytes_s = TELEMETRY_SHARE * BAUD / 10
        assert (radio.bytes_read - start) / 10.0 <= budget_bytes_s
        attitude_hz = len(of_type(heard_radio, "ATTITUDE")) / 10.0
        assert 10.0 < attitude_hz <= 1e6 / granted.interval_us + 0.5  # faster, but capped
        assert 9.0 <= len(of_type(heard_udp, "ATTITUDE")) / 10.0 <= 11.0  # still 10 Hz
    finally:
        boat.router.close()
        radio.close()


def test_timesync_answers_on_the_time_line_of_time_boot_ms(two_gcs) -> None:  # type: ignore[no-untyped-def]
    """In SITL the vehicle's clock runs ahead of the link (wall) clock; TIMESYNC's tc1 must
    be the vehicle's, the clock ATTITUDE.time_boot_ms is stamped with."""
    boat, a, b = two_gcs
    for _ in range(1000):  # 10 s of simulated time, with the link clock standing still
        boat.world.step()
    a.send(M.MAVLink_timesync_message(0, 123456789))
    heard_a, _ = boat.run(0.2, [a, b])
    (reply,) = of_type(heard_a, "TIMESYNC")
    attitude = of_type(heard_a, "ATTITUDE")[-1]
    assert reply.ts1 == 123456789
    assert abs(reply.tc1 / 1e6 - attitude.time_boot_ms) <= 1.0
    assert reply.tc1 / 1e9 > 9.9  # not the link clock's ~1.7 s


def test_sys_status_reports_the_routers_drop_and_handler_error_counts(two_gcs) -> None:  # type: ignore[no-untyped-def]
    boat, a, b = two_gcs

    def trips_on_ping(msg: object, link: int) -> None:
        if msg.get_type() == "PING":  # type: ignore[attr-defined]
            raise RuntimeError("a handler bug, for the test")

    boat.router.subscribe(trips_on_ping)
    assert boat.vehicle.router.totals().dropped == 0
    good = M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, 8, 0, 0, 0, 3).pack(GCS_MAV)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0x55
    assert a.boat is not None
    a.sock.sendto(b"line noise", a.boat)  # one run of junk
    a.sock.sendto(bytes(bad_crc), a.boat)  # one frame failing its checksum
    a.send(M.MAVLink_ping_message(0, 0, 0, 0))  # one message a handler trips on
    a.sock.sendto(good, a.boat)
    heard_a, _ = boat.run(1.2, [a, b])
    status = of_type(heard_a, "SYS_STATUS")[-1]
    assert status.errors_comm == 2
    assert status.errors_count1 == 1
    received = boat.router.totals().received
    assert status.drop_rate_comm == round(10000 * 2 / (received + 2))
