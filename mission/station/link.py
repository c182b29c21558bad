"""The station's one MAVLink link to the fleet: pymavlink on a UDP port (or any URL
pymavlink takes), speaking MAVLink 2 with the bridge's dialect whatever a peer says first
(`mission.mavlink2`), so the Corral messages are decoded and can be sent. The only module
of the station that touches a socket."""

from __future__ import annotations

import select

from autopilot_bridge.dialect import mavlink as M
from mission.mavlink2 import open_mavlink2

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = M.MAV_COMP_ID_MISSIONPLANNER


class FleetLink:
    """`udpin:127.0.0.1:PORT` by default: every boat (`corral sim --gcs udpout:...:PORT`)
    reaches the station on one port, and what the station sends goes to every sender."""

    def __init__(self, url: str, source_system: int = GCS_SYSTEM_ID,
                 source_component: int = GCS_COMPONENT_ID) -> None:
        try:
            self.conn = open_mavlink2(url, source_system, source_component)
        except (OSError, ValueError) as e:
            raise ValueError(f"station link {url}: {e}") from e
        self.url = url
        self.source_system = source_system
        self.frames_in = 0
        self.frames_out = 0

    def send(self, msg: object) -> None:
        self.conn.mav.send(msg)
        self.frames_out += 1

    def receive(self, timeout_s: float) -> list[object]:
        """Every message that arrives within `timeout_s` (returns as soon as some have)."""
        sock = getattr(self.conn, "port", None)
        if sock is not None and hasattr(sock, "fileno"):
            readable, _, _ = select.select([sock], [], [], max(0.0, timeout_s))
            if not readable:
                return []
            out = []
            while (msg := self.conn.recv_msg()) is not None:
                out.append(msg)
        else:  # a serial port or TCP: pymavlink's own wait
            msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
            out = [] if msg is None else [msg]
            while (msg := self.conn.recv_msg()) is not None:
                out.append(msg)
        out = [m for m in out if m.get_type() != "BAD_DATA"]
        self.frames_in += len(out)
        return out

    def close(self) -> None:
        self.conn.close()
