"""The CAN boards under each fault the boards can have, judged by the simulator's truth,
the SYS_STATUS health bits and STATUSTEXTs a GCS would see, and the process's CPU time."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import can
import dronecan
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil

from autopilot_bridge.link import open_link
from autopilot_bridge.router import Router
from companion.autopilot import StatusText
from companion.can.boards import CAN_ERR_BUSOFF, CanBoards, CanBoardsConfig
from companion.can.bus import BusSpec, open_bus, open_bus_log
from companion.can.transfers import Reassembler
from companion.clock import WallClock, process_cpu_s
from companion.runtime import Boat, build_boat
from sim.can_nodes import ESC_TIMEOUT_S, Fault
from tests.sitl.sim_process import free_udp_port
from tests.unit.boards_rigs import CanRig, run

M = mavutil.mavlink
NODE_STATUS_DTID = dronecan.uavcan.protocol.NodeStatus.default_dtid


@pytest.fixture
def rig() -> Iterator[CanRig]:
    r = CanRig()
    yield r
    r.close()


def stack(rig: CanRig) -> Boat:
    router = Router([open_link(f"udpout:127.0.0.1:{free_udp_port()}")], WallClock())
    return build_boat(rig.boards, rig.world.clock, router, WallClock(), None, system_id=1)


def fly(rig: CanRig, boat: Boat, seconds: float) -> None:
    for _ in range(round(seconds / rig.world.spec.dt_s)):
        rig.step()
        boat.autopilot.step()


def health(boat: Boat) -> int:
    return boat.vehicle.telemetry.sys_status().onboard_control_sensors_health


def said(boat: Boat) -> list[tuple[int, str]]:
    return [(e.severity, e.text) for e in boat.autopilot.events if isinstance(e, StatusText)]


def companion_health(tap: can.BusABC) -> list[int]:
    """The health our companion's NodeStatus gave, each change in order, as a bus tool reads it."""
    assembler, seen = Reassembler(), []
    while (msg := tap.recv(0.0)) is not None:
        t = assembler.feed(msg, 0.0)
        if t is not None and t.source_node_id == 10 and t.data_type_id == NODE_STATUS_DTID:
            if not seen or seen[-1] != t.payload.health:
                seen.append(int(t.payload.health))
    return seen


def test_a_silent_gnss_board_goes_stale_and_drops_the_gps_health_bit(rig: CanRig) -> None:
    boat = stack(rig)
    fly(rig, boat, 3.0)
    assert health(boat) & M.MAV_SYS_STATUS_SENSOR_GPS
    tap = can.Bus(interface="virtual", channel=rig.channel)
    rig.nodes.set_fault(rig.nodes.gnss, Fault.SILENT)
    fly(rig, boat, 3.0)
    assert companion_health(tap) == [0, 1]  # NodeStatus: OK, then WARNING once stale
    tap.shutdown()
    stale = rig.can_boards.stale_sensors()
    assert stale == {"gps": True, "compass": False, "imu": False, "battery": False}
    assert not health(boat) & M.MAV_SYS_STATUS_SENSOR_GPS
    assert health(boat) & M.MAV_SYS_STATUS_SENSOR_3D_MAG
    assert rig.can_boards.monitor.online(rig.nodes.gnss.node_id)  # alive, just no data


def test_a_board_off_the_bus_is_offline_after_three_seconds_and_said(rig: CanRig) -> None:
    boat = stack(rig)
    fly(rig, boat, 2.0)
    gnss = rig.nodes.gnss.node_id
    assert rig.can_boards.monitor.nodes[gnss].name == "org.corral.sim.gnss"  # GetNodeInfo
    rig.nodes.set_fault(rig.nodes.gnss, Fault.OFF_BUS)
    fly(rig, boat, 2.5)
    assert rig.can_boards.monitor.online(gnss)
    fly(rig, boat, 1.5)
    assert not rig.can_boards.monitor.online(gnss)
    assert (M.MAV_SEVERITY_WARNING, f"CAN node {gnss} offline") in said(boat)
    rig.nodes.set_fault(rig.nodes.gnss, Fault.NONE)
    fly(rig, boat, 1.5)
    assert rig.can_boards.monitor.online(gnss)
    assert rig.can_boards.monitor.nodes[gnss].name == "org.corral.sim.gnss"  # asked again


def test_garbage_frames_are_counted_and_ignored(rig: CanRig) -> None:
    run(rig, 1.0)
    assert rig.can_boards.garbage_frames == 0
    rig.nodes.set_fault(rig.nodes.imu, Fault.GARBAGE)
    frames = run(rig, 2.0)
    sent = rig.nodes.garbage_sent
    assert sent >= 500
    assert 0.5 * sent <= rig.can_boards.garbage_frames <= sent
    assert not any(f.imu for f in frames)  # nothing made of it
    fixes = [g for f in frames for g in f.gps]
    assert len(fixes) >= 3  # the other boards carry on
    north, east = rig.world.frame.to_ne_m(fixes[-1].lat_deg, fixes[-1].lon_deg)
    true_n, true_e = rig.boat.north_east_m
    assert abs(north - true_n) + abs(east - true_e) < 6 * fixes[-1].eph_m
    rig.nodes.set_fault(rig.nodes.imu, Fault.NONE)
    assert sum(len(f.imu) for f in run(rig, 0.5)) >= 45


def test_bus_lost_and_back_is_reported_and_recovered_without_spinning() -> None:
    """On the wall clock: the adapter vanishes (its python-can bus closed under us, and
    reopening fails as python-can's socketcan fails for a missing interface)."""
    channel = "corral-test-unplug"
    peer = can.Bus(interface="virtual", channel=channel)
    plugged = [True]
    attempts = [0]

    def opener() -> can.BusABC:
        attempts[0] += 1
        spec = BusSpec("virtual", channel) if plugged[0] else BusSpec("socketcan", "corral9")
        return open_bus(spec)

    clock = WallClock()
    boards = CanBoards(opener, clock, CanBoardsConfig())

    def loop(seconds: float) -> None:
        end = clock.now_s() + seconds
        while clock.now_s() < end:
            boards.read()
            boards.command_thrusters(0.3, 0.3)
            clock.sleep_s(0.01)

    loop(0.2)
    assert boards.outputs_ok and peer.recv(0.0) is not None  # our RawCommands arrive
    assert boards.node.bus is not None
    boards.node.bus.shutdown()  # unplugged
    plugged[0] = False
    attempts[0] = 0
    cpu0 = process_cpu_s()
    loop(1.2)
    cpu_s = process_cpu_s() - cpu0
    assert not boards.outputs_ok and not boards.health.up
    assert 1 <= attempts[0] <= 3  # 0.5 s, then 1 s later: backing off, not every tick
    assert cpu_s < 0.4, f"{cpu_s:.2f} s of CPU in 1.2 s unplugged: the loop spins"
    plugged[0] = True
    loop(1.2)
    assert boards.health.up and boards.outputs_ok
    texts = [(n.severity, n.text.split(":")[0]) for n in boards.notices()]
    assert ("CRITICAL", "CAN bus lost") in texts
    assert any(sev == "WARNING" and t.startswith("CAN bus back") for sev, t in texts)
    while peer.recv(0.0) is not None:
        pass
    loop(0.1)
    assert peer.recv(0.0) is not None  # commands flow again
    boards.node.bus.shutdown()
    peer.shutdown()


def test_a_bus_off_error_frame_clears_the_motor_outputs_bit_until_frames_flow(
        rig: CanRig) -> None:
    boat = stack(rig)
    fly(rig, boat, 1.5)
    assert health(boat) & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    controller = can.Bus(interface="virtual", channel=rig.channel)
    controller.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True,
                                is_extended_id=False, data=bytes(8)))
    rig.can_boards.read()  # as the loop's next sensor read would
    assert rig.can_boards.node.counters.error_frames == 1
    assert not rig.can_boards.outputs_ok
    assert not health(boat) & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    fly(rig, boat, 0.1)
    assert (M.MAV_SEVERITY_CRITICAL, "CAN bus-off: thrusters unreachable") in said(boat)
    assert health(boat) & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS  # the boards' frames again
    controller.shutdown()


def test_the_thrusters_stop_within_the_board_timeout_when_the_companion_dies(
        rig: CanRig) -> None:
    run(rig, 1.0, 0.8, 0.8)
    assert rig.boat.hull.command == pytest.approx((0.8, 0.8), abs=1e-3)
    assert rig.can_boards.node.bus is not None
    rig.can_boards.node.bus.shutdown()  # the companion's process is gone
    died_s = rig.world.time_s
    stopped_s = None
    while rig.world.time_s < died_s + 2.0:
        rig.step()
        if stopped_s is None and rig.boat.hull.command == (0.0, 0.0):
            stopped_s = rig.world.time_s
    assert stopped_s is not None
    # held the last command until its timeout (a dropped frame is not a stop), then zero
    assert ESC_TIMEOUT_S - 0.05 <= stopped_s - died_s <= ESC_TIMEOUT_S + 0.02


def test_the_bus_log_reads_back_as_every_frame_that_crossed(tmp_path: Path) -> None:
    path = tmp_path / "corral.can.log"
    log = open_bus_log(path)
    rig = CanRig(log=log)
    run(rig, 1.0, 0.2, 0.2)
    log.stop()
    counters = rig.can_boards.node.counters
    back = list(can.LogReader(path))
    assert len(back) == counters.frames_rx + counters.frames_tx > 500
    assert sum(1 for m in back if not m.is_rx) == counters.frames_tx
    rig.close()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, (1 << 29) - 1), st.binary(min_size=0, max_size=8),
                          st.booleans()), max_size=60))
def test_no_sequence_of_frames_makes_the_boards_raise(frames) -> None:  # type: ignore[no-untyped-def]
    """Whatever arrives, the node counts it and carries on; memory stays bounded."""
    from companion.can.node import CanNode
    from companion.can.transfers import MAX_OPEN_TRANSFERS
    from companion.clock import SimClock

    node = CanNode(None, 10, SimClock(), "org.corral.test")
    for arbitration_id, data, extended in frames:
        node.feed(can.Message(arbitration_id=arbitration_id if extended
                              else arbitration_id & 0x7FF, data=data, is_extended_id=extended),
                  0.0)
    assert node.counters.frames_rx == len(frames)
    assert len(node.reassembler._open) <= MAX_OPEN_TRANSFERS
