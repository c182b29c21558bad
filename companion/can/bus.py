"""Open a python-can bus by backend name, and the candump-style log of what crossed it.

The backends Corral supports are a plain tuple, checked before python-can is asked, so a
config typo is named rather than surfacing as a python-can import error.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from pathlib import Path

import can
from can.interfaces.udp_multicast.bus import SO_TIMESTAMPNS

BACKENDS = ("socketcan", "slcan", "gs_usb", "virtual", "udp_multicast")
"""socketcan on a boat; slcan and gs_usb for USB adapters; virtual in tests (in one
process); udp_multicast for SITL across processes."""

DEFAULT_BITRATE = 1_000_000  # DroneCAN's usual rate
LOG_MAX_BYTES = 50_000_000  # the bus log rolls over to a new file beyond this


SEND_TIMEOUT_S: dict[str, float] = {"slcanBus": 0.01}
"""How long a send may wait, by python-can bus class. Zero (the rest) fails at once when
the adapter's queue is full, as on a bus-off SocketCAN; a serial adapter's write of one
slcan line needs a moment (pyserial's zero write timeout refuses any write that would
block at all)."""


def send_timeout_s(bus: can.BusABC) -> float:
    return SEND_TIMEOUT_S.get(type(bus).__name__, 0.0)


class BusError(ValueError):
    """The bus could not be opened: the message names the backend and channel."""


@dataclass(frozen=True)
class BusSpec:
    interface: str
    channel: str
    bitrate: int = DEFAULT_BITRATE

    def __post_init__(self) -> None:
        if self.interface not in BACKENDS:
            raise BusError(f"CAN interface {self.interface!r}: expected one of "
                           + ", ".join(BACKENDS))
        if not self.channel:
            raise BusError(f"CAN interface {self.interface}: no channel given")

    def __str__(self) -> str:
        return f"{self.interface}:{self.channel}"


def open_bus(spec: BusSpec) -> can.BusABC:
    """A python-can bus for `spec`; `BusError` when the adapter is absent or refuses."""
    kwargs: dict[str, object] = {}
    if spec.interface in ("slcan", "gs_usb"):
        kwargs["bitrate"] = spec.bitrate  # socketcan's bitrate is set with `ip link`
    try:
        bus = can.Bus(interface=spec.interface, channel=spec.channel, **kwargs)
        if spec.interface == "udp_multicast":
            _keep_on_loopback(bus, spec.channel)
        return bus
    except (can.CanError, OSError, ValueError, ImportError) as e:
        raise BusError(f"CAN bus {spec}: {e}") from None


def _keep_on_loopback(bus: can.BusABC, group: str) -> None:
    """udp_multicast is SITL between processes on one machine, so its frames must never
    leave it: python-can binds every interface and sends on the default route, so its
    socket is replaced by one bound to the group, joined and sending on loopback only."""
    inner = bus._multicast  # type: ignore[attr-defined]
    old: socket.socket = inner._socket
    if old.family != socket.AF_INET:
        raise BusError(f"udp_multicast:{group}: an IPv4 group is needed (loopback only)")
    port = old.getsockname()[1]
    loopback = socket.inet_aton("127.0.0.1")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        if inner.timestamp_nanosecond:
            sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, loopback)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        sock.bind((group, port))
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                        socket.inet_aton(group) + loopback)
    except OSError:
        sock.close()
        raise
    old.close()
    inner._socket = sock


def open_bus_log(path: Path) -> can.io.generic.MessageWriter:
    """A candump `-L` style log (python-can's `.log` format), rolled over by size."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix != ".log":
        raise BusError(f"{path}: the bus log is a candump .log file")
    return can.SizedRotatingLogger(path, max_bytes=LOG_MAX_BYTES)
