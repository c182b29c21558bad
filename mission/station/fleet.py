"""What the station knows of each boat: only what the boat itself said over MAVLink.

A pure picture with no I/O: `Fleet.handle(msg, now_s)` files a message under its sender
and returns the events it caused (a boat heard first, a mode change, a STATUSTEXT, a chain
step, a way-point reached); `Fleet.update(now_s)` notices boats gone silent. Times are the
station's wall clock (link time), so a fast simulation never confuses it.

A long STATUSTEXT comes in MAVLink 2 chunks: it is one "text" event, joined
(`StatusTextJoiner`), as QGroundControl shows it.

Link quality is the share of a boat's frames that arrived, from the gaps in the MAVLink
sequence numbers (one counter per sender), averaged over about the last 100 frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from autopilot_bridge.dialect import mavlink as M
from mission.station.statustext import StatusText, StatusTextJoiner

LINK_LOST_S = 5.0
"""No heartbeat for this long and a boat is lost (five of its 1 Hz heartbeats)."""
LINK_WINDOW_FRAMES = 100.0
"""The link-quality average's memory, in frames."""
STATUSTEXT_KEPT = 20

MODE_NAMES: dict[int, str] = {  # Rover's custom_mode numbers, as the boats report them
    M.ROVER_MODE_MANUAL: "MANUAL", M.ROVER_MODE_HOLD: "HOLD", M.ROVER_MODE_LOITER: "LOITER",
    M.ROVER_MODE_AUTO: "AUTO", M.ROVER_MODE_RTL: "RTL", M.ROVER_MODE_GUIDED: "GUIDED",
    M.ROVER_MODE_DOCK: "DOCK",
}

# CORRAL_CHAIN_STATE as chain-contract.md numbers it; the dialect's own names win when the
# dialect has the enum (chainexec adds it), so this table only names what the contract fixed.
_CONTRACT_CHAIN_STATES = ("IDLE", "TRANSIT", "WAITING_START", "DOCK_APPROACH", "DOCK_SERVO",
                          "LATCHED", "SEPARATING", "HOLDING_TARGET", "RING_CLOSED", "DONE",
                          "FAILED")
CHAIN_FAILED = _CONTRACT_CHAIN_STATES.index("FAILED")
CHAIN_RING_CLOSED = _CONTRACT_CHAIN_STATES.index("RING_CLOSED")
CHAIN_LATCHED = _CONTRACT_CHAIN_STATES.index("LATCHED")
CHAIN_WAITING_START = _CONTRACT_CHAIN_STATES.index("WAITING_START")
CHAIN_DONE = _CONTRACT_CHAIN_STATES.index("DONE")


def chain_status_decoded() -> bool:
    """Whether the dialect decodes CORRAL_CHAIN_STATUS (chainexec registers it)."""
    return hasattr(M, "MAVLink_corral_chain_status_message")


def chain_state_name(value: int) -> str:
    enum = M.enums.get("CORRAL_CHAIN_STATE", {})
    if value in enum:
        return enum[value].name.removeprefix("CORRAL_CHAIN_STATE_")
    if 0 <= value < len(_CONTRACT_CHAIN_STATES):
        return _CONTRACT_CHAIN_STATES[value]
    return str(value)


@dataclass(frozen=True)
class Event:
    """One thing worth telling the operator: for the timeline and the web page's log."""

    t_s: float
    system_id: int
    kind: str  # discovered, lost, back, mode, armed, disarmed, text, current, reached, chain
    text: str
    severity: int = M.MAV_SEVERITY_INFO

    def to_dict(self) -> dict:
        return {"t_s": round(self.t_s, 3), "system_id": self.system_id, "kind": self.kind,
                "text": self.text, "severity": self.severity}


@dataclass
class ChainStatus:
    formation_id: int
    seq: int
    command: int
    state: int
    partner: int
    progress: int
    t_s: float

    @property
    def state_name(self) -> str:
        return chain_state_name(self.state)


@dataclass
class BoatState:
    """One boat as the station sees it. Positions in degrees, heading in degrees true."""

    system_id: int
    first_heard_s: float
    last_heard_s: float
    last_heartbeat_s: float | None = None
    custom_mode: int | None = None
    armed: bool = False
    lat_deg: float | None = None
    lon_deg: float | None = None
    heading_deg: float | None = None
    ground_speed_m_s: float | None = None
    boot_s: float | None = None
    """The boat's own clock (GLOBAL_POSITION_INT.time_boot_ms): simulated time in SITL."""
    battery_pct: int | None = None
    battery_v: float | None = None
    ready_to_arm: bool = False
    mission_seq: int | None = None
    mission_total: int | None = None
    reached: list[int] = field(default_factory=list)
    visited: set[int] = field(default_factory=set)
    """Every mission item that has been current."""
    texts: list[tuple[float, int, str]] = field(default_factory=list)
    chain: ChainStatus | None = None
    lost: bool = False
    frames: int = 0
    components: set[int] = field(default_factory=set)
    """Other components heard on this system (a camera, 100): their heartbeats are not
    the boat's, and say nothing of its mode or arming."""
    _quality: float = 1.0
    _last_seq: dict[int, int] = field(default_factory=dict)
    """Each component's last sequence number: MAVLink counts them per component."""

    @property
    def mode(self) -> str:
        if self.custom_mode is None:
            return "?"
        return MODE_NAMES.get(self.custom_mode, str(self.custom_mode))

    @property
    def link_quality(self) -> float:
        """Share of this boat's frames that arrived, 0..1 (recent frames count most)."""
        return self._quality

    def count_frame(self, seq: int, component_id: int = 1) -> None:
        last = self._last_seq.get(component_id)
        if last is not None:
            missed = (seq - last - 1) % 256
            if missed > 128:  # a duplicate or a frame overtaken: no loss to count
                missed = 0
            a = 1.0 / LINK_WINDOW_FRAMES
            for _ in range(missed):  # Exponential average of "arrived" over frames sent.
                self._quality *= 1.0 - a
            self._quality = (1.0 - a) * self._quality + a
        self._last_seq[component_id] = seq
        self.frames += 1

    def to_dict(self) -> dict:
        chain = None
        if self.chain is not None:
            c = self.chain
            chain = {"formation_id": c.formation_id, "seq": c.seq, "command": c.command,
                     "state": c.state, "state_name": c.state_name, "partner": c.partner,
                     "progress": c.progress}
        return {"system_id": self.system_id, "mode": self.mode, "armed": self.armed,
                "lat_deg": self.lat_deg, "lon_deg": self.lon_deg,
                "heading_deg": self.heading_deg, "ground_speed_m_s": self.ground_speed_m_s,
                "boot_s": self.boot_s,
                "battery_pct": self.battery_pct, "battery_v": self.battery_v,
                "ready_to_arm": self.ready_to_arm, "link_quality": round(self.link_quality, 3),
                "lost": self.lost, "mission_seq": self.mission_seq,
                "mission_total": self.mission_total, "reached": list(self.reached),
                "last_text": self.texts[-1][2] if self.texts else None, "chain": chain}


class Fleet:
    """Every boat heard on the station's link, by system id."""

    def __init__(self, gcs_system_id: int = 255) -> None:
        self.boats: dict[int, BoatState] = {}
        self.gcs_system_id = gcs_system_id
        self._texts = StatusTextJoiner()

    def handle(self, msg: object, now_s: float) -> list[Event]:
        """File one message; the events it caused, in order."""
        kind = msg.get_type()  # type: ignore[attr-defined]
        sid = msg.get_srcSystem()  # type: ignore[attr-defined]
        if kind == "BAD_DATA" or sid in (0, self.gcs_system_id):
            return []
        events: list[Event] = []
        boat = self.boats.get(sid)
        # A heartbeat of MAV_AUTOPILOT_INVALID is a component beside the autopilot (the
        # boat's camera): as QGroundControl does, it is not the vehicle's own.
        component = kind == "HEARTBEAT" and \
            msg.autopilot == M.MAV_AUTOPILOT_INVALID  # type: ignore[attr-defined]
        if boat is None:
            if kind != "HEARTBEAT" or component or \
                    msg.type == M.MAV_TYPE_GCS:  # type: ignore[attr-defined]
                return []  # a boat is found by its heartbeat; another GCS is not a boat
            boat = self.boats[sid] = BoatState(sid, now_s, now_s)
            events.append(Event(now_s, sid, "discovered", f"boat {sid} discovered"))
        boat.last_heard_s = now_s
        comp = msg.get_srcComponent()  # type: ignore[attr-defined]
        boat.count_frame(msg.get_seq(), comp)  # type: ignore[attr-defined]
        if component:
            boat.components.add(comp)
            return events
        handler = getattr(self, "_" + kind.lower(), None)
        if handler is not None:
            handler(boat, msg, now_s, events)
        return events

    def update(self, now_s: float) -> list[Event]:
        """Boats whose heartbeat stopped: the "lost link" events; and the texts whose next
        chunk did not come, as far as they got."""
        events: list[Event] = []
        for text in self._texts.expire(now_s):
            self._said(text, events)
        for boat in self.boats.values():
            last = boat.last_heartbeat_s if boat.last_heartbeat_s is not None else \
                boat.first_heard_s
            if not boat.lost and now_s - last > LINK_LOST_S:
                boat.lost = True
                events.append(Event(now_s, boat.system_id, "lost",
                                    f"boat {boat.system_id}: no heartbeat for "
                                    f"{now_s - last:.0f} s", M.MAV_SEVERITY_CRITICAL))
        return events

    def snapshot(self) -> list[dict]:
        return [self.boats[s].to_dict() for s in sorted(self.boats)]

    # ------------------------------------------------------------ per message
    def _heartbeat(self, boat: BoatState, msg, now_s: float, events: list[Event]) -> None:  # type: ignore[no-untyped-def]
        boat.last_heartbeat_s = now_s
        if boat.lost:
            boat.lost = False
            events.append(Event(now_s, boat.system_id, "back", f"boat {boat.system_id} back"))
        if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and \
                msg.custom_mode != boat.custom_mode:
            boat.custom_mode = msg.custom_mode
            events.append(Event(now_s, boat.system_id, "mode",
                                f"boat {boat.system_id}: mode {boat.mode}"))
        armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        if armed != boat.armed:
            boat.armed = armed
            events.append(Event(now_s, boat.system_id, "armed" if armed else "disarmed",
                                f"boat {boat.system_id}: {'armed' if armed else 'disarmed'}"))

    def _global_position_int(self, boat: BoatState, msg, now_s: float,  # type: ignore[no-untyped-def]
                             events: list[Event]) -> None:
        boat.lat_deg, boat.lon_deg = msg.lat / 1e7, msg.lon / 1e7
        boat.boot_s = msg.time_boot_ms / 1000.0
        boat.heading_deg = None if msg.hdg == 65535 else msg.hdg / 100.0  # UINT16_MAX: unknown
        boat.ground_speed_m_s = math.hypot(msg.vx, msg.vy) / 100.0

    def _sys_status(self, boat: BoatState, msg, now_s: float, events: list[Event]) -> None:  # type: ignore[no-untyped-def]
        boat.battery_pct = None if msg.battery_remaining < 0 else msg.battery_remaining
        boat.battery_v = None if msg.voltage_battery == 65535 else msg.voltage_battery / 1000.0
        bit = M.MAV_SYS_STATUS_PREARM_CHECK
        boat.ready_to_arm = bool(msg.onboard_control_sensors_health & bit)

    def _mission_current(self, boat: BoatState, msg, now_s: float,  # type: ignore[no-untyped-def]
                         events: list[Event]) -> None:
        total = getattr(msg, "total", None)
        boat.mission_total = None if total in (None, 65535) else total
        if msg.seq != boat.mission_seq:
            boat.mission_seq = msg.seq
            boat.visited.add(msg.seq)
            events.append(Event(now_s, boat.system_id, "current",
                                f"boat {boat.system_id}: mission item {msg.seq}"))

    def _mission_item_reached(self, boat: BoatState, msg, now_s: float,  # type: ignore[no-untyped-def]
                              events: list[Event]) -> None:
        if msg.seq not in boat.reached:
            boat.reached.append(msg.seq)
            events.append(Event(now_s, boat.system_id, "reached",
                                f"boat {boat.system_id}: reached item {msg.seq}"))

    def _statustext(self, boat: BoatState, msg, now_s: float, events: list[Event]) -> None:  # type: ignore[no-untyped-def]
        # pymavlink's `text` is ASCII (a U+FFFD for every other byte) cut at the first NUL;
        # its raw field keeps the UTF-8 bytes and the NUL that ends a chunked text.
        raw = getattr(msg, "_text_raw", msg.text)
        # id and chunk_seq are MAVLink 2 extensions: a MAVLink 1 dialect decodes neither,
        # and its `msg.id` is then the message's own id (253), not the text's.
        fields = msg.get_fieldnames()
        text_id = msg.id if "id" in fields else 0
        chunk_seq = msg.chunk_seq if "chunk_seq" in fields else 0
        for text in self._texts.add(boat.system_id, msg.get_srcComponent(), msg.severity,
                                    text_id, chunk_seq, raw, now_s):
            self._said(text, events)

    def _said(self, text: StatusText, events: list[Event]) -> None:
        """One whole text of a boat (or as much as came of it): kept, and an event."""
        boat = self.boats[text.system_id]
        boat.texts.append((text.t_s, text.severity, text.text))
        del boat.texts[:-STATUSTEXT_KEPT]
        events.append(Event(text.t_s, text.system_id, "text",
                            f"boat {text.system_id}: {text.text}", text.severity))

    def _corral_chain_status(self, boat: BoatState, msg, now_s: float,  # type: ignore[no-untyped-def]
                             events: list[Event]) -> None:
        new = ChainStatus(msg.formation_id, msg.seq, msg.command, msg.state, msg.partner,
                          msg.progress, now_s)
        old = boat.chain
        boat.chain = new
        if old is None or (old.state, old.partner, old.seq) != (new.state, new.partner, new.seq):
            partner = f" (partner {new.partner})" if new.partner else ""
            severity = M.MAV_SEVERITY_ERROR if new.state == CHAIN_FAILED else \
                M.MAV_SEVERITY_INFO
            events.append(Event(now_s, boat.system_id, "chain",
                                f"boat {boat.system_id}: chain {new.state_name}{partner}",
                                severity))
