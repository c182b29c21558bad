"""DroneCAN readings a broken board could send: NaN fits in float16 and float32, so it
arrives in well-formed transfers (an infinity is saturated to the type's largest value by
pydronecan's encoder, so it is not tried here). They are dropped and counted, and a board that
sends only those goes stale as a silent one does."""

from __future__ import annotations

import math
from collections.abc import Iterator

import can
import dronecan
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.can.node import CanNode
from sim.can_nodes import Fault
from tests.unit.boards_rigs import CanRig, run

uavcan = dronecan.uavcan
NAN = math.nan


@pytest.fixture
def rig() -> Iterator[CanRig]:
    r = CanRig()
    yield r
    r.close()


def bad_readings(rig: CanRig) -> list[tuple[object, object]]:
    """(sending node, payload) for each sensor message, each with one non-finite field."""
    n = rig.nodes
    return [
        (n.imu, uavcan.equipment.ahrs.RawIMU(accelerometer_latest=[NAN, 0.0, -9.8],
                                             rate_gyro_latest=[0.0, 0.0, 0.0])),
        (n.imu, uavcan.equipment.ahrs.RawIMU(accelerometer_latest=[0.0, 0.0, -9.8],
                                             rate_gyro_latest=[0.0, NAN, 0.0])),
        (n.compass, uavcan.equipment.ahrs.MagneticFieldStrength2(
            sensor_id=0, magnetic_field_ga=[NAN, 0.1, 0.4])),
        (n.gnss, uavcan.equipment.gnss.Fix2(
            latitude_deg_1e8=0, longitude_deg_1e8=0, ned_velocity=[NAN, 0.0, 0.0],
            sats_used=10, status=3, pdop=1.0)),
        (n.gnss, uavcan.equipment.gnss.Fix2(
            latitude_deg_1e8=0, longitude_deg_1e8=0, ned_velocity=[0.0, 0.0, 0.0],
            sats_used=10, status=3, pdop=NAN)),
        (n.esc, uavcan.equipment.power.BatteryInfo(voltage=NAN, current=1.0,
                                                   state_of_charge_pct=50)),
    ]


def finite_frame(frame) -> bool:  # type: ignore[no-untyped-def]
    values = [v for s in frame.imu for v in (*s.accel_m_s2, *s.gyro_rad_s)]
    values += [c.heading_rad for c in frame.compass]
    values += [g.speed_m_s for g in frame.gps] + [g.course_rad for g in frame.gps]
    values += [b.voltage_v for b in frame.battery] + [b.current_a for b in frame.battery]
    charge_ok = all(math.isnan(b.remaining_pct) or 0 <= b.remaining_pct <= 100
                    for b in frame.battery)  # NaN: the board said it does not know
    return all(math.isfinite(v) for v in values) and charge_ok


def test_non_finite_readings_are_dropped_and_counted_and_good_ones_flow(rig: CanRig) -> None:
    run(rig, 1.0)
    assert rig.can_boards.health.non_finite == 0
    frames = []
    for _ in range(5):
        for node, payload in bad_readings(rig):
            node.broadcast(payload)
        frames += run(rig, 0.2)
    assert rig.can_boards.health.non_finite == 5 * len(bad_readings(rig))
    assert all(finite_frame(f) for f in frames)  # before: NaN samples reached the autopilot
    assert sum(len(f.imu) for f in frames) >= 90  # the board's good samples carry on
    assert sum(len(f.gps) for f in frames) >= 1


def test_an_imu_sending_only_nan_goes_stale(rig: CanRig) -> None:
    run(rig, 1.0)
    rig.nodes.set_fault(rig.nodes.imu, Fault.SILENT)  # its real samples stop
    for _ in range(40):  # 2 s of NaN at 20 Hz from the IMU's node id
        rig.nodes.imu.broadcast(uavcan.equipment.ahrs.RawIMU(
            accelerometer_latest=[NAN, NAN, NAN], rate_gyro_latest=[NAN, NAN, NAN]))
        run(rig, 0.05)
    assert rig.can_boards.stale_sensors()["imu"]  # before: NaN kept it fresh
    assert rig.can_boards.health.non_finite == 40


def test_another_node_using_our_node_id_is_counted_and_said_its_frames_dropped(
        rig: CanRig) -> None:
    run(rig, 1.0)
    rogue_bus = can.Bus(interface="virtual", channel=rig.channel)
    rogue = CanNode(rogue_bus, rig.can_boards.node.node_id, rig.world.clock, "org.rogue")
    try:
        for _ in range(3):
            rogue.broadcast(uavcan.equipment.ahrs.RawIMU(
                accelerometer_latest=[5.0, 5.0, 5.0], rate_gyro_latest=[1.0, 1.0, 1.0]))
        frames = run(rig, 0.5)
    finally:
        rogue_bus.shutdown()
    # before: dropped as if our own echo, and nothing said
    assert rig.can_boards.node.counters.id_collisions == rogue.counters.frames_tx > 3
    assert [n.text for n in rig.can_boards.notices()].count(
        f"CAN node id {rig.can_boards.node.node_id} used by another node") == 1
    samples = [s for f in frames for s in f.imu]
    assert samples and all(s.accel_m_s2[0] != 5.0 for s in samples)  # not the rogue's


def test_echoes_of_our_own_frames_are_not_collisions() -> None:
    """udp_multicast loops back what it sends: those frames are ours, matched as sent."""
    from companion.clock import SimClock

    bus = can.Bus(interface="virtual", channel="corral-echo-test", receive_own_messages=True)
    try:
        node = CanNode(bus, 10, SimClock(), "org.corral.test")
        node.tick()  # a NodeStatus
        node.broadcast(uavcan.equipment.esc.RawCommand(cmd=[100, -100]))
        assert node.poll() == 2
        assert node.counters.id_collisions == 0
    finally:
        bus.shutdown()


def test_a_nan_thrust_demand_stops_that_thruster_instead_of_full_ahead(rig: CanRig) -> None:
    run(rig, 0.5, math.nan, 0.5)
    # what the ESC board received over the bus (esc.RawCommand), as the simulator applies it
    assert rig.boat.hull.command == (0.0, round(0.5 * 8191) / 8191)  # before: (1.0, ...)


def test_a_nan_thrust_demand_in_process_stops_that_thruster_too() -> None:
    from tests.unit.boards_rigs import SimRig

    sim = SimRig()
    try:
        run(sim, 0.1, 0.25, math.nan)
        assert sim.boat.hull.command == (0.25, 0.0)
    finally:
        sim.close()


def test_a_transfer_that_never_ends_is_dropped_at_the_largest_transfer_size() -> None:
    """A start frame, then continuations with correct toggles and no end, for ever."""
    from companion.can.transfers import MAX_TRANSFER_FRAMES, Reassembler, encode

    r = Reassembler()
    status_dtid = uavcan.protocol.NodeStatus.default_dtid
    arbitration_id = (16 << 24) | (status_dtid << 8) | 42
    r.feed(can.Message(arbitration_id=arbitration_id, data=bytes(7) + bytes([0x80]),
                       is_extended_id=True), 0.0)
    toggle = 0
    for _ in range(10 * MAX_TRANSFER_FRAMES):
        toggle ^= 0x20
        r.feed(can.Message(arbitration_id=arbitration_id, data=bytes(7) + bytes([toggle]),
                           is_extended_id=True), 0.0)
    held = sum(len(frames) for frames in r._open.values())
    assert held <= MAX_TRANSFER_FRAMES  # before: all 641 frames held
    assert r.garbage_frames >= 9 * MAX_TRANSFER_FRAMES
    # the largest standard response still goes through (GetNodeInfo, an 80-byte name)
    info = uavcan.protocol.GetNodeInfo.Response()
    info.name = "n" * 80
    info.hardware_version.certificate_of_authenticity = [7] * 255
    frames = encode(info, 5, 3, dest_node_id=10)
    assert len(frames) <= MAX_TRANSFER_FRAMES
    done = [r.feed(f, 1.0) for f in frames][-1]
    assert done is not None and str(done.payload.name) == "n" * 80


def test_a_fix_off_the_globe_or_with_a_negative_covariance_does_not_raise(rig: CanRig) -> None:
    run(rig, 1.0)
    gnss = rig.nodes.gnss
    gnss.broadcast(uavcan.equipment.gnss.Fix2(  # int37 latitude: 600°
        latitude_deg_1e8=600 * 10**8, longitude_deg_1e8=8 * 10**8, sats_used=10, status=3,
        pdop=1.0))
    gnss.broadcast(uavcan.equipment.gnss.Fix2(  # before: math domain error in sqrt
        latitude_deg_1e8=30 * 10**8, longitude_deg_1e8=-96 * 10**8, sats_used=10, status=3,
        pdop=1.0, covariance=[-4.0, -4.0, 1.0]))
    frames = run(rig, 0.2)
    fixes = [g for f in frames for g in f.gps]
    assert rig.can_boards.health.off_globe == 1
    assert all(abs(g.lat_deg) < 90 for g in fixes)
    odd = [g for g in fixes if g.lat_deg == 30.0]
    assert len(odd) == 1 and math.isnan(odd[0].eph_m)  # accuracy unknown, not imaginary


def test_a_node_whose_name_is_not_utf8_is_named_with_replacements(rig: CanRig) -> None:
    run(rig, 0.5)
    bus = can.Bus(interface="virtual", channel=rig.channel)
    rogue = CanNode(bus, 42, rig.world.clock, "org.rogue")

    def info(_request: object) -> object:
        response = uavcan.protocol.GetNodeInfo.Response()
        response.name = bytes([0xFF, 0xFE]) + b"esc"
        return response

    rogue.serve(uavcan.protocol.GetNodeInfo, info)
    try:
        for _ in range(20):  # before: UnicodeDecodeError out of the boards' read
            rogue.tick()
            rogue.poll()
            run(rig, 0.1)
    finally:
        bus.shutdown()
    assert rig.can_boards.monitor.nodes[42].name == "\ufffd\ufffdesc"


def test_a_handler_that_raises_drops_its_transfer_and_the_bus_goes_on(rig: CanRig) -> None:
    """The last net under the handlers: whatever a payload makes one raise, the boards'
    read does not raise and the other sensors carry on."""
    def broken(_t: object) -> None:
        raise KeyError("a payload the handler did not expect")

    rig.can_boards.node.subscribe(uavcan.equipment.ahrs.MagneticFieldStrength2, broken)
    frames = run(rig, 1.0)  # before: KeyError out of read()
    counters = rig.can_boards.node.counters
    assert counters.handler_errors >= 3  # CAN_MAG_RATE 4 Hz
    assert sum(len(f.imu) for f in frames) >= 90 and not any(f.compass for f in frames)


FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=32)


@st.composite
def sensor_messages(draw: st.DrawFn) -> list[tuple[str, object]]:
    """Each sensor message with any field values its DSDL types can carry."""
    f3 = st.lists(FLOATS, min_size=3, max_size=3)
    out: list[tuple[str, object]] = []
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["imu", "mag", "fix", "battery", "esc"]))
        if kind == "imu":
            msg: object = uavcan.equipment.ahrs.RawIMU(accelerometer_latest=draw(f3),
                                                       rate_gyro_latest=draw(f3))
        elif kind == "mag":
            msg = uavcan.equipment.ahrs.MagneticFieldStrength2(sensor_id=0,
                                                               magnetic_field_ga=draw(f3))
        elif kind == "fix":
            msg = uavcan.equipment.gnss.Fix2(
                latitude_deg_1e8=draw(st.integers(-(2**36), 2**36 - 1)),
                longitude_deg_1e8=draw(st.integers(-(2**36), 2**36 - 1)),
                height_msl_mm=draw(st.integers(-(2**26), 2**26 - 1)),
                ned_velocity=draw(f3), sats_used=draw(st.integers(0, 63)),
                status=draw(st.integers(0, 3)), pdop=draw(FLOATS),
                covariance=draw(st.lists(FLOATS, max_size=6)))
        elif kind == "battery":
            msg = uavcan.equipment.power.BatteryInfo(
                voltage=draw(FLOATS), current=draw(FLOATS),
                state_of_charge_pct=draw(st.integers(0, 127)))
        else:
            msg = uavcan.equipment.esc.Status(
                esc_index=draw(st.integers(0, 31)), rpm=draw(st.integers(-(2**17), 2**17 - 1)),
                voltage=draw(FLOATS), current=draw(FLOATS), temperature=draw(FLOATS),
                error_count=draw(st.integers(0, 2**32 - 1)))
        out.append((kind, msg))
    return out


@pytest.fixture(scope="module")
def fuzz_rig() -> Iterator[CanRig]:
    r = CanRig()
    yield r
    r.close()


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(sensor_messages())
def test_no_sensor_payload_makes_the_boards_raise_or_hand_on_a_non_finite_reading(
        fuzz_rig: CanRig, messages: list[tuple[str, object]]) -> None:
    rig = fuzz_rig
    n = rig.nodes
    sender = {"imu": n.imu, "mag": n.compass, "fix": n.gnss, "battery": n.esc, "esc": n.esc}
    for kind, msg in messages:
        sender[kind].broadcast(msg)  # type: ignore[attr-defined]
    frames = run(rig, 0.02)
    assert all(finite_frame(f) for f in frames)
    assert all(abs(g.lat_deg) < 90 and abs(g.lon_deg) <= 180 for f in frames for g in f.gps)
    assert all(math.isfinite(e.voltage_v) for e in rig.can_boards.health.esc.values())


def test_a_battery_beyond_what_sys_status_can_carry_is_saturated_not_a_crash(
        rig: CanRig) -> None:
    from pymavlink.dialects.v20 import common as mavlink

    from autopilot_bridge.link import open_link
    from autopilot_bridge.router import Router
    from companion.clock import WallClock
    from companion.runtime import build_boat
    from tests.sitl.sim_process import free_udp_port

    router = Router([open_link(f"udpout:127.0.0.1:{free_udp_port()}")], WallClock())
    boat = build_boat(rig.boards, rig.world.clock, router, WallClock(), None, system_id=1)
    try:
        for _ in range(50):
            rig.step()
            boat.autopilot.step()
        rig.nodes.esc.broadcast(uavcan.equipment.power.BatteryInfo(  # a 70 V pack at 500 A
            voltage=70.0, current=500.0, state_of_charge_pct=127))  # 127: charge unknown
        for _ in range(5):
            rig.step()
            boat.autopilot.step()
        assert boat.autopilot.nav.battery is not None
        assert boat.autopilot.nav.battery.voltage_v == 70.0
        mav = mavlink.MAVLink(None)
        sys_status = boat.vehicle.telemetry.sys_status()
        battery = boat.vehicle.telemetry.battery_status()
        # before: struct.error out of pack on every tick; and 127 % charge shown
        decoded = mavlink.MAVLink(None).decode(bytearray(sys_status.pack(mav)))
        assert (decoded.voltage_battery, decoded.current_battery,
                decoded.battery_remaining) == (65534, 32767, -1)
        decoded = mavlink.MAVLink(None).decode(bytearray(battery.pack(mav)))
        assert decoded.voltages[0] == 65534 and decoded.battery_remaining == -1
    finally:
        router.close()


def test_a_fix_without_covariance_reaches_the_gcs_as_gps_raw_int(rig: CanRig) -> None:
    """Many receivers leave Fix2's covariance empty: the accuracy is unknown (NaN), and
    GPS_RAW_INT carries it as 0 (not given); before, round(NaN) raised every tick."""
    from pymavlink.dialects.v20 import common as mavlink

    from autopilot_bridge.link import open_link
    from autopilot_bridge.router import Router
    from companion.clock import WallClock
    from companion.runtime import build_boat
    from tests.sitl.sim_process import free_udp_port

    router = Router([open_link(f"udpout:127.0.0.1:{free_udp_port()}")], WallClock())
    boat = build_boat(rig.boards, rig.world.clock, router, WallClock(), None, system_id=1)
    rig.nodes.set_fault(rig.nodes.gnss, Fault.SILENT)  # only our fix from here on
    try:
        rig.nodes.gnss.broadcast(uavcan.equipment.gnss.Fix2(
            latitude_deg_1e8=30 * 10**8, longitude_deg_1e8=-96 * 10**8, sats_used=9,
            status=3, pdop=1.2, ned_velocity=[1.0, 0.0, 0.0]))
        for _ in range(5):
            rig.step()
            boat.autopilot.step()
        msg = boat.vehicle.telemetry.gps_raw_int()
        decoded = mavlink.MAVLink(None).decode(bytearray(msg.pack(mavlink.MAVLink(None))))
        assert (decoded.lat, decoded.lon, decoded.h_acc, decoded.vel) == (
            300_000_000, -960_000_000, 0, 100)
    finally:
        router.close()


def test_esc_reports_reach_the_gcs_as_esc_telemetry(rig: CanRig) -> None:
    """The thruster board's esc.Status (index 0 left, 1 right) goes out as
    ESC_TELEMETRY_1_TO_4; what it says is the simulated board's: rpm = |demand| x 3000,
    4 A per unit demand, 300 K."""
    from pymavlink.dialects.v20 import all as mavlink

    from autopilot_bridge.link import open_link
    from autopilot_bridge.router import Router
    from companion.clock import WallClock
    from companion.runtime import build_boat
    from tests.sitl.sim_process import free_udp_port

    router = Router([open_link(f"udpout:127.0.0.1:{free_udp_port()}")], WallClock())
    boat = build_boat(rig.boards, rig.world.clock, router, WallClock(), None, system_id=1)
    try:
        assert boat.vehicle.telemetry.esc_telemetry() is None  # nothing heard yet
        run(rig, 1.0, 0.5, -0.25)  # commanded through the CAN boards, as the mixer would
        msg = boat.vehicle.telemetry.esc_telemetry()
        mav = mavlink.MAVLink(None)
        decoded = mavlink.MAVLink(None).decode(bytearray(msg.pack(mav)))
        assert abs(decoded.rpm[0] - 1500) <= 1 and abs(decoded.rpm[1] - 750) <= 1
        assert decoded.current[:2] == [200, 100]  # cA
        assert decoded.temperature[:2] == [27, 27]  # 300 K
        assert decoded.voltage[0] > 0 and decoded.count[0] >= 1
        assert decoded.rpm[2:] == [0, 0] and decoded.count[2:] == [0, 0]
    finally:
        router.close()
