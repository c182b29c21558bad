"""The CAN backends by name: a DroneCAN transfer survives each that runs here, and those
that cannot run here (no SocketCAN in this kernel, no candleLight plugged in) say so."""

from __future__ import annotations

import dronecan
import pytest

from companion.can.bus import BusError, BusSpec, open_bus
from companion.can.node import CanNode
from companion.clock import SimClock

uavcan = dronecan.uavcan


def test_a_fix_crosses_slcan_framing_intact() -> None:
    """slcan on pyserial's `loop://` port: our frames go out as slcan ASCII lines and come
    back parsed by python-can's slcan reader, as from a USB adapter."""
    bus = open_bus(BusSpec("slcan", "loop://"))
    clock = SimClock()
    gnss, companion = CanNode(bus, 20, clock, "gnss"), CanNode(bus, 10, clock, "us")
    got = []
    companion.subscribe(uavcan.equipment.gnss.Fix2, lambda t: got.append(t.payload))
    gnss.broadcast(uavcan.equipment.gnss.Fix2(latitude_deg_1e8=3061912345, sats_used=9,
                                               status=3, covariance=[1.0, 1.0]))
    for _ in range(20):
        if got:
            break
        companion.poll()
        clock.advance(0.01)
    bus.shutdown()
    assert len(got) == 1 and got[0].latitude_deg_1e8 == 3061912345 and got[0].sats_used == 9
    assert companion.reassembler.garbage_frames == 0


@pytest.mark.parametrize(("spec", "says"), [
    (BusSpec("socketcan", "can7"), "CAN bus socketcan:can7:"),
    (BusSpec("slcan", "/dev/corral-no-adapter"), "CAN bus slcan:/dev/corral-no-adapter:"),
])
def test_an_absent_adapter_is_a_clear_error(spec: BusSpec, says: str) -> None:
    with pytest.raises(BusError, match=says):
        open_bus(spec)


def test_an_unknown_backend_is_named_before_python_can_is_asked() -> None:
    with pytest.raises(BusError, match="'pcan': expected one of socketcan, slcan, gs_usb"):
        BusSpec("pcan", "PCAN_USBBUS1")


def test_udp_multicast_never_leaves_this_machine() -> None:
    """SITL across processes must not put frames on a real network: the socket is bound to
    the group, joined on loopback and sends on loopback, yet two buses still talk."""
    import socket

    import can

    group = "239.74.163.251"
    a, b = open_bus(BusSpec("udp_multicast", group)), open_bus(BusSpec("udp_multicast", group))
    try:
        sock: socket.socket = a._multicast._socket  # type: ignore[attr-defined]
        assert sock.getsockname()[0] == group
        out_if = sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)
        assert socket.inet_ntoa(out_if) == "127.0.0.1"
        assert sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
        a.send(can.Message(arbitration_id=0x1234, data=b"boom", is_extended_id=True))
        got = b.recv(2.0)
        assert got is not None and bytes(got.data) == b"boom"
    finally:
        a.shutdown()
        b.shutdown()
