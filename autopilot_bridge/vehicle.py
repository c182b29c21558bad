"""One boat as a MAVLink vehicle: the microservices wired to its autopilot.

`handle` is called by the router for every message heard on any link, with the
link's index (stream rates and TIMESYNC answers stay on that link); `update` is
called by the I/O loop as often as it turns, to send due telemetry, pace parameter
listings, retransmit mission requests and publish the autopilot's events.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot_bridge.camera_component import CameraComponent
from autopilot_bridge.chain_status import ChainService
from autopilot_bridge.command_service import BROADCAST, CommandRefused, CommandService
from autopilot_bridge.component_metadata import ComponentMetadata
from autopilot_bridge.dialect import mavlink
from autopilot_bridge.dock_command import DockCommand
from autopilot_bridge.ftp_server import FtpServer, burst_packets_for
from autopilot_bridge.identity import COMPONENT_ID, Identity
from autopilot_bridge.mission_service import MissionService
from autopilot_bridge.modes import available_modes, mode_from_base, mode_from_custom
from autopilot_bridge.param_service import ParamService
from autopilot_bridge.router import Router
from autopilot_bridge.signing import Signing, SigningConfig
from autopilot_bridge.telemetry import Streams, TelemetryBuilder
from companion.autopilot import Autopilot, HomeChanged, StatusText
from companion.clock import Clock
from companion.failsafe import GcsHeartbeatLost
from companion.mission_executor import CurrentChanged, ItemReached
from mission.items import NAV_WAYPOINT, MissionItem

M = mavlink
STATUSTEXT_MAX = 50
MAX_ROUTES = 1024  # peers remembered for replies (the links themselves hold 16 each)
AXIS_UNUSED = 32767  # MANUAL_CONTROL: INT16_MAX marks an axis the sender does not drive


def statustext_chunks(text: str) -> list[bytes]:
    """`text` in UTF-8 pieces of STATUSTEXT_MAX bytes, the last one shorter. A receiver
    takes a NUL in the field (a piece shorter than 50 bytes) for the end of the text
    (common.xml), so a piece is cut at 50 bytes even inside a character: the receiver
    joins the bytes (MAVSDK does), not the pieces decoded one by one. A text that fills its
    last piece exactly gets an empty one after it, the NUL that ends it."""
    data = text.encode()
    if len(data) <= STATUSTEXT_MAX:
        return [data]
    chunks = [data[i:i + STATUSTEXT_MAX] for i in range(0, len(data), STATUSTEXT_MAX)]
    if len(chunks[-1]) == STATUSTEXT_MAX:
        chunks.append(b"")
    return chunks


class MavlinkVehicle:
    def __init__(self, autopilot: Autopilot, router: Router, link_clock: Clock,
                 signing: SigningConfig | None = None) -> None:
        self.ap = autopilot
        self.router = router
        self.clock = link_clock
        self.frames_sent = 0  # before the services: they may speak as they are built
        self._statustext_id = 0
        self.identity = Identity.from_params(autopilot.params)
        sysid = self.identity.system_id
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self.signing = Signing(autopilot.params, sysid, COMPONENT_ID, link_clock,
                               [link.spec for link in router.links],
                               signing or SigningConfig(), self.statustext)
        self.params = ParamService(autopilot.params, sysid, COMPONENT_ID,
                                   self.identity.param_encoding_bytewise, self.send,
                                   self.statustext)
        self.params.set_link_capacity(router.bytes_per_s())
        self._routes: dict[tuple[int, int], int] = {}
        """The link each peer (system, component) was last heard on: where replies go."""
        self.missions = MissionService(autopilot.missions, sysid, COMPONENT_ID, self.reply,
                                       self.statustext, autopilot.mission_replaced,
                                       self._set_current, self._home_item)
        self.telemetry = TelemetryBuilder(autopilot, self.identity, router.totals)
        self.streams = Streams(self.telemetry, self.send, self.send_on,
                               [router.bytes_per_s(i) for i in range(len(router.links))])
        self._origin = 0  # the link the message being handled came from
        self.commands = CommandService(autopilot, sysid, COMPONENT_ID,
                                       not self.identity.is_ardupilot, self.reply,
                                       self.statustext, self._set_interval,
                                       self._request_message)
        self.dock = DockCommand(autopilot, sysid, COMPONENT_ID, self.reply, self.statustext)
        self.chain = ChainService(autopilot, sysid, COMPONENT_ID, self.reply, self.statustext,
                                  lambda: self.streams.send_now(
                                      M.MAVLINK_MSG_ID_CORRAL_CHAIN_STATUS))
        self.gcs_link = GcsHeartbeatLost(autopilot.params, link_clock)
        autopilot.failsafes.register(self.gcs_link)
        self.metadata = ComponentMetadata.in_temporary_directory(autopilot.params.defs)
        self.ftp = FtpServer(self.metadata.directory)
        self.camera: CameraComponent | None = None
        """The camera as MAVLink component 100, when the boat streams its camera
        (`companion.runtime.attach_camera`)."""
        router.subscribe(self.handle)
        router.subscribe_local(sysid, self.hear_local)
        router.subscribe_notices(lambda text: self.statustext(M.MAV_SEVERITY_WARNING, text))

    @property
    def system_id(self) -> int:
        return self.identity.system_id

    def send(self, msg: object) -> None:
        if self.signing.active:  # signed per link: each link has its own id and sequence
            for link in range(len(self.router.links)):
                self.router.send(self.signing.pack(msg, link), link)
        else:
            self.router.send(msg.pack(self.mav))  # type: ignore[attr-defined]
        self.frames_sent += 1

    def send_on(self, link: int, msg: object) -> None:
        frame = self.signing.pack(msg, link) if self.signing.active else msg.pack(self.mav)  # type: ignore[attr-defined]
        self.router.send(frame, link)
        self.frames_sent += 1

    def reply(self, msg: object) -> None:
        """A message to one peer (COMMAND_ACK, the mission protocol): on the link that peer
        was last heard on, as MAVLink routing does, or on every link if it never spoke."""
        link = self._routes.get((msg.target_system, msg.target_component))  # type: ignore[attr-defined]
        if link is None:
            self.send(msg)
        else:
            self.send_on(link, msg)

    def statustext(self, severity: int, text: str) -> None:
        for msg in self._statustexts(severity, text):
            self.send(msg)

    def _statustexts(self, severity: int, text: str) -> list[object]:
        """One STATUSTEXT, or a text longer than its 50 bytes as MAVLink 2 chunks (one
        `id`, `chunk_seq` from 0, the last ending in NUL), which QGC and MAVSDK join."""
        chunks = statustext_chunks(text)
        if len(chunks) == 1:
            return [M.MAVLink_statustext_message(severity, chunks[0], 0, 0)]
        self._statustext_id = self._statustext_id % 0xFFFF + 1  # never 0: that is "alone"
        return [M.MAVLink_statustext_message(severity, c, self._statustext_id, i)
                for i, c in enumerate(chunks)]

    def handle(self, msg: object, link: int) -> None:
        if msg.get_srcSystem() == self.system_id:  # type: ignore[attr-defined]
            return  # our own frames reflected back, or a duplicate id on the network
        if not self.signing.accept(msg, link) or self.signing.handle(msg, link):
            return  # refused (and counted) by the signing gate, or SETUP_SIGNING
        now = self.clock.now_s()
        self._note_partner(msg)
        self._origin = link
        if len(self._routes) >= MAX_ROUTES:
            self._routes.clear()  # forged ids by the thousand: forget, relearn as they speak
        self._routes[(msg.get_srcSystem(), msg.get_srcComponent())] = link  # type: ignore[attr-defined]
        if (msg.get_type() == "HEARTBEAT" and msg.type == M.MAV_TYPE_GCS  # type: ignore[attr-defined]
                and (getattr(msg, "_signed", False) or not self.signing.required)):
            self.gcs_link.heard()  # the GCS failsafe's clock: a spoofed heartbeat is no GCS
        if self.camera is not None and self.camera.handle(msg, link):
            return
        if (self.params.handle(msg, now) or self.missions.handle(msg, now)
                or self.dock.handle(msg, now) or self.chain.handle(msg, now)
                or self.commands.handle(msg, now)):
            return
        kind = msg.get_type()  # type: ignore[attr-defined]
        if kind == "SET_MODE":
            self._legacy_set_mode(msg)
        elif kind == "TIMESYNC":
            reply = self.telemetry.timesync_reply(msg)
            if reply is not None:
                self.send_on(link, reply)
        elif kind == "FILE_TRANSFER_PROTOCOL":
            self._ftp(msg, link, now)
        elif kind == "MANUAL_CONTROL":
            # A joystick drives one boat, never "all".
            if msg.target == self.system_id:  # type: ignore[attr-defined]
                self.ap.manual_control(_axis(msg.x), _axis(msg.r))  # type: ignore[attr-defined]

    def hear_local(self, msg: object) -> None:
        """A frame another vehicle of this process sent (the router's local bus)."""
        self._note_partner(msg)

    def _note_partner(self, msg: object) -> None:
        """Another system's own position report, for the dock's loop B (`Partners`), and
        its chain step (CORRAL_CHAIN_STATUS, `chain_status`)."""
        self.chain.heard(msg)
        if msg.get_type() != "GLOBAL_POSITION_INT":  # type: ignore[attr-defined]
            return
        src = msg.get_srcSystem()  # type: ignore[attr-defined]
        if src != self.system_id:
            self.ap.partners.heard(src, msg.lat / 1e7, msg.lon / 1e7,  # type: ignore[attr-defined]
                                   self.ap.clock.now_s(), msg.hdg / 100)  # type: ignore[attr-defined]

    def update(self) -> None:
        now = self.clock.now_s()
        while self.ap.events:
            ev = self.ap.events.popleft()
            if isinstance(ev, StatusText):
                self.statustext(ev.severity.value, ev.text)
            elif isinstance(ev, ItemReached):
                self.send(M.MAVLink_mission_item_reached_message(ev.seq))
            elif isinstance(ev, CurrentChanged):
                self.streams.send_now(M.MAVLINK_MSG_ID_MISSION_CURRENT)
            elif isinstance(ev, HomeChanged):  # GCSs redraw home at once, not at 0.2 Hz
                self.streams.send_now(M.MAVLINK_MSG_ID_HOME_POSITION)
        self.dock.update(now)
        self.chain.update(now)
        if self.camera is not None:
            self.camera.update(now)
        self.streams.update(now)
        self.signing.update(now)
        self.params.update(now)
        self.missions.update(now)

    @property
    def busy(self) -> bool:
        """A bulk transfer is under way: the I/O loop should favour the links."""
        return self.params.listing or self.missions.busy

    # ------------------------------------------------------------ helpers
    def _legacy_set_mode(self, msg: object) -> None:
        # Addressed to us or broadcast, as COMMAND_LONG is.
        if msg.target_system not in (BROADCAST, self.system_id):  # type: ignore[attr-defined]
            return
        base, custom = msg.base_mode, msg.custom_mode  # type: ignore[attr-defined]
        if base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = mode_from_custom(custom, not self.identity.is_ardupilot)
        else:
            mode = mode_from_base(base)
        if mode is None:
            result = M.MAV_RESULT_DENIED
            self.statustext(M.MAV_SEVERITY_WARNING, f"SET_MODE: no mode {custom}")
        else:
            outcome = self.ap.set_mode(mode)
            result = M.MAV_RESULT_ACCEPTED if outcome.accepted else M.MAV_RESULT_FAILED
            if not outcome.accepted:
                self.statustext(M.MAV_SEVERITY_WARNING, outcome.reason)
        self.reply(M.MAVLink_command_ack_message(
            M.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, msg.get_srcSystem(),  # type: ignore[attr-defined]
            msg.get_srcComponent()))  # type: ignore[attr-defined]

    def _set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL on the link it came from; a capped rate is said, not hidden."""
        change = self.streams.set_interval_us(self._origin, msg_id, interval_us)
        if change is None:
            return False
        if change.refused:
            raise CommandRefused(M.MAV_RESULT_DENIED, f"msg {msg_id}: {change.refused}")
        if change.capped:
            # The granted interval as MESSAGE_INTERVAL (what GET_MESSAGE_INTERVAL answers),
            # and in words for the operator; the command itself is ACCEPTED, as ArduPilot.
            self.send_on(self._origin, M.MAVLink_message_interval_message(msg_id,
                                                                          change.granted_us))
            text = f"msg {msg_id}: rate capped to {1e6 / change.granted_us:.3g} Hz on link"
            for part in self._statustexts(M.MAV_SEVERITY_INFO, text):
                self.send_on(self._origin, part)
        return True

    def _ftp(self, msg: object, link: int, now_s: float) -> None:
        """A MAVLink FTP request addressed to us: the replies go back on its link only."""
        if msg.target_system != self.system_id or \
                msg.target_component not in (BROADCAST, COMPONENT_ID):  # type: ignore[attr-defined]
            return
        peer = (msg.get_srcSystem(), msg.get_srcComponent())  # type: ignore[attr-defined]
        burst = burst_packets_for(self.router.bytes_per_s(link))
        trusted = bool(getattr(msg, "_signed", False)) or not self.signing.required
        for payload in self.ftp.handle(bytes(msg.payload), peer, now_s, burst, trusted):  # type: ignore[attr-defined]
            self.send_on(link, M.MAVLink_file_transfer_protocol_message(0, *peer, list(payload)))

    def _request_message(self, msg_id: int, cmd: object) -> Callable[[], None] | None:
        """What to send for REQUEST_MESSAGE, or None when we cannot provide it: a reply,
        on the link the request came from."""
        link = self._origin
        boot_ms = int(self.ap.clock.now_s() * 1000) & 0xFFFFFFFF
        if msg_id == M.MAVLINK_MSG_ID_COMPONENT_METADATA:
            meta = self.metadata.component_metadata(boot_ms)
            return lambda: self.send_on(link, meta)
        if msg_id == M.MAVLINK_MSG_ID_COMPONENT_INFORMATION:
            info = self.metadata.component_information(boot_ms)
            return lambda: self.send_on(link, info)
        if msg_id == M.MAVLINK_MSG_ID_AVAILABLE_MODES:
            index = cmd.p(2)  # type: ignore[attr-defined]
            if math.isnan(index):
                index = 0  # "all modes"
            elif not math.isfinite(index) or index != int(index):
                raise CommandRefused(M.MAV_RESULT_DENIED, f"param2={index:g}: a mode index")
            index = int(index)
            modes = available_modes()
            if index == 0:
                return lambda: self._send_all(modes, link)
            if 1 <= index <= len(modes):
                return lambda: self.send_on(link, modes[index - 1])
            return None
        if not self.telemetry.knows(msg_id):
            return None
        msg = self.telemetry.build(msg_id)
        if msg is None:
            return None
        return lambda: self.send_on(link, msg)

    def _send_all(self, msgs: list, link: int) -> None:
        for msg in msgs:
            self.send_on(link, msg)

    def _set_current(self, seq: int) -> bool:
        ok = self.ap.set_current_item(seq).accepted
        self.streams.send_now(M.MAVLINK_MSG_ID_MISSION_CURRENT)
        return ok

    def _home_item(self) -> MissionItem | None:
        """Under ArduPilot's convention, mission item 0 is home."""
        if not self.identity.is_ardupilot or self.ap.home is None:
            return None
        lat, lon = self.ap.home
        return MissionItem(0, M.MAV_FRAME_GLOBAL, NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0,
                           round(lat * 1e7), round(lon * 1e7), 0.0)


def _axis(value: int) -> float:
    """A MANUAL_CONTROL axis in -1..1 (the autopilot clamps); an unused axis is 0."""
    return 0.0 if value == AXIS_UNUSED else value / 1000.0
