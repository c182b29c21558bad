"""The station's view of the boats' cameras, against `corral sim --vision` with 2 boats.

A plain pymavlink peer asks each boat's camera component for VIDEO_STREAM_INFORMATION,
reads the announced MJPEG stream, and finds the detector's box (white) and the tracker's
(red) where the boat's own LANDING_TARGET puts the target. Boat 1 looks for boat 2,
3 m ahead (the world file's column); boat 2 looks for boat 1, astern: out of sight.
"""

from __future__ import annotations

import json
import math
import socket
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest
from pymavlink import mavutil

from autopilot_bridge.dialect import mavlink as M
from mission.camera_client import (
    CAMERA_COMPONENT,
    CameraClientError,
    StreamFrame,
    capture_image,
    command,
    fetch,
    read_frames,
    request_stream_info,
)
from tests.sitl.sim_process import SimProcess, free_udp_port

ORIGIN = (30.619, -96.339)
AHEAD_M, ASIDE_M = 3.0, 0.4
WIDTH_PX, HEIGHT_PX, HFOV_DEG = 640, 480, 70.0  # CAM_WIDTH, CAM_HEIGHT, CAM_HFOV defaults


def column_world(path: Path) -> Path:
    lat, lon = ORIGIN
    dlat = AHEAD_M / 111_320.0
    dlon = ASIDE_M / (111_320.0 * math.cos(math.radians(lat)))
    path.write_text(json.dumps({
        "origin": {"lat_deg": lat, "lon_deg": lon}, "boom_length_m": 1.0,
        "boats": [{"lat_deg": lat, "lon_deg": lon, "heading_deg": 0.0},
                  {"lat_deg": lat + dlat, "lon_deg": lon + dlon, "heading_deg": 0.0}]}))
    return path


class Station:
    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="all",
                                               source_system=255, source_component=190)

    def wait_camera(self, system_id: int, timeout_s: float = 20.0) -> object:
        """The camera component's HEARTBEAT: how a GCS discovers it."""
        for _ in range(int(timeout_s * 4)):
            msg = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.25)
            if msg is not None and msg.get_srcSystem() == system_id \
                    and msg.get_srcComponent() == CAMERA_COMPONENT:
                return msg
        raise AssertionError(f"no camera heartbeat from system {system_id}")

    def landing_target(self, system_id: int) -> object:
        """The boat's vision report now (REQUEST_MESSAGE to its autopilot)."""
        for _ in range(3):
            self.conn.mav.command_long_send(system_id, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                            M.MAVLINK_MSG_ID_LANDING_TARGET, 0, 0, 0, 0, 0, 0)
            for _ in range(12):
                msg = self.conn.recv_match(type="LANDING_TARGET", blocking=True, timeout=0.25)
                if msg is not None and msg.get_srcSystem() == system_id:
                    return msg
            self.conn.recv_match(blocking=True, timeout=0.25)
        raise AssertionError(f"system {system_id}: no LANDING_TARGET")


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimProcess, Station, Path]]:
    base = tmp_path_factory.mktemp("camstream")
    port = free_udp_port()
    proc = SimProcess(base / "state", port, boats=2, speedup=1.0)
    proc.args += ["--vision", "--world", str(column_world(base / "column.json"))]
    with proc:
        station = Station(port)
        station.wait_camera(1)
        for _ in range(20):  # until the detector has found boat 2 and the tracker holds it
            try:
                if station.landing_target(1).time_usec > 2_000_000:  # type: ignore[attr-defined]
                    break
            except AssertionError:  # not found yet: nothing to report
                continue
        yield proc, station, base / "state"
        station.conn.close()


def target_box_px(lt: object) -> tuple[float, float, float, float]:
    """LANDING_TARGET's angles back to pixels through the pinhole model (x0, y0, x1, y1)."""
    f = (WIDTH_PX / 2) / math.tan(math.radians(HFOV_DEG) / 2)
    u = WIDTH_PX / 2 + f * math.tan(lt.angle_x)  # type: ignore[attr-defined]
    v = HEIGHT_PX / 2 + f * math.tan(lt.angle_y)  # type: ignore[attr-defined]
    half_w, half_h = f * lt.size_x / 2, f * lt.size_y / 2  # type: ignore[attr-defined]
    return u - half_w, v - half_h, u + half_w, v + half_h


def test_each_boat_announces_its_own_stream_and_camera(sim) -> None:  # type: ignore[no-untyped-def]
    _, station, _ = sim
    beat = station.wait_camera(2)
    assert beat.type == M.MAV_TYPE_CAMERA
    one, two = request_stream_info(station.conn, 1), request_stream_info(station.conn, 2)
    for info in (one, two):
        host = urlsplit(info.uri)
        assert host.scheme == "http" and host.hostname == "127.0.0.1" and host.port
        assert (info.width_px, info.height_px, info.hfov_deg) == (WIDTH_PX, HEIGHT_PX, 70)
        assert 1 <= info.framerate_hz <= 10
    assert urlsplit(one.uri).port != urlsplit(two.uri).port
    result, camera = command(station.conn, 1, M.MAV_CMD_REQUEST_MESSAGE,
                             M.MAVLINK_MSG_ID_CAMERA_INFORMATION,
                             want=lambda m: m.get_type() == "CAMERA_INFORMATION")
    assert result == M.MAV_RESULT_ACCEPTED and camera is not None
    assert camera.flags & M.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
    assert camera.flags & M.CAMERA_CAP_FLAGS_CAPTURE_IMAGE
    result, status = command(station.conn, 1, M.MAV_CMD_REQUEST_MESSAGE,
                             M.MAVLINK_MSG_ID_VIDEO_STREAM_STATUS, 1,
                             want=lambda m: m.get_type() == "VIDEO_STREAM_STATUS")
    assert result == M.MAV_RESULT_ACCEPTED
    assert status.flags & M.VIDEO_STREAM_STATUS_FLAGS_RUNNING


def test_the_stream_shows_the_detector_and_tracker_boxes_on_the_target(sim) -> None:  # type: ignore[no-untyped-def]
    _, station, _ = sim
    info = request_stream_info(station.conn, 1)
    frames: list[StreamFrame] = list(read_frames(info.uri, count=3))
    assert len(frames) == 3
    assert frames[0].capture_s < frames[1].capture_s < frames[2].capture_s
    lt = station.landing_target(1)
    x0, y0, x1, y1 = target_box_px(lt)
    for frame in frames:
        image = frame.image().astype(int)
        assert image.shape == (HEIGHT_PX, WIDTH_PX, 3)
        b, g, r = image[..., 0], image[..., 1], image[..., 2]
        red = (r > 170) & (g < 90) & (b < 90)
        ys, xs = np.nonzero(red)
        assert red.sum() > 200, "no tracker box"
        # the red box is the tracker's hull box: LANDING_TARGET's box, to a few pixels
        # (the boats drift a little between the frame and the report)
        for got, want in ((xs.min(), x0), (ys.min(), y0), (xs.max(), x1), (ys.max(), y1)):
            assert abs(got - want) < 12, (got, want, frame.capture_s, lt)
        # the detector's quad: its top and bottom edges are white rows across most of the
        # box, which the marker's black-and-white pattern never makes
        white = (b > 215) & (g > 215) & (r > 215)
        inside = white[int(y0) - 4:int(y1) + 4, int(x0) - 4:int(x1) + 4]
        rows = np.nonzero(inside.sum(axis=1) > 0.6 * (x1 - x0))[0]
        assert rows.size >= 2 and rows.max() - rows.min() > 0.4 * (y1 - y0), \
            (inside.sum(axis=1).max(), x1 - x0, y1 - y0, frame.capture_s)
        outside = white.copy()
        outside[int(y0) - 4:int(y1) + 4, int(x0) - 4:int(x1) + 4] = False
        outside[HEIGHT_PX - 30:, :] = False  # the caption: range and loop
        assert outside.sum() < 50


def test_bad_requests_get_the_right_answer(sim) -> None:  # type: ignore[no-untyped-def]
    _, station, _ = sim
    with pytest.raises(CameraClientError, match="MAV_RESULT 2"):  # DENIED: no stream 7
        request_stream_info(station.conn, 1, stream_id=7)
    result, _ = command(station.conn, 1, M.MAV_CMD_REQUEST_MESSAGE,
                        M.MAVLINK_MSG_ID_SYS_STATUS)
    assert result == M.MAV_RESULT_UNSUPPORTED  # the camera is not the autopilot
    result, _ = command(station.conn, 1, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 1, 5)
    assert result == M.MAV_RESULT_DENIED  # a sequence of 5: single shots only
    base = request_stream_info(station.conn, 1).uri.rsplit("/", 1)[0]
    for path in ("/", "/nope", "/snapshots/params.parm", "/snapshots/..%2Fparams.parm",
                 "/snapshots/vision-000000000ms.jpg"):
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + path, timeout=5)
        assert e.value.code == 404, path
    with pytest.raises(CameraClientError, match="404"):
        fetch(base + "/nope")


def test_a_client_that_never_reads_does_not_stall_the_boat(sim) -> None:  # type: ignore[no-untyped-def]
    _, station, _ = sim
    uri = urlsplit(request_stream_info(station.conn, 1).uri)
    stalled = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.connect((uri.hostname, uri.port))
    stalled.sendall(f"GET {uri.path} HTTP/1.0\r\n\r\n".encode())
    try:
        # while it holds its connection unread, the boat's loop runs on (the frames'
        # capture times advance), another client is served and the autopilot answers
        frames = list(read_frames(uri.geturl(), count=6))
        stamps = [f.capture_s for f in frames]
        assert stamps == sorted(stamps) and stamps[-1] - stamps[0] >= 0.5
        assert station.landing_target(1) is not None
    finally:
        stalled.close()


def test_an_image_capture_is_announced_with_a_url_of_the_same_jpeg(sim) -> None:  # type: ignore[no-untyped-def]
    _, station, state_dir = sim
    shot = capture_image(station.conn, 1)
    assert shot.ok and shot.index >= 0
    assert abs(shot.lat_deg - ORIGIN[0]) < 1e-4 and abs(shot.lon_deg - ORIGIN[1]) < 1e-4
    name = urlsplit(shot.file_url).path.rsplit("/", 1)[1]
    written = state_dir / "boat-1" / "vision" / name
    assert written.is_file()
    assert fetch(shot.file_url) == written.read_bytes()
    # the autopilot's own IMAGE_START_CAPTURE (component 1, as before) is announced too
    station.conn.mav.command_long_send(1, 1, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 0, 1,
                                       0, 0, 0, 0)
    for _ in range(40):
        msg = station.conn.recv_match(type="CAMERA_IMAGE_CAPTURED", blocking=True,
                                      timeout=0.25)
        if msg is not None and msg.get_srcSystem() == 1:
            assert msg.image_index == shot.index + 1
            assert msg.get_srcComponent() == CAMERA_COMPONENT
            break
    else:
        raise AssertionError("no CAMERA_IMAGE_CAPTURED after the autopilot's capture")


def test_the_caption_names_the_active_loop_while_docking() -> None:
    """In-process SITL: boat 1 docks with boat 2, 3 m ahead, so its outer loop is A
    (vision); the frame's caption says loop A, not B nor "-"."""
    import cv2

    from autopilot_bridge.link import free_loopback_port, open_link
    from companion.video_stream import StreamBind, caption_image, dock_loop_name
    from sim.bench_vision import column
    from sim.scenarios import SCENARIOS
    from sim.sitl import Sitl

    link = open_link(f"udpout:127.0.0.1:{free_loopback_port()}")
    sitl = Sitl(2, [link], seed=1, speedup=0.0, vision=True, scenario=SCENARIOS["calm"],
                camera_stream=StreamBind())
    column(sitl)
    try:
        sitl.run(2.0)
        ap = sitl.boats[0].autopilot
        assert ap.arm(True).accepted
        for _ in range(40):  # until boat 2's position report has been heard (wall-clock rate)
            if ap.dock(2, 60.0).accepted:
                break
            sitl.run(0.1)
        else:
            raise AssertionError("boat 2 never heard")
        sitl.run(0.3)
        assert dock_loop_name(ap) == "A"
        camera = sitl.boats[0].vehicle.camera
        assert camera is not None and ap.vision is not None
        jpeg = fetch(camera.server.base_url + "/frame.jpg")  # the sim is paused: this frame
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        strip = slice(HEIGHT_PX - 30, HEIGHT_PX)
        seen = image[strip].min(axis=2) > 215  # white text; the water is dark blue
        report = ap.vision.report

        def drawn(loop: str) -> np.ndarray:
            range_m = report.range_m if report.found else None
            return caption_image(np.zeros_like(image), range_m, loop)[strip].min(axis=2) > 215

        loops = {loop: drawn(loop) for loop in ("A", "B", "-")}
        # the columns of the loop's letter: where the three captions differ
        letter = (loops["A"] != loops["B"]).any(axis=0) | (loops["A"] != loops["-"]).any(axis=0)

        def overlap(loop: str) -> float:
            want, got = loops[loop][:, letter], seen[:, letter]
            return (want & got).sum() / max(1, (want | got).sum())

        assert overlap("A") > 0.5, (overlap("A"), overlap("B"), overlap("-"))
        assert overlap("A") > 2 * max(overlap("B"), overlap("-"))
    finally:
        sitl.close()
