"""`corral run --check` on a CAN bus: node ids the parameters name, judged against the nodes
that really answer on the bus (python-can's virtual interface, our DroneCAN node)."""

from __future__ import annotations

import itertools
import threading
from collections.abc import Iterator

import can
import pytest

from companion.can.boards import CanBoardsConfig
from companion.can.node import CanNode
from companion.can.service import check_can
from companion.clock import WallClock

_channels = itertools.count()


@pytest.fixture
def board_on_bus() -> Iterator[tuple[str, int]]:
    """A board (node 10, the companion's default id) sending NodeStatus as boards do."""
    channel = f"corral-check-{next(_channels)}"
    bus = can.Bus(interface="virtual", channel=channel)
    clock = WallClock()
    node = CanNode(bus, 10, clock, "org.example.gnss")
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            node.tick()
            node.poll()  # answers the check's GetNodeInfo
            clock.sleep_s(0.01)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    yield channel, 10
    stop.set()
    thread.join(2.0)
    bus.shutdown()


def test_a_node_already_using_our_id_is_an_error_naming_the_parameter(
        board_on_bus: tuple[str, int]) -> None:
    channel, board_id = board_on_bus
    config = {"kind": "can", "can_interface": "virtual", "can_channel": channel}
    _, _, wrong = check_can(config, CanBoardsConfig(node_id=board_id))
    assert wrong == [f"CAN_NODE_ID = {board_id}: another node already sends as node "
                     f"{board_id}; DroneCAN node ids must be unique on a bus"]


def test_board_ids_are_checked_against_the_nodes_heard(board_on_bus: tuple[str, int]) -> None:
    channel, board_id = board_on_bus
    config = {"kind": "can", "can_interface": "virtual", "can_channel": channel}
    fine, warned, wrong = check_can(config, CanBoardsConfig(node_id=20, gps_node=board_id,
                                                            esc_node=33, imu_node=20))
    assert any(f"CAN node {board_id}: org.example.gnss" in line for line in fine)
    assert wrong == ["CAN_IMU_NODE = 20: that is the companion's own CAN_NODE_ID"]
    assert [w for w in warned if w.startswith("CAN_")] == [
        "CAN_ESC_NODE = 33: no such node heard; heard 10"]
