"""Replies go to the link the request came from, not to every link.

Two ground stations on two UDP links of one vehicle: what each one reads back from its
own socket is what went over its link.
"""

from __future__ import annotations

import socket

from autopilot_bridge.dialect import mavlink as M
from autopilot_bridge.link import open_link
from autopilot_bridge.router import Router
from autopilot_bridge.vehicle import MavlinkVehicle
from companion.autopilot import Autopilot
from companion.clock import SimClock
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params
from sim.world import SimBoards, World, WorldSpec


class TwoLinks:
    def __init__(self) -> None:
        self.socks = []
        for _ in range(2):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            self.socks.append(s)
        world = World(WorldSpec(), seed=0)
        ap = Autopilot(ParamStore(all_params()), SimBoards(world.add_boat(0.0, 0.0, 0.0)),
                       world.clock, MissionStore())
        self.router = Router([open_link(f"udpout:127.0.0.1:{s.getsockname()[1]}")
                              for s in self.socks], SimClock())
        self.vehicle = MavlinkVehicle(ap, self.router, SimClock())
        self.gcs = [M.MAVLink(None, srcSystem=255, srcComponent=190),
                    M.MAVLink(None, srcSystem=254, srcComponent=190)]
        self.read()

    def send(self, link: int, msg: object) -> None:
        """`msg` from GCS `link`, heard by the vehicle on that link."""
        frame = msg.pack(self.gcs[link])  # type: ignore[attr-defined]
        self.router.feed(link, "peer", frame)

    def read(self) -> list[list]:
        """What each GCS's socket has received, by link."""
        out: list[list] = []
        for s in self.socks:
            parser = M.MAVLink(None)
            got: list = []
            while True:
                try:
                    got.extend(parser.parse_buffer(s.recv(65536)) or [])
                except BlockingIOError:
                    break
            out.append(got)
        return out

    def close(self) -> None:
        self.router.close()
        for s in self.socks:
            s.close()


def kinds(msgs: list, kind: str) -> list:
    return [m for m in msgs if m.get_type() == kind]


def test_command_ack_and_requested_message_go_only_to_the_asking_link() -> None:
    v = TwoLinks()
    try:
        v.send(1, M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                                 M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                                 0, 0, 0, 0, 0, 0))
        on_0, on_1 = v.read()
        assert [a.target_system for a in kinds(on_1, "COMMAND_ACK")] == [254]
        assert len(kinds(on_1, "AUTOPILOT_VERSION")) == 1
        assert kinds(on_0, "COMMAND_ACK") == [] and kinds(on_0, "AUTOPILOT_VERSION") == []
        v.send(0, M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4))
        on_0, on_1 = v.read()
        assert len(kinds(on_0, "COMMAND_ACK")) == 1 and kinds(on_1, "COMMAND_ACK") == []
    finally:
        v.close()


def test_mission_replies_and_retries_follow_the_uploading_gcs_link() -> None:
    v = TwoLinks()
    try:
        v.send(0, M.MAVLink_mission_count_message(1, 1, 2, 0))
        on_0, on_1 = v.read()
        assert [r.seq for r in kinds(on_0, "MISSION_REQUEST_INT")] == [0]
        assert kinds(on_1, "MISSION_REQUEST_INT") == []
        v.vehicle.clock.advance(2.0)  # type: ignore[attr-defined]
        v.vehicle.update()  # a retry, from the timer: still only to that GCS
        on_0, on_1 = v.read()
        assert [r.seq for r in kinds(on_0, "MISSION_REQUEST_INT")] == [0]
        assert kinds(on_1, "MISSION_REQUEST_INT") == []
        v.send(1, M.MAVLink_mission_request_list_message(1, 1, 0))  # the other GCS reads
        on_0, on_1 = v.read()
        assert len(kinds(on_1, "MISSION_COUNT")) == 1 and kinds(on_0, "MISSION_COUNT") == []
    finally:
        v.close()
