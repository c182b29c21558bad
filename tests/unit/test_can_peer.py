"""A peer built with the dronecan package's own node API, not our node code: it publishes
Fix2 that our boards must read, and it must understand our thruster RawCommand.

The peer runs on `companion.can.driver.PythonCanDriver`, our adapter between dronecan's
driver interface and a python-can bus, so the adapter is tested by the same conversation.
"""

from __future__ import annotations

from collections.abc import Iterator

import can
import dronecan
import pytest
from dronecan.node import Node

from companion.can.boards import CanBoards, CanBoardsConfig
from companion.can.bus import BusSpec, open_bus
from companion.can.driver import PythonCanDriver
from companion.clock import SimClock, WallClock

uavcan = dronecan.uavcan
CHANNEL = "corral-test-peer"
PEER_ID = 42


@pytest.fixture
def pair() -> Iterator[tuple[Node, CanBoards, SimClock]]:
    info = uavcan.protocol.GetNodeInfo.Response()
    info.name = "com.example.gnss_esc"
    peer = Node(PythonCanDriver(can.Bus(interface="virtual", channel=CHANNEL), WallClock()),
                node_id=PEER_ID, node_info=info)
    clock = SimClock()
    boards = CanBoards(lambda: open_bus(BusSpec("virtual", CHANNEL)), clock,
                       CanBoardsConfig(node_id=10, gps_node=PEER_ID))
    yield peer, boards, clock
    peer.close()
    assert boards.node.bus is not None
    boards.node.bus.shutdown()


def test_our_boards_read_the_fix2_a_dronecan_node_publishes(pair) -> None:  # type: ignore[no-untyped-def]
    peer, boards, clock = pair
    fix = uavcan.equipment.gnss.Fix2(
        latitude_deg_1e8=3061912345, longitude_deg_1e8=-9633887654, height_msl_mm=71500,
        ned_velocity=[0.6, -0.8, 0.0], sats_used=11, status=3, pdop=1.25,
        covariance=[2.0, 2.5, 9.0])
    peer.broadcast(fix)
    clock.advance(0.01)
    got = boards.read().gps
    assert len(got) == 1
    g = got[0]
    assert (g.lat_deg, g.lon_deg, g.alt_m) == pytest.approx((30.61912345, -96.33887654, 71.5))
    assert g.fix_type == 3 and g.satellites == 11 and g.hdop == pytest.approx(1.25)
    assert g.speed_m_s == pytest.approx(1.0, abs=1e-6)  # |(0.6, −0.8)|
    assert g.course_rad == pytest.approx(5.355890089, abs=1e-6)  # atan2(−0.8, 0.6) + 2π
    assert g.eph_m == pytest.approx(2.1213, abs=1e-3)  # drms: sqrt(σn² + σe²) = sqrt(4.5)
    assert g.fix_time_s is None  # a real receiver's network time is not our clock


def test_a_dronecan_node_understands_our_raw_command(pair) -> None:  # type: ignore[no-untyped-def]
    peer, boards, _clock = pair
    heard: list[list[int]] = []
    peer.add_handler(uavcan.equipment.esc.RawCommand,
                     lambda e: heard.append([int(c) for c in e.message.cmd]))
    boards.command_thrusters(0.25, -0.5)
    peer.spin(0)
    assert heard == [[2048, -4096]]  # round(0.25 × 8191), round(−0.5 × 8191)


def test_node_status_and_get_node_info_both_ways(pair) -> None:  # type: ignore[no-untyped-def]
    peer, boards, clock = pair
    statuses: list[int] = []
    peer.add_handler(uavcan.protocol.NodeStatus,
                     lambda e: statuses.append(e.transfer.source_node_id))
    peer.broadcast(uavcan.protocol.NodeStatus(uptime_sec=7, health=0, mode=0))
    boards.read()  # sees the peer, sends our NodeStatus and asks the peer its name
    peer.spin(0)  # the peer's own GetNodeInfo server answers
    clock.advance(0.01)
    boards.read()
    assert statuses and statuses[0] == 10
    assert boards.monitor.nodes[PEER_ID].name == "com.example.gnss_esc"
    names: list[str] = []
    peer.request(uavcan.protocol.GetNodeInfo.Request(), 10,
                 lambda e: names.append(e.response.name.decode()) if e else None)
    boards.read()
    peer.spin(0)
    assert names == ["org.corral.companion"]


@pytest.mark.timeout(20)
def test_a_dronecan_node_on_our_driver_waits_seconds_not_milliseconds_times_1000() -> None:
    """pydronecan's own python-can driver multiplies the timeout by 1000 (upstream #79):
    spinning 0.05 s would block for 50 s, and this test would time out."""
    bus = can.Bus(interface="virtual", channel="corral-test-timeout")
    node = Node(PythonCanDriver(bus, WallClock()), node_id=43)
    node.spin(0.05)
    for _ in range(200):  # and no flush_tx_buffer on a bus that lacks it (upstream #77)
        node.broadcast(uavcan.protocol.NodeStatus(uptime_sec=1))
    node.close()
