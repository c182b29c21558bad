"""A boat on a bare UDP socket that chooses the MAVLink version of every frame it sends.

Not a mavutil connection: mavutil would pick its own version and set `MAVLINK20` in the
environment, the very thing the ground side's tests check it does not depend on.
"""

from __future__ import annotations

import select
import socket

from pymavlink.dialects.v10 import all as v1

from autopilot_bridge.dialect import mavlink as M


class RawBoat:
    """Sends to a ground side listening on `port` (so it hears the replies, too)."""

    def __init__(self, port: int, system_id: int, component_id: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.to = ("127.0.0.1", port)
        self.v1 = v1.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.v2 = M.MAVLink(None, srcSystem=system_id, srcComponent=component_id)

    def heartbeat_v1(self) -> bytes:
        """A MAVLink 1 HEARTBEAT of a boat in AUTO, the frame an old radio passes on."""
        msg = self.v1.heartbeat_encode(M.MAV_TYPE_SURFACE_BOAT, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                       M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.ROVER_MODE_AUTO,
                                       M.MAV_STATE_ACTIVE)
        frame = bytes(msg.pack(self.v1))
        self.sock.sendto(frame, self.to)
        return frame

    def send_v2(self, msg: object) -> bytes:
        frame = bytes(msg.pack(self.v2))  # type: ignore[attr-defined]
        self.sock.sendto(frame, self.to)
        return frame

    def datagrams(self, timeout_s: float) -> list[bytes]:
        """Every datagram that arrives within `timeout_s` (returns once some have)."""
        out: list[bytes] = []
        readable, _, _ = select.select([self.sock], [], [], timeout_s)
        while readable:
            out.append(self.sock.recv(65535))
            readable, _, _ = select.select([self.sock], [], [], 0.0)
        return out

    def close(self) -> None:
        self.sock.close()


def parse(frames: list[bytes]) -> list[object]:
    """Every message in `frames`, parsed with the bridge's (MAVLink 2) dialect."""
    parser = M.MAVLink(None)
    out: list[object] = []
    for frame in frames:
        out += parser.parse_buffer(frame) or []
    return out
