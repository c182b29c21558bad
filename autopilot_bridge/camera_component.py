"""The boat's camera as a MAVLink camera (the camera protocol), its own component.

Decided here, and why:
- **Its own component, MAV_COMP_ID_CAMERA (100), with its own HEARTBEAT** (MAV_TYPE_CAMERA,
  1 Hz). The spec's rule for a MAVLink camera, and how QGroundControl and MAVSDK discover
  one: they look for a camera component's heartbeat, then ask it for CAMERA_INFORMATION.
  The alternative, the autopilot answering for an attached camera (`camera_device_id`
  1-6), is newer than most GCSs. So `camera_device_id` is 0 in every message here.
- It answers commands addressed to it (target component 100). A broadcast component (0)
  stays the autopilot's, as before, so a command never gets two ACKs.
- **VIDEO_STREAM_INFORMATION's type**: pymavlink 2.4.50's `all` dialect has no
  VIDEO_STREAM_TYPE_MJPEG nor an HTTP type (RTSP, RTPUDP, TCP_MPEG, MPEG_TS, WHEP). The
  stream is JPEGs over HTTP, so over TCP: VIDEO_STREAM_TYPE_TCP_MPEG is the nearest
  transport, with encoding UNKNOWN (not H.264/H.265) and the name "MJPEG"; the `http://`
  URI is what a reader goes by (`mission.camera_client` does).
- **CAMERA_IMAGE_CAPTURED** follows every snapshot the pipeline writes (whoever asked for
  it: this component or, as before, the autopilot), with a 0-based index, the boat's
  position and attitude at the time, and `file_url`: that JPEG on the same HTTP server.

Stream ids: one stream, id 1. Asked for another (neither 0 = all nor 1), REQUEST_MESSAGE is
DENIED: supported, with a parameter that retrying will not make valid.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from autopilot_bridge.command_service import BROADCAST, Command, from_message
from autopilot_bridge.dialect import mavlink
from autopilot_bridge.router import Router
from autopilot_bridge.signing import Signing
from companion.autopilot import Autopilot
from companion.camera import CameraConfig
from companion.clock import Clock, unix_time_us
from companion.video_stream import VideoStreamServer
from companion.vision.pipeline import VisionPipeline

M = mavlink
CAMERA_COMPONENT_ID = M.MAV_COMP_ID_CAMERA
STREAM_ID = 1
HEARTBEAT_PERIOD_S = 1.0
STREAM_TYPE = M.VIDEO_STREAM_TYPE_TCP_MPEG  # no MJPEG/HTTP type in 2.4.50: see above
STREAM_NAME = "MJPEG"
VENDOR, MODEL = "Corral", "bow camera (annotated)"


def _chars32(text: str) -> list[int]:
    data = text.encode()[:32]
    return list(data) + [0] * (32 - len(data))


def _quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """w, x, y, z of the rotation by the Z-Y-X Euler angles (yaw, then pitch, then roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


class CameraComponent:
    """Component 100 of a boat's system: HEARTBEAT, the camera protocol's messages, and
    IMAGE_START_CAPTURE; frames go out through the boat's router (signed if it signs)."""

    def __init__(self, autopilot: Autopilot, vision: VisionPipeline, server: VideoStreamServer,
                 router: Router, signing: Signing, system_id: int, link_clock: Clock,
                 position: Callable[[], object | None],
                 attitude: Callable[[], object | None]) -> None:
        """`position` and `attitude` build the boat's GLOBAL_POSITION_INT and ATTITUDE now
        (the telemetry's own), for CAMERA_IMAGE_CAPTURED."""
        self.ap = autopilot
        self.vision = vision
        self.server = server
        self.router = router
        self.signing = signing
        self.system_id = system_id
        self.clock = link_clock
        self.position = position
        self.attitude = attitude
        self.camera = CameraConfig.from_params(autopilot.params)
        self.mav = M.MAVLink(None, srcSystem=system_id, srcComponent=CAMERA_COMPONENT_ID)
        self._signed = [M.MAVLink(None, srcSystem=system_id, srcComponent=CAMERA_COMPONENT_ID)
                        for _ in router.links]
        self._next_heartbeat_s = -math.inf
        self._announced = len(vision.snapshots)
        self.captured: list[object] = []
        """Every CAMERA_IMAGE_CAPTURED sent, in order."""

    # ------------------------------------------------------------ sending
    def _pack(self, msg: object, link: int) -> bytes:
        if not self.signing.active:
            return msg.pack(self.mav)  # type: ignore[attr-defined, no-any-return]
        enc = self._signed[link]  # the boat's key and link id, this component's sequence
        enc.signing.secret_key = self.signing.key
        enc.signing.link_id = link
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = self.signing.next_timestamp()
        return msg.pack(enc)  # type: ignore[attr-defined, no-any-return]

    def send(self, msg: object, link: int | None = None) -> None:
        for i in range(len(self.router.links)) if link is None else (link,):
            self.router.send(self._pack(msg, i), i)

    # ------------------------------------------------------------ the loop's side
    def update(self, now_s: float) -> None:
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
            self.send(M.MAVLink_heartbeat_message(
                M.MAV_TYPE_CAMERA, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3))
        while self._announced < len(self.vision.snapshots):
            path = self.vision.snapshots[self._announced]
            msg = self.image_captured(self._announced, path)
            self._announced += 1
            self.captured.append(msg)
            self.send(msg)

    def handle(self, msg: object, link: int) -> bool:
        """True if `msg` was a command for this component (it got its one ACK)."""
        if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT"):  # type: ignore[attr-defined]
            return False
        if msg.target_system not in (BROADCAST, self.system_id) \
                or msg.target_component != CAMERA_COMPONENT_ID:  # type: ignore[attr-defined]
            return False
        cmd = from_message(msg)
        result, replies = self._execute(cmd)
        self.send(M.MAVLink_command_ack_message(cmd.command, result, 0, 0, *cmd.source), link)
        for reply in replies:
            self.send(reply, link)
        return True

    def _execute(self, cmd: Command) -> tuple[int, list[object]]:
        """The MAV_RESULT, and the messages to send after the ACK."""
        if cmd.command == M.MAV_CMD_REQUEST_MESSAGE:
            return self._request(int(cmd.p(1)) if math.isfinite(cmd.p(1)) else -1, cmd.p(2))
        if cmd.command == M.MAV_CMD_REQUEST_CAMERA_INFORMATION:  # deprecated, still sent
            return self._request(M.MAVLINK_MSG_ID_CAMERA_INFORMATION, 0.0)
        if cmd.command == M.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION:  # deprecated too
            return self._request(M.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION, cmd.p(1))
        if cmd.command == M.MAV_CMD_IMAGE_START_CAPTURE:
            # p3 total images: only single shots (1); intervals and sequences are not kept
            if cmd.p(3) != 1:
                return M.MAV_RESULT_DENIED, []
            if self.vision.snapshot_dir is None:  # nowhere to keep it (SITL without state)
                return M.MAV_RESULT_UNSUPPORTED, []
            self.vision.request_snapshot()
            return M.MAV_RESULT_ACCEPTED, []
        return M.MAV_RESULT_UNSUPPORTED, []

    def _request(self, msg_id: int, stream: float) -> tuple[int, list[object]]:
        if msg_id in (M.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION,
                      M.MAVLINK_MSG_ID_VIDEO_STREAM_STATUS):
            if math.isnan(stream):
                stream = 0.0
            if stream not in (0.0, float(STREAM_ID)):
                return M.MAV_RESULT_DENIED, []  # no such stream
            build = (self.stream_information
                     if msg_id == M.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION
                     else self.stream_status)
            return M.MAV_RESULT_ACCEPTED, [build()]
        if msg_id == M.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            return M.MAV_RESULT_ACCEPTED, [self.information()]
        if msg_id == M.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS:
            return M.MAV_RESULT_ACCEPTED, [self.capture_status()]
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            self._next_heartbeat_s = -math.inf
            return M.MAV_RESULT_ACCEPTED, []
        return M.MAV_RESULT_UNSUPPORTED, []

    # ------------------------------------------------------------ messages
    def _boot_ms(self) -> int:
        return int(self.ap.clock.now_s() * 1000) & 0xFFFFFFFF

    def information(self) -> object:
        flags = M.CAMERA_CAP_FLAGS_CAPTURE_IMAGE | M.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
        nan = float("nan")  # focal length and sensor size: not known (the spec's NaN)
        return M.MAVLink_camera_information_message(
            self._boot_ms(), _chars32(VENDOR), _chars32(MODEL), 0, nan, nan, nan,
            self.camera.width_px, self.camera.height_px, 0, flags, 0, b"", 0, 0)

    def stream_information(self) -> object:
        return M.MAVLink_video_stream_information_message(
            STREAM_ID, 1, STREAM_TYPE, M.VIDEO_STREAM_STATUS_FLAGS_RUNNING,
            self.framerate_hz, self.camera.width_px, self.camera.height_px, 0, 0,
            round(self.camera.hfov_deg), STREAM_NAME.encode(),
            self.server.stream_url.encode(), M.VIDEO_STREAM_ENCODING_UNKNOWN, 0)

    def stream_status(self) -> object:
        return M.MAVLink_video_stream_status_message(
            STREAM_ID, M.VIDEO_STREAM_STATUS_FLAGS_RUNNING, self.framerate_hz,
            self.camera.width_px, self.camera.height_px, 0, 0, round(self.camera.hfov_deg), 0)

    @property
    def framerate_hz(self) -> float:
        return min(self.server.rate_hz, self.camera.rate_hz)

    def capture_status(self) -> object:
        return M.MAVLink_camera_capture_status_message(
            self._boot_ms(), 0, 0, 0.0, 0, float("nan"), len(self.vision.snapshots), 0)

    def image_captured(self, index: int, path: Path) -> object:
        pos = self.position()
        att = self.attitude()
        lat, lon, alt, rel = ((pos.lat, pos.lon, pos.alt, pos.relative_alt)  # type: ignore[attr-defined]
                              if pos is not None else (0, 0, 0, 0))
        q = (_quaternion(att.roll, att.pitch - math.radians(self.camera.tilt_down_deg),  # type: ignore[attr-defined]
                         att.yaw) if att is not None else [1.0, 0.0, 0.0, 0.0])  # type: ignore[attr-defined]
        return M.MAVLink_camera_image_captured_message(
            self._boot_ms(), unix_time_us(), 0, lat, lon, alt, rel, q, index, 1,
            self.server.snapshot_url(path).encode())

