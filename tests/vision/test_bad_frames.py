"""Frames a real camera can hand over that the camera model does not describe: grey (a
GStreamer GRAY8 pipeline), empty, float, or another size than CAM_WIDTH × CAM_HEIGHT.
Each is dropped and counted; the track goes on, on the simulator's true box."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sim.camera import CameraFrame
from tests.vision.scenes import on_target, scene, still

EAST = math.pi / 2


def grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def empty(image: np.ndarray) -> np.ndarray:
    return np.zeros((0, 0, 3), np.uint8)


def doubled(image: np.ndarray) -> np.ndarray:
    return cv2.resize(image, (2 * image.shape[1], 2 * image.shape[0]))


def floats(image: np.ndarray) -> np.ndarray:
    return image.astype(np.float32)


@pytest.mark.parametrize("spoil", [grey, empty, doubled, floats])
def test_a_frame_unlike_the_camera_model_is_dropped_and_the_track_goes_on(spoil) -> None:  # type: ignore[no-untyped-def]
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(3.5, 0.8, EAST)}, latency_s=0.3)
    s.run(2.0)
    assert s.pipeline.report.found and s.pipeline.report.source == "tracker"
    good = s.pipeline.frame
    assert good is not None
    for k in range(3):
        # before: grey and empty frames raised cv2.error out of step(), a doubled or
        # float frame lost the track
        s.source.push(CameraFrame(s.world.time_s + 0.001 * k, 0, spoil(good.image_bgr)))
        s.pipeline.step()
    assert s.pipeline.bad_frames == 3
    assert s.pipeline.report.found
    s.run(1.0)
    last = s.samples[-1]
    assert last.report.found and on_target(last.report, last.truths[1])


def test_a_snapshot_into_a_folder_that_cannot_be_made_is_no_crash(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """IMAGE_START_CAPTURE from a GCS while the snapshot folder's place holds a file."""
    s = scene({0: still(0.0, 0.0, 0.0), 1: still(3.5, 0.8, EAST)}, latency_s=0.3)
    blocker = tmp_path / "vision"
    blocker.write_text("not a folder")
    s.pipeline.snapshot_dir = blocker
    s.run(1.0)
    s.pipeline.request_snapshot()
    s.pipeline.step()  # before: FileExistsError out of step() (the runner logged it)
    assert s.pipeline.snapshots == [] and blocker.read_text() == "not a folder"
    s.pipeline.snapshot_dir = tmp_path / "ok"
    s.pipeline.request_snapshot()
    s.run(0.2)
    assert len(s.pipeline.snapshots) == 1 and s.pipeline.snapshots[0].stat().st_size > 1000
