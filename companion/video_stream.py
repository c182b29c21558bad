"""The camera's video stream: the newest annotated frame as MJPEG over HTTP, off the loop.

What camera-equipped vehicles do: the companion serves its video, and the GCS learns where
from the MAVLink camera protocol's VIDEO_STREAM_INFORMATION (`autopilot_bridge.camera`).
Here the picture is the vision pipeline's own snapshot (the detector's box white, the
tracker's red, paper Fig. 10) with a caption: the range estimate and the active outer loop
of the dock (A: vision, B: GPS; "-" when not docking).

Paths (everything else is 404):
- `/stream.mjpg`  multipart/x-mixed-replace JPEGs at `rate_hz`, each part with
  `X-Capture-S`: the control-clock capture time of its frame (LANDING_TARGET's time_usec);
- `/frame.jpg`    the newest frame, once;
- `/snapshots/NAME.jpg`  a JPEG the pipeline wrote on MAV_CMD_IMAGE_START_CAPTURE (only
  those: CAMERA_IMAGE_CAPTURED's file_url).

Why it costs the control loop nothing it need not: the server runs in its own threads;
a frame is encoded only when a client asks for it, at most once per camera frame (clients
share it), so with no client nothing is encoded. A client that stops reading blocks only
its own thread until the socket's `CLIENT_TIMEOUT_S` drops it.
"""

from __future__ import annotations

import logging
import re
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from companion.clock import WallClock

if TYPE_CHECKING:
    from companion.autopilot import Autopilot
    from companion.vision.pipeline import VisionPipeline

log = logging.getLogger(__name__)

STREAM_RATE_HZ = 4.0
"""MJPEG frames a second per client: 'a few', enough to watch a dock (the tracker runs at
the camera's 10 Hz; the detector's box changes about every 0.3-1 s)."""
JPEG_QUALITY = 80
CLIENT_TIMEOUT_S = 5.0
"""A client that has not taken a frame for this long is dropped (its socket times out)."""
BOUNDARY = "corralframe"
STREAM_PATH, FRAME_PATH, SNAPSHOT_PREFIX = "/stream.mjpg", "/frame.jpg", "/snapshots/"
_SNAPSHOT_NAME = re.compile(r"^[A-Za-z0-9_.-]+\.jpg$")
WILDCARD_HOSTS = ("0.0.0.0", "", "::")

View = Callable[[], "tuple[float, np.ndarray] | None"]
"""The newest annotated frame and its capture time (control clock), or None yet."""


class StreamConfigError(ValueError):
    pass


@dataclass(frozen=True)
class StreamBind:
    """Where the stream listens (`host:port`; port 0 picks a free one) and the host name
    the announced URI carries (a wildcard bind is reached by the boat's host name unless
    `advertise_host` says otherwise)."""

    host: str = "127.0.0.1"
    port: int = 0
    advertise_host: str | None = None

    @staticmethod
    def parse(text: str, advertise_host: str | None = None) -> StreamBind:
        host, sep, port_text = text.rpartition(":")
        if not sep or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
            raise StreamConfigError(f"camera stream {text!r}: expected HOST:PORT, "
                                    "port 0..65535 (e.g. \"0.0.0.0:8554\")")
        return StreamBind(host.strip("[]"), int(port_text), advertise_host)


def caption_image(image: np.ndarray, range_m: float | None, loop: str) -> np.ndarray:
    """The range estimate and the active loop written in the frame's bottom-left corner
    (white on a black outline: readable on sky and water). Draws on `image`."""
    text = f"range {'--' if range_m is None else f'{range_m:.1f} m'}  loop {loop}"
    origin = (6, image.shape[0] - 8)
    for color, thick in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, thick,
                    cv2.LINE_AA)
    return image


class FrameCache:
    """Encodes a view's newest frame to JPEG on demand, once per frame for every client."""

    def __init__(self, view: View, quality: int = JPEG_QUALITY) -> None:
        self.view = view
        self.quality = quality
        self.encoded = 0
        """Frames encoded so far: stays 0 while no client asks."""
        self._lock = threading.Lock()
        self._jpeg: tuple[float, bytes] | None = None

    def latest(self) -> tuple[float, bytes] | None:
        with self._lock:
            got = self.view()
            if got is None:
                return self._jpeg
            capture_s, image = got
            if self._jpeg is None or self._jpeg[0] != capture_s:
                ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
                if ok:
                    self._jpeg = (capture_s, buf.tobytes())
                    self.encoded += 1
            return self._jpeg


class VideoStreamServer:
    """The MJPEG server of one camera, in a daemon thread; `close()` stops it."""

    def __init__(self, view: View, snapshot: Callable[[str], Path | None],
                 bind: StreamBind = StreamBind(), rate_hz: float = STREAM_RATE_HZ,
                 clock: WallClock | None = None,
                 client_timeout_s: float = CLIENT_TIMEOUT_S) -> None:
        """`snapshot(name)` is the path of a snapshot the pipeline wrote, or None; a
        client whose socket takes nothing for `client_timeout_s` is dropped."""
        if not rate_hz > 0:
            raise StreamConfigError(f"stream rate must be > 0 Hz, not {rate_hz}")
        self.frames = FrameCache(view)
        self.snapshot = snapshot
        self.rate_hz = rate_hz
        self.clock = clock or WallClock()
        self.clients = 0
        self.frames_sent = 0
        self.dropped = 0
        """Stream clients dropped for not reading (their socket timed out)."""
        self._count = threading.Lock()
        self._closing = threading.Event()
        try:
            self.httpd = ThreadingHTTPServer((bind.host, bind.port),
                                             _handler_for(self, client_timeout_s))
        except OSError as e:
            raise StreamConfigError(f"camera stream {bind.host}:{bind.port}: {e.strerror}") \
                from e
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        host = bind.advertise_host or (socket.gethostname() if bind.host in WILDCARD_HOSTS
                                       else bind.host)
        self.base_url = f"http://{host}:{self.port}"
        self._thread = threading.Thread(target=self.httpd.serve_forever, args=(0.1,),
                                        name=f"video-stream-{self.port}", daemon=True)
        self._thread.start()

    @property
    def stream_url(self) -> str:
        return self.base_url + STREAM_PATH

    def snapshot_url(self, path: Path) -> str:
        return f"{self.base_url}{SNAPSHOT_PREFIX}{path.name}"

    def close(self) -> None:
        self._closing.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(timeout=2.0)

    def _client(self, delta: int, dropped: int = 0) -> None:
        with self._count:
            self.clients += delta
            self.dropped += dropped


def _handler_for(server: VideoStreamServer,
                 client_timeout_s: float) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        timeout = client_timeout_s  # a client that stops reading is dropped, not waited on
        protocol_version = "HTTP/1.0"

        def log_message(self, format: str, *args: object) -> None:
            log.debug("video stream: " + format, *args)

        def do_GET(self) -> None:
            path = self.path.split("?", 1)[0]
            try:
                if path == STREAM_PATH:
                    self._stream()
                elif path == FRAME_PATH:
                    self._frame()
                elif path.startswith(SNAPSHOT_PREFIX):
                    self._snapshot(path[len(SNAPSHOT_PREFIX):])
                else:
                    self.send_error(HTTPStatus.NOT_FOUND, "no such path")
            except TimeoutError:  # the client stopped reading: dropped
                server._client(0, dropped=1)
                self.close_connection = True
            except OSError:  # the client went away
                self.close_connection = True

        def _frame(self) -> None:
            got = server.frames.latest()
            if got is None:
                self.send_error(HTTPStatus.SERVICE_UNAVAILABLE, "no camera frame yet")
                return
            self._send_jpeg(*got)

        def _send_jpeg(self, capture_s: float, jpeg: bytes) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "image/jpeg")
            self.send_header("Content-Length", str(len(jpeg)))
            self.send_header("X-Capture-S", f"{capture_s:.3f}")
            self.end_headers()
            self.wfile.write(jpeg)

        def _snapshot(self, name: str) -> None:
            found = server.snapshot(name) if _SNAPSHOT_NAME.match(name) else None
            if found is None or not found.is_file():
                self.send_error(HTTPStatus.NOT_FOUND, "no such snapshot")
                return
            self._send_jpeg(float("nan"), found.read_bytes())

        def _stream(self) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            self.send_header("Cache-Control", "no-cache")
            self.end_headers()
            server._client(+1)
            try:
                period_s = 1.0 / server.rate_hz
                last_s = None
                while not server._closing.is_set():
                    got = server.frames.latest()
                    if got is not None and got[0] != last_s:
                        last_s, jpeg = got
                        self.wfile.write(
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                            f"Content-Length: {len(jpeg)}\r\nX-Capture-S: {last_s:.3f}\r\n\r\n"
                            .encode() + jpeg + b"\r\n")
                        self.wfile.flush()
                        server.frames_sent += 1
                    server.clock.sleep_s(period_s)
            finally:
                server._client(-1)

    return Handler


def pipeline_view(vision: VisionPipeline, loop: Callable[[], str]) -> View:
    """The view of a vision pipeline: its snapshot annotation (`VisionPipeline.annotated`)
    with the range estimate and `loop()` (the dock's active outer loop) written on it."""

    def view() -> tuple[float, np.ndarray] | None:
        frame = vision.frame
        image = vision.annotated()
        if frame is None or image is None:
            return None
        report = vision.report
        return frame.capture_s, caption_image(image, report.range_m if report.found else None,
                                              loop())

    return view


def dock_loop_name(autopilot: Autopilot) -> str:
    """"A" (vision) or "B" (GPS) while a dock runs, else "-"."""
    dock = autopilot.active_dock()
    return "-" if dock is None else dock.switch.loop.value


def snapshot_lookup(vision: VisionPipeline) -> Callable[[str], Path | None]:
    """The server's view of the snapshots: only files this pipeline wrote, by name."""

    def find(name: str) -> Path | None:
        for path in reversed(vision.snapshots):
            if path.name == name:
                return path
        return None

    return find
