"""A ground station written with plain pymavlink, the way MAVProxy talks to a vehicle.

The demo speaks through it, and the SITL tests fly the vehicle with it.
"""

from __future__ import annotations

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock
from mission.items import MissionItem, item
from mission.mavlink2 import open_mavlink2


class Gcs:
    def __init__(self, port: int, target_system: int = 1) -> None:
        # MAVLink 2 with the bridge's dialect from the start, as the boats speak it.
        self.conn = open_mavlink2(f"udpin:127.0.0.1:{port}", 255, 190)
        self.target = target_system
        self.clock = WallClock()
        self.history: list = []
        """Every message from the target, in arrival order: a fast simulation may say
        something before the test starts waiting for it."""

    def close(self) -> None:
        self.conn.close()

    @property
    def mav(self):  # type: ignore[no-untyped-def]
        return self.conn.mav

    def mark(self) -> int:
        return len(self.history)

    def recv(self, types: str | list[str], timeout_s: float = 5.0, cond=None,  # type: ignore[no-untyped-def]
             since: int | None = None):
        """The next message of a type from our target meeting `cond`, or None.

        With `since` (a `mark()`), messages already received after that mark count too.
        """
        types = [types] if isinstance(types, str) else types
        if since is not None:
            for msg in self.history[since:]:
                if msg.get_type() in types and (cond is None or cond(msg)):
                    return msg
        end = self.clock.now_s() + timeout_s
        while (left := end - self.clock.now_s()) > 0:
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.5))
            if msg is None or msg.get_srcSystem() != self.target:
                continue
            self.history.append(msg)
            if msg.get_type() in types and (cond is None or cond(msg)):
                return msg
        return None

    def heartbeat(self, timeout_s: float = 10.0):  # type: ignore[no-untyped-def]
        return self.recv("HEARTBEAT", timeout_s)

    def wait_ready(self, timeout_s: float = 15.0) -> bool:
        """Wait for SYS_STATUS to report the pre-arm checks passing ("ready to arm")."""
        bit = M.MAV_SYS_STATUS_PREARM_CHECK
        return self.recv("SYS_STATUS", timeout_s,
                         lambda m: m.onboard_control_sensors_health & bit) is not None

    def send_heartbeat(self) -> None:
        self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int | None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.mav.command_long_send(self.target, 1, command, 0, *p)
        ack = self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == command)
        return None if ack is None else ack.result

    def command_int(self, command: int, frame: int, p1: float, p2: float, p3: float, p4: float,
                    x: int, y: int, z: float, timeout_s: float = 3.0) -> int | None:
        self.mav.command_int_send(self.target, 1, frame, command, 0, 0, p1, p2, p3, p4, x, y, z)
        ack = self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == command)
        return None if ack is None else ack.result

    def params(self, timeout_s: float = 10.0) -> dict[int, object]:
        self.mav.param_request_list_send(self.target, 1)
        got: dict[int, object] = {}
        count = None
        end = self.clock.now_s() + timeout_s
        while self.clock.now_s() < end and (count is None or len(got) < count):
            msg = self.recv("PARAM_VALUE", 1.0)
            if msg is not None:
                count = msg.param_count
                got[msg.param_index] = msg
        return got

    def set_param(self, name: str, value: float, ptype: int = M.MAV_PARAM_TYPE_REAL32):  # type: ignore[no-untyped-def]
        self.mav.param_set_send(self.target, 1, name.encode(), value, ptype)
        return self.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)

    def read_param(self, name: str):  # type: ignore[no-untyped-def]
        self.mav.param_request_read_send(self.target, 1, name.encode(), -1)
        return self.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)

    def upload(self, items: list[MissionItem], mission_type: int = 0, legacy: bool = False,
               timeout_s: float = 10.0) -> int | None:
        """Answer the vehicle's requests until it acks; returns the MISSION_ACK type."""
        self.mav.mission_count_send(self.target, 1, len(items), mission_type)
        end = self.clock.now_s() + timeout_s
        while self.clock.now_s() < end:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 2.0)
            if msg is None:
                return None
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            self.send_item(items[msg.seq], mission_type, legacy)
        return None

    def send_item(self, it: MissionItem, mission_type: int = 0, legacy: bool = False) -> None:
        if legacy:
            self.mav.mission_item_send(self.target, 1, it.seq, it.frame, it.command, it.current,
                                       it.autocontinue, it.param1, it.param2, it.param3,
                                       it.param4, it.x / 1e7, it.y / 1e7, it.z, mission_type)
        else:
            self.mav.mission_item_int_send(self.target, 1, it.seq, it.frame, it.command,
                                           it.current, it.autocontinue, it.param1, it.param2,
                                           it.param3, it.param4, it.x, it.y, it.z, mission_type)

    def download(self, mission_type: int = 0, legacy: bool = False) -> list[MissionItem] | None:
        self.mav.mission_request_list_send(self.target, 1, mission_type)
        count = self.recv("MISSION_COUNT", 3.0)
        if count is None:
            return None
        items = []
        for seq in range(count.count):
            if legacy:
                self.mav.mission_request_send(self.target, 1, seq, mission_type)
                m = self.recv("MISSION_ITEM", 3.0, lambda m, s=seq: m.seq == s)
            else:
                self.mav.mission_request_int_send(self.target, 1, seq, mission_type)
                m = self.recv("MISSION_ITEM_INT", 3.0, lambda m, s=seq: m.seq == s)
            if m is None:
                return None
            x, y = (round(m.x * 1e7), round(m.y * 1e7)) if legacy else (m.x, m.y)
            items.append(item(m.seq, m.frame, m.command, m.param1, m.param2, m.param3,
                              m.param4, x, y, m.z, m.current, m.autocontinue, mission_type))
        self.mav.mission_ack_send(self.target, 1, M.MAV_MISSION_ACCEPTED, mission_type)
        return items
