"""The MJPEG server on its own: what it encodes, whom it drops, what it refuses.

The view is a seeded stream of noise images (large JPEGs, so a client that stops reading
fills its socket within a second), stamped with a counter as capture time.
"""

from __future__ import annotations

import itertools
import socket
import threading

import cv2
import numpy as np
import pytest

from companion.clock import WallClock
from companion.video_stream import (
    StreamBind,
    StreamConfigError,
    VideoStreamServer,
    caption_image,
)
from mission.camera_client import CameraClientError, fetch, read_frames


class NoiseCamera:
    def __init__(self, seed: int = 3) -> None:
        self.rng = np.random.default_rng(seed)
        self.count = itertools.count()
        self.lock = threading.Lock()
        self.last: np.ndarray | None = None

    def __call__(self) -> tuple[float, np.ndarray]:
        with self.lock:  # a new frame on every call
            self.last = self.rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
            return float(next(self.count)), self.last


def wait_for(predicate, timeout_s: float = 10.0) -> bool:  # type: ignore[no-untyped-def]
    clock = WallClock()
    end = clock.now_s() + timeout_s
    while clock.now_s() < end:
        if predicate():
            return True
        clock.sleep_s(0.02)
    return bool(predicate())


@pytest.fixture
def server():  # type: ignore[no-untyped-def]
    s = VideoStreamServer(NoiseCamera(), lambda name: None, rate_hz=50.0,
                          client_timeout_s=0.5)
    yield s
    s.close()


def test_nothing_is_encoded_until_a_client_asks(server: VideoStreamServer) -> None:
    WallClock().sleep_s(0.3)
    assert server.frames.encoded == 0
    frames = list(read_frames(server.stream_url, count=3))
    assert len(frames) == 3 and server.frames.encoded >= 3
    decoded = [f.image() for f in frames]
    assert all(d.shape == (480, 640, 3) for d in decoded)
    assert [f.capture_s for f in frames] == sorted({f.capture_s for f in frames})
    assert wait_for(lambda: server.clients == 0)  # the client left: the server noticed


def test_a_client_that_stops_reading_is_dropped_and_others_are_served(
        server: VideoStreamServer) -> None:
    stalled = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.connect(("127.0.0.1", server.port))
    stalled.sendall(b"GET /stream.mjpg HTTP/1.0\r\n\r\n")
    try:
        assert wait_for(lambda: server.clients == 1)
        assert len(list(read_frames(server.stream_url, count=10))) == 10
        assert wait_for(lambda: server.dropped == 1), "the stalled client was never dropped"
        assert wait_for(lambda: server.clients == 0)
    finally:
        stalled.close()


def test_frame_and_missing_paths(server: VideoStreamServer) -> None:
    one = cv2.imdecode(np.frombuffer(fetch(server.base_url + "/frame.jpg"), np.uint8),
                       cv2.IMREAD_COLOR)
    assert one.shape == (480, 640, 3)
    for path in ("/", "/stream", "/snapshots/a.jpg", "/snapshots/../x.jpg"):
        with pytest.raises(CameraClientError, match="HTTP 404"):
            fetch(server.base_url + path)
    with pytest.raises(CameraClientError, match="not an MJPEG stream"):
        next(read_frames(server.base_url + "/frame.jpg"))


def test_bind_strings() -> None:
    assert StreamBind.parse("0.0.0.0:8554") == StreamBind("0.0.0.0", 8554)
    assert StreamBind.parse("[::1]:0") == StreamBind("::1", 0)
    for bad in ("8554", "host:", "host:http", "host:70000"):
        with pytest.raises(StreamConfigError, match="HOST:PORT"):
            StreamBind.parse(bad)


def test_a_port_in_use_is_a_clear_error(server: VideoStreamServer) -> None:
    with pytest.raises(StreamConfigError, match=f"127.0.0.1:{server.port}"):
        VideoStreamServer(NoiseCamera(), lambda name: None, StreamBind(port=server.port))


def test_the_caption_is_written_in_the_bottom_left_corner() -> None:
    blank = np.zeros((480, 640, 3), np.uint8)
    image = caption_image(blank.copy(), 2.46, "A")
    rows, cols = np.nonzero(image.max(axis=2) > 200)
    assert rows.min() > 440 and cols.min() < 20 and cols.max() < 320


def test_corral_run_config_names_a_bad_stream_address() -> None:
    from pathlib import Path

    from companion.service import ConfigError, check_config

    check_config({"camera": {"device": "0", "stream": "0.0.0.0:8554",
                             "stream_host": "boat1.local"}}, Path("c.toml"))
    with pytest.raises(ConfigError, match=r"c\.toml: camera\.stream: .*HOST:PORT"):
        check_config({"camera": {"device": "0", "stream": "8554"}}, Path("c.toml"))


def test_corral_sim_refuses_a_bad_camera_stream_before_starting(
        capsys: pytest.CaptureFixture[str]) -> None:
    from sim.cli import main as sim_main

    assert sim_main(["--vision", "--camera-stream", "localhost", "--duration", "0.1"]) == 2
    assert "--camera-stream" in capsys.readouterr().err


def test_corral_sim_names_a_taken_camera_port(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    from autopilot_bridge.link import free_loopback_port
    from sim.cli import main as sim_main

    taken = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    try:  # boat 1's port is taken
        code = sim_main(["--vision", "--boats", "2", "--camera-stream", f"127.0.0.1:{port}",
                         "--gcs", f"udpout:127.0.0.1:{free_loopback_port(socket.SOCK_DGRAM)}",
                         "--state-dir", str(tmp_path), "--duration", "0.1"])
    finally:
        taken.close()
    assert code == 2
    assert f"127.0.0.1:{port}" in capsys.readouterr().err
