"""The CAN boards as a `corral run` backend, and what `corral run --check` asks of them.

`[boards] kind = "can"` with `can_interface` (python-can backend: socketcan, slcan, gs_usb,
virtual, udp_multicast), `can_channel` ("can0", "/dev/ttyACM0", ...) and, for the USB
adapters, `can_bitrate`. Node ids and rates are parameters (`CAN_*`), applied once the
boat's parameters are loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import can

from companion.can.boards import CanBoards, CanBoardsConfig
from companion.can.bus import BACKENDS, DEFAULT_BITRATE, BusError, BusSpec, open_bus, open_bus_log
from companion.clock import WallClock

CHECK_LISTEN_S = 1.5  # how long --check listens for the boards' NodeStatus
HEALTH_NAMES = {0: "ok", 1: "warning", 2: "error", 3: "critical"}  # NodeStatus.HEALTH_*


def bus_spec(boards_config: dict[str, Any]) -> BusSpec:
    """The bus the [boards] table names; `BusError` names the key that is wrong."""
    interface = boards_config.get("can_interface", "socketcan")
    channel = boards_config.get("can_channel", "can0")
    bitrate = boards_config.get("can_bitrate", DEFAULT_BITRATE)
    if not isinstance(bitrate, int) or not 10_000 <= bitrate <= 1_000_000:
        raise BusError(f"boards.can_bitrate = {bitrate!r}: expected 10000..1000000 bit/s")
    if interface not in BACKENDS:
        raise BusError(f"boards.can_interface = {interface!r}: expected one of "
                       + ", ".join(BACKENDS))
    if not channel:
        raise BusError("boards.can_channel is empty: name the adapter (can0, /dev/ttyACM0)")
    return BusSpec(interface, channel, bitrate)


def open_named(spec: BusSpec) -> can.BusABC:
    """`open_bus`, its failure under the config keys that chose the bus."""
    try:
        return open_bus(spec)
    except BusError as e:  # the backend's own reason
        raise BusError(f"boards.can_interface, boards.can_channel = "
                       f"{spec.interface!r}, {spec.channel!r}: {e}") from None


def open_can_boards(boards_config: dict[str, Any], bus_log: Path | None = None) -> Any:
    """`OpenedBoards` for the service: the boards on the wall clock, no plant."""
    from companion.service import OpenedBoards

    spec = bus_spec(boards_config)
    first = [open_named(spec)]  # at start a missing adapter is an error (systemd restarts);
    # once running, a lost one is reopened from the loop

    def opener() -> can.BusABC:
        return first.pop() if first else open_bus(spec)

    clock = WallClock()
    log = open_bus_log(bus_log) if bus_log else None
    boards = CanBoards(opener, clock, CanBoardsConfig(), log)

    def configure(params: Any) -> None:
        boards.configure(CanBoardsConfig.from_params(params))

    def close() -> None:
        boards.command_thrusters(0.0, 0.0)  # the last word on the bus: stop
        if boards.node.bus is not None:
            boards.node.bus.shutdown()
        if log is not None:
            log.stop()

    return OpenedBoards(boards, clock, configure=configure, close=close)


ROLE_PARAMS = ("CAN_GPS_NODE", "CAN_MAG_NODE", "CAN_IMU_NODE", "CAN_ESC_NODE")


def check_can(boards_config: dict[str, Any], expected: CanBoardsConfig | None = None,
              ) -> tuple[list[str], list[str], list[str]]:
    """Open the bus and listen: what is fine, warnings and errors. `BusError` if it will
    not open. `expected` holds the node ids the parameters name: a node already using the
    companion's own id is an error (two nodes with one id corrupt each other's
    multi-frame transfers), a board id nobody answers to is a warning."""
    expected = expected or CanBoardsConfig()
    spec = bus_spec(boards_config)
    bus = open_named(spec)
    clock = WallClock()
    boards = CanBoards(lambda: bus, clock, expected)
    try:
        end = clock.now_s() + CHECK_LISTEN_S
        while clock.now_s() < end:
            boards.read()
            clock.sleep_s(0.01)
        boards.read()
    finally:
        bus.shutdown()
    lines = [f"CAN bus {spec}: open"]
    warnings = []
    nodes = boards.monitor.nodes
    if not nodes:
        warnings.append(f"CAN bus {spec}: no node heard in {CHECK_LISTEN_S:g} s "
                     "(boards powered? bitrate?)")
    for entry in nodes.values():
        lines.append(f"CAN node {entry.node_id}: {entry.name or '(no GetNodeInfo answer)'}, "
                     f"health {HEALTH_NAMES.get(entry.health, entry.health)}")
    if boards.node.counters.error_frames:
        warnings.append(f"CAN bus {spec}: {boards.node.counters.error_frames} error frames")
    errors = []
    own = expected.node_id
    if boards.node.counters.id_collisions or own in nodes:
        errors.append(f"CAN_NODE_ID = {own}: another node already sends as node {own}; "
                      "DroneCAN node ids must be unique on a bus")
    roles = (expected.gps_node, expected.mag_node, expected.imu_node, expected.esc_node)
    for name, node_id in zip(ROLE_PARAMS, roles, strict=True):
        if node_id == 0:
            continue
        if node_id == own:
            errors.append(f"{name} = {node_id}: that is the companion's own CAN_NODE_ID")
        elif nodes and node_id not in nodes:
            warnings.append(f"{name} = {node_id}: no such node heard; heard "
                            + ", ".join(str(n) for n in sorted(nodes)))
    return lines, warnings, errors
