"""The station's side of a boat's camera: ask over MAVLink where its video is, then read it.

The ground side reaches boats only through MAVLink and what they announce over it: here the
camera protocol's VIDEO_STREAM_INFORMATION (its `uri`, an MJPEG stream over HTTP) and
CAMERA_IMAGE_CAPTURED (its `file_url`). The camera answers as its own component,
MAV_COMP_ID_CAMERA, of the boat's system (`autopilot_bridge.camera_component` on board).

For the web page's bridge:

    info = request_stream_info(conn, system_id)          # StreamInfo, or CameraClientError
    for frame in read_frames(info.uri, count=None):      # StreamFrame(capture_s, jpeg)
        websocket.send_bytes(frame.jpeg)                  # or frame.image() for BGR pixels
    shot = capture_image(conn, system_id)                # CapturedImage(index, file_url, ...)
    jpeg = fetch(shot.file_url)

`conn` is any pymavlink connection (`mavutil.mavlink_connection(..., dialect="all")`); a
message these functions read that is not theirs goes to `on_other`, so a bridge that reads
the same connection elsewhere loses nothing.
"""

from __future__ import annotations

import math
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from autopilot_bridge.dialect import mavlink as M
from companion.clock import WallClock

CAMERA_COMPONENT = M.MAV_COMP_ID_CAMERA
RETRIES = 3
"""REQUEST_MESSAGE is sent again this many times when neither ACK nor answer comes (UDP)."""


class CameraClientError(Exception):
    pass


@dataclass(frozen=True)
class StreamInfo:
    """A boat's VIDEO_STREAM_INFORMATION, decoded."""

    system_id: int
    stream_id: int
    uri: str
    name: str
    stream_type: int
    width_px: int
    height_px: int
    framerate_hz: float
    hfov_deg: int


@dataclass(frozen=True)
class StreamFrame:
    """One JPEG of the stream and the capture time of its frame (the vehicle's control
    clock, seconds: LANDING_TARGET's time_usec / 1e6 for the same frame)."""

    capture_s: float
    jpeg: bytes

    def image(self) -> np.ndarray:
        """The frame as 8-bit BGR pixels."""
        image = cv2.imdecode(np.frombuffer(self.jpeg, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise CameraClientError("a stream part is not a JPEG")
        return image


@dataclass(frozen=True)
class CapturedImage:
    """A boat's CAMERA_IMAGE_CAPTURED, decoded (lat/lon in degrees, alt in metres)."""

    system_id: int
    index: int
    file_url: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    ok: bool


Other = Callable[[Any], None]


def _text(value: object) -> str:
    if isinstance(value, bytes):
        return value.split(b"\0", 1)[0].decode(errors="replace")
    return str(value).split("\0", 1)[0]


def command(conn: Any, system_id: int, cmd: int, *params: float,
            want: Callable[[Any], bool] | None = None, timeout_s: float = 2.0,
            on_other: Other | None = None, clock: WallClock | None = None) -> tuple[int, Any]:
    """COMMAND_LONG to the boat's camera component: its MAV_RESULT and, when the ACK is
    ACCEPTED and `want` is given, the first message from the boat meeting `want` (else
    None). Sent again up to `RETRIES` times while nothing comes back."""
    clock = clock or WallClock()
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    for _ in range(RETRIES):
        conn.mav.command_long_send(system_id, CAMERA_COMPONENT, cmd, 0, *p)
        result: int | None = None
        answer = None
        end = clock.now_s() + timeout_s
        while (left := end - clock.now_s()) > 0:
            msg = conn.recv_match(blocking=True, timeout=min(left, 0.25))
            if msg is None:
                continue
            if msg.get_srcSystem() == system_id and msg.get_type() == "COMMAND_ACK" \
                    and msg.command == cmd and msg.get_srcComponent() == CAMERA_COMPONENT:
                result = msg.result
                if result != M.MAV_RESULT_ACCEPTED or want is None or answer is not None:
                    return result, answer
            elif msg.get_srcSystem() == system_id and want is not None and want(msg):
                answer = msg
                if result is not None:
                    return result, answer
            elif on_other is not None:
                on_other(msg)
        if result is not None:
            return result, answer
    raise CameraClientError(f"system {system_id}: no answer from its camera (component "
                            f"{CAMERA_COMPONENT}) to command {cmd}")


def request_stream_info(conn: Any, system_id: int, stream_id: int = 1, timeout_s: float = 2.0,
                        on_other: Other | None = None) -> StreamInfo:
    """The boat's video stream, as its camera announces it (MAV_CMD_REQUEST_MESSAGE)."""

    def wanted(m: Any) -> bool:
        return m.get_type() == "VIDEO_STREAM_INFORMATION" and m.stream_id == stream_id

    result, msg = command(conn, system_id, M.MAV_CMD_REQUEST_MESSAGE,
                          M.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION, stream_id, want=wanted,
                          timeout_s=timeout_s, on_other=on_other)
    if result != M.MAV_RESULT_ACCEPTED or msg is None:
        raise CameraClientError(f"system {system_id}: VIDEO_STREAM_INFORMATION for stream "
                                f"{stream_id} refused (MAV_RESULT {result})")
    uri = _text(msg.uri)
    if not uri.startswith("http://"):
        raise CameraClientError(f"system {system_id}: stream {uri!r} is not MJPEG over HTTP")
    return StreamInfo(system_id, msg.stream_id, uri, _text(msg.name), msg.type,
                      msg.resolution_h, msg.resolution_v, msg.framerate, msg.hfov)


def capture_image(conn: Any, system_id: int, timeout_s: float = 5.0,
                  on_other: Other | None = None) -> CapturedImage:
    """One annotated still (MAV_CMD_IMAGE_START_CAPTURE, a single image) and where it is."""

    def wanted(m: Any) -> bool:
        return m.get_type() == "CAMERA_IMAGE_CAPTURED" \
            and m.get_srcComponent() == CAMERA_COMPONENT

    result, msg = command(conn, system_id, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, 0,
                          want=wanted, timeout_s=timeout_s, on_other=on_other)
    if result != M.MAV_RESULT_ACCEPTED or msg is None:
        raise CameraClientError(f"system {system_id}: image capture refused or not "
                                f"reported (MAV_RESULT {result})")
    return CapturedImage(system_id, msg.image_index, _text(msg.file_url), msg.lat / 1e7,
                         msg.lon / 1e7, msg.alt / 1e3, msg.capture_result == 1)


def fetch(url: str, timeout_s: float = 5.0) -> bytes:
    """One HTTP GET (a snapshot's file_url, or the stream server's /frame.jpg)."""
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            return bytes(response.read())
    except urllib.error.HTTPError as e:
        raise CameraClientError(f"{url}: HTTP {e.code} {e.reason}") from e
    except (urllib.error.URLError, OSError) as e:
        raise CameraClientError(f"{url}: {e}") from e


def read_frames(uri: str, count: int | None = None,
                timeout_s: float = 5.0) -> Iterator[StreamFrame]:
    """The JPEGs of an MJPEG stream (multipart/x-mixed-replace), `count` of them or until
    the stream ends; a socket silent for `timeout_s` raises CameraClientError."""
    try:
        response = urllib.request.urlopen(uri, timeout=timeout_s)
    except urllib.error.HTTPError as e:
        raise CameraClientError(f"{uri}: HTTP {e.code} {e.reason}") from e
    except (urllib.error.URLError, OSError) as e:
        raise CameraClientError(f"{uri}: {e}") from e
    with response:
        kind = response.headers.get("Content-Type", "")
        if not kind.startswith("multipart/x-mixed-replace") or "boundary=" not in kind:
            raise CameraClientError(f"{uri}: not an MJPEG stream ({kind!r})")
        boundary = b"--" + kind.split("boundary=", 1)[1].strip().strip('"').encode()
        got = 0
        try:
            while count is None or got < count:
                part = _next_part(response, boundary)
                if part is None:
                    return
                got += 1
                yield part
        except (OSError, ValueError) as e:
            raise CameraClientError(f"{uri}: {e}") from e


def _next_part(response: Any, boundary: bytes) -> StreamFrame | None:
    line = response.readline()
    while line and line.strip() != boundary:
        line = response.readline()
    if not line:
        return None
    headers: dict[str, str] = {}
    while (line := response.readline().strip()):
        name, _, value = line.decode(errors="replace").partition(":")
        headers[name.strip().lower()] = value.strip()
    length = int(headers.get("content-length", "-1"))
    if length < 0:
        raise ValueError("a stream part without Content-Length")
    jpeg = response.read(length)
    if len(jpeg) != length:
        return None
    capture = headers.get("x-capture-s")
    return StreamFrame(float(capture) if capture else math.nan, jpeg)
