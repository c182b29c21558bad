"""`corral run` with `[camera] stream`: a boat's camera (here a video file of rendered
frames) served on the port the config names and announced over MAVLink, as on the water."""

from __future__ import annotations

import math
import socket
import subprocess
from pathlib import Path
from urllib.parse import urlsplit

import cv2
from pymavlink import mavutil

from autopilot_bridge.link import free_loopback_port
from companion.cli import main as corral
from mission.camera_client import read_frames, request_stream_info
from sim.vision_cli import staged_frame
from tests.sitl.sim_process import corral_command, free_udp_port


def test_corral_run_serves_and_announces_the_configured_stream(tmp_path: Path) -> None:
    photo = tmp_path / "boat2.png"
    assert corral(["vision", "reference", "--boat", "2", str(photo)]) == 0
    video = tmp_path / "camera.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    for i in range(30):
        stage = staged_frame(3.0, math.radians(5), 0.0, "calm", seed=i % 3)
        writer.write(stage.frame.image)
    writer.release()
    gcs_port, stream_port = free_udp_port(), free_loopback_port(socket.SOCK_STREAM)
    config = tmp_path / "boat.toml"
    config.write_text(f'[links]\nurls = ["udpout:127.0.0.1:{gcs_port}"]\n'
                      f'[state]\ndir = "{tmp_path / "state"}"\n'
                      f'[camera]\ndevice = "{video}"\nreference = "{photo}"\n'
                      f'stream = "127.0.0.1:{stream_port}"\n')
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", dialect="all",
                                      source_system=255, source_component=190)
    proc = subprocess.Popen([*corral_command(), "run", "--config", str(config)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=30) is not None
        info = request_stream_info(conn, 1)
        assert urlsplit(info.uri).port == stream_port
        (frame,) = list(read_frames(info.uri, count=1))
        assert frame.image().shape == (480, 640, 3)
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
        conn.close()
    assert proc.returncode == 0, out.decode(errors="replace")
