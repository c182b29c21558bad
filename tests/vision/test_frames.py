"""The camera seam: one contract, run over the simulator's source and OpenCV's.

The OpenCV source reads a real video file through `cv2.VideoCapture` (the same call that
opens a V4L2 device or a GStreamer pipeline on a boat); each frame is painted with its
number, which is the truth the test reads back.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.clock import SimClock, WallClock
from companion.frames import (
    CameraError,
    Frame,
    FrameSource,
    OpenCvFrameSource,
    open_frame_source,
    parse_device,
)
from sim.camera import Camera, CameraSpec
from sim.environment import EnvironmentSpec
from sim.frame_source import SimFrameSource
from sim.world import World, WorldSpec

FRAMES = 6
W, H = 160, 120


def numbered(k: int) -> np.ndarray:
    """Frame k: grey level 40·k, so a decoded frame (JPEG-blurred) still says which it is."""
    return np.full((H, W, 3), 40 * k, np.uint8)


def drain(source: FrameSource, more: Callable[[], bool], clock: SimClock) -> list[Frame]:
    frames: list[Frame] = []
    for _ in range(2000):
        frame = source.read()
        if frame is not None:
            frames.append(frame)
        elif not more():
            break
        clock.advance(0.01)
        WallClock().sleep_s(0.002)  # the capture thread's turn; nothing here is timed
    return frames


@pytest.fixture(params=["sim", "opencv"])
def source_and_frames(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[
        tuple[FrameSource, list[Frame]]]:
    clock = SimClock()
    if request.param == "sim":
        world = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
        camera = Camera(world, world.add_boat(0.0, 0.0, 0.0), CameraSpec(W, H))
        sim_source = SimFrameSource()
        sim_frames: list[Frame] = []
        for _ in range(FRAMES):
            while not camera.due():
                world.step()
            sim_source.push(camera.render())
            frames_now = drain(sim_source, lambda: False, clock)
            sim_frames.extend(frames_now)
        frames = sim_frames
        yield sim_source, frames
        return
    path = tmp_path / "numbered.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    for k in range(FRAMES):
        writer.write(numbered(k))
    writer.release()
    cv_source = OpenCvFrameSource(str(path), clock)
    frames = drain(cv_source, lambda: not cv_source.ended, clock)
    yield cv_source, frames
    cv_source.close()


def test_frames_come_stamped_in_order_and_are_handed_out_once(
        source_and_frames: tuple[FrameSource, list[Frame]]) -> None:
    source, frames = source_and_frames
    assert frames, "no frame came through"
    assert all(f.image_bgr.shape == (H, W, 3) and f.image_bgr.dtype == np.uint8 for f in frames)
    assert all(math.isfinite(f.capture_s) for f in frames)
    assert [f.capture_s for f in frames] == sorted(f.capture_s for f in frames)
    assert [f.index for f in frames] == sorted({f.index for f in frames})
    assert source.read() is None  # nothing new: never the same frame twice


def test_the_newest_sim_frame_wins_and_its_time_is_the_render_time() -> None:
    world = World(WorldSpec(environment=EnvironmentSpec()), seed=1)
    camera = Camera(world, world.add_boat(0.0, 0.0, 0.0), CameraSpec(W, H))
    source = SimFrameSource()
    times = []
    for _ in range(3):
        while not camera.due():
            world.step()
        times.append(world.time_s)
        source.push(camera.render())
    frame = source.read()
    assert frame is not None and frame.capture_s == times[-1] and frame.index == 2
    assert source.read() is None


def test_video_file_frames_are_the_ones_written_in_order(tmp_path: Path) -> None:
    path = tmp_path / "numbered.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    for k in range(FRAMES):
        writer.write(numbered(k))
    writer.release()
    clock = SimClock()
    source = OpenCvFrameSource(str(path), clock)
    try:
        frames = drain(source, lambda: not source.ended, clock)
    finally:
        source.close()
    seen = [round(float(f.image_bgr.mean()) / 40) for f in frames]
    assert seen == sorted(seen) and seen[-1] == FRAMES - 1  # the newest always arrives


def test_devices_are_parsed_and_bad_ones_named() -> None:
    assert parse_device("0") == 0 and parse_device(" 2 ") == 2
    assert parse_device("/dev/video1") == "/dev/video1"
    gst = "v4l2src device=/dev/video0 ! videoconvert ! appsink"
    assert parse_device(gst) == gst
    with pytest.raises(CameraError, match=r"no-such-camera\.avi"):
        OpenCvFrameSource("/nonexistent/no-such-camera.avi", SimClock())
    with pytest.raises(CameraError, match="api 'v4l3'"):
        OpenCvFrameSource("0", SimClock(), api="v4l3")
    with pytest.raises(CameraError, match="device is needed"):
        open_frame_source({}, SimClock())
