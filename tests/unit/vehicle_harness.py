"""One boat as a MAVLink vehicle over a real UDP link on loopback, driven a message at a time.

The GCS side is a plain UDP socket and pymavlink's parser: what a test reads back is
what went over the wire, not what a service meant to send.
"""

from __future__ import annotations

import socket

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import open_link
from autopilot_bridge.router import Router
from autopilot_bridge.signing import SigningConfig
from autopilot_bridge.vehicle import MavlinkVehicle
from companion.autopilot import Autopilot
from companion.clock import SimClock
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.world import SimBoards, World, WorldSpec

GCS = (255, 190)


class VehicleHarness:
    def __init__(self, system_id: int = 1, signing: SigningConfig | None = None,
                 extra_params: dict[str, float] | None = None,
                 autopilot: int = M.MAV_AUTOPILOT_GENERIC) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        port = self.sock.getsockname()[1]
        self.world = World(WorldSpec(), seed=0)
        params = ParamStore(all_params())
        params.set("SYSID_THISMAV", system_id)
        params.set("MAV_AUTOPILOT", autopilot)
        for name, value in (extra_params or {}).items():
            params.set(name, value)
        self.autopilot = Autopilot(params, SimBoards(self.world.add_boat(0.0, 0.0, 0.0)),
                                   self.world.clock, MissionStore())
        self.clock = SimClock()
        self.router = Router([open_link(f"udpout:127.0.0.1:{port}")], self.clock)
        self.vehicle = MavlinkVehicle(self.autopilot, self.router, self.clock, signing)
        self.gcs = M.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
        self._parser = M.MAVLink(None)
        self._parser.robust_parsing = True

    def frame(self, msg: object) -> object:
        """`msg` as the vehicle would hear it: packed by the GCS, parsed off the wire."""
        return M.MAVLink(None).parse_char(msg.pack(self.gcs))  # type: ignore[attr-defined]

    def deliver(self, msg: object, dt_s: float = 0.0) -> list:
        """Hand one GCS message to the vehicle, run its update, return what it sent."""
        self.clock.advance(dt_s)
        self.vehicle.handle(self.frame(msg), 0)
        self.vehicle.update()
        return self.received()

    def run(self, duration_s: float) -> list:
        """Fly the world and the autopilot in lock-step for `duration_s`; what was sent."""
        out: list = []
        end = self.world.time_s + duration_s
        while self.world.time_s < end - 1e-9:
            self.world.step()
            self.autopilot.step()
            self.vehicle.update()
            out.extend(self.received())
        return out

    def received(self) -> list:
        out: list = []
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return out
            out.extend(self._parser.parse_buffer(data) or [])

    def close(self) -> None:
        self.router.close()
        self.sock.close()

    def __enter__(self) -> VehicleHarness:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def of_type(msgs: list, kind: str) -> list:
    return [m for m in msgs if m.get_type() == kind]
